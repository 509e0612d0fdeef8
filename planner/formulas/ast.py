"""Immutable LTL formula trees, printing in Spot's syntax, NNF and negation.

Every node is a frozen (hashable, comparable) dataclass. Binary operators are
binary nodes; ``a & b & c`` is ``And(And(a, b), c)``. Each node knows its depth
(``f._depth``, 1 for a leaf) and compares with ``==`` by a loop, so formulas
hundreds of levels deep hash and compare without recursion; the recursive
functions below run deep ones on a stack that fits them
(:mod:`planner.formulas.deep`). The sugar of Spot's syntax (``F G W M -> <-> xor``)
is kept as written so that printing a parsed formula gives back what the user
wrote, up to spacing and parentheses;
:func:`nnf` removes ``-> <-> xor`` and pushes negations to the propositions.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import ClassVar

from planner.formulas.deep import deep


@dataclass(frozen=True, slots=True)
class Formula:
    """Base class of all formula nodes."""

    _depth: ClassVar[int] = 1  # leaves; Unary and Binary nodes store their own

    def __str__(self) -> str:
        return to_string(self)

    def __and__(self, other: Formula) -> Formula:
        return And(self, other)

    def __or__(self, other: Formula) -> Formula:
        return Or(self, other)

    def __invert__(self) -> Formula:
        return Not(self)


@dataclass(frozen=True, slots=True)
class TrueF(Formula):
    """The constant ``true``."""

    def __hash__(self) -> int:
        return 1


@dataclass(frozen=True, slots=True)
class FalseF(Formula):
    """The constant ``false``."""

    def __hash__(self) -> int:
        return 0


# Formulas are hashed a lot (memo tables of the rewriting); the nodes below
# compute their hash once, from their children's cached hashes. A copied or
# unpickled node is rebuilt by its constructor, so the hash is recomputed.


@dataclass(frozen=True, slots=True)
class Prop(Formula):
    """An atomic proposition."""

    name: str
    _hash: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_hash", hash((Prop, self.name)))

    def __hash__(self) -> int:
        return self._hash

    def __reduce__(self) -> tuple[type, tuple[str]]:
        return (Prop, (self.name,))


@dataclass(frozen=True, slots=True)
class Unary(Formula):
    """Base class of the unary operators."""

    arg: Formula
    _hash: int = field(init=False, repr=False, compare=False)
    _depth: int = field(init=False, repr=False, compare=False)  # type: ignore[misc]

    def __post_init__(self) -> None:
        object.__setattr__(self, "_hash", hash((type(self), self.arg)))
        object.__setattr__(self, "_depth", self.arg._depth + 1)

    def __eq__(self, other: object) -> bool:
        return _equal(self, other)

    def __hash__(self) -> int:
        return self._hash

    def __reduce__(self) -> tuple[type, tuple[Formula]]:
        return (type(self), (self.arg,))


@dataclass(frozen=True, slots=True)
class Binary(Formula):
    """Base class of the binary operators."""

    left: Formula
    right: Formula
    _hash: int = field(init=False, repr=False, compare=False)
    _depth: int = field(init=False, repr=False, compare=False)  # type: ignore[misc]

    def __post_init__(self) -> None:
        object.__setattr__(self, "_hash", hash((type(self), self.left, self.right)))
        object.__setattr__(self, "_depth", max(self.left._depth, self.right._depth) + 1)

    def __eq__(self, other: object) -> bool:
        return _equal(self, other)

    def __hash__(self) -> int:
        return self._hash

    def __reduce__(self) -> tuple[type, tuple[Formula, Formula]]:
        return (type(self), (self.left, self.right))


def _equal(f: Formula, g: object) -> bool:
    """Structural equality of two formulas, by a loop over pairs of subformulas
    (hashes and depths are compared first, so unequal trees differ fast)."""
    if not isinstance(g, Formula):
        return NotImplemented  # type: ignore[return-value]
    pairs = [(f, g)]
    while pairs:
        x, y = pairs.pop()
        if x is y:
            continue
        if type(x) is not type(y) or hash(x) != hash(y) or x._depth != y._depth:
            return False
        if isinstance(x, Unary):
            pairs.append((x.arg, y.arg))  # type: ignore[attr-defined]
        elif isinstance(x, Binary):
            pairs.append((x.right, y.right))  # type: ignore[attr-defined]
            pairs.append((x.left, y.left))  # type: ignore[attr-defined]
        elif x != y:  # leaves: Prop, TrueF, FalseF
            return False
    return True


class Not(Unary):
    """``!f``."""

    __slots__ = ()


class Next(Unary):
    """``X f``: ``f`` holds at the next position."""

    __slots__ = ()


class Finally(Unary):
    """``F f``: ``f`` holds now or later."""

    __slots__ = ()


class Globally(Unary):
    """``G f``: ``f`` holds now and forever."""

    __slots__ = ()


class And(Binary):
    """``f & g``."""

    __slots__ = ()


class Or(Binary):
    """``f | g``."""

    __slots__ = ()


class Implies(Binary):
    """``f -> g``."""

    __slots__ = ()


class Equiv(Binary):
    """``f <-> g``."""

    __slots__ = ()


class Xor(Binary):
    """``f xor g``."""

    __slots__ = ()


class Until(Binary):
    """``f U g``: ``g`` eventually holds and ``f`` holds until then."""

    __slots__ = ()


class Release(Binary):
    """``f R g``: ``g`` holds up to and including the first position where ``f`` holds."""

    __slots__ = ()


class WeakUntil(Binary):
    """``f W g``: ``f U g`` or ``G f``."""

    __slots__ = ()


class StrongRelease(Binary):
    """``f M g``: ``f R g`` and ``F f``."""

    __slots__ = ()


TRUE = TrueF()
FALSE = FalseF()

UNARY_SYMBOL: dict[type[Unary], str] = {Not: "!", Next: "X", Finally: "F", Globally: "G"}
BINARY_SYMBOL: dict[type[Binary], str] = {
    Equiv: "<->",
    Xor: "xor",
    Implies: "->",
    Or: "|",
    And: "&",
    Until: "U",
    Release: "R",
    WeakUntil: "W",
    StrongRelease: "M",
}
#: Operators that chain to the left without parentheses (``a & b & c``).
LEFT_CHAINS = (And, Or, Equiv, Xor)
#: Words that cannot be printed as a bare proposition name.
KEYWORDS = frozenset({"true", "false", "xor"})
_PLAIN_NAME = re.compile(r"[a-z_][A-Za-z0-9_]*\Z")


def _name(name: str) -> str:
    if _PLAIN_NAME.match(name) and name not in KEYWORDS:
        return name
    return '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _child(parent: Binary, child: Formula, left: bool) -> str:
    text = _to_string(child)
    if not isinstance(child, Binary):
        return text
    chained = type(child) is type(parent) and left and isinstance(parent, LEFT_CHAINS)
    return text if chained else f"({text})"


@deep
def to_string(f: Formula) -> str:
    """Print ``f`` in Spot's syntax; :func:`planner.formulas.parse` reads it back to ``f``.

    Args:
        f: the formula.

    Returns:
        The text, e.g. ``"GF(y & XFw) & G!r"``.
    """
    return _to_string(f)


def _to_string(f: Formula) -> str:
    if isinstance(f, Prop):
        return _name(f.name)
    if isinstance(f, TrueF):
        return "true"
    if isinstance(f, FalseF):
        return "false"
    if isinstance(f, Unary):
        arg = _to_string(f.arg)
        if isinstance(f.arg, Binary):
            arg = f"({arg})"
        symbol = UNARY_SYMBOL[type(f)]
        # Spot's "Fa", but "F room_0_1" and "F true": a word after F, G or X reads as one
        # name to a person (the parser splits it either way)
        word = isinstance(f.arg, (TrueF, FalseF)) or (
            isinstance(f.arg, Prop) and len(f.arg.name) > 1 and arg[0] != '"')
        return f"{symbol} {arg}" if symbol.isalpha() and word else symbol + arg
    if isinstance(f, Binary):
        left, right = _child(f, f.left, True), _child(f, f.right, False)
        return f"{left} {BINARY_SYMBOL[type(f)]} {right}"
    raise TypeError(f"not a formula: {f!r}")


def atomic_propositions(f: Formula) -> tuple[str, ...]:
    """The names of the atomic propositions of ``f``, sorted."""
    names: set[str] = set()
    stack = [f]
    while stack:
        g = stack.pop()
        if isinstance(g, Prop):
            names.add(g.name)
        elif isinstance(g, Unary):
            stack.append(g.arg)
        elif isinstance(g, Binary):
            stack.extend((g.left, g.right))
    return tuple(sorted(names))


@deep
def substitute(f: Formula, mapping: Mapping[str, Formula]) -> Formula:
    """``f`` with each proposition named in ``mapping`` replaced by its formula
    (all at once: a replacement is not substituted again)."""
    return _substitute(f, mapping)


def _substitute(f: Formula, mapping: Mapping[str, Formula]) -> Formula:
    if isinstance(f, Prop):
        return mapping.get(f.name, f)
    if isinstance(f, Unary):
        return type(f)(_substitute(f.arg, mapping))
    if isinstance(f, Binary):
        return type(f)(_substitute(f.left, mapping), _substitute(f.right, mapping))
    return f


_DUAL: dict[type[Formula], type[Formula]] = {
    And: Or,
    Or: And,
    Until: Release,
    Release: Until,
    WeakUntil: StrongRelease,
    StrongRelease: WeakUntil,
    Finally: Globally,
    Globally: Finally,
    Next: Next,
}


@lru_cache(maxsize=1 << 16)
def _nnf(f: Formula, negated: bool) -> Formula:
    if isinstance(f, TrueF | FalseF):
        return (FALSE if isinstance(f, TrueF) else TRUE) if negated else f
    if isinstance(f, Prop):
        return Not(f) if negated else f
    if isinstance(f, Not):
        return _nnf(f.arg, not negated)
    if isinstance(f, Implies):
        return _nnf(Or(Not(f.left), f.right), negated)
    if isinstance(f, Equiv | Xor):
        same = isinstance(f, Equiv) != negated
        a, b = f.left, f.right
        if same:
            return Or(And(_nnf(a, False), _nnf(b, False)), And(_nnf(a, True), _nnf(b, True)))
        return Or(And(_nnf(a, False), _nnf(b, True)), And(_nnf(a, True), _nnf(b, False)))
    op = _DUAL[type(f)] if negated else type(f)
    if isinstance(f, Unary):
        return op(_nnf(f.arg, negated))
    if isinstance(f, Binary):
        return op(_nnf(f.left, negated), _nnf(f.right, negated))
    raise TypeError(f"not a formula: {f!r}")


@deep
def nnf(f: Formula) -> Formula:
    """Negation normal form of ``f``.

    The result uses only ``true false`` propositions, negated propositions,
    ``& | X F G U R W M``; ``-> <-> xor`` are expanded.
    """
    return _nnf(f, False)


@deep
def negate(f: Formula) -> Formula:
    """The negation of ``f``, in negation normal form."""
    return _nnf(f, True)
