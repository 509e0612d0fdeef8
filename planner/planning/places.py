"""Place-aware prefix search: Eq. 6 with legs that start where the last one ended.

Pairwise goal values 𝒱(s, g_i, g_j) see every leg from the instance of g_i that the
agent would reach *from where it stands now*. On a plan ``a → b → c`` the agent walks
from the ``a`` it reached to the ``b`` nearest to *that* ``a``, which may be another
instance than the one nearest to the start: leg ``b → c`` is then weighed from the
wrong place, and a choice between orders (``F(a & F b) & F(c & F d)``) or between
disjuncts several legs ahead (``F((a | b) & F((c | d) & …))``) is made on wrong costs.

:class:`Places` describes the agent's *places* (LetterWorld: the cells of the grid;
ZoneEnv: the zones and the robot), with the value of reaching each proposition from
each place and the place where the agent is once it has.
:func:`planner.planning.search.place_lasso` searches the prefix over pairs (G_B node,
place): an edge out of a node is weighed by Eq. 6 with the values of the place the path
has brought the agent to, and moves it to the place it arrives at.
Cycles (the ω part of a lasso) and the cost to go that decides which letters to avoid
keep the pairwise values (:attr:`Places.pairs`). With one place per proposition
(``arrive[m, g]`` the place of ``g`` whatever ``m``) this is the pairwise search.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.planning.graph import GBGraph, Values, known_letter, weights

Where = tuple[int, ...]
"""Where the agent may be: one place, or the (sorted) places it reaches with equal chance."""


@dataclass(frozen=True, eq=False)
class Places:
    """Goal values per place of the agent, at the state planned from.

    Attributes:
        value: float ``[M, P]`` value (in [0, 1], like 𝒱) of reaching proposition ``g``
            from place ``m``.
        arrive: int ``[M, P]`` the place the agent is at once it has reached ``g``
            from ``m``.
        start: the place of the state planned from.
        pairs: the pairwise values ``pairs(g_from, g_to)`` (:data:`Values`) for what
            stays pairwise: cycles, the cost to go, random paths, conjunction beams.
        tie: int ``[M, P]`` another place the agent may reach ``g`` at from ``m``, as
            near as ``arrive`` (``arrive`` itself where there is none), or None. The
            agent is then at either (:data:`Where`), and every leg from there is
            weighed by the mean of the values of its places.
        detour: the cost of going around a letter to avoid that lies on the way
            (:meth:`danger`; the executing agent's ``−2 log σ``); 0: none.
    """

    value: np.ndarray
    arrive: np.ndarray
    start: int
    pairs: Values
    tie: np.ndarray | None = None
    detour: float = 0.0

    def __call__(self, g_from: np.ndarray, g_to: np.ndarray) -> np.ndarray:
        return self.pairs(g_from, g_to)

    def row(self, where: Where) -> np.ndarray:
        """float ``[P]``: the values of reaching each proposition from ``where``."""
        return np.asarray(self.value[list(where)], np.float64).mean(0)

    def after(self, where: Where, g: int) -> Where:
        """Where the agent is once it has reached ``g`` from ``where``."""
        ends = self.arrive[list(where), g].tolist()
        if self.tie is not None:
            ends += self.tie[list(where), g].tolist()
        ends = sorted(set(ends))
        return (ends[0],) if len(ends) == 1 else (ends[0], ends[-1])

    def weights_at(self, graph: GBGraph, where: Where) -> tuple[np.ndarray, np.ndarray]:
        """Edge and hold weights ``([E], [N])`` of G_B with every leg from ``where``, each
        edge with its :meth:`danger` added."""
        row = self.row(where)
        edge_w, hold_w = weights(graph, lambda g_from, g_to: row[np.asarray(g_to)])
        if self.detour > 0:
            edge_w = edge_w + self.danger(graph, where)
        return edge_w, hold_w

    def danger(self, graph: GBGraph, where: Where) -> np.ndarray:
        """float ``[E]``: what going around the letters each edge avoids adds to it.

        A leg from ``where`` to ``g`` that avoids ``k`` (a fatal negative literal of the
        source's self-loop) and would cost ``x`` more by way of ``k``
        (``x = −log V(where, k) − log V(k, g) + log V(where, g)``, about 0 when an
        instance of ``k`` lies on a shortest way) meets ``k`` when ``x`` is below a
        detour (:attr:`detour`), and pays what is left of it: ``max(0, detour − x)``
        per avoided letter (a heuristic: a letter on the way costs one detour, one a
        detour or more off the way nothing).
        """
        cost = -np.log(np.maximum(self.row(where), 1e-12))                       # [P]
        p = len(cost)
        avoid = graph.loop_neg[graph.edge_src] & graph.node_fatal[graph.edge_src] \
            & ~graph.edge_pos
        goal = _leg_targets(graph, cost)
        hit = _mask_bits(avoid, p) & (goal >= 0)[:, None]                       # [E, P]
        penalty = np.zeros((p, p))                                               # [k, g]
        for k in np.flatnonzero(hit.any(0)).tolist():
            via = cost[k] - np.log(np.maximum(self.row(self.after(where, k)), 1e-12))
            penalty[k] = np.maximum(0.0, self.detour - (via - cost))
        return (hit * penalty[:, np.maximum(goal, 0)].T).sum(1)


def _mask_bits(masks: np.ndarray, p: int) -> np.ndarray:
    """bool ``[E, p]``: the bits of each mask."""
    return (masks[:, None] >> np.arange(p)) & 1 == 1


def _leg_targets(graph: GBGraph, cost: np.ndarray) -> np.ndarray:
    """int ``[E]``: the new proposition each edge's leg goes to, from a place whose
    legs cost ``cost [P]`` (-1: none, the agent stays). Under several new propositions
    the agent ends at the one it costs most to reach (the leg Eq. 6's max charges),
    the lowest index among equals."""
    new = graph.edge_pos & ~graph.node_pos[graph.edge_src]
    bits = _mask_bits(new, len(cost))
    goal = np.argmax(np.where(bits, cost, -np.inf), axis=1)
    return np.where(bits.any(1), goal, -1)


def _arrivals(graph: GBGraph, places: Places, where: Where) -> list[Where | None]:
    """Where the agent is after each edge ``[E]`` from ``where`` (None: the edge reaches
    no new proposition, the agent stays; :func:`_leg_targets`)."""
    goal = _leg_targets(graph, -np.log(np.maximum(places.row(where), 1e-12))).tolist()
    ends = {g: places.after(where, g) for g in set(goal) if g >= 0}
    return [ends[g] if g >= 0 else None for g in goal]


def place_distances(graph: GBGraph, places: Places, start: int | Sequence[int],
                    letter: int | None = None):
    """Dijkstra over (node, where) from ``start`` (node(s), at ``places.start``), the
    current state's letter known where ``letter`` is given (:func:`known_letter`).

    Returns:
        ``(best, pred)``: ``best[(node, where)] = (cost, steps)`` of every reached pair
        and ``pred[(node, where)] = (edge, (node, where))`` (``None`` at a start).
    """
    dst = graph.edge_dst.tolist()
    ptr = graph.out_ptr.tolist()
    cache: dict[Where, tuple[list[float], list[Where | None]]] = {}

    def at(where: Where) -> tuple[list[float], list[Where | None]]:
        if where not in cache:
            w, h = places.weights_at(graph, where)
            w, _ = known_letter(graph, w, h, letter)
            cache[where] = (w.tolist(), _arrivals(graph, places, where))
        return cache[where]

    starts = [start] if isinstance(start, int | np.integer) else list(start)
    best: dict[tuple[int, Where], tuple[float, int]] = {}
    pred: dict[tuple[int, Where], tuple[int, tuple[int, Where]] | None] = {}
    heap = []
    for u in starts:
        s = (int(u), (int(places.start),))
        best[s], pred[s] = (0.0, 0), None
        heap.append((0.0, 0, s))
    heapq.heapify(heap)
    while heap:
        c, k, s = heapq.heappop(heap)
        if (c, k) > best[s]:
            continue
        u, where = s
        w, nxt = at(where)
        for e in range(ptr[u], ptr[u + 1]):
            if w[e] == np.inf:
                continue
            t = (dst[e], where if nxt[e] is None else nxt[e])
            key = (c + w[e], k + 1)
            if key < best.get(t, (np.inf, 0)):
                best[t], pred[t] = key, (e, s)
                heapq.heappush(heap, (key[0], key[1], t))
    return best, pred


def place_path(pred, pair: tuple[int, Where]) -> list[int]:
    """Edges of the search tree path ending at ``pair``."""
    path = []
    while pred[pair] is not None:
        e, pair = pred[pair]
        path.append(e)
    return path[::-1]
