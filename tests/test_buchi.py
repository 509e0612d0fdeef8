"""Tests of planner.buchi (emptiness, lassos, acceptance, trim) and planner.hoa."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.automata import (
    Buchi,
    Edge,
    accepting_lasso,
    accepts,
    from_hoa,
    is_empty,
    to_dot,
    to_hoa,
    translate,
    trim,
)
from planner.automata.scc import strongly_connected_components

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "planner"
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


def shared_formulas() -> list[str]:
    path = DATA / "formulas.tsv"
    if not path.exists():
        return ["a U b"]
    with path.open() as fh:
        return [row["formula"] for row in csv.DictReader(fh, delimiter="\t")]


@pytest.mark.parametrize("text", shared_formulas())
def test_hoa_round_trip(text: str) -> None:
    b = translate(text)
    assert from_hoa(to_hoa(b, name=text)) == b


def test_hoa_output_shape() -> None:
    text = to_hoa(translate("a U b"))
    assert text.startswith("HOA: v1\n")
    for line in ('AP: 2 "a" "b"', "acc-name: Buchi", "Acceptance: 1 Inf(0)", "--BODY--"):
        assert line in text
    assert "State: 1 {0}\n[t] 1\n" in text and "[1] 1" in text and text.endswith("--END--\n")


def test_from_hoa_reads_disjunctions_constants_and_comments() -> None:
    text = """HOA: v1 /* comment */
    States: 2 Start: 0 AP: 2 "a" "b" acc-name: Buchi Acceptance: 1 Inf(0)
    --BODY--
    State: 0 "first" {0}
    [!(0 | 1) | 0&1] 1
    [f] 0
    State: 1
    [t] 1
    --END--"""
    b = from_hoa(text)
    assert b.props == ("a", "b") and b.accepting == {0}
    assert sorted((e.src, e.dst, e.pos, e.neg) for e in b.edges) == [
        (0, 1, 0, 3),
        (0, 1, 3, 0),
        (1, 1, 0, 0),
    ]
    all_acc = from_hoa(text.replace("Acceptance: 1 Inf(0)", "Acceptance: 0 t"))
    assert all_acc.accepting == {0, 1}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("Acceptance: 1 Inf(0)", "Acceptance: 2 Inf(0)&Inf(1)"), "unsupported acceptance"),
        (("[t] 1\n", "[t] 1 {0}\n"), "transition-based"),
        (("[t] 1\n", "1\n"), "implicit labels"),
        (("Start: 0", "Start: 0&1"), "conjunctive initial"),
        (("[t] 1\n", "[@x] 1\n"), "aliases"),
        (("HOA: v1", "HOA: v2"), "HOA: v1"),
        (("[t] 1\n", "[t] 7\n"), "out of range"),
    ],
)
def test_from_hoa_rejects_unsupported_input(change: tuple[str, str], message: str) -> None:
    text = 'HOA: v1 States: 2 Start: 0 AP: 1 "a" Acceptance: 1 Inf(0) --BODY--\n'
    text += "State: 0 {0}\n[0] 1\nState: 1\n[t] 1\n--END--\n"
    with pytest.raises(ValueError, match=message):
        from_hoa(text.replace(*change))


def test_to_dot() -> None:
    dot = to_dot(translate("a U b"))
    assert dot.startswith("digraph") and "doublecircle" in dot
    assert '0 -> 1 [label="b"];' in dot and "init -> 0;" in dot


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_from_hoa_fuzz_raises_only_value_errors(data: st.DataObject) -> None:
    text = to_hoa(translate("GF(a & XF b) & G!c"))
    i = data.draw(st.integers(0, len(text)))
    j = data.draw(st.integers(i, min(len(text), i + 8)))
    junk = data.draw(st.text(alphabet='0123!&|[]{}()tf "-:STAabc\n', max_size=6))
    try:
        from_hoa(text[:i] + junk + text[j:])
    except ValueError:
        pass
