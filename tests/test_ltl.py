"""Tests of planner.ltl: parser, printer, NNF, simplifier, lasso semantics."""

from __future__ import annotations

import pickle

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ltl_strategies import formulas, lassos
from planner_data import shared_formulas

from planner.formulas import (
    FALSE,
    TRUE,
    And,
    Binary,
    Equiv,
    Finally,
    Globally,
    Implies,
    LTLSyntaxError,
    Next,
    Not,
    Or,
    Prop,
    Release,
    StrongRelease,
    Unary,
    Until,
    WeakUntil,
    Xor,
    atomic_propositions,
    holds,
    negate,
    nnf,
    parse,
    simplify,
    to_string,
)

a, b, c, d = Prop("a"), Prop("b"), Prop("c"), Prop("d")



# ---------------------------------------------------------------- parser ----


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("a | b & c", Or(a, And(b, c))),
        ("a & b | c", Or(And(a, b), c)),
        ("a & b & c", And(And(a, b), c)),
        ("a -> b -> c", Implies(a, Implies(b, c))),
        ("a -> b | c", Implies(a, Or(b, c))),
        ("a <-> b -> c", Equiv(a, Implies(b, c))),
        ("a xor b <-> c", Equiv(Xor(a, b), c)),
        ("a U b U c", Until(a, Until(b, c))),
        ("a U b & c", And(Until(a, b), c)),
        ("a U b R c", Until(a, Release(b, c))),
        ("!a U b", Until(Not(a), b)),
        ("F a U b", Until(Finally(a), b)),
        ("X a W b M c", WeakUntil(Next(a), StrongRelease(b, c))),
        ("!(a U b)", Not(Until(a, b))),
        ("Fd", Finally(d)),
        ("GFw", Globally(Finally(Prop("w")))),
        ("XFa_4", Next(Finally(Prop("a_4")))),
        ("F room_0_1", Finally(Prop("room_0_1"))),
        ("Gp2 | Fp0", Or(Globally(Prop("p2")), Finally(Prop("p0")))),
        ("[]<>a", Globally(Finally(a))),
        ("a && b || ~c", Or(And(a, b), Not(c))),
        ("a /\\ b \\/ c", Or(And(a, b), c)),
        ("a V b", Release(a, b)),
        ("a => b", Implies(a, b)),
        ("a <=> b", Equiv(a, b)),
        ("a ^ b", Xor(a, b)),
        ("true & 1 | false | 0", Or(Or(And(TRUE, TRUE), FALSE), FALSE)),
        ('"a b" & "F"', And(Prop("a b"), Prop("F"))),
        ("  ( ( a ) )  ", a),
        ("aUb", Prop("aUb")),
        ("true_x & xor_1", And(Prop("true_x"), Prop("xor_1"))),
    ],
)
def test_parse(text: str, expected: object) -> None:
    assert parse(text) == expected


@pytest.mark.parametrize(
    ("text", "column", "message"),
    [
        ("(a & b", 7, "expected ')' but found end of input"),
        ("a &", 4, "expected a formula but found end of input"),
        ("a b", 3, "expected end of input but found 'b'"),
        ("a & & b", 5, "expected a formula but found '&'"),
        ("a # b", 3, "unexpected character '#'"),
        ("F(a U 2)", 7, "expected a formula but found '2'"),
        ("", 1, "expected a formula but found end of input"),
        ("U a", 1, "expected a formula but found 'U'"),
        ('a & "b', 5, "unterminated quoted proposition"),
        ("a)", 2, "expected end of input but found ')'"),
    ],
)
def test_syntax_errors_name_the_column(text: str, column: int, message: str) -> None:
    with pytest.raises(LTLSyntaxError) as info:
        parse(text)
    assert info.value.column == column
    assert str(info.value) == f"column {column}: {message}"
    assert isinstance(info.value, ValueError)


def test_deep_nesting_is_read_by_a_loop_up_to_the_named_limit() -> None:
    from planner.formulas.parser import MAX_DEPTH

    assert parse("(" * 5000 + "a" + ")" * 5000) == a  # parentheses add no depth
    assert isinstance(parse("!" * (MAX_DEPTH - 1) + "a"), Not)
    with pytest.raises(LTLSyntaxError, match=f"nested more than {MAX_DEPTH} levels.*MAX_DEPTH"):
        parse("!" * MAX_DEPTH + "a")


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="abFGXURWMV!&|-><()[] tru0123_^~\"\\=/xo", max_size=30))
def test_parser_fuzz_raises_only_syntax_errors(text: str) -> None:
    try:
        f = parse(text)
    except LTLSyntaxError as e:
        assert 1 <= e.column <= len(text) + 1
    else:
        assert parse(to_string(f)) == f


@pytest.mark.parametrize("text", shared_formulas())
def test_shared_formulas_round_trip(text: str) -> None:
    f = parse(text)
    assert parse(str(f)) == f
    assert parse(str(simplify(f))) == simplify(f)


@settings(max_examples=300, deadline=None)
@given(formulas(props=("a", "b", "F", "x y", "true", "room_1")))
def test_printing_round_trips(f: object) -> None:
    assert parse(to_string(f)) == f


