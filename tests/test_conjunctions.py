"""Large conjunctions: planned and monitored conjunct by conjunct, judged by `holds`."""

import numpy as np
import pytest

from gcrl_ltl.evaluation.tasks import sample_tasks
from planner.automata.buchi import Edge
from planner.formulas.semantics import holds
from planner.planning import conjunctions
from planner.planning.conjunctions import (
    ConjunctionMonitor,
    ConjunctionPlanner,
    is_large_conjunction,
    monitor_for,
    planner_for,
)
from planner.planning.monitor import Monitor
from planner.planning.search import NoExecutablePlanError, Planner, UnsatisfiableError

PROPS = tuple("abcdefghijkl")


def _word(plan, start=()):
    """The word the plan asks for: empty letters between the targets, then idling."""
    word = [set(start)]
    for step in plan.prefix:
        word += [{plan.props[step.target_pos.bit_length() - 1]}, set()]
    return word


def _random_values(seed):
    table = np.random.default_rng(seed).uniform(0.05, 1.0, (len(PROPS) + 1, len(PROPS)))
    return lambda g_from, g_to: table[np.asarray(g_from) + 1, np.asarray(g_to)]


@pytest.mark.parametrize("family", ["conjunctions_12", "depth_15", "partially_ordered"])
def test_plans_of_large_conjunctions_satisfy_the_formula(family):
    formulas = [f for f in sample_tasks(family, 40, PROPS, 5) if is_large_conjunction(f, PROPS)]
    assert len(formulas) >= 5
    for k, f in enumerate(formulas):
        planner = planner_for(f, PROPS, exclusive=True)
        assert isinstance(planner, ConjunctionPlanner)
        for plan in (planner.plan(_random_values(k)), planner.plan(random_path=True, rng=k)):
            assert holds(f, _word(plan), [set()]), (f, plan.describe())


def test_avoid_sets_keep_the_plan_alive():
    # Walking onto `a` before `b` violates the second conjunct: the first steps avoid it.
    f = ("(!a U b) & F(c & F(d & F(e & F(f)))) & F(g & F(h & F(i & F(j)))) "
         "& F(k & F(l & F(c & F(d))))")
    assert is_large_conjunction(f, PROPS)
    plan = planner_for(f, PROPS, exclusive=True).plan(None)
    a, b = 1 << PROPS.index("a"), 1 << PROPS.index("b")
    steps = list(plan.prefix)
    first_b = next(i for i, s in enumerate(steps) if s.target_pos == b)
    assert all(s.avoid & a for s in steps[: first_b + 1])
    assert not any(s.avoid & a for s in steps[first_b + 1:])
    assert holds(f, _word(plan), [set()])


def test_beam_finds_the_exact_optimum_on_small_conjunctions(monkeypatch):
    formulas = sample_tasks("partially_ordered", 60, PROPS, 2)
    formulas = [f for f in formulas if ") & F(" in f and "|" not in f][:12]
    assert formulas
    exact = {f: Planner(f, PROPS, exclusive=True) for f in formulas}
    monkeypatch.setattr(conjunctions, "PRODUCT_LIMIT", 1)
    conjunctions._conjuncts.cache_clear()
    try:
        for k, f in enumerate(formulas):
            values = _random_values(100 + k)
            ours = ConjunctionPlanner(f, PROPS).plan(values)
            best = exact[f].plan(values)
            assert ours.cost == pytest.approx(best.cost, rel=1e-9), f
    finally:
        conjunctions._conjuncts.cache_clear()


def test_conjunction_monitor_agrees_with_the_exact_one(monkeypatch):
    formulas = ["F(a & F b) & F(c & F d)", "(!a U b) & F(c & F a)", "F(a & F b) & G !c",
                "F(a & X(!b U c)) & G !d"]
    props = tuple("abcd")
    rng = np.random.default_rng(0)
    letters = np.eye(4, dtype=bool)[rng.integers(0, 4, (300, 12))]
    traces = letters & (rng.random((300, 12, 1)) < 0.6)  # at most one letter, or none
    exact = {f: Monitor(f, props) for f in formulas}
    monkeypatch.setattr(conjunctions, "PRODUCT_LIMIT", 1)
    conjunctions._conjuncts.cache_clear()
    try:
        for f in formulas:
            ours = monitor_for(f, props)
            assert isinstance(ours, ConjunctionMonitor)
            v_ours, v_exact = ours.verdict(traces), exact[f].verdict(traces)
            assert np.array_equal(v_ours == 1, v_exact == 1), f  # satisfied: exact
            assert np.all(v_exact[v_ours == -1] == -1), f  # violated: sound
            s_ours, step_ours = ours.finite_success(traces)
            s_exact, step_exact = exact[f].finite_success(traces)
            assert np.array_equal(s_ours, s_exact), f
            assert np.array_equal(step_ours, step_exact), f
    finally:
        conjunctions._conjuncts.cache_clear()


