"""HOA v1 in and out: our automata round trip, generalised Büchi input (Spot's
default TGBA output, state- and transition-based marks) is degeneralised with its
language kept, unsupported input raises HOAError; DOT output."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from planner_data import shared_formulas

from planner.automata import from_hoa, to_dot, to_hoa, translate
from planner.automata.translation import stages
from planner.errors import HOAError, PlannerError
from planner.formulas.families import pattern_formulas
from planner.verify import counterexample

# Spot 2.12 `ltl2tgba 'GFa & GFb'` style: transition-based generalised Büchi.
SPOT_TGBA = """HOA: v1
name: "GFa & GFb"
States: 1
Start: 0
AP: 2 "a" "b"
acc-name: generalized-Buchi 2
Acceptance: 2 Inf(0)&Inf(1)
properties: trans-labels explicit-labels trans-acc complete
properties: deterministic stutter-invariant
tool: "spot" "2.12.1"
--BODY--
State: 0
[!0&!1] 0
[0&!1] 0 {0}
[!0&1] 0 {1}
[0&1] 0 {0 1}
--END--
"""

# State-based marks: state 1 has just read a, state 2 b without a.
STATE_BASED = """HOA: v1 States: 3 Start: 0 AP: 2 "a" "b"
Acceptance: 2 (Inf(0) & Inf(1)) --BODY--
State: 0      [0] 1 [1&!0] 2 [!0&!1] 0
State: 1 {0}  [0] 1 [1&!0] 2 [!0&!1] 0
State: 2 {1}  [0] 1 [1&!0] 2 [!0&!1] 0
--END--"""

# Marks on a state and on an edge: state 1 waits (on b) for a !b after an a.
MIXED = """HOA: v1 States: 2 Start: 0 AP: 2 "a" "b"
Acceptance: 3 Inf(0) & Inf(2) & t --BODY--
State: 0        [!0] 0 [0] 1
State: 1 {0}    [!1] 0 {2} [1] 1
--END--"""


@pytest.mark.parametrize("text", shared_formulas())
def test_our_hoa_round_trips_exactly(text: str) -> None:
    b = translate(text)
    assert from_hoa(to_hoa(b, name=text)) == b


@pytest.mark.parametrize(("name", "f"), pattern_formulas()[::3], ids=lambda x: str(x)[:40])
def test_our_tgba_hoa_reads_back_with_the_formulas_language(name: str, f) -> None:
    tgba = stages(f).merged
    text = to_hoa(tgba)
    assert "trans-acc" in text and f"Acceptance: {tgba.n_acc} " in text
    assert counterexample(f, from_hoa(text), bound=2) is None


@pytest.mark.parametrize(("text", "formula"), [
    (SPOT_TGBA, "GFa & GFb"),
    (STATE_BASED, "GFa & GF(b & !a)"),
    (MIXED, "GFa & GF!b"),
])
def test_generalised_buchi_input_keeps_its_language(text: str, formula: str) -> None:
    b = from_hoa(text)
    assert b.props == ("a", "b")
    assert counterexample(formula, b, bound=5) is None


def test_generalised_input_is_degeneralised_into_buchi_states() -> None:
    b = from_hoa(SPOT_TGBA)
    assert b.n_states >= 2 and b.accepting  # one state cannot wait for two sets


def test_constant_and_single_set_conditions() -> None:
    base = 'HOA: v1 States: 2 Start: 0 AP: 1 "a" Acceptance: {} --BODY--\n' \
           "State: 0 {{0}}\n[0] 1\nState: 1\n[t] 1\n--END--\n"
    assert from_hoa(base.format("0 t")).accepting == {0, 1}
    assert from_hoa(base.format("1 f")).accepting == frozenset()
    assert counterexample("false", from_hoa(base.format("1 f")), bound=3) is None
    assert from_hoa(base.format("1 Inf(0)")).accepting == {0}  # state-based Büchi: as is
    assert counterexample("a & XG false", from_hoa(base.format("1 Inf(0)")), bound=3) is None


def test_several_initial_states_give_the_union() -> None:
    text = """HOA: v1 States: 2 Start: 0 Start: 1 AP: 2 "a" "b" Acceptance: 1 Inf(0)
    --BODY-- State: 0 {0} [0] 0 State: 1 {0} [1] 1 --END--"""
    assert counterexample("Ga | Gb", from_hoa(text), bound=4) is None


def test_hoa_output_shape() -> None:
    text = to_hoa(translate("a U b"))
    assert text.startswith("HOA: v1\n")
    for line in ('AP: 2 "a" "b"', "acc-name: Buchi", "Acceptance: 1 Inf(0)", "--BODY--"):
        assert line in text
    assert "State: 1 {0}\n[t] 1\n" in text and "[1] 1" in text and text.endswith("--END--\n")


def test_tgba_output_shape() -> None:
    text = to_hoa(stages("GFa & GFb").merged, name="two")
    assert 'name: "two"' in text and "acc-name: generalized-Buchi 2" in text
    assert "Acceptance: 2 Inf(0)&Inf(1)" in text and "{0 1}" in text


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
        (("Acceptance: 1 Inf(0)", "Acceptance: 2 Inf(0)|Inf(1)"), "only generalised Büchi"),
        (("Acceptance: 1 Inf(0)", "Acceptance: 1 Fin(0)"), "only generalised Büchi"),
        (("Acceptance: 1 Inf(0)", "Acceptance: 1 Inf(3)"), "bad acceptance set"),
        (("Acceptance: 1 Inf(0)", "Acceptance: x"), "number of sets"),
        (("[t] 1\n", "1\n"), "implicit labels"),
        (("State: 1", "State: [0] 1"), "state labels"),
        (("Start: 0", "Start: 0&1"), "conjunctive initial"),
        (("Start: 0", ""), "no initial state"),
        (("[t] 1\n", "[@x] 1\n"), "aliases"),
        (("HOA: v1", "HOA: v2"), "HOA: v1"),
        (("[t] 1\n", "[t] 7\n"), "out of range"),
    ],
)
def test_from_hoa_rejects_unsupported_input(change: tuple[str, str], message: str) -> None:
    text = 'HOA: v1 States: 2 Start: 0 AP: 1 "a" Acceptance: 1 Inf(0) --BODY--\n'
    text += "State: 0 {0}\n[0] 1\nState: 1\n[t] 1\n--END--\n"
    with pytest.raises(HOAError, match=message) as info:
        from_hoa(text.replace(*change))
    assert isinstance(info.value, PlannerError) and isinstance(info.value, ValueError)


def test_to_dot() -> None:
    dot = to_dot(translate("a U b"))
    assert dot.startswith("digraph") and "doublecircle" in dot
    assert '0 -> 1 [label="b"];' in dot and "init -> 0;" in dot


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_from_hoa_fuzz_raises_only_hoa_errors(data: st.DataObject) -> None:
    text = to_hoa(stages("GF(a & XF b) & G!c").merged) if data.draw(st.booleans()) \
        else to_hoa(translate("GF(a & XF b) & G!c"))
    i = data.draw(st.integers(0, len(text)))
    j = data.draw(st.integers(i, min(len(text), i + 8)))
    junk = data.draw(st.text(alphabet='0123!&|[]{}()tf "-:STAabcInf\n', max_size=6))
    try:
        from_hoa(text[:i] + junk + text[j:])
    except HOAError:
        pass
