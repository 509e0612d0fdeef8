"""The task monitor: LTL3 verdicts on finite label traces and accepting-visit counts."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planner.automata import from_hoa, to_hoa, translate
from planner.formulas import holds
from planner.planning.monitor import SATISFIED, UNDECIDED, VIOLATED, Monitor
from planner.planning.search import UnknownPropositionError

PROPS = ("a", "b")
LETTERS = [frozenset(s) for s in ([], ["a"], ["b"], ["a", "b"])]


def trace(props, *letters):
    """bool [T, P] from letters written as strings of proposition names ("" = none)."""
    return np.array([[p in letter.split() for p in props] for letter in letters],
                    dtype=bool).reshape(len(letters), len(props))


def ltl3(formula, prefix):
    """Brute force: satisfied / violated iff all / none of the lasso extensions
    ``prefix · v · w^ω`` (|v| <= 1, |w| <= 2) hold."""
    results = set()
    for nv in (0, 1):
        for v in itertools.product(LETTERS, repeat=nv):
            for nw in (1, 2):
                for w in itertools.product(LETTERS, repeat=nw):
                    results.add(holds(formula, list(prefix) + list(v), list(w)))
    return SATISFIED if results == {True} else VIOLATED if results == {False} else UNDECIDED


SMALL = ["F a", "G a", "a U b", "G(a -> F b)", "X a", "FG a", "GF a", "!a U b", "a R b",
         "F(a & X b)", "a & X !a", "true", "false", "a W b"]


@pytest.mark.parametrize("formula", SMALL)
def test_verdicts_match_the_lasso_semantics(formula):
    m = Monitor(formula, PROPS)
    traces = [t for n in range(3) for t in itertools.product(LETTERS, repeat=n)]
    for prefix in traces:
        arr = np.array([[p in letter for p in PROPS] for letter in prefix], bool).reshape(-1, 2)
        assert m.verdict(arr) == ltl3(formula, prefix), (formula, prefix)


@pytest.mark.parametrize("formula", ["a U b", "G(a -> X b)", "F a & G !b", "true", "false"])
def test_verdict_step_is_the_first_deciding_letter(formula):
    m = Monitor(formula, PROPS)
    rng = np.random.default_rng(0)
    batch = rng.random((40, 6, 2)) < 0.4
    verdict, step = m.evaluate(batch)
    for tr, v, s in zip(batch, verdict, step, strict=True):
        prefix_verdicts = [int(m.verdict(tr[:t])) for t in range(7)]
        assert v == prefix_verdicts[-1]
        if v == UNDECIDED:
            assert s == -1
        else:
            first = next(t for t, x in enumerate(prefix_verdicts) if x != UNDECIDED)
            assert s == max(first - 1, 0)


def test_avoidance_family():
    props = ("a", "b", "c", "d")
    m = Monitor("!a U (b & (!c U d))", props)
    cases = [
        (["", "b", "", "d"], SATISFIED, 3),
        (["", "a"], VIOLATED, 1),
        (["b", "c"], UNDECIDED, -1),  # b & (!c U d) may still hold later
        (["b", "a c"], VIOLATED, 1),
        (["b d"], SATISFIED, 0),
        (["b", ""], UNDECIDED, -1),
        (["", "b", "a", "d"], SATISFIED, 3),  # a is allowed once b held
    ]
    # padding with empty letters does not change these verdicts
    batch = np.stack([np.pad(trace(props, *t), ((0, 4 - len(t)), (0, 0))) for t, _, _ in cases])
    verdict, step = m.evaluate(batch)
    assert verdict.tolist() == [v for _, v, _ in cases]
    assert step.tolist() == [s for _, _, s in cases]


def test_avoid_more_family_is_never_satisfied_on_a_finite_trace():
    props = ("a", "b", "c", "d")
    m = Monitor("F(a & X(!b U c)) & G!d", props)
    assert m.verdict(trace(props, "a", "", "c")) == UNDECIDED  # G!d stays open
    assert m.verdict(trace(props, "a", "b")) == UNDECIDED  # may try a again
    assert m.verdict(trace(props, "a", "c", "d")) == VIOLATED
    assert m.verdict_step(trace(props, "", "d", "a")) == 1


def rounds(k, gap=1):
    letters = [""]
    for _ in range(k):
        letters += ["a"] + [""] * gap + ["b"] + [""] * gap
    return letters


def test_omega_loop_counts_rounds():
    props = ("a", "b", "c")
    m = Monitor("GF(a & XF b) & G!c", props)
    counts = [int(m.accepting_visits(trace(props, *rounds(k)))) for k in range(5)]
    assert counts == [0, 1, 2, 3, 4]  # one accepting visit per completed a -> b round
    assert m.verdict(trace(props, *rounds(3))) == UNDECIDED
    hit = trace(props, *rounds(3), "c")
    assert m.verdict(hit) == VIOLATED and m.accepting_visits(hit) == 0


def test_omega_stability_counts_the_final_stretch():
    m = Monitor("FG a", ("a",))
    t = trace(("a",), "a", "a", "", "a", "a", "a")
    assert m.accepting_visits(t) == 3
    assert m.verdict(t) == UNDECIDED
    batch = np.stack([t, trace(("a",), "", "", "", "", "", "a")])
    assert m.accepting_visits(batch).tolist() == [3, 1]


def test_shapes_and_errors():
    m = Monitor("F a", PROPS)
    one = trace(PROPS, "", "a")
    assert m.verdict(one).shape == () and m.verdict(one[None]).shape == (1,)
    assert m.verdict(np.zeros((3, 0, 2), bool)).tolist() == [UNDECIDED] * 3
    with pytest.raises(ValueError, match="P = 2"):
        m.verdict(np.zeros((4, 3), bool))
    with pytest.raises(UnknownPropositionError, match="known: a, b"):
        Monitor("F c", PROPS)
    assert Monitor("F b").props == ("b",)


def _trace(letters, props):
    """bool [T, P] from a list of sets of proposition names."""
    return np.array([[p in step for p in props] for step in letters], bool)


def test_finite_success_counts_a_safety_part_that_never_broke():
    props = ("a", "b", "c", "d")
    m = Monitor("F(a & X(!b U c)) & G!d", props)
    good = _trace([set(), {"a"}, set(), {"c"}, set()], props)
    touched_d = _trace([set(), {"a"}, set(), {"c"}, {"d"}], props)
    b_before_c = _trace([set(), {"a"}, {"b"}, {"c"}, set()], props)
    unfinished = _trace([set(), {"a"}, set(), set(), set()], props)
    ok, step = m.finite_success(np.stack([good, touched_d, b_before_c, unfinished]))
    assert ok.tolist() == [True, False, False, False]
    assert step.tolist() == [3, -1, -1, -1]
    assert (m.verdict(good[None]) == 0).all()  # LTL3 alone never says satisfied here


def test_finite_success_agrees_with_ltl3_on_cosafe_formulas():
    props = ("a", "b")
    m = Monitor("F(a & F b)", props)
    traces = np.stack([_trace([{"a"}, set(), {"b"}, set()], props),
                       _trace([{"b"}, set(), {"a"}, set()], props)])
    ok, step = m.finite_success(traces)
    verdict, vstep = m.evaluate(traces)
    assert ok.tolist() == [True, False] and step[0] == vstep[0] == 2
    assert verdict.tolist() == [1, 0]


# ------------------------------------------------------------ from automata


def all_traces(n_props, length):
    letters = list(itertools.product([False, True], repeat=n_props))
    words = list(itertools.product(letters, repeat=length))
    return np.array(words, bool).reshape(len(words), length, n_props)


@pytest.mark.parametrize("formula", SMALL)
def test_a_monitor_of_the_automaton_and_its_negation_is_the_formulas(formula):
    by_formula = Monitor(formula, PROPS)
    automaton = from_hoa(to_hoa(translate(formula, PROPS)))
    exact = Monitor(automaton, negation=translate(f"!({formula})", PROPS))
    alone = Monitor(automaton)
    for length in range(4):
        traces = all_traces(2, length)
        expected = by_formula.judge(traces)
        got = exact.judge(traces)
        for a, b in zip(expected, got, strict=True):
            assert a.tolist() == b.tolist(), formula
        # Without the negation: violated is exact, satisfied is sound.
        v = alone.verdict(traces)
        assert ((v == VIOLATED) == (expected.verdict == VIOLATED)).all()
        assert ((v != SATISFIED) | (expected.verdict == SATISFIED)).all()
        assert (alone.accepting_visits(traces) == expected.accepting_visits).all()


def test_a_monitor_of_an_automaton_alone_sees_a_finished_task():
    m = Monitor(from_hoa(to_hoa(translate("F(a & F b)"))))
    assert m.props == ("a", "b")
    assert m.verdict(trace(m.props, "a", "", "b")) == SATISFIED
    assert m.verdict(trace(m.props, "b")) == UNDECIDED
    # GFa | FG!a is valid, but in this union of GFa's (0, 1) and FG!a's (2, 3)
    # automata no state accepts every continuation on its own.
    union = from_hoa("""HOA: v1 States: 4 Start: 1 Start: 3 AP: 1 "a" Acceptance: 1 Inf(0)
        --BODY-- State: 0 {0} [0] 0 [!0] 1  State: 1 [0] 0 [!0] 1
        State: 2 {0} [!0] 2  State: 3 [t] 3 [!0] 2 --END--""")
    valid = Monitor(union)
    assert valid.verdict(trace(("a",), "a", "a")) == UNDECIDED
    assert Monitor("GFa | FG!a", ("a",)).verdict(trace(("a",), "a")) == SATISFIED


def test_a_monitor_of_an_automaton_takes_a_proposition_order():
    b = translate("a U b")
    m = Monitor(b, ("z", "b", "a"))
    assert m.props == ("z", "b", "a")
    assert m.verdict(trace(m.props, "a", "b")) == SATISFIED
    with pytest.raises(UnknownPropositionError, match="in the automaton; known: a"):
        Monitor(b, ("a",))
    with pytest.raises(TypeError, match="negation"):
        Monitor("a U b", negation=b)
