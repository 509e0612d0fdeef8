"""State-based Büchi automata with guards as conjunctions of literals.

A guard is a *cube*: a pair of bit masks ``(pos, neg)`` over the automaton's
ordered proposition list ``props``. Bit ``i`` stands for ``props[i]``. A letter
(one valuation of the propositions) is an ``int`` mask ``m``; the edge is
enabled on ``m`` iff ``m & pos == pos and m & neg == 0``. A disjunctive guard
is represented by several edges between the same pair of states.

Acceptance is state-based: a run is accepting iff it visits a state of
``accepting`` infinitely often.

Besides the data structure, the module offers emptiness checking
(:func:`is_empty`, :func:`accepting_lasso`), membership of lasso words
(:func:`accepts`), :func:`trim` and :func:`with_props`. HOA input and output
are in :mod:`planner.automata.hoa`, DOT output in :mod:`planner.automata.dot`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

from planner.automata.scc import predecessors, reachable, strongly_connected_components
from planner.errors import PropositionError

__all__ = [
    "Buchi",
    "Edge",
    "accepting_lasso",
    "accepts",
    "is_empty",
    "live_states",
    "strongly_connected_components",
    "trim",
    "with_props",
]


class Edge(NamedTuple):
    """One transition ``src --(pos, neg)--> dst`` of a Büchi automaton (an
    immutable named tuple: edges sort and compare as ``(src, dst, pos, neg)``)."""

    src: int
    dst: int
    pos: int  # bit mask of propositions that must hold
    neg: int  # bit mask of propositions that must not hold

    def enabled(self, letter: int) -> bool:
        """True if the guard holds on the valuation ``letter`` (an int bit mask)."""
        return (letter & self.pos) == self.pos and (letter & self.neg) == 0


@dataclass(frozen=True)
class Buchi:
    """A state-based Büchi automaton.

    Attributes:
        props: ordered proposition names; bit ``i`` of a mask is ``props[i]``.
        n_states: states are ``0 .. n_states - 1``.
        init: the initial state.
        accepting: the accepting states.
        edges: the transitions, sorted; several edges may join one pair of states.
    """

    props: tuple[str, ...]
    n_states: int
    init: int
    accepting: frozenset[int]
    edges: tuple[Edge, ...]

    def out_edges(self, state: int) -> tuple[Edge, ...]:
        """Edges leaving ``state``."""
        return tuple(e for e in self.edges if e.src == state)

    def successors(self, states: frozenset[int] | set[int], letter: int) -> frozenset[int]:
        """States reachable from ``states`` by reading one letter (an int bit mask)."""
        return frozenset(e.dst for e in self.edges if e.src in states and e.enabled(letter))


def _successors(b: Buchi) -> list[list[int]]:
    succ: list[list[int]] = [[] for _ in range(b.n_states)]
    for e in b.edges:
        if not succ[e.src] or succ[e.src][-1] != e.dst:
            succ[e.src].append(e.dst)
    return succ


def _cyclic(n: int, succ: Sequence[Sequence[int]]) -> list[bool]:
    """Whether each node lies on a cycle."""
    comp = strongly_connected_components(n, succ)
    size = [0] * n
    for c in comp:
        size[c] += 1
    return [size[comp[v]] > 1 or v in succ[v] for v in range(n)]


def live_states(b: Buchi) -> frozenset[int]:
    """States from which an accepting cycle can be reached (reachable or not)."""
    succ = _successors(b)
    cyclic = _cyclic(b.n_states, succ)
    return frozenset(reachable(predecessors(succ), (q for q in sorted(b.accepting) if cyclic[q])))


def is_empty(b: Buchi) -> bool:
    """True iff the automaton accepts no word."""
    return b.init not in live_states(b)


def _shortest_path(b: Buchi, src: int, targets: Callable[[int], bool]) -> list[Edge] | None:
    """Fewest edges from ``src`` to a state satisfying ``targets`` (at least one edge)."""
    out = [b.out_edges(q) for q in range(b.n_states)]
    parent: dict[int, Edge] = {}
    frontier = [src]
    while frontier:
        nxt = []
        for v in frontier:
            for e in out[v]:
                if e.dst in parent:
                    continue
                parent[e.dst] = e
                if targets(e.dst):
                    path = [e]
                    while path[-1].src != src:
                        path.append(parent[path[-1].src])
                    return path[::-1]
                nxt.append(e.dst)
        frontier = nxt
    return None


def accepting_lasso(b: Buchi) -> tuple[list[Edge], list[Edge]] | None:
    """A witness of non-emptiness: an accepted lasso as two lists of edges.

    Returns:
        ``(prefix, cycle)``: ``prefix`` leads from ``b.init`` to an accepting
        state ``q`` (empty if ``q`` is the initial state) and ``cycle`` leads
        from ``q`` back to ``q`` (at least one edge); None if the language is
        empty. Among the accepting states on a cycle, the one with the shortest
        prefix + cycle is chosen.
    """
    live = live_states(b)
    if b.init not in live:
        return None
    best: tuple[list[Edge], list[Edge]] | None = None
    for q in sorted(b.accepting & live):
        cycle = _shortest_path(b, q, lambda s, q=q: s == q)
        if cycle is None:
            continue
        prefix = [] if q == b.init else _shortest_path(b, b.init, lambda s, q=q: s == q)
        if prefix is None:
            continue
        if best is None or len(prefix) + len(cycle) < len(best[0]) + len(best[1]):
            best = (prefix, cycle)
    return best


def accepts(b: Buchi, prefix_letters: Sequence[int], cycle_letters: Sequence[int]) -> bool:
    """Whether the automaton accepts the lasso word ``prefix · cycle^ω``.

    Args:
        b: the automaton.
        prefix_letters: letters (int bit masks over ``b.props``) before the loop.
        cycle_letters: the letters repeated forever; not empty.

    Returns:
        True iff some run on the word visits an accepting state infinitely often.
    """
    if not cycle_letters:
        raise ValueError("the cycle of a lasso word must not be empty")
    letters = list(prefix_letters) + list(cycle_letters)
    n, k = len(letters), b.n_states
    loop = len(prefix_letters)
    out = [b.out_edges(q) for q in range(k)]
    # Product node (i, q) is i * k + q: position i of the lasso, automaton state q.
    succ: list[list[int]] = [[] for _ in range(n * k)]
    for i, letter in enumerate(letters):
        j = i + 1 if i + 1 < n else loop
        for q in range(k):
            succ[i * k + q] = sorted({j * k + e.dst for e in out[q] if e.enabled(letter)})
    reach = reachable(succ, [b.init])
    cyclic = _cyclic(n * k, succ)
    return any(v % k in b.accepting and cyclic[v] for v in reach)


@lru_cache(maxsize=4096)
def trim(b: Buchi) -> Buchi:
    """The states reachable from the initial state and from which an accepting
    cycle is reachable, renumbered in breadth-first order (initial state 0).

    The initial state is always kept; if the language is empty the result has
    that one state and no edges. Remembered per automaton (automata are immutable
    values; the planner, the conjunction split and the monitor trim the same ones).
    """
    live = live_states(b)
    if b.init not in live:
        return Buchi(b.props, 1, 0, frozenset(), ())
    succ = [[w for w in ws if w in live] for ws in _successors(b)]
    order = reachable(succ, [b.init])
    number = {q: i for i, q in enumerate(order)}
    edges = sorted(
        Edge(number[e.src], number[e.dst], e.pos, e.neg)
        for e in b.edges
        if e.src in number and e.dst in number
    )
    accepting = frozenset(number[q] for q in b.accepting if q in number)
    return Buchi(b.props, len(order), 0, accepting, tuple(edges))


def with_props(b: Buchi, props: Sequence[str]) -> Buchi:
    """``b`` over the proposition order ``props``, which must contain every
    proposition of ``b`` (and may add more, that no guard mentions).

    Raises:
        PropositionError: ``props`` repeats a name or lacks one of ``b.props``.
    """
    props = tuple(props)
    if props == b.props:
        return b
    if len(set(props)) != len(props):
        raise PropositionError(f"repeated propositions in {props}")
    missing = [p for p in b.props if p not in props]
    if missing:
        raise PropositionError(
            f"propositions of the automaton missing from props: {', '.join(missing)}")
    bit = [1 << props.index(p) for p in b.props]

    def mask(m: int) -> int:
        return sum(bit[i] for i in range(len(bit)) if m >> i & 1)

    edges = tuple(sorted(Edge(e.src, e.dst, mask(e.pos), mask(e.neg)) for e in b.edges))
    return Buchi(props, b.n_states, b.init, b.accepting, edges)
