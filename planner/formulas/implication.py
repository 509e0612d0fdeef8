"""Syntactic classes and syntactic implication of LTL formulas in NNF.

*Pure eventualities* are left-append closed (``F e == e``), *purely universal*
formulas are suffix closed (``G u == u``); a formula in both classes is
*suspendable* (Etessami & Holzmann 2000). ``implies(f, g)`` is a sound but
incomplete check that ``f`` entails ``g``, extending the rules of Somenzi &
Bloem (2000); Boolean formulas are compared exactly by truth tables.
"""

from __future__ import annotations

from functools import lru_cache
from itertools import product

from planner.formulas.ast import (
    And,
    Binary,
    FalseF,
    Finally,
    Formula,
    Globally,
    Next,
    Not,
    Or,
    Prop,
    Release,
    StrongRelease,
    TrueF,
    Unary,
    Until,
    WeakUntil,
    atomic_propositions,
)

#: Largest number of propositions for which Boolean implication is decided by a truth table.
MAX_TABLE_PROPS = 10

_CACHE = 1 << 16


@lru_cache(maxsize=_CACHE)
def is_boolean(f: Formula) -> bool:
    """True iff ``f`` has no temporal operator."""
    if isinstance(f, Unary):
        return isinstance(f, Not) and is_boolean(f.arg)
    if isinstance(f, Binary):
        return isinstance(f, And | Or) and is_boolean(f.left) and is_boolean(f.right)
    return True


@lru_cache(maxsize=_CACHE)
def is_eventual(f: Formula) -> bool:
    """True iff ``f`` is syntactically a pure eventuality (NNF input)."""
    if isinstance(f, TrueF | FalseF | Finally):
        return True
    if isinstance(f, Next | Globally):
        return is_eventual(f.arg)
    if isinstance(f, And | Or | Release | WeakUntil):
        return is_eventual(f.left) and is_eventual(f.right)
    if isinstance(f, Until):
        return isinstance(f.left, TrueF) or is_eventual(f.right)
    if isinstance(f, StrongRelease):
        return isinstance(f.right, TrueF) or (is_eventual(f.left) and is_eventual(f.right))
    return False


@lru_cache(maxsize=_CACHE)
def is_universal(f: Formula) -> bool:
    """True iff ``f`` is syntactically purely universal (NNF input)."""
    if isinstance(f, TrueF | FalseF | Globally):
        return True
    if isinstance(f, Next | Finally):
        return is_universal(f.arg)
    if isinstance(f, And | Or | Until | StrongRelease):
        return is_universal(f.left) and is_universal(f.right)
    if isinstance(f, Release):
        return isinstance(f.left, FalseF) or is_universal(f.right)
    if isinstance(f, WeakUntil):
        return isinstance(f.right, FalseF) or (is_universal(f.left) and is_universal(f.right))
    return False


def is_suspendable(f: Formula) -> bool:
    """True iff ``f`` is both a pure eventuality and purely universal."""
    return is_eventual(f) and is_universal(f)


def _value(f: Formula, true_props: frozenset[str]) -> bool:
    if isinstance(f, Prop):
        return f.name in true_props
    if isinstance(f, Not):
        return not _value(f.arg, true_props)
    if isinstance(f, And):
        return _value(f.left, true_props) and _value(f.right, true_props)
    if isinstance(f, Or):
        return _value(f.left, true_props) or _value(f.right, true_props)
    return isinstance(f, TrueF)


def _boolean_implies(f: Formula, g: Formula) -> bool:
    names = sorted(set(atomic_propositions(f)) | set(atomic_propositions(g)))
    if len(names) > MAX_TABLE_PROPS:
        return False
    for values in product((False, True), repeat=len(names)):
        true_props = frozenset(n for n, v in zip(names, values, strict=True) if v)
        if _value(f, true_props) and not _value(g, true_props):
            return False
    return True


