"""Tests of planner.translate against the reference lasso semantics, and of its parts."""

from __future__ import annotations

import random
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ltl_strategies import PROPS, formulas, lassos, mask
from planner_data import shared_rows

from planner.automata import translate
from planner.automata.buchi import accepts, is_empty
from planner.automata.cube import TRUE_CUBE, conj, cube_to_string, implies, simplify_cubes
from planner.automata.simulation import MAX_PROPS, Letters, direct_simulation
from planner.formulas import Formula, Not, atomic_propositions, holds, parse


def random_lasso(rng: random.Random, n_props: int) -> tuple[list[int], list[int]]:
    prefix = [rng.getrandbits(n_props) for _ in range(rng.randint(0, 3))]
    cycle = [rng.getrandbits(n_props) for _ in range(rng.randint(1, 4))]
    return prefix, cycle


def names(letter: int, props: tuple[str, ...]) -> frozenset[str]:
    return frozenset(p for i, p in enumerate(props) if letter >> i & 1)


def check_against_semantics(f: Formula, words: list[tuple[list[int], list[int]]]) -> None:
    b = translate(f, PROPS)
    nb = translate(Not(f), PROPS)
    for prefix, cycle in words:
        expected = holds(f, [names(x, PROPS) for x in prefix], [names(x, PROPS) for x in cycle])
        assert accepts(b, prefix, cycle) == expected, (str(f), prefix, cycle)
        assert accepts(nb, prefix, cycle) != expected, (str(f), prefix, cycle)


@pytest.mark.parametrize("row", shared_rows(), ids=lambda r: r["id"])
def test_shared_formulas_match_semantics(row: dict[str, str]) -> None:
    f = parse(row["formula"])
    b = translate(f)
    rng = random.Random(row["id"])
    for _ in range(60):
        prefix, cycle = random_lasso(rng, len(b.props))
        word = ([names(x, b.props) for x in prefix], [names(x, b.props) for x in cycle])
        assert accepts(b, prefix, cycle) == holds(f, *word), (prefix, cycle)


lasso_masks = lassos().map(
    lambda w: ([mask(x, PROPS) for x in w[0]], [mask(x, PROPS) for x in w[1]])
)


@settings(max_examples=2000, deadline=None)
@given(formulas(), st.lists(lasso_masks, min_size=6, max_size=6))
def test_random_formulas_match_semantics(f: Formula, words: list) -> None:
    check_against_semantics(f, words)


@pytest.mark.slow
@settings(max_examples=5000, deadline=None)
@given(formulas(max_leaves=14), st.lists(lasso_masks, min_size=10, max_size=10))
def test_random_formulas_match_semantics_many(f: Formula, words: list) -> None:
    check_against_semantics(f, words)


def test_props_order_and_extra_props() -> None:
    b = translate("F(b & !a)", props=["b", "z", "a"])
    assert b.props == ("b", "z", "a")
    assert accepts(b, [], [0b001]) and accepts(b, [], [0b011])
    assert not accepts(b, [], [0b101])
    assert all(not (e.pos | e.neg) & 0b010 for e in b.edges)


def test_missing_props_are_named() -> None:
    with pytest.raises(ValueError, match="missing from props: b, c"):
        translate("a U (b & c)", props=["a"])
    with pytest.raises(ValueError, match="repeated"):
        translate("a", props=["a", "a"])


@pytest.mark.parametrize("text", ["false", "F(p & G!p)", "a & !a", "G a & F !a"])
def test_unsatisfiable_gives_one_state_no_edge(text: str) -> None:
    b = translate(text)
    assert (b.n_states, b.edges, b.accepting) == (1, (), frozenset())
    assert is_empty(b)


def test_true_is_one_accepting_state_with_a_loop() -> None:
    b = translate("true")
    assert b.n_states == 1 and b.accepting == {0} and len(b.edges) == 1


