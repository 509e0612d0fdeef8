"""Accepting-lasso search on G_B (Sec. 3.2) and the planning API.

A plan is a lasso ``p q^ω`` of G_B: a prefix ``p`` from the initial node to an
accepting node and a cycle ``q`` back to it, of cost ``w(p) + ω·w(q)``
(ω = 5). For each accepting node the cheapest prefix (Dijkstra from the
initial node) and the cheapest cycle inside its strongly connected component
(Dijkstra from the node) are combined; the cheapest lasso wins. Ties go to
fewer steps, then to the lowest accepting node id, so equal inputs give equal
plans.

An accepting node can also close its lasso on its own self-loop: the *empty
cycle* ``()``. It means "stay here forever, keeping the self-loop constraint
``hold_avoid`` / ``hold_stay``". For a finite task such as ``F a`` the
accepting state has a ``true`` self-loop: the plan is the prefix (reach a),
the empty cycle and zero hold masks, and the agent may stop or idle once the
prefix is done. For ``FG a`` the hold is ``stay = a``.

Executing a plan step: while travelling, each letter must avoid ``avoid``
and contain ``stay`` (the source node's self-loop, less the target's own
propositions: a loop ``!r & !y`` towards ``r`` means avoid ``y``); the step is
done on the first letter that satisfies the target cube
``target_pos ∧ ¬target_neg``; the next step starts on the following letter.
A ``'jump'`` step has no positive literal to reach: it is normally done on
the next letter.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from planner.automata.buchi import Buchi, is_empty, strongly_connected_components
from planner.automata.cube import cube_to_string
from planner.errors import (
    NoExecutablePlanError,
    PlanningError,
    UnknownPropositionError,
    UnsatisfiableError,
)
from planner.planning.graph import GBGraph, Values, build_graph, known_letter, weights
from planner.planning.places import Places, place_distances, place_path
from planner.planning.spec import Spec, checked_props, describe, planning_automaton

__all__ = [
    "NoExecutablePlanError",
    "Plan",
    "PlanStep",
    "Planner",
    "PlanningError",
    "UnknownPropositionError",
    "UnsatisfiableError",
    "best_lasso",
    "checked_props",
    "plan",
    "random_lasso",
]

MAX_RANDOM_PATHS = 10_000


@dataclass(frozen=True)
class PlanStep:
    """One transition of G_B on a plan (bit masks over ``Plan.props``).

    Attributes:
        target_pos, target_neg: target region ψ (must hold / must not hold).
        avoid: propositions to avoid while travelling (negative self-loop
            literals that are not target propositions).
        stay: propositions to keep while travelling (positive self-loop literals).
        kind: ``'reach'`` (ψ has a positive literal) or ``'jump'`` (ψ = ∧¬g_k).
        node: the G_B node reached by the step.
        leave_costs: ``(proposition index, Δ)`` for each proposition whose letter leaves
            the source node's self-loop without being the target, when the plan was
            made with an avoid margin: Δ is the cost to go from the state that letter
            leads to, less the cost to go from here (``inf``: no accepting run left).
            Those with Δ above the margin are in ``avoid``.
    """

    target_pos: int
    target_neg: int
    avoid: int
    stay: int
    kind: str
    node: int
    leave_costs: tuple[tuple[int, float], ...] = ()

    def describe(self, props: Sequence[str]) -> str:
        """One line: target, avoid (and why) and stay sets, kind."""
        target = _cube_text(self.target_pos, self.target_neg, props)
        stay = _names(self.stay, props)
        if self.leave_costs:
            why = {p: ("dead end" if d == np.inf else f"{d:+.2f}") for p, d in self.leave_costs}
            avoid = ", ".join(f"{props[p]} ({why[p]})" for p in _bit_indices(self.avoid)
                              if p in why) or "-"
            fatal = [props[p] for p in _bit_indices(self.avoid) if p not in why]
            avoid = ", ".join(fatal + ([avoid] if avoid != "-" else [])) or "-"
            allowed = [f"{props[p]} ({why[p]})" for p, _ in self.leave_costs
                       if not self.avoid >> p & 1]
            allow = f"   allowed: {', '.join(allowed)}" if allowed else ""
        else:
            avoid, allow = _names(self.avoid, props), ""
        return (f"{self.kind} {target}   avoid: {avoid}{allow}   stay: {stay}   "
                f"-> node {self.node}")


@dataclass(frozen=True)
class Plan:
    """An accepting lasso: run ``prefix`` once, then ``cycle`` forever.

    Attributes:
        props: proposition names; bit ``i`` of every mask is ``props[i]``.
        prefix: steps from the initial node to the accepting node.
        cycle: steps from the accepting node back to itself; ``()`` means the
            agent stays at the accepting node forever, keeping the hold masks.
        cost: ``w(prefix) + ω·w(cycle)`` (the hold's weight for an empty cycle).
        hold_avoid, hold_stay: self-loop constraint kept forever when the
            cycle is empty (0 when it is ``true`` or the cycle is not empty).
        start: the G_B node the prefix starts from.
        avoid_margin: the margin the avoid sets were decided with (None: only
            letters that end every run are avoided, see :func:`best_lasso`).
    """

    props: tuple[str, ...]
    prefix: tuple[PlanStep, ...]
    cycle: tuple[PlanStep, ...]
    cost: float
    hold_avoid: int = 0
    hold_stay: int = 0
    start: int = 0
    avoid_margin: float | None = None

    @property
    def kind(self) -> str:
        """What a finite episode can show of the task: ``"repeat"`` (a cycle of goals
        visited forever, ``GF a & GF b``: rounds completed), ``"hold"`` (propositions kept
        forever at the end, ``FG a``: how long they held) or ``"finite"`` (reaching the
        accepting node settles it, ``F(a & F b)``, ``!a U b``, ``F a & G !d``: success and
        steps)."""
        if self.cycle:
            return "repeat"
        if self.hold_stay:
            return "hold"
        return "finite"

    def describe(self) -> str:
        """A readable multi-line description of the lasso."""
        lines = ["prefix:"]
        lines += [f"  {i + 1}. {s.describe(self.props)}" for i, s in enumerate(self.prefix)]
        lines.append("cycle:")
        lines += [f"  {i + 1}. {s.describe(self.props)}" for i, s in enumerate(self.cycle)]
        if not self.cycle:
            hold = _cube_text(self.hold_stay, self.hold_avoid, self.props)
            lines.append(f"  (none: stay at the accepting node forever, keeping {hold})")
        lines.append(f"cost: {self.cost:g}")
        if self.avoid_margin is not None:
            lines.append(f"avoided: letters that end every run (dead end), or whose new "
                         f"obligations cost more than a detour ({self.avoid_margin:.2f}); "
                         "(+Δ): cost to go added by entering the letter")
        return "\n".join(lines)


def _cube_text(pos: int, neg: int, props: Sequence[str]) -> str:
    """A cube as text, positive literals first: ``y & !r``."""
    parts = [cube_to_string((pos, 0), props)] if pos else []
    return " & ".join(parts + ([cube_to_string((0, neg), props)] if neg else [])) or "true"


def _bit_indices(mask: int) -> list[int]:
    return [i for i in range(mask.bit_length()) if mask >> i & 1]


def _names(mask: int, props: Sequence[str]) -> str:
    names = [p for i, p in enumerate(props) if mask >> i & 1]
    return ",".join(names) if names else "-"


class _Adjacency:
    """Out- and in-edges of G_B as Python lists, for the searches."""

    def __init__(self, graph: GBGraph) -> None:
        ptr = graph.out_ptr.tolist()
        dst = graph.edge_dst.tolist()
        self.src = graph.edge_src.tolist()
        self.out = [[(e, dst[e]) for e in range(ptr[n], ptr[n + 1])] for n in range(graph.n_nodes)]
        self.into: list[list[int]] = [[] for _ in range(graph.n_nodes)]
        for e, d in enumerate(dst):
            self.into[d].append(e)


@lru_cache(maxsize=256)
def _adjacency(graph: GBGraph) -> _Adjacency:
    return _Adjacency(graph)


def _dijkstra(adj: _Adjacency, w: list[float], source: int | Sequence[int],
              allowed: np.ndarray):
    """Shortest paths by (cost, steps) from ``source`` (one node, or the nearest of
    several) over finite edges inside ``allowed``.

    Returns:
        ``(dist, steps, pred)``: per node cost, step count and last edge (-1).
    """
    n = len(adj.out)
    dist, steps, pred = [np.inf] * n, [0] * n, [-1] * n
    sources = [source] if isinstance(source, int | np.integer) else list(source)
    for u in sources:
        dist[int(u)] = 0.0
    heap = [(0.0, 0, int(u)) for u in sources]
    while heap:
        c, k, u = heapq.heappop(heap)
        if (c, k) > (dist[u], steps[u]):
            continue
        for e, v in adj.out[u]:
            if not allowed[v] or w[e] == np.inf:
                continue
            key = (c + w[e], k + 1)
            if key < (dist[v], steps[v]):
                dist[v], steps[v], pred[v] = key[0], key[1], e
                heapq.heappush(heap, (key[0], key[1], v))
    return dist, steps, pred


def _path(pred: list[int], src: list[int], node: int) -> list[int]:
    """Edges of the Dijkstra tree path ending at ``node``."""
    path = []
    while pred[node] != -1:
        path.append(pred[node])
        node = src[pred[node]]
    return path[::-1]


def _components(adj: _Adjacency, finite: list[bool]) -> np.ndarray:
    """Strongly connected component of each node over the finite-weight edges."""
    succ = [[v for e, v in out if finite[e]] for out in adj.out]
    return np.array(strongly_connected_components(len(succ), succ), dtype=np.int64)


def _avoid(graph: GBGraph, node: int) -> int:
    """The propositions the agent avoids at ``node``: self-loop negatives that are fatal."""
    return int(graph.loop_neg[node]) & int(graph.node_fatal[node])


def _leave_costs(graph: GBGraph, node: int, target: int, togo: np.ndarray
                 ) -> list[tuple[int, float]]:
    """``(p, Δ)`` for each proposition ``p`` whose letter ``{p}`` leaves ``node``'s
    self-loop (no self-loop of its state allows it) and is not ``target``: Δ is the
    least cost to go over the G_B edges ``{p}`` enables, less ``togo[node]``."""
    b = graph.automaton
    state = int(graph.node_state[node])
    loops = [e for e in b.out_edges(state) if e.dst == state]
    lo, hi = int(graph.out_ptr[node]), int(graph.out_ptr[node + 1])
    out = []
    for p in _bit_indices(int(graph.loop_neg[node]) & ~target):
        letter = 1 << p
        if any(e.enabled(letter) for e in loops):
            continue  # another self-loop allows it: the automaton stays where it is
        after = [togo[graph.edge_dst[e]] for e in range(lo, hi)
                 if (letter & graph.edge_pos[e]) == graph.edge_pos[e]
                 and letter & graph.edge_neg[e] == 0]
        out.append((p, float(min(after, default=np.inf) - togo[node])))
    return out


def _lasso_plan(graph: GBGraph, node: int, prefix: Sequence[int], cycle: Sequence[int],
                cost: float, origin: int = 0, togo: np.ndarray | None = None,
                margin: float | None = None, strict: int = 0) -> Plan:
    """Turn edge lists into a :class:`Plan` (see :func:`best_lasso` for ``togo``/``margin``)."""

    def step(e: int) -> PlanStep:
        s, target = int(graph.edge_src[e]), int(graph.edge_pos[e])
        # Under `exclusive` a positive literal implies every other proposition false.
        neg = 0 if graph.exclusive and target else int(graph.edge_neg[e])
        avoid = _avoid(graph, s) & ~target  # entering the target ends the step
        leave: list[tuple[int, float]] = []
        if togo is not None:
            leave = _leave_costs(graph, s, target, togo)
            for p, delta in leave:
                if delta == np.inf or delta > margin or (strict >> p & 1 and delta >= 0):
                    avoid |= 1 << p
        return PlanStep(
            target_pos=target,
            target_neg=neg,
            avoid=avoid,
            stay=int(graph.loop_pos[s]),
            kind="jump" if graph.edge_jump[e] else "reach",
            node=int(graph.edge_dst[e]),
            leave_costs=tuple(leave),
        )

    hold = not cycle
    return Plan(
        props=graph.props,
        prefix=tuple(step(e) for e in prefix),
        cycle=tuple(step(e) for e in cycle),
        cost=float(cost),
        # Staying forever means keeping the self-loop: every letter that leaves it
        # (fatal or not) leaves the accepting node, so the hold avoids them all.
        hold_avoid=int(graph.loop_neg[node]) if hold else 0,
        hold_stay=int(graph.loop_pos[node]) if hold else 0,
        start=int(origin),
        avoid_margin=margin,
    )


def _cycles(graph: GBGraph, edge_w: np.ndarray, hold_w: np.ndarray
            ) -> dict[int, tuple[tuple[float, int], list[int]]]:
    """The cheapest cycle of each accepting node: ``{a: ((cost, steps), edges)}`` (the
    empty cycle is the node's hold); only nodes with a finite cycle."""
    adj = _adjacency(graph)
    w, src = edge_w.tolist(), adj.src
    comp = _components(adj, np.isfinite(edge_w).tolist())
    out = {}
    for a in np.flatnonzero(graph.accepting).tolist():
        cyc_key, cyc = (float(hold_w[a]), 0), []
        inside = comp == comp[a]
        if inside.sum() > 1:
            dist, steps, pred = _dijkstra(adj, w, a, inside)
            for e in adj.into[a]:
                u = src[e]
                if inside[u] and dist[u] + w[e] < np.inf:
                    key = (dist[u] + w[e], steps[u] + 1)
                    if key < cyc_key:
                        cyc_key, cyc = key, _path(pred, src, u) + [e]
        if cyc_key[0] < np.inf:
            out[a] = (cyc_key, cyc)
    return out


def best_lasso(graph: GBGraph, edge_w: np.ndarray, hold_w: np.ndarray,
               omega: float = 5.0, start: int | Sequence[int] = 0,
               avoid_margin: float | None = None, avoid_strict: int = 0) -> Plan | None:
    """The least-cost accepting lasso of G_B, or None if every lasso costs ∞.

    Args:
        graph: the graph.
        edge_w: float ``[E]`` edge weights; hold_w: float ``[N]`` hold weights.
        omega: weight of the cycle in the cost ``w(p) + ω·w(q)``.
        start: the node the prefix starts from (0: the initial node; another
            node to replan the rest of a lasso), or several: the cheapest of them.
        avoid_margin: None: a step avoids the self-loop's negative literals whose
            letter ends every run (fatal). A number: it also avoids each letter that
            leaves the self-loop into a state whose cost to go (:func:`cost_to_go`)
            exceeds the current one by more than ``avoid_margin`` (the estimated
            cost of a detour around it), and lets the others be entered (harmless
            or cheaper); the steps record the differences (``leave_costs``).
        avoid_strict: with a margin, letters (bit mask) avoided whenever entering them
            adds any cost (Δ ≥ 0): an executing agent passes the letters that already
            took an episode off its plan, so that a cheap-looking letter on the way
            cannot trap it in a loop of entering it again and again.
    """
    adj = _adjacency(graph)
    w, src = edge_w.tolist(), adj.src
    dist0, steps0, pred0 = _dijkstra(adj, w, start, np.ones(graph.n_nodes, bool))
    best, best_key = None, None
    for a, (cyc_key, cyc) in _cycles(graph, edge_w, hold_w).items():
        if dist0[a] == np.inf:
            continue
        key = (dist0[a] + omega * cyc_key[0], steps0[a] + cyc_key[1], a)
        if best_key is None or key < best_key:
            best_key, best = key, (a, _path(pred0, src, a), cyc)
    if best is None:
        return None
    a, prefix, cycle = best
    origin = src[prefix[0]] if prefix else a
    togo = None if avoid_margin is None else cost_to_go(graph, edge_w, hold_w, omega)
    return _lasso_plan(graph, a, prefix, cycle, best_key[0], origin, togo, avoid_margin,
                       avoid_strict)


def cost_to_go(graph: GBGraph, edge_w: np.ndarray, hold_w: np.ndarray,
               omega: float = 5.0) -> np.ndarray:
    """float64 ``[N]``: the cost of the cheapest accepting lasso from each node (∞: none).

    One backward Dijkstra from every accepting node, started at ω times the cost of
    its cheapest cycle.
    """
    adj = _adjacency(graph)
    dist = np.full(graph.n_nodes, np.inf)
    heap = []
    for a, ((c, _), _) in _cycles(graph, edge_w, hold_w).items():
        dist[a] = omega * c
        heap.append((dist[a], a))
    heapq.heapify(heap)
    w = edge_w.tolist()
    while heap:
        c, v = heapq.heappop(heap)
        if c > dist[v]:
            continue
        for e in adj.into[v]:
            u = adj.src[e]
            if w[e] < np.inf and c + w[e] < dist[u]:
                dist[u] = c + w[e]
                heapq.heappush(heap, (dist[u], u))
    return dist


def _simple_paths(adj: _Adjacency, finite: list[bool], src: int, target: int) -> list[tuple]:
    """Simple paths (edge tuples) from ``src`` to ``target`` over finite edges.

    With ``src == target`` these are the simple cycles through ``src``. At
    most :data:`MAX_RANDOM_PATHS` are listed (depth-first order).
    """
    reaches = [False] * len(adj.out)  # nodes that can reach `target`
    reaches[target] = True
    stack = [target]
    while stack:
        for e in adj.into[stack.pop()]:
            u = adj.src[e]
            if finite[e] and not reaches[u]:
                reaches[u] = True
                stack.append(u)
    found: list[tuple] = []
    visited = {src}

    def walk(u: int, path: tuple) -> None:
        for e, v in adj.out[u]:
            if len(found) >= MAX_RANDOM_PATHS:
                return
            if not finite[e]:
                continue
            if v == target:
                found.append(path + (e,))
            elif v not in visited and reaches[v]:
                visited.add(v)
                walk(v, path + (e,))
                visited.discard(v)

    walk(src, ())
    return found


def random_lasso(graph: GBGraph, edge_w: np.ndarray, hold_w: np.ndarray, omega: float,
                 rng: np.random.Generator, start: int = 0) -> Plan | None:
    """A random accepting lasso of finite weight (ablation of App. F.3), or None.

    Uniform over the accepting nodes that close a finite lasso, then over the
    simple prefixes to the node, then over its simple cycles (the empty
    cycle counts as one when the node's hold is finite).
    """
    adj = _adjacency(graph)
    finite = np.isfinite(edge_w).tolist()
    comp = _components(adj, finite)
    dist0 = _dijkstra(adj, edge_w.tolist(), start, np.ones(graph.n_nodes, bool))[0]
    cand = [a for a in np.flatnonzero(graph.accepting).tolist() if dist0[a] < np.inf
            and (hold_w[a] < np.inf or (comp == comp[a]).sum() > 1)]
    if not cand:
        return None
    a = cand[int(rng.integers(len(cand)))]
    prefixes = [()] if a == start else _simple_paths(adj, finite, start, a)
    cycles = ([()] if hold_w[a] < np.inf else []) + _simple_paths(adj, finite, a, a)
    prefix = prefixes[int(rng.integers(len(prefixes)))]
    cycle = cycles[int(rng.integers(len(cycles)))]
    cost = edge_w[list(prefix)].sum() + omega * (
        edge_w[list(cycle)].sum() if cycle else hold_w[a])
    return _lasso_plan(graph, a, prefix, cycle, cost, start)


def _first_letter_nodes(graph: GBGraph) -> list[int]:
    """Current-state nodes of the states one letter after the initial state."""
    b = graph.automaton
    after = {e.dst for e in b.out_edges(b.init)}
    return [int(graph.state_node[q]) for q in sorted(after) if graph.state_node[q] >= 0]


@lru_cache(maxsize=128)
def _prepare(spec: Spec, props: tuple[str, ...] | None, exclusive: bool,
             every_state: bool = False, can_stay: bool = True) -> GBGraph:
    """Parse, check, translate and convert once per (spec, props, exclusive, every_state,
    can_stay).

    With ``every_state`` the task is executable when a lasso starts at the initial
    node or at the state after some first letter (an agent that reads the initial
    state's label first, then plans from where the automaton is).
    """
    b = planning_automaton(spec, props)
    text = describe(spec)
    if is_empty(b):
        raise UnsatisfiableError(f"{text} is unsatisfiable: no behaviour satisfies it")
    graph = build_graph(b, exclusive=exclusive, every_state=every_state, can_stay=can_stay)
    starts = [0] + (_first_letter_nodes(graph) if every_state else [])
    if best_lasso(graph, *weights(graph), start=starts) is None:
        single = Buchi(b.props, b.n_states, b.init, b.accepting,
                       tuple(e for e in b.edges if e.pos.bit_count() <= 1))
        if exclusive and is_empty(single):
            why = "needs two propositions to hold at once, which exclusive=True rules out"
        else:
            why = ("needs a transition in exactly one step (a state without self-loop whose "
                   "target region is not already reached)")
        raise NoExecutablePlanError(f"no executable plan for {text}: every accepting "
                                    f"run {why}")
    return graph


def place_lasso(graph: GBGraph, places: Places, omega: float = 5.0,
                start: int | Sequence[int] = 0, avoid_margin: float | None = None,
                avoid_strict: int = 0, letter: int | None = None):
    """The least-cost accepting lasso with a place-aware prefix, or None.

    The prefix to each accepting node is the cheapest over the places it can be
    reached at (:func:`place_distances`); its cycle, the cost to go and the avoid
    sets are those of :func:`best_lasso` under the pairwise
    values. Ties go to fewer steps, then to the lowest (node, where). ``letter``: the
    current state's letter, where known (:func:`~planner.planning.graph.known_letter`).
    """
    edge_w, hold_w = known_letter(graph, *weights(graph, places.pairs), letter)
    cycles = _cycles(graph, edge_w, hold_w)
    best, pred = place_distances(graph, places, start, letter)
    found = None
    for pair, (cost, steps) in best.items():
        if pair[0] not in cycles:
            continue
        cyc_key, cyc = cycles[pair[0]]
        key = (cost + omega * cyc_key[0], steps + cyc_key[1], pair)
        if found is None or key < found[0]:
            found = (key, cyc)
    if found is None:
        return None
    (cost, _, pair), cycle = found
    prefix = place_path(pred, pair)
    origin = int(graph.edge_src[prefix[0]]) if prefix else pair[0]
    togo = None if avoid_margin is None else cost_to_go(graph, edge_w, hold_w, omega)
    return _lasso_plan(graph, pair[0], prefix, cycle, cost, origin, togo, avoid_margin,
                       avoid_strict)


class Planner:
    """Plans for one task: translate and build G_B once, then plan per episode.

    Args:
        formula: LTL formula (Spot syntax), a parsed formula, or a Büchi
            automaton (e.g. :func:`planner.from_hoa` of a file).
        props: proposition order of the plan masks; default the formula's
            propositions, sorted (the automaton's own order for an automaton).
            Must contain every proposition of the formula or automaton.
        exclusive: at most one proposition holds at a time (zones, rooms).
        omega: weight ω of the cycle in the lasso cost ``w(p) + ω·w(q)``.
        every_state: build G_B with a current-state node for every automaton state
            (:func:`~planner.planning.graph.build_graph`), so that :meth:`start_nodes`
            can plan from wherever the automaton really is; the task is then refused
            only if no first letter leaves it executable.
        can_stay: the agent can remain inside a proposition's region (False: holds
            that keep one are a last resort, :mod:`planner.planning.graph`).

    Raises:
        LTLSyntaxError: the formula does not parse.
        UnknownPropositionError, UnsatisfiableError, NoExecutablePlanError:
            see :class:`PlanningError`.
    """

    def __init__(self, formula: Spec, props: Sequence[str] | None = None, *,
                 exclusive: bool = False, omega: float = 5.0, every_state: bool = False,
                 can_stay: bool = True) -> None:
        self.graph = _prepare(formula, None if props is None else tuple(props), exclusive,
                              every_state, can_stay)
        self.props = self.graph.props
        self.omega = float(omega)
        self.every_state = bool(every_state)

    def start_nodes(self, states: Sequence[int], letter: int) -> list[int]:
        """The nodes to plan from when the automaton is in ``states`` (its states after
        the letters seen so far) and the current letter is ``letter`` (int mask): the
        current-state node of each state, and every node of those states whose label
        holds on ``letter`` (the agent stands in it). Needs ``every_state=True``."""
        if not self.every_state:
            raise ValueError("start_nodes needs a Planner built with every_state=True")
        g = self.graph
        ok = np.zeros(g.automaton.n_states, bool)
        ok[list(states)] = True
        cube = ((letter & g.node_pos) == g.node_pos) & ((letter & g.node_neg) == 0)
        labelled = np.flatnonzero(ok[g.node_state] & g.node_labelled & cube)
        current = [int(g.state_node[q]) for q in states if g.state_node[q] >= 0]
        return sorted(set(current) | set(labelled.tolist()))

    def weights(self, values: Values | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Edge and hold weights ``([E], [N])``, see :func:`planner.planning.graph.weights`."""
        return weights(self.graph, values)

    def plan(self, values: Values | None = None, *, random_path: bool = False,
             rng: np.random.Generator | int | None = None, start: int | Sequence[int] = 0,
             avoid_margin: float | None = None, avoid_strict: int = 0,
             letter: int | None = None) -> Plan:
        """The least-cost accepting lasso (or a random one) under ``values``.

        Args:
            values: ``values(g_from, g_to) -> [Q]`` goal values at the current
                state, called at most once; None for uniform weights; a
                :class:`~planner.planning.places.Places` plans the prefix with legs
                from where the previous one ended (:func:`place_lasso`).
            random_path: pick a random finite-weight lasso instead (App. F.3).
            rng: generator or seed for ``random_path``.
            start: G_B node to plan from (``PlanStep.node`` of the last step
                done, to replan the rest of a task); 0 is the initial node. Several
                nodes (:meth:`start_nodes`): the cheapest lasso from any of them
                (a random path starts at the first).
            avoid_margin: avoid letters whose new obligations cost more than this
                (see :func:`best_lasso`); None: only letters that end every run.
            avoid_strict: see :func:`best_lasso`.
            letter: the current state's letter (mask of the propositions true now),
                where known, e.g. when replanning from :meth:`start_nodes`: moves out
                of the current state into a region it is already in weigh 0
                (:func:`~planner.planning.graph.known_letter`).

        Raises:
            NoExecutablePlanError: no finite lasso starts at ``start``.
        """
        starts = [start] if isinstance(start, int | np.integer) else [int(u) for u in start]
        if not starts or not all(0 <= u < self.graph.n_nodes for u in starts):
            raise ValueError(f"start must be a node of G_B (0..{self.graph.n_nodes - 1})")
        edge_w, hold_w = known_letter(self.graph, *self.weights(values), letter)
        if random_path:
            found = random_lasso(self.graph, edge_w, hold_w, self.omega,
                                 np.random.default_rng(rng), starts[0])
        elif isinstance(values, Places):
            found = place_lasso(self.graph, values, self.omega, starts, avoid_margin,
                                avoid_strict, letter)
        else:
            found = best_lasso(self.graph, edge_w, hold_w, self.omega, starts, avoid_margin,
                               avoid_strict)
        if found is None:  # finiteness does not depend on the values: only for start > 0
            raise NoExecutablePlanError(f"no executable plan from node {start}")
        return found


def plan(formula: Spec, props: Sequence[str] | None = None,
         values: Values | None = None, *, exclusive: bool = False, omega: float = 5.0,
         random_path: bool = False, rng: np.random.Generator | int | None = None) -> Plan:
    """Plan an accepting lasso for ``formula``; see :class:`Planner` (translation is cached)."""
    return Planner(formula, props, exclusive=exclusive, omega=omega).plan(
        values, random_path=random_path, rng=rng)