_MONOTONE = frozenset({Until, Release, WeakUntil, StrongRelease})
_WEAKER = {Until: (Until, WeakUntil), StrongRelease: (StrongRelease, Release)}
_LEFT_IN_RIGHT = frozenset({Finally, Until, WeakUntil})  # hold when their second part does
_RELEASES = frozenset({Release, StrongRelease})
_UNTILS = frozenset({Until, WeakUntil})
_UNARY = frozenset({Not, Next, Finally, Globally})
_NEXT_OR_F = frozenset({Next, Finally})
_NEXT_OR_G = frozenset({Next, Globally})


@lru_cache(maxsize=_CACHE)
def implies(f: Formula, g: Formula) -> bool:
    """Sound syntactic check that every word satisfying ``f`` satisfies ``g``.

    Both formulas must be in negation normal form. A False answer means
    "not proved", not "does not imply". (Node types are compared with ``is``:
    the operator classes have no subclasses.)
    """
    tf, tg = type(f), type(g)
    if tg is TrueF or tf is FalseF:
        return True
    if tf is TrueF or tg is FalseF:
        return False
    if f is g or (f._hash == g._hash and f == g):  # type: ignore[attr-defined]
        return True
    if not _props(f) & _props(g):
        return False  # no shared proposition: only a false f or a valid g (simplified away)
    if is_boolean(f) and is_boolean(g):
        return _boolean_implies(f, g)
    # Exact decompositions first.
    if tf is Or:
        return implies(f.left, g) and implies(f.right, g)  # type: ignore[attr-defined]
    if tg is And:
        return implies(f, g.left) and implies(f, g.right)  # type: ignore[attr-defined]
    if tf is And and (implies(f.left, g) or implies(f.right, g)):  # type: ignore[attr-defined]
        return True
    if tg is Or and (implies(f, g.left) or implies(f, g.right)):  # type: ignore[attr-defined]
        return True
    # g is weaker than one of its parts.
    if tg in _LEFT_IN_RIGHT and implies(f, _second(g)):
        return True
    if tg in _RELEASES and implies(f, g.left) and implies(f, g.right):  # type: ignore[attr-defined]
        return True
    # f is stronger than one of its parts.
    if tf is Globally and implies(f.arg, g):  # type: ignore[attr-defined]
        return True
    if tf in _RELEASES and implies(f.right, g):  # type: ignore[attr-defined]
        return True
    if tf in _UNTILS and implies(f.left, g) and implies(f.right, g):  # type: ignore[attr-defined]
        return True
    # Monotonicity of the operators.
    if tf in _UNARY and tf is tg and implies(f.arg, g.arg):  # type: ignore[attr-defined]
        return True
    if tf in _MONOTONE and tg in _WEAKER.get(tf, (tf,)):
        if implies(f.left, g.left) and implies(f.right, g.right):  # type: ignore[attr-defined]
            return True
    # Closure properties of the syntactic classes.
    if is_eventual(g):
        if tf in _NEXT_OR_F and implies(f.arg, g):  # type: ignore[attr-defined]
            return True
        if tf is Until and implies(f.right, g):  # type: ignore[attr-defined]
            return True
        if tf is StrongRelease and implies(f.left, g):  # type: ignore[attr-defined]
            return True
    if is_universal(f):
        if tg in _NEXT_OR_G and implies(f, g.arg):  # type: ignore[attr-defined]
            return True
        if tg is Release and implies(f, g.right):  # type: ignore[attr-defined]
            return True
        if tg is WeakUntil and implies(f, g.left):  # type: ignore[attr-defined]
            return True
    return False


@lru_cache(maxsize=_CACHE)
def _props(f: Formula) -> frozenset[str]:
    """The propositions of ``f``, from its children's (remembered) sets: asking for
    every subformula of a deep formula costs its size once, not its size each time.
    Recursive, as :func:`implies` (which runs on a stack sized for the formula)."""
    if isinstance(f, Prop):
        return frozenset((f.name,))
    if isinstance(f, Unary):
        return _props(f.arg)
    if isinstance(f, Binary):
        left, right = _props(f.left), _props(f.right)
        return left if right <= left else right if left <= right else left | right
    return frozenset()


def _second(g: Formula) -> Formula:
    return g.arg if isinstance(g, Finally) else g.right  # type: ignore[attr-defined]