def test_printing_style() -> None:
    assert str(parse("GF(y & XF w) & G!r")) == "GF(y & XFw) & G!r"
    assert str(parse("a & (b & c)")) == "a & (b & c)"
    assert str(parse("(a U b) U c")) == "(a U b) U c"
    assert str(parse("a | b & c")) == "a | (b & c)"
    # a word after F, G or X is spaced off (Spot's "Fa" for one letter)
    assert str(parse("F room_0_1 & G(X true)")) == "F room_0_1 & GX true"
    assert str(parse("XX room_0_1")) == "XX room_0_1"


# ------------------------------------------------------------- semantics ----


def test_holds_examples() -> None:
    assert holds("a U b", [{"a"}, {"a"}], [{"b"}])
    assert not holds("a U b", [{"a"}, set()], [{"b"}])
    assert not holds("F b", [], [{"a"}])
    assert holds("GF b", [], [{"a"}, {"a"}, {"a"}, {"b"}])
    assert not holds("FG a", [], [{"a"}, {"a"}, {"a"}, {"b"}])
    assert holds("a R b", [], [{"b"}])
    assert holds("a W b", [], [{"a"}])
    assert not holds("a M b", [], [{"b"}])
    assert holds("X X a", [set(), set()], [{"a"}])
    assert holds("G(a -> X b)", [], [{"a"}, {"b"}])
    assert not holds("G(a -> X b)", [], [{"a"}, {"a", "b"}, set()])
    assert holds("a xor b", [], [{"a"}]) and not holds("a <-> b", [], [{"a"}])
    # Nested fixpoints around the loop: (a U b) holds at every position here.
    assert holds("G(a U b)", [{"a"}], [{"a"}, {"b"}])
    assert holds("G F(a & X(!a U b))", [], [{"a"}, set(), set(), {"b"}])


def test_holds_rejects_an_empty_cycle() -> None:
    with pytest.raises(ValueError):
        holds("a", [{"a"}], [])


def test_atomic_propositions_sorted() -> None:
    assert atomic_propositions(parse("(z U a) & G(m | !a) & true")) == ("a", "m", "z")
    assert atomic_propositions(TRUE) == ()


@settings(max_examples=300, deadline=None)
@given(formulas(props=("a", "b", "c", "room_1")))
def test_implication_props_from_the_children_sets(f: object) -> None:
    # implication._props builds a formula's set from its subformulas' remembered sets
    from planner.formulas.implication import _props

    assert _props(f) == frozenset(atomic_propositions(f))
    assert all(_props(g) == frozenset(atomic_propositions(g)) for g in _subformulas(f))


def _subformulas(f: object) -> list:
    out, todo = [], [f]
    while todo:
        g = todo.pop()
        out.append(g)
        todo += [getattr(g, k) for k in ("arg", "left", "right") if hasattr(g, k)]
    return out


_NNF_NODES = (Prop, And, Or, Next, Finally, Globally, Until, Release, WeakUntil, StrongRelease)


def _is_nnf(f: object) -> bool:
    if isinstance(f, Not):
        return isinstance(f.arg, Prop)
    if f in (TRUE, FALSE):
        return True
    if not isinstance(f, _NNF_NODES):
        return False
    if isinstance(f, Unary):
        return _is_nnf(f.arg)
    if isinstance(f, Binary):
        return _is_nnf(f.left) and _is_nnf(f.right)
    return True


@settings(max_examples=300, deadline=None)
@given(formulas(), st.lists(lassos(), min_size=1, max_size=5))
def test_nnf_negate_simplify_preserve_meaning(f: object, words: list) -> None:
    n, neg, s = nnf(f), negate(f), simplify(f)
    assert _is_nnf(n) and _is_nnf(neg) and _is_nnf(s)
    for prefix, cycle in words:
        expected = holds(f, prefix, cycle)
        assert holds(n, prefix, cycle) == expected
        assert holds(neg, prefix, cycle) != expected
        assert holds(s, prefix, cycle) == expected


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("F F a", "Fa"),
        ("G G a", "Ga"),
        ("X true", "true"),
        ("a & a", "a"),
        ("a & !a", "false"),
        ("a | !a", "true"),
        ("a & true", "a"),
        ("a | true", "true"),
        ("F(a U b)", "Fb"),
        ("G(a R b)", "Gb"),
        ("a U F b", "Fb"),
        ("true U a", "Fa"),
        ("false R a", "Ga"),
        ("X F G a", "FGa"),
        ("GF(a & XF b)", "GFa & GFb"),
        ("G(a & XF(b & XF c))", "Ga & GFb & GFc"),
        ("Fa | Fb", "F(a | b)"),
        ("!(a -> b)", "a & !b"),
    ],
)
def test_simplify_examples(text: str, expected: str) -> None:
    assert simplify(parse(text)) == parse(expected)


def test_formulas_are_immutable_and_hashable() -> None:
    f = parse("a U (b & Xc)")
    assert hash(f) == hash(parse("a U (b & Xc)"))
    assert {f: 1}[parse("a U (b & Xc)")] == 1
    with pytest.raises(AttributeError):
        f.left = b  # type: ignore[misc]
    assert Next(a) != Finally(a) and Until(a, b) != Release(a, b)
    copy = pickle.loads(pickle.dumps(f))
    assert copy == f and hash(copy) == hash(f)
