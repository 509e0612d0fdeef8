"""F-sequences built directly (planner.automata.sequences) against the translation pipeline.

For random sequences (LetterWorld's partially ordered tasks are conjunctions of them)
and their negations, the directly built automaton must be the pipeline's up to the
numbering of states (an isomorphism that keeps the initial state, the accepting states
and every edge's guard), give the same monitor verdicts on random traces, and the same
plan costs; every other formula must go through the pipeline.
"""

from collections import deque

import numpy as np
import pytest

from gcrl_ltl.evaluation.tasks import eventually_sampler
from planner.automata import sequences
from planner.automata.sequences import MAX_TERMS, sequence_automaton
from planner.automata.translation import translate
from planner.formulas import negate, parse
from planner.planning.monitor import Monitor
from planner.planning.search import Planner

PROPS = tuple("abcdefghijkl")


def pipeline(f, props):
    with sequences.disabled():
        return translate(f, props)


def isomorphism(a, b) -> dict[int, int] | None:
    """The state map a -> b matching guards edge for edge, or None."""
    if (a.n_states, len(a.edges), len(a.accepting)) != (b.n_states, len(b.edges),
                                                         len(b.accepting)):
        return None

    def guards(x, q):
        out: dict[int, set] = {}
        for e in x.out_edges(q):
            out.setdefault(e.dst, set()).add((e.pos, e.neg))
        return {frozenset(g): d for d, g in out.items()}

    m = {a.init: b.init}
    todo = deque([a.init])
    while todo:
        q = todo.popleft()
        ga, gb = guards(a, q), guards(b, m[q])
        if set(ga) != set(gb):
            return None
        for g, d in ga.items():
            if d in m:
                if m[d] != gb[g]:
                    return None
            else:
                m[d] = gb[g]
                todo.append(d)
    if len(m) != a.n_states or {m[q] for q in a.accepting} != set(b.accepting):
        return None
    return m


def random_sequences(n, max_depth, props, seed):
    rng = np.random.default_rng(seed)
    return [eventually_sampler(rng, props, 1, max_depth, 1, 1, p_disjunction=0.4)
            for _ in range(n)]


@pytest.mark.parametrize("props,max_depth,seed", [(tuple("abcd"), 6, 0), (PROPS, 15, 1)])
def test_sequences_and_negations_are_the_pipelines_automata(props, max_depth, seed):
    for text in random_sequences(40, max_depth, props, seed):
        for f in (parse(text), negate(parse(text))):
            fast = sequence_automaton(f, props)
            assert fast is not None, f
            assert translate(f, props) == fast  # the call site in translate uses it
            assert isomorphism(fast, pipeline(f, props)) is not None, f


def test_same_verdicts_and_plan_costs_as_the_pipeline():
    rng = np.random.default_rng(5)
    props = tuple("abcdef")
    for text in random_sequences(25, 8, props, 2):
        traces = rng.random((64, 30, len(props))) < 0.15
        exclusive = np.zeros_like(traces)
        exclusive[np.arange(64)[:, None], np.arange(30)[None], rng.integers(0, 6, (64, 30))] = (
            rng.random((64, 30)) < 0.5)
        fast_m = Monitor(text, props)
        with sequences.disabled():
            slow_m = Monitor(text, props)
        for t in (traces, exclusive):
            np.testing.assert_array_equal(fast_m.verdict(t), slow_m.verdict(t))
            np.testing.assert_array_equal(fast_m.verdict_step(t), slow_m.verdict_step(t))
        table = rng.random((len(props) + 1, len(props)))

        def values(g_from, g_to, table=table):
            return table[np.asarray(g_from) + 1, np.asarray(g_to)]

        fast_p = Planner(text, props, exclusive=True).plan(values)
        with sequences.disabled():
            slow_p = Planner(parse(text), props, exclusive=True).plan(values)  # uncached key
        assert fast_p.cost == pytest.approx(slow_p.cost, rel=1e-12)
        assert [(s.target_pos, s.target_neg, s.avoid) for s in fast_p.prefix] == [
            (s.target_pos, s.target_neg, s.avoid) for s in slow_p.prefix]


@pytest.mark.parametrize("text", [
    "F a & F b", "F(a & F(a | b))", "G a", "a U b", "F(a & X b)", "F !a", "F(a & G b)",
    "F(a & b & F c)", "GF a", "G(!a | F b)", "true",
])
def test_other_formulas_go_through_the_pipeline(text):
    assert sequence_automaton(parse(text), tuple("abc")) is None


def test_long_sequences_go_through_the_pipeline():
    def chain(n):
        text = "F(a)"
        for i in range(1, n):
            text = f"F({'ab'[i % 2]} & {text})"
        return parse(text)

    assert sequence_automaton(chain(MAX_TERMS), ("a", "b")).n_states == MAX_TERMS + 1
    assert sequence_automaton(chain(MAX_TERMS + 1), ("a", "b")) is None
