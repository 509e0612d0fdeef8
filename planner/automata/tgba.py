"""Very weak alternating automaton to transition-based generalised Büchi
automaton (TGBA), after Gastin & Oddoux (2001).

A TGBA state is a conjunction of VWAA states; its transitions are the products
of the transitions of its members. There is one acceptance set per
eventuality ``u`` of the VWAA: a transition is in the set of ``u`` when ``u``
is not in its target, or when ``u`` itself can leave (a transition of ``u``
without ``u`` in its target, on a larger cube, whose target is included);
and one per Büchi state ``q = G F b``: a transition is in it when ``q`` is not
in its target, or when its cube is inside a cube of ``b`` (the member ``q``
contributes the loop on ``true`` and, marked, the loop on each cube of ``b``).

Reductions: a transition is dropped when another one from the same state has a
larger cube, a smaller target and at least its acceptance marks; cubes of
transitions with the same target and marks are merged; when the formula is a
disjunction, a single initial state carries the transitions of every
disjunct (so they can dominate each other).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass

from planner.automata.cube import Cube, simplify_cubes
from planner.automata.vwaa import VWAA, Conjunction, undominated

#: A TGBA edge: source, destination, cube, acceptance marks (bit ``i`` = set ``i``).
TEdge = tuple[int, int, Cube, int]
#: A transition being built: packed cube and target (see ``_Builder``), and marks.
_Packed = tuple[int, int]


@dataclass(frozen=True)
class TGBA:
    """A transition-based generalised Büchi automaton.

    A run is accepting iff, for each of the ``n_acc`` sets, it takes edges
    marked with that set infinitely often.
    """

    props: tuple[str, ...]
    n_states: int
    init: int
    n_acc: int
    edges: tuple[TEdge, ...]


class _Builder:
    """Transitions of TGBA states, on packed integers.

    A transition's cube and target are packed as ``pos | neg << P | target << 2P``
    (``P`` propositions), so that conjunction is ``|`` and "cube and target
    of ``w`` are weaker" is ``w & ~x == 0``.
    """

    def __init__(self, vwaa: VWAA) -> None:
        self.n_props = n = len(vwaa.props)
        self.prop_mask = (1 << n) - 1
        self.mark_shift = 2 * n + len(vwaa.states)
        n_ev = len(vwaa.eventualities)
        self.acc_mask = (1 << (n_ev + len(vwaa.buchi))) - 1
        exit_bit = {u: 1 << i for i, u in enumerate(vwaa.eventualities)}
        # Per state: (packed transition, acceptance bit if it leaves an eventuality,
        # or if it is a Büchi state's marked loop).
        self.delta = [
            [
                (pos | neg << n | t << 2 * n, exit_bit.get(q, 0) if not t >> q & 1 else 0)
                for (pos, neg), t in transitions
            ]
            for q, transitions in enumerate(vwaa.delta)
        ]
        # Per Büchi state: its acceptance bit and state bit (in a packed target).
        self.buchi = []
        for j, (q, cubes) in enumerate(vwaa.buchi):
            bit, loop = 1 << (n_ev + j), 1 << (2 * n + q)
            self.delta[q] += [(pos | neg << n | loop, bit) for pos, neg in cubes]
            self.buchi.append((bit, loop))
        self.partials: dict[Conjunction, list[_Packed]] = {}
        # Per eventuality: its acceptance bit, state bit, and packed ways out.
        self.exits = [
            (exit_bit[u], 1 << (2 * n + u), [w for w, x in self.delta[u] if x])
            for u in vwaa.eventualities
        ]

    def marks(self, packed: int, taken: int = 0) -> int:
        """Acceptance marks of a transition: Gastin-Oddoux's from its cube and
        target; a Büchi state's from ``taken``, the bits of the member
        transitions it was made of (or its absence from the target)."""
        out = 0
        for bit, state_bit, ways_out in self.exits:
            if not packed & state_bit or any(w & ~packed == 0 for w in ways_out):
                out |= bit
        for bit, state_bit in self.buchi:
            if not packed & state_bit or taken & bit:
                out |= bit
        return out

    def unpack(self, packed: int) -> tuple[Cube, Conjunction]:
        n, mask = self.n_props, self.prop_mask
        return (packed & mask, packed >> n & mask), packed >> 2 * n

    def reduce(self, items: Iterable[_Packed], use_marks: bool = True) -> list[_Packed]:
        """Merge the cubes of transitions ``(packed, marks)`` with the same target
        and marks, then drop dominated ones (``use_marks=False`` ignores marks,
        which is only right for a state that no cycle goes through)."""
        groups: dict[tuple[int, int], list[Cube]] = defaultdict(list)
        for packed, marks in items:
            cube, target = self.unpack(packed)
            groups[target, marks if use_marks else 0].append(cube)
        n, shift = self.n_props, self.mark_shift
        merged = sorted(
            (p | q << n | t << 2 * n, m)
            for (t, m), cubes in groups.items()
            for p, q in simplify_cubes(cubes)
        )
        return undominated((x | (~m & self.acc_mask) << shift, (x, m)) for x, m in merged)

    def transitions(self, state: Conjunction) -> list[_Packed]:
        """Transitions ``(packed, marks)`` of a conjunction of VWAA states, reduced.

        While folding the product, each partial transition records the
        eventualities whose chosen transition leaves them; pruning on
        (cube, target, those exits) is safe for the final marks. Partial
        products are memoised by the set of states folded so far, which
        TGBA states often share.
        """
        mask, n, shift = self.prop_mask, self.n_props, self.mark_shift
        partial = [(0, 0)]
        done = 0
        rest = state
        while rest:
            low = rest & -rest
            rest ^= low
            done |= low
            if done not in self.partials:
                q = low.bit_length() - 1
                step = [
                    (x | w, e | f)
                    for x, e in partial
                    for w, f in self.delta[q]
                    if not (x | w) & mask & (x | w) >> n
                ]
                self.partials[done] = undominated(
                    (x | (~e & self.acc_mask) << shift, (x, e)) for x, e in step
                )
            partial = self.partials[done]
        return self.reduce((x, self.marks(x, e)) for x, e in partial)


def build_tgba(vwaa: VWAA) -> TGBA:
    """The TGBA of a VWAA, restricted to the states reachable from the initial one.

    A conjunction whose (reduced) transitions are exactly those of a state
    already built is that state (as in LTL2BA): same cubes, same target
    conjunctions, same marks, hence the same future. ``GFa & GFb & …`` then
    builds one state instead of one per subset of pending ``F`` obligations.
    """
    builder = _Builder(vwaa)
    if len(vwaa.initial) == 1:
        start = (vwaa.initial[0], builder.transitions(vwaa.initial[0]))
    else:  # one initial state for the whole disjunction; no cycle goes through it
        union = [t for s in vwaa.initial for t in builder.transitions(s)]
        merged = builder.reduce(union, use_marks=False)
        start = (None, [(x, builder.marks(x)) for x, _ in merged])
    number: dict[Conjunction | None, int] = {start[0]: 0}
    # (The start of a disjunction is reduced ignoring marks: nothing may join it.)
    by_transitions: dict[tuple[_Packed, ...], int] = {} if start[0] is None else {
        tuple(start[1]): 0}
    todo = [(0, start[1])]
    edges: list[TEdge] = []
    n_states = 1
    while todo:
        src, transitions = todo.pop()
        for packed, marks in transitions:
            cube, target = builder.unpack(packed)
            if target not in number:
                out = builder.transitions(target)
                key = tuple(out)
                if key not in by_transitions:
                    by_transitions[key] = n_states
                    todo.append((n_states, out))
                    n_states += 1
                number[target] = by_transitions[key]
            edges.append((src, number[target], cube, marks))
    n_acc = len(vwaa.eventualities) + len(vwaa.buchi)
    return TGBA(vwaa.props, n_states, 0, n_acc, tuple(sorted(edges)))
