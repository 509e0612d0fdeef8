"""Degeneralisation: TGBA to state-based Büchi automaton, SCC by SCC.

Acceptance only matters on cycles, hence inside strongly connected components
(SCCs). Per SCC of the TGBA:

* an SCC whose internal edges do not carry every acceptance set cannot host an
  accepting run; states that cannot reach an accepting SCC are dropped (by
  backward reachability from the accepting SCCs);
* in an accepting SCC, a set marked on every internal edge is ignored, and so
  is a set implied by another one (marked on every internal edge that carries
  the other): only the minimal sets are tracked, in index order;
* with ``m`` tracked sets, a state ``q`` becomes copies ``(q, level)``,
  ``level`` in ``0 .. m``; an edge advances the level over every consecutive
  tracked set it carries, and copies at level ``m`` are accepting (the next
  edge starts again from level 0). With no tracked set every state of the SCC
  is accepting; states outside accepting SCCs need no level.

An edge entering an SCC reuses the level of the first copy already built for
its target, if any (any entry level is correct inside an SCC); otherwise it
enters at the accepting level if the target has an accepting self-loop, else
after the tracked sets that all its edges inside the SCC carry (as Spot does).
The best order of the tracked sets depends on the automaton: two are tried.

Two variants with the same language serve the planner and the monitor of formulas
whose SCCs track several sets (``GF a & GF b & GF c``):
:func:`degeneralize_any_order` lets a run meet them in any order (copies record the
set of those met), so that a planner chooses a cycle's order by its weights;
:func:`degeneralize_each_order` builds the level copies for every order, so that a
monitor counts the rounds made in whichever order a trace keeps.
"""

from __future__ import annotations

from collections import defaultdict
from itertools import permutations

from planner.automata.buchi import Buchi, Edge
from planner.automata.cube import Cube, simplify_cubes
from planner.automata.scc import predecessors, reachable, strongly_connected_components
from planner.automata.tgba import TGBA


def _tracked_sets(marks: list[int], n_acc: int) -> list[int]:
    """The acceptance sets (as bit masks) to track in an accepting SCC whose
    internal edges carry ``marks``."""
    columns: dict[int, int] = {}  # set bit -> edges carrying it (bit mask over edges)
    for i in range(n_acc):
        column = sum(1 << j for j, m in enumerate(marks) if m >> i & 1)
        if column != (1 << len(marks)) - 1:
            columns[1 << i] = column
    tracked = []
    for bit, column in columns.items():
        implied_by_other = any(
            other != bit and col & ~column == 0 and (col != column or other < bit)
            for other, col in columns.items()
        )
        if not implied_by_other:
            tracked.append(bit)
    return tracked


def degeneralizations(g: TGBA) -> list[Buchi]:
    """State-based Büchi automata with the language of ``g``: one per order of
    the tracked sets that is tried (index order, and the reverse order when
    some SCC tracks two sets or more, as neither is always better)."""
    comp, order, out, alive = _accepting_sccs(g)
    if not alive:
        return [Buchi(g.props, 1, 0, frozenset(), ())]
    orders = [order]
    if any(len(tracked) > 1 for tracked in order.values()):
        orders.append({c: tracked[::-1] for c, tracked in order.items()})
    return [_degeneralize(g, comp, o, out) for o in orders]


def _degeneralize(
    g: TGBA, comp: list[int], order: dict[int, list[int]], out: list[list[tuple[int, Cube, int]]]
) -> Buchi:
    """Build the level copies reachable from the initial state (see the module doc)."""
    number: dict[tuple[int, int], int] = {}
    first_level: dict[int, int] = {}
    accepting: set[int] = set()
    todo: list[tuple[int, int]] = []

    def copy(q: int, level: int) -> int:
        key = (q, level)
        if key not in number:
            number[key] = len(number)
            first_level.setdefault(q, level)
            tracked = order.get(comp[q])
            if tracked is not None and level == len(tracked):
                accepting.add(number[key])
            todo.append(key)
        return number[key]

    def entry_level(q: int) -> int:
        """Level of the first copy of ``q`` when a run enters its SCC there."""
        tracked = order.get(comp[q])
        if tracked is None:
            return -1
        inside = [(dst, marks) for dst, _, marks in out[q] if comp[dst] == comp[q]]
        wanted = sum(tracked)
        if any(dst == q and marks & wanted == wanted for dst, marks in inside):
            return len(tracked)  # an accepting self-loop: start accepting
        common = wanted
        for _, marks in inside:
            common &= marks
        level = 0  # skip the sets that every edge inside the SCC carries anyway
        while level < len(tracked) and common & tracked[level]:
            level += 1
        return level

    copy(g.init, entry_level(g.init))
    cubes: dict[tuple[int, int], list[Cube]] = defaultdict(list)
    while todo:
        q, level = todo.pop()
        src = number[q, level]
        tracked = order.get(comp[q])
        for dst, cube, marks in out[q]:
            if comp[dst] != comp[q]:  # entering another SCC
                new = first_level.get(dst, entry_level(dst))
            elif tracked is None:
                new = -1
            else:
                new = 0 if level == len(tracked) else level
                while new < len(tracked) and marks & tracked[new]:
                    new += 1
            cubes[src, copy(dst, new)].append(cube)
    edges = tuple(
        sorted(
            Edge(src, dst, pos, neg)
            for (src, dst), cs in cubes.items()
            for pos, neg in simplify_cubes(cs)
        )
    )
    return Buchi(g.props, len(number), 0, frozenset(accepting), edges)


#: Most tracked acceptance sets in one SCC for :func:`degeneralize_any_order` (its copies
#: per state are ``2^m``).
MAX_ANY_ORDER_SETS = 6


