"""Direct simulation reduction of state-based Büchi automata.

State ``p`` *directly simulates* ``q`` when ``p`` is accepting if ``q`` is and
every edge ``q --a--> q'`` is matched by an edge ``p --a--> p'`` with ``p'``
simulating ``q'`` (greatest fixpoint). Then (Etessami & Holzmann 2000; Bustan &
Grumberg 2003) both reductions below preserve the language:

* states that simulate each other are merged (quotient);
* an edge ``s --a--> q`` is dropped on the letters ``a`` for which ``s`` also
  has an edge to a state strictly simulating ``q`` (a "little brother").

Guards are handled as sets of letters, i.e. bit masks over the ``2**n``
valuations, hence the limit :data:`MAX_PROPS` on the number of propositions.
"""

from __future__ import annotations

from collections import defaultdict
from functools import lru_cache

from planner.automata.buchi import Buchi, Edge, trim
from planner.automata.cube import Cube, simplify_cubes

#: Largest number of propositions for which guards are handled as letter sets.
MAX_PROPS = 12
#: Most cubes whose letter sets are remembered (per number of propositions).
MEMO_SIZE = 4096

_Out = list[list[tuple[int, int]]]  # per state: (destination, letter set)


class Letters:
    """Guards over ``n`` propositions as bit masks over the ``2**n`` letters."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.full = (1 << (1 << n)) - 1
        self.var = [self._var(i) for i in range(n)]
        self.memo: dict[Cube, int] = {}

    def _var(self, i: int) -> int:
        """The letters in which proposition ``i`` holds: blocks of ``2**i`` zeros
        then ``2**i`` ones, repeated."""
        width = 2 << i
        mask = ((1 << (1 << i)) - 1) << (1 << i)
        while width < 1 << self.n:
            mask |= mask << width
            width *= 2
        return mask

    def of_cube(self, cube: Cube) -> int:
        """The set of letters of a cube."""
        if cube in self.memo:
            return self.memo[cube]
        if len(self.memo) >= MEMO_SIZE:
            self.memo.clear()
        out = self.full
        for i in range(self.n):
            if cube[0] >> i & 1:
                out &= self.var[i]
            elif cube[1] >> i & 1:
                out &= ~self.var[i]
        self.memo[cube] = out
        return out

    def to_cubes(self, letters: int) -> list[Cube]:
        """A cover of ``letters`` by prime cubes (greedy, not always minimum)."""
        cubes: list[Cube] = []
        rest = letters
        while rest:
            m = (rest & -rest).bit_length() - 1  # the smallest uncovered letter
            pos, neg = m, ~m & ((1 << self.n) - 1)
            inside = 1 << m  # the letters of the cube (pos, neg)
            for i in range(self.n):  # drop literal i if the mirrored letters are inside
                mirror = inside >> (1 << i) if pos >> i & 1 else inside << (1 << i)
                if mirror & ~letters == 0:
                    inside |= mirror
                    pos &= ~(1 << i)
                    neg &= ~(1 << i)
            cubes.append((pos, neg))
            rest &= ~inside
        return simplify_cubes(cubes)


def direct_simulation(accepting: list[bool], out: _Out) -> list[int]:
    """``sim[q]``: bit mask of the states that directly simulate ``q`` (``q`` included).

    Greatest fixpoint, in rounds over the candidate pairs ``(q, p)``, from the
    pairs where ``p`` is accepting if ``q`` is and has an edge on every letter
    on which ``q`` has one.
    """
    n = len(out)
    acc_mask = sum(1 << p for p in range(n) if accepting[p])
    enabled = [0] * n  # the letters on which each state has an edge
    for q, edges in enumerate(out):
        for _, letters in edges:
            enabled[q] |= letters
    sim = []
    for q in range(n):
        allowed = acc_mask if accepting[q] else (1 << n) - 1
        sim.append(sum(1 << p for p in range(n)
                       if allowed >> p & 1 and not enabled[q] & ~enabled[p]))
    changed = True
    while changed:
        changed = False
        # cover[p][q2]: the letters on which p has an edge to a state simulating q2.
        # It depends on (p, q2) only, so it is computed once per round; a round that
        # removes pairs may use covers that are too large, but then another round
        # follows, and the last round (no change) uses exact ones.
        cover: list[dict[int, int]] = [{} for _ in range(n)]
        for q in range(n):
            candidates = sim[q] & ~(1 << q)
            while candidates:
                p = (candidates & -candidates).bit_length() - 1
                candidates &= candidates - 1
                row, out_p = cover[p], out[p]
                for q2, letters in out[q]:
                    c = row.get(q2)
                    if c is None:
                        target, c = sim[q2], 0
                        for p2, letters2 in out_p:
                            if target >> p2 & 1:
                                c |= letters2
                        row[q2] = c
                    if letters & ~c:
                        sim[q] &= ~(1 << p)
                        changed = True
                        break
    return sim


def _reduce_once(b: Buchi, letters: Letters) -> Buchi:
    guards: dict[tuple[int, int], int] = defaultdict(int)
    cubes: dict[tuple[int, int], list[Cube]] = defaultdict(list)
    for e in b.edges:
        guards[e.src, e.dst] |= letters.of_cube((e.pos, e.neg))
        cubes[e.src, e.dst].append((e.pos, e.neg))
    out: _Out = [[] for _ in range(b.n_states)]
    for (s, d), g in guards.items():
        out[s].append((d, g))
    sim = direct_simulation([q in b.accepting for q in range(b.n_states)], out)
    # Quotient: each state goes to the smallest state it is equivalent to.
    rep = [
        min(p for p in range(b.n_states) if sim[q] >> p & 1 and sim[p] >> q & 1)
        for q in range(b.n_states)
    ]
    merged: dict[tuple[int, int], int] = defaultdict(int)
    for (s, d), g in guards.items():
        merged[rep[s], rep[d]] |= g
    # Little brothers: drop letters that also lead to a strictly simulating state.
    by_source: dict[int, list[tuple[int, int]]] = defaultdict(list)
    for (s, d), g in merged.items():
        by_source[s].append((d, g))
    edges = []
    for s, targets in by_source.items():
        for d, g in targets:
            kept = g
            for d2, g2 in targets:
                if d2 != d and sim[d] >> d2 & 1:
                    kept &= ~g2
            if not kept:
                continue
            # Keep the original cubes when neither the states nor the guard changed.
            same = rep[s] == s and rep[d] == d and guards.get((s, d)) == kept
            found = simplify_cubes(cubes[s, d]) if same else letters.to_cubes(kept)
            edges += [Edge(s, d, pos, neg) for pos, neg in found]
    accepting = frozenset(rep[q] for q in b.accepting)
    return trim(Buchi(b.props, b.n_states, rep[b.init], accepting, tuple(sorted(edges))))


@lru_cache(maxsize=MAX_PROPS + 1)
def letters_over(n: int) -> Letters:
    """The (cached) letter-set algebra over ``n`` propositions."""
    return Letters(n)


def reduce_by_simulation(b: Buchi) -> Buchi:
    """Quotient by simulation equivalence and prune little brothers, repeated
    while states get merged. ``b`` must be trimmed and have at most
    :data:`MAX_PROPS` propositions."""
    letters = letters_over(len(b.props))
    while True:
        reduced = _reduce_once(b, letters)
        if reduced.n_states == b.n_states:
            return reduced
        b = reduced