def test_errors_for_large_conjunctions():
    tail = " & F(c & F(d & F(e))) & F(f & F(g & F(h))) & F(i & F(j & F(k)))"
    with pytest.raises(UnsatisfiableError):  # the simplifier sees this one
        planner_for("G(a & X !a)" + tail, PROPS, exclusive=True)
    contradiction = "F(a & F b) & G(a -> X G !b)" + tail  # b with a, or never again
    assert is_large_conjunction(contradiction, PROPS)
    with pytest.raises(NoExecutablePlanError, match="conjuncts"):
        planner_for(contradiction, PROPS, exclusive=True)


def test_replanning_starts_from_a_product_state():
    f = sample_tasks("conjunctions_12", 1, PROPS, 11)[0]
    planner = planner_for(f, PROPS, exclusive=True)
    plan = planner.plan(None)
    middle = plan.prefix[len(plan.prefix) // 2]
    rest = planner.plan(None, start=middle.node)
    done = _word(plan)[: 2 * (len(plan.prefix) // 2 + 1)]
    assert holds(f, done + _word(rest)[1:], [set()])
    assert len(rest.prefix) < len(plan.prefix)


def test_safety_conjuncts_are_avoided_while_travelling_and_after():
    f = "G !a & F(b & F(c & F d)) & F(e & F(f & F g)) & F(h & F(i & F j)) & G !k"
    assert is_large_conjunction(f, PROPS)
    planner = planner_for(f, PROPS, exclusive=True)
    plan = planner.plan(None)
    a_k = 1 << PROPS.index("a") | 1 << PROPS.index("k")
    assert len(plan.prefix) == 9 and all(s.avoid & a_k == a_k for s in plan.prefix)
    assert plan.hold_avoid == a_k
    done = planner.plan(None, start=plan.prefix[-1].node)  # from the final state: just stay
    assert done.prefix == () and done.hold_avoid == a_k
    assert holds(f, _word(plan), [set()]) and not holds(f, _word(plan) + [{"k"}], [set()])


def test_a_conjunct_that_needs_a_fixed_step_is_named():
    f = "X a & F(b & F(c & F d)) & F(e & F(f & F g)) & F(h & F(i & F j))"
    assert is_large_conjunction(f, PROPS)
    with pytest.raises(NoExecutablePlanError, match="conjunct 'Xa'"):
        planner_for(f, PROPS, exclusive=True)


@pytest.mark.parametrize("family", ["conjunctions_12", "depth_15"])
def test_stacked_lookups_match_the_conjuncts_own_tables(family):
    # The beam search reads all conjuncts at once (stacked tables, place values);
    # the same answers as one conjunct at a time, on reachable product states.
    rng = np.random.default_rng(3)
    formulas = [f for f in sample_tasks(family, 30, PROPS, 2) if is_large_conjunction(f, PROPS)]
    for f in formulas:
        planner = planner_for(f, PROPS, exclusive=True)
        comps = planner.components
        state = np.stack([rng.integers(0, c.next.shape[0], 64) for c in comps], 1)
        target = rng.integers(0, len(PROPS), 64)
        fatal = np.zeros((64, len(PROPS)), bool)
        final = np.ones(64, bool)
        key = np.zeros(64, np.int64)
        for i, c in enumerate(comps):
            fatal |= c.next[state[:, i], 1:] < 0
            final &= c.idle_ok[state[:, i]]
            key = key * c.next.shape[0] + state[:, i]
        key = key * len(PROPS) + target
        np.testing.assert_array_equal(planner._fatal(state), fatal)
        np.testing.assert_array_equal(planner._final(state), final)
        np.testing.assert_array_equal(planner._keys(state, target), key)
        assert len(np.unique(key)) == len({tuple(r) for r in np.c_[state, target]})


def test_enabling_columns_are_the_letters_each_guard_enables():
    letters = [0] + [1 << i for i in range(5)]
    for pos in range(1 << 5):
        for neg in range(1 << 5):
            edge = Edge(0, 0, pos, neg)
            expected = [c for c, letter in enumerate(letters) if edge.enabled(letter)]
            assert conjunctions._enabling_columns(pos, neg, 5) == expected, (pos, neg)