@pytest.mark.parametrize(
    ("text", "n_states"),
    [
        ("GF(y & XF w) & G!r", 3),  # the paper's Fig. 1 task
        ("!j U (w & (!y U r))", 3),  # the paper's Fig. 2 task
        ("F((room_0_2 | room_2_0) & F room_2_2)", 3),
        ("GFp0 & GFp1 & GFp2 & GFp3 & GFp4", 6),
        ("(p0 U (p1 U p2)) | (p1 U (p2 U p0)) | (p2 U (p0 U p1))", 2),
        ("F((c | n) & F(r & Fd)) & F(q & F((r | t) & Fm))", 16),
    ],
)
def test_known_sizes(text: str, n_states: int) -> None:
    assert translate(text).n_states == n_states


def test_automaton_uses_only_its_props() -> None:
    for text in ("a U b", "G(a -> X b)", "a & !a | c"):
        b = translate(text)
        assert b.props == atomic_propositions(parse(text))
        full = (1 << len(b.props)) - 1
        assert all(e.pos & e.neg == 0 and (e.pos | e.neg) & ~full == 0 for e in b.edges)


def test_planner_imports_without_jax() -> None:
    code = (
        "import sys; sys.modules['jax'] = None\n"
        "import planner, planner.formulas, planner.automata, planner.planning\n"
        "import planner.verify, planner.errors, planner.ltl, planner.search, planner.monitor\n"
        "planner.plan('F a'), planner.Monitor('F a')\n"
        "print(planner.translate('GF a').n_states)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "2"


# ------------------------------------------------------------ internals ----

N_VARS = 4
cubes_st = st.tuples(st.integers(0, 2**N_VARS - 1), st.integers(0, 2**N_VARS - 1)).map(
    lambda pn: (pn[0] & ~pn[1], pn[1])
)


def cube_letters(cubes: list[tuple[int, int]]) -> set[int]:
    return {m for m in range(2**N_VARS) for p, n in cubes if m & p == p and not m & n}


@settings(max_examples=200, deadline=None)
@given(st.lists(cubes_st, max_size=6))
def test_simplify_cubes_keeps_the_letters(cubes: list) -> None:
    out = simplify_cubes(cubes)
    assert cube_letters(out) == cube_letters(cubes)
    assert not any(c != d and implies(c, d) for c in out for d in out)


def test_cube_operations() -> None:
    assert conj((0b01, 0), (0, 0b10)) == (0b01, 0b10)
    assert conj((0b01, 0), (0, 0b01)) is None
    assert implies((0b11, 0), (0b01, 0)) and not implies((0b01, 0), (0b11, 0))
    assert simplify_cubes([(0b11, 0), (0b01, 0b10)]) == [(0b01, 0)]  # a&b | a&!b = a
    assert cube_to_string((0b01, 0b10), ("a", "b")) == "a & !b"
    assert cube_to_string(TRUE_CUBE, ("a",)) == "true"


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2 ** (2**N_VARS) - 1))
def test_letter_sets_to_cubes_and_back(letters: int) -> None:
    algebra = Letters(N_VARS)
    cubes = algebra.to_cubes(letters)
    union = 0
    for c in cubes:
        union |= algebra.of_cube(c)
    assert union == letters
    assert cube_letters(cubes) == {m for m in range(2**N_VARS) if letters >> m & 1}


def test_direct_simulation() -> None:
    # 0 -a-> 2, 1 -true-> 2, 2 -true-> 2 (accepting): 1 simulates 0, not the reverse.
    a, everything = 0b10, 0b11  # letter sets over one proposition
    out = [[(2, a)], [(2, everything)], [(2, everything)]]
    sim = direct_simulation([False, False, True], out)
    assert sim[0] >> 1 & 1 and not sim[1] >> 0 & 1
    assert sim[2] == 0b100  # only accepting states simulate an accepting state


@pytest.mark.parametrize("text", ["GF(a & XF b) & G!c", "a U (b R c)", "F(a & X(b W c))"])
def test_many_propositions_use_the_bisimulation_path(text: str) -> None:
    props = PROPS + tuple(f"z{i}" for i in range(MAX_PROPS))
    b = translate(text, props)
    f = parse(text)
    rng = random.Random(text)
    for _ in range(100):
        prefix, cycle = random_lasso(rng, len(PROPS))
        word = ([names(x, PROPS) for x in prefix], [names(x, PROPS) for x in cycle])
        assert accepts(b, prefix, cycle) == holds(f, *word)