def _accepting_sccs(g: TGBA) -> tuple[list[int], dict[int, list[int]],
                                      list[list[tuple[int, Cube, int]]], bool]:
    """``(comp, order, out, alive_init)`` as :func:`degeneralizations` computes them:
    the SCC of each state, the tracked sets of each accepting SCC (index order) and the
    edges into states that can still reach an accepting SCC."""
    succ: list[list[int]] = [[] for _ in range(g.n_states)]
    for src, dst, _, _ in g.edges:
        succ[src].append(dst)
    comp = strongly_connected_components(g.n_states, succ)
    internal: dict[int, list[int]] = defaultdict(list)
    for src, dst, _, marks in g.edges:
        if comp[src] == comp[dst]:
            internal[comp[src]].append(marks)
    full = (1 << g.n_acc) - 1
    order: dict[int, list[int]] = {}
    for c, marks in internal.items():
        union = 0
        for m in marks:
            union |= m
        if union == full:
            order[c] = _tracked_sets(marks, g.n_acc)
    alive = [False] * g.n_states
    for q in reachable(predecessors(succ), (q for q in range(g.n_states) if comp[q] in order)):
        alive[q] = True
    out: list[list[tuple[int, Cube, int]]] = [[] for _ in range(g.n_states)]
    for src, dst, cube, marks in g.edges:
        if alive[dst]:
            out[src].append((dst, cube, marks))
    return comp, order, out, alive[g.init]


def degeneralize_any_order(g: TGBA) -> Buchi | None:
    """A state-based Büchi automaton with the language of ``g`` whose runs may meet the
    tracked acceptance sets of an SCC in *any* order, or None when no SCC tracks two
    sets or more (the level copies of :func:`degeneralizations` lose nothing then) or
    one tracks more than :data:`MAX_ANY_ORDER_SETS`.

    A copy ``(q, seen)`` records the tracked sets met since the last accepting copy
    (a bit mask over the SCC's tracked sets); an edge adds those it carries, and the
    copies with every set seen are accepting (the next edge starts from none). For
    ``GF a & GF b & GF c`` the level copies fix the order a → b → c, so a planner on
    them can only choose where to start; here every order is a path, and the planner's
    lasso search picks the cheapest one under the values — the cycle as the prefix.
    """
    comp, order, out, alive = _accepting_sccs(g)
    if not alive or not any(len(t) > 1 for t in order.values()):
        return None
    if any(len(t) > MAX_ANY_ORDER_SETS for t in order.values()):
        return None
    number: dict[tuple[int, int], int] = {}
    accepting: set[int] = set()
    todo: list[tuple[int, int]] = []

    def seen_of(q: int, marks: int) -> int:
        tracked = order.get(comp[q], [])
        return sum(1 << i for i, s in enumerate(tracked) if marks & s)

    def copy(q: int, seen: int) -> int:
        key = (q, seen)
        if key not in number:
            number[key] = len(number)
            tracked = order.get(comp[q])
            if tracked is not None and seen == (1 << len(tracked)) - 1:
                accepting.add(number[key])
            todo.append(key)
        return number[key]

    def entry(q: int) -> int:
        """Sets every edge inside ``q``'s SCC carries count as met on entering it."""
        tracked = order.get(comp[q])
        if tracked is None:
            return -1
        inside = [marks for dst, _, marks in out[q] if comp[dst] == comp[q]]
        common = sum(tracked)
        for m in inside:
            common &= m
        return seen_of(q, common)

    copy(g.init, entry(g.init))
    cubes: dict[tuple[int, int], list[Cube]] = defaultdict(list)
    while todo:
        q, seen = todo.pop()
        src = number[q, seen]
        tracked = order.get(comp[q])
        for dst, cube, marks in out[q]:
            if comp[dst] != comp[q]:
                new = entry(dst)
            elif tracked is None:
                new = -1
            else:
                base = 0 if seen == (1 << len(tracked)) - 1 else seen
                new = base | seen_of(q, marks)
            cubes[src, copy(dst, new)].append(cube)
    edges = tuple(sorted(Edge(src, dst, pos, neg) for (src, dst), cs in cubes.items()
                         for pos, neg in simplify_cubes(cs)))
    return Buchi(g.props, len(number), 0, frozenset(accepting), edges)


#: Most acceptance sets for :func:`degeneralize_each_order` (its automata are ``n!``).
MAX_EACH_ORDER_SETS = 4


def degeneralize_each_order(g: TGBA) -> list[Buchi] | None:
    """The level-copy automaton of :func:`degeneralizations` for *every* order of the
    acceptance sets (distinct ones only), or None when no SCC tracks two sets or more,
    or ``g`` has more than :data:`MAX_EACH_ORDER_SETS` sets.

    Each meets the sets in one fixed order, so its accepting visits on a trace count the
    rounds made in that order; the most over all orders counts the rounds of a trace that
    keeps to any one order (a monitor's progress measure). The automaton of
    :func:`degeneralize_any_order` cannot: a letter that completes a round there also
    starts the next one (a robot staying in ``b`` meets ``b`` again), so it counts every
    leg of ``a → b → a`` as a round.
    """
    comp, order, out, alive = _accepting_sccs(g)
    if not alive or not any(len(t) > 1 for t in order.values()):
        return None
    if g.n_acc > MAX_EACH_ORDER_SETS:
        return None
    found: list[Buchi] = []
    seen: set[tuple[tuple[int, tuple[int, ...]], ...]] = set()
    for perm in permutations(range(g.n_acc)):
        rank = {1 << s: k for k, s in enumerate(perm)}
        o = {c: sorted(t, key=rank.__getitem__) for c, t in order.items()}
        key = tuple(sorted((c, tuple(t)) for c, t in o.items()))
        if key not in seen:
            seen.add(key)
            found.append(_degeneralize(g, comp, o, out))
    return found
