"""Tests of planner.automata.buchi: emptiness, lassos, acceptance, trim, with_props, SCCs."""

from __future__ import annotations

import pytest

from planner.automata import (
    Buchi,
    Edge,
    accepting_lasso,
    accepts,
    is_empty,
    translate,
    trim,
    with_props,
)
from planner.automata.scc import strongly_connected_components
from planner.errors import PropositionError

T = (0, 0)  # the true cube


def automaton(n: int, accepting: set[int], edges: list[tuple[int, int, int, int]]) -> Buchi:
    return Buchi(("a", "b"), n, 0, frozenset(accepting), tuple(sorted(Edge(*e) for e in edges)))


# 0 -a-> 1 -b-> 1 (accepting loop), 0 -!a-> 2 (dead end), 3 unreachable accepting loop.
SAMPLE = automaton(
    4, {1, 3}, [(0, 1, 1, 0), (1, 1, 2, 0), (0, 2, 0, 1), (2, 2, 0, 0), (3, 3, 0, 0)]
)


def test_scc_numbering_is_reverse_topological() -> None:
    succ = [[1], [2], [1, 3], [], [4]]
    comp = strongly_connected_components(5, succ)
    assert comp[1] == comp[2] and len(set(comp)) == 4
    assert comp[3] < comp[1] < comp[0]


def test_emptiness_and_lasso() -> None:
    assert not is_empty(SAMPLE)
    prefix, cycle = accepting_lasso(SAMPLE)
    assert [(e.src, e.dst) for e in prefix] == [(0, 1)]
    assert [(e.src, e.dst) for e in cycle] == [(1, 1)]
    assert accepts(SAMPLE, [e.pos for e in prefix], [e.pos for e in cycle])
    dead = automaton(2, {1}, [(0, 1, 0, 0)])
    assert is_empty(dead) and accepting_lasso(dead) is None


def test_lasso_of_translated_formulas_is_accepted() -> None:
    for text in ("GF(y & XF w) & G!r", "!j U (w & (!y U r))", "a", "G(a -> X !a) & GF a"):
        b = translate(text)
        prefix, cycle = accepting_lasso(b)
        chain = prefix + cycle
        assert chain[0].src == b.init and cycle[-1].dst == cycle[0].src
        assert cycle[0].src in b.accepting
        assert all(x.dst == y.src for x, y in zip(chain, chain[1:], strict=False))
        assert accepts(b, [e.pos for e in prefix], [e.pos for e in cycle])


def test_accepts() -> None:
    assert accepts(SAMPLE, [0b01], [0b10])
    assert not accepts(SAMPLE, [0b01], [0b00])  # stuck in 1 without b
    assert not accepts(SAMPLE, [], [0b00])  # 0 -> 2, never accepting
    with pytest.raises(ValueError):
        accepts(SAMPLE, [1], [])


def test_trim_keeps_useful_states_renumbered() -> None:
    t = trim(SAMPLE)
    assert (t.n_states, t.init, t.accepting) == (2, 0, frozenset({1}))
    assert [(e.src, e.dst) for e in t.edges] == [(0, 1), (1, 1)]
    empty = trim(automaton(3, {2}, [(0, 1, 0, 0), (1, 0, 0, 0), (0, 0, 0, 0)]))
    assert (empty.n_states, empty.edges, empty.accepting) == (1, (), frozenset())


def test_successors_and_out_edges() -> None:
    assert SAMPLE.successors(frozenset({0}), 0b01) == {1}
    assert SAMPLE.successors(frozenset({0, 1}), 0b10) == {1, 2}
    assert [e.dst for e in SAMPLE.out_edges(0)] == [1, 2]




def test_with_props_reorders_and_extends_the_masks() -> None:
    b = with_props(SAMPLE, ("c", "b", "a"))
    assert b.props == ("c", "b", "a")
    for x, y in zip(SAMPLE.edges, sorted(b.edges, key=lambda e: (e.src, e.dst)), strict=True):
        assert (x.src, x.dst) == (y.src, y.dst)
    assert accepts(b, [0b100], [0b010]) and not accepts(b, [0b001], [0b010])
    assert with_props(SAMPLE, SAMPLE.props) is SAMPLE
    with pytest.raises(PropositionError, match="missing from props: b"):
        with_props(SAMPLE, ("a",))
    with pytest.raises(PropositionError, match="repeated"):
        with_props(SAMPLE, ("a", "b", "a"))
