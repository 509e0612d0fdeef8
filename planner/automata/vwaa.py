"""LTL (in NNF) to a very weak alternating automaton, after Gastin & Oddoux (2001).

The states are the *elementary* subformulas that appear as obligations:
temporal formulas (``X F G U R W M``) and literals that occur under ``X``.
A transition is a pair ``(cube, conjunction)``: on a letter of ``cube``, every
state of ``conjunction`` (a bit mask over state indices) must accept the rest
of the word; the empty conjunction ``0`` accepts everything. ``delta[q]`` lists the
transitions of state ``q`` as a disjunction. The co-Büchi condition forbids
staying forever in an *eventuality* (a ``U``, ``F`` or ``M`` state).

A state ``G F b`` with ``b`` Boolean is kept whole, as a *Büchi state*: its
only transition is the loop ``(true, {q})``, and a run that stays in it must
read a letter of ``b`` infinitely often (Gastin and Oddoux would spawn an
``F b`` state on every letter; conjunctions of ``GF`` then give one TGBA
state per subset of pending ``F b``, all equivalent).

Transitions are kept reduced: a transition ``(c, e)`` is dropped when another
``(c', e')`` has ``c ⊆ c'`` and ``e' ⊆ e`` (it asks less, on more letters), and
transitions with the same conjunction have their cubes merged. Domination is
tested on packed integers (see :func:`undominated`).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TypeVar

from planner.automata.cube import TRUE_CUBE, Cube, conj, simplify_cubes
from planner.formulas.ast import (
    And,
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
    Until,
    WeakUntil,
)
from planner.formulas.implication import is_boolean

Conjunction = int  # bit mask over state indices
Transition = tuple[Cube, Conjunction]

T = TypeVar("T")


@dataclass(frozen=True)
class VWAA:
    """A very weak alternating automaton with cube guards.

    Attributes:
        props: proposition names; bit ``i`` of a cube is ``props[i]``.
        states: the formula of each state.
        delta: the transitions of each state (a disjunction).
        initial: the initial conjunctions (a disjunction).
        eventualities: the states that a run may not stay in forever.
        buchi: the Büchi states ``G F b`` with the cubes of ``b``: a run that
            stays in one forever reads a letter of its cubes infinitely often.
    """

    props: tuple[str, ...]
    states: tuple[Formula, ...]
    delta: tuple[tuple[Transition, ...], ...]
    initial: tuple[Conjunction, ...]
    eventualities: tuple[int, ...]
    buchi: tuple[tuple[int, tuple[Cube, ...]], ...] = ()


def undominated(items: Iterable[tuple[int, T]]) -> list[T]:
    """The items whose key is not a bitwise superset of another item's key.

    Keys pack the fields of a transition so that "``y`` dominates ``x``" is
    ``key_y & ~key_x == 0``: cube bits (a larger cube has fewer literals),
    target bits (fewer obligations) and complemented marks (more marks). Of
    several items with equal keys the first is kept. Order is preserved.
    """
    ranked = sorted(enumerate(items), key=lambda ix: (ix[1][0].bit_count(), ix[0]))
    kept: list[int] = []
    chosen: list[tuple[int, T]] = []
    for index, (key, item) in ranked:
        missing = ~key
        for k in kept:
            if not k & missing:
                break
        else:
            kept.append(key)
            chosen.append((index, item))
    chosen.sort(key=lambda ix: ix[0])
    return [item for _, item in chosen]


def reduce_transitions(transitions: Iterable[Transition], n_props: int) -> list[Transition]:
    """Merge cubes of transitions with the same conjunction, then drop the
    transitions dominated by another one; the result is sorted."""
    by_target: dict[Conjunction, list[Cube]] = defaultdict(list)
    for cube, target in transitions:
        by_target[target].append(cube)
    merged = sorted(
        ((c, t) for t, cubes in by_target.items() for c in simplify_cubes(cubes)),
        key=lambda ct: (ct[1].bit_count(), ct[1], ct[0]),
    )
    shift = 2 * n_props
    return undominated(((p | n << n_props | t << shift), ((p, n), t)) for (p, n), t in merged)


def product(a: Sequence[Transition], b: Sequence[Transition], n_props: int) -> list[Transition]:
    """Transitions of the conjunction of two states (or formulas)."""
    out = []
    for c1, t1 in a:
        for c2, t2 in b:
            c = conj(c1, c2)
            if c is not None:
                out.append((c, t1 | t2))
    return reduce_transitions(out, n_props)


class _Builder:
    def __init__(self, props: Sequence[str]) -> None:
        self.n_props = len(props)
        self.bit = {name: 1 << i for i, name in enumerate(props)}
        self.index: dict[Formula, int] = {}
        self.states: list[Formula] = []
        self.memo: dict[Formula, list[Transition]] = {}
        self.buchi: dict[Formula, tuple[Cube, ...]] = {}  # G F b -> cubes of b

    def state(self, f: Formula) -> Conjunction:
        """The conjunction made of the state of ``f`` alone (created if new)."""
        if f not in self.index:
            self.index[f] = len(self.states)
            self.states.append(f)
        return 1 << self.index[f]

    def dnf(self, f: Formula) -> list[Conjunction]:
        """``f`` as a disjunction of conjunctions of elementary formulas (states)."""
        if isinstance(f, TrueF):
            return [0]
        if isinstance(f, FalseF):
            return []
        if isinstance(f, Or):
            out = self.dnf(f.left) + self.dnf(f.right)
        elif isinstance(f, And):
            out = [x | y for x in self.dnf(f.left) for y in self.dnf(f.right)]
        else:
            return [self.state(f)]
        return sorted({x for x in out if not any(y != x and y & ~x == 0 for y in out)})

    def delta(self, f: Formula) -> list[Transition]:
        if f not in self.memo:
            self.memo[f] = self._delta(f)
        return self.memo[f]

    def _delta(self, f: Formula) -> list[Transition]:
        n = self.n_props
        if isinstance(f, TrueF):
            return [(TRUE_CUBE, 0)]
        if isinstance(f, FalseF):
            return []
        if isinstance(f, Prop):
            return [((self.bit[f.name], 0), 0)]
        if isinstance(f, Not):
            assert isinstance(f.arg, Prop), "the formula must be in negation normal form"
            return [((0, self.bit[f.arg.name]), 0)]
        if isinstance(f, And):
            return product(self.delta(f.left), self.delta(f.right), n)
        if isinstance(f, Or):
            return reduce_transitions(self.delta(f.left) + self.delta(f.right), n)
        if isinstance(f, Next):
            return reduce_transitions(((TRUE_CUBE, e) for e in self.dnf(f.arg)), n)
        loop = [(TRUE_CUBE, self.state(f))]
        if isinstance(f, Finally):  # F a = a | X F a
            return reduce_transitions(self.delta(f.arg) + loop, n)
        if isinstance(f, Globally) and isinstance(f.arg, Finally) and is_boolean(f.arg.arg):
            self.buchi[f] = tuple(cube for cube, _ in self.delta(f.arg.arg))  # a Büchi state
            return loop
        if isinstance(f, Globally):  # G a = a & X G a
            return product(self.delta(f.arg), loop, n)
        a, b = self.delta(f.left), self.delta(f.right)  # type: ignore[attr-defined]
        if isinstance(f, Until | WeakUntil):  # a U b = b | (a & X(a U b))
            return reduce_transitions(b + product(a, loop, n), n)
        if isinstance(f, Release | StrongRelease):  # a R b = b & (a | X(a R b))
            return product(b, reduce_transitions(a + loop, n), n)
        raise TypeError(f"unsupported formula node: {f!r}")


def build_vwaa(formula: Formula, props: Sequence[str]) -> VWAA:
    """The very weak alternating automaton of ``formula`` (which must be in NNF
    and use only propositions of ``props``)."""
    builder = _Builder(props)
    initial = builder.dnf(formula)
    delta: list[tuple[Transition, ...]] = []
    while len(delta) < len(builder.states):  # computing delta may discover states
        delta.append(tuple(builder.delta(builder.states[len(delta)])))
    eventualities = tuple(
        i for i, f in enumerate(builder.states) if isinstance(f, Until | Finally | StrongRelease)
    )
    buchi = tuple((builder.index[f], cubes) for f, cubes in builder.buchi.items())
    return VWAA(
        tuple(props),
        tuple(builder.states),
        tuple(delta),
        tuple(initial),
        eventualities,
        tuple(sorted(buchi)),
    )
