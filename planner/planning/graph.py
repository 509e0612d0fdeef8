"""The graph G_B of a Büchi automaton (Sec. 3.1, Fig. 4, App. G.3) and its weights (Eq. 6).

A node of G_B is a pair (automaton state, label). The label L(q) is the cube
(conjunction of literals) of the non-self transition that entered the node: a
state entered by transitions with different guards is duplicated, one node per
distinct guard. Transitions whose guard has no positive literal (``∧ ¬g_k``,
including ``true``) are *jumps*: the target node inherits the source's label,
so a node is identified by (state, inherited label). The initial node and the
nodes reached from it by jumps only carry the label "the current state"
(``labelled == False``).

While travelling out of a node the agent keeps the self-loop guard ψ' of the
node's automaton state: its negative literals form the *avoid* mask and its
positive literals the *stay* mask (App. G.3). When the state has several
self-loop cubes, the one used is the least restrictive cube (fewest literals,
then the smallest ``(pos, neg)`` masks, so avoiding is preferred to staying)
among those *compatible* with the node's label (their conjunction with the
label is satisfiable, and under ``exclusive`` needs at most one positive
literal). Under ``exclusive``, compatible loops that allow the empty letter
are merged exactly instead (``!j & !r | !j & !w`` becomes avoid ``j``). A
state whose self-loops are all incompatible is treated as having none.

Edge kinds (Fig. 4): ``'d'`` reach the target region while keeping a
non-trivial self-loop constraint; ``'e'`` the self-loop is ``true``; ``'f'``
no usable self-loop: the transition must happen on the next letter.

Weights of a move from label L to a target cube ψ (:func:`weights`):

* 0 when L ⇒ ψ (the agent is already in the region; this covers the jumps of
  Fig. 4(f), e.g. ``y ∧ ¬r ⇒ ¬r``);
* ∞ for kind ``'f'`` otherwise (a goal region cannot be reached in one step),
  except a pure-avoidance target from an unlabelled node: that step reads the
  current state's own letter, which most likely avoids g_k, and is weighed
  by the avoidance rule below (so ``G(a -> (b U c))``, whose initial state
  may have no self-loop, stays plannable);
* otherwise Eq. 6: max over g_i of L and the positive literals g_j of ψ not
  already in L of −log 𝒱(g_i, g_j);
* a target with no positive literal left to reach (pure avoidance, e.g. from
  ``F !a``): max over its negative literals g_k not implied by L of
  −log(1 − 𝒱(g_i, g_k)) (the chance of *not* being in g_k).

g_i = −1 stands for "the current state" (unlabelled nodes). 𝒱 is clipped to
[1e-6, 1]. An accepting node can also close its lasso by staying in its own
self-loop forever (the *hold*, an empty cycle); the hold weighs the move from
its label to the self-loop cube by the same rule.

A *stay exit* is a move whose self-loop keeps a proposition p (the stay mask)
while its target needs another one, g: the agent may not leave p before it is
in g. Under ``exclusive`` the regions of p and g are disjoint, so the move
succeeds only by a single step from p straight into g (neighbouring cells, or
touching regions), which goal reaching does not aim for: ``F(k | f) U g``
planned "reach f, then g keeping f", and the agent left f, replanned and came
back until the timeout (26 % of LetterWorld episodes), where "reach g, then
k or f" always works. Such a move weighs `STAY_EXIT_COST` on top of Eq. 6: it
is planned only where no other plan is left (``F(a & (a U b))``). Where the
agent cannot remain inside a region (``can_stay=False``: on LetterWorld every
action moves to another cell), a hold that keeps a proposition forever (``FG a``,
the ``G g`` branch of ``g W l``) weighs `STAY_EXIT_COST` more for the same
reason: it succeeds only between two neighbouring cells of one letter.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.automata.buchi import Buchi, Edge, strongly_connected_components, trim
from planner.automata.cube import conj, implies

Values = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``values(g_from, g_to) -> V``: int arrays ``[Q]`` of proposition indices
(``g_from = -1`` is the current state) to goal values ``[Q]`` in [0, 1]."""

V_MIN = 1e-6

STAY_EXIT_COST = -10.0 * float(np.log(V_MIN))
"""Weight added to a stay exit (module docstring): ten legs at the smallest value, so
any plan without one is preferred."""


def _bit_indices(mask: int) -> list[int]:
    """Indices of the set bits of ``mask``, ascending."""
    return [i for i in range(mask.bit_length()) if mask >> i & 1]


@dataclass(frozen=True)
class Label:
    """A node label: the cube ``pos ∧ ¬neg``, or the current state (``labelled=False``)."""

    labelled: bool
    pos: int = 0
    neg: int = 0

    def false_props(self, full: int, exclusive: bool) -> int:
        """Mask of the propositions the label forces false (all others when exclusive)."""
        if exclusive and self.pos:
            return full & ~self.pos
        return self.neg

    def implies(self, pos: int, neg: int, full: int, exclusive: bool) -> bool:
        """True if every state in the label's region satisfies the cube ``pos ∧ ¬neg``."""
        if not self.labelled:
            return pos == 0 and neg == 0
        return implies((self.pos, self.false_props(full, exclusive)), (pos, neg))

    def compatible(self, pos: int, neg: int, exclusive: bool) -> bool:
        """True if the label and the cube ``pos ∧ ¬neg`` can hold at once."""
        if exclusive and (self.pos | pos).bit_count() > 1:
            return False
        return conj((self.pos, self.neg), (pos, neg)) is not None


@dataclass(frozen=True, eq=False)
class GBGraph:
    """The graph G_B with the data needed to weigh it (read-only NumPy arrays).

    Node 0 is the initial node. Edges are sorted by source: the out-edges of
    node ``n`` are ``out_ptr[n]:out_ptr[n + 1]``. Masks are over ``props``.

    Attributes:
        props: proposition names; bit ``i`` of a mask is ``props[i]``.
        exclusive: built for environments where at most one proposition holds.
        node_state: int32 ``[N]`` automaton state of each node.
        node_labelled: bool ``[N]``; False where the label is the current state.
        node_pos, node_neg: int64 ``[N]`` label cube.
        loop_pos, loop_neg: int64 ``[N]`` chosen self-loop cube (stay / avoid masks).
        node_fatal: int64 ``[N]`` propositions whose letter alone (``{p}``) enables no
            transition at all from the node's state: entering ``p`` there ends every
            run. The avoid mask a plan hands to the agent is ``loop_neg & node_fatal``;
            a proposition that merely moves the automaton elsewhere (``b`` in
            ``F a & F b`` while heading for ``a``) is not avoided.
        has_loop: bool ``[N]`` whether the node has a usable self-loop.
        accepting: bool ``[N]`` copies of accepting states.
        edge_src, edge_dst: int32 ``[E]``.
        edge_pos, edge_neg: int64 ``[E]`` target region ψ.
        edge_kind: ``[E]`` str, ``'d'``, ``'e'`` or ``'f'`` (Fig. 4).
        edge_jump: bool ``[E]`` guard without positive literal (label inherited).
        edge_stay_exit: bool ``[E]`` stay exits (module docstring; ``exclusive`` only).
        hold_in_place: bool ``[N]`` holds that keep a proposition forever, built with
            ``can_stay=False`` (module docstring).
        out_ptr: int32 ``[N + 1]`` CSR offsets of the out-edges.
        query_from, query_to: int32 ``[Q]`` distinct goal-value queries.
        base_weight: float64 ``[E + N]`` weight of the edges then of the holds
            (empty cycles) of the nodes, before the value terms: 0 or ∞.
        term_row, term_query: int32 ``[K]`` a term ``−log V`` (or ``−log(1−V)``
            where ``term_avoid``) of row ``term_row`` from query ``term_query``;
            a row's weight is the max of its base and its terms.
        term_avoid: bool ``[K]``.
        automaton: the trimmed automaton the nodes' states index (``node_state``).
        state_node: int32 ``[S]`` the current-state node ``(q, Label(False))`` of each
            state ``q`` of ``automaton``, where the graph was built with
            ``every_state=True`` (-1 where dropped, or not built); node 0 is always
            the initial state's.
    """

    props: tuple[str, ...]
    exclusive: bool
    node_state: np.ndarray
    node_labelled: np.ndarray
    node_pos: np.ndarray
    node_neg: np.ndarray
    loop_pos: np.ndarray
    loop_neg: np.ndarray
    node_fatal: np.ndarray
    has_loop: np.ndarray
    accepting: np.ndarray
    edge_src: np.ndarray
    edge_dst: np.ndarray
    edge_pos: np.ndarray
    edge_neg: np.ndarray
    edge_kind: np.ndarray
    edge_jump: np.ndarray
    edge_stay_exit: np.ndarray
    hold_in_place: np.ndarray
    out_ptr: np.ndarray
    query_from: np.ndarray
    query_to: np.ndarray
    base_weight: np.ndarray
    term_row: np.ndarray
    term_query: np.ndarray
    term_avoid: np.ndarray
    automaton: Buchi | None = None
    state_node: np.ndarray | None = None

    @property
    def n_nodes(self) -> int:
        """Number of nodes N."""
        return int(self.node_state.shape[0])

    @property
    def n_edges(self) -> int:
        """Number of edges E."""
        return int(self.edge_src.shape[0])

    def label(self, node: int) -> Label:
        """The label of ``node``."""
        return Label(
            bool(self.node_labelled[node]), int(self.node_pos[node]), int(self.node_neg[node])
        )


def _choose_loop(loops: list[Edge], label: Label, exclusive: bool, full: int) -> Edge | None:
    """The self-loop constraint of a node (None if no self-loop is compatible with its label).

    Under ``exclusive`` the letters are the empty one and single propositions, so
    loops that allow the empty letter merge exactly into one cube: avoid the
    propositions that no loop allows alone. Otherwise the least restrictive
    compatible loop is kept.
    """
    usable = [e for e in loops if label.compatible(e.pos, e.neg, exclusive)]
    if not usable:
        return None
    if exclusive and any(e.pos == 0 for e in usable):
        allowed = 0
        for e in usable:
            allowed |= (e.pos or full) & ~e.neg  # the single letters {p} the loop allows
        return Edge(usable[0].src, usable[0].src, 0, full & ~allowed)
    return min(usable, key=lambda e: ((e.pos.bit_count() + e.neg.bit_count()), e.pos, e.neg))


def _stay_exit(loop: Edge | None, move: Edge) -> bool:
    """Whether ``move`` out of a node with self-loop ``loop`` must keep a proposition
    while reaching another one (a stay exit, module docstring)."""
    return loop is not None and loop.pos != 0 and move.pos & ~loop.pos != 0


def _fatal(b: Buchi, state: int) -> int:
    """Mask of the propositions p such that no edge of ``state`` is enabled on ``{p}``."""
    out = [e for e in b.edges if e.src == state]
    return sum(1 << p for p in range(len(b.props))
               if not any(e.enabled(1 << p) for e in out))


class _Builder:
    """Accumulates the nodes and edges of G_B, exploring from the initial node."""

    def __init__(self, b: Buchi, exclusive: bool) -> None:
        self.b = b
        self.exclusive = exclusive
        self.full = (1 << len(b.props)) - 1
        self.loops: dict[int, list[Edge]] = {}
        self.moves: dict[int, list[Edge]] = {}
        for e in b.edges:
            if e.pos & e.neg or (exclusive and e.pos.bit_count() > 1):
                continue  # unsatisfiable guard, or two propositions at once
            (self.loops if e.src == e.dst else self.moves).setdefault(e.src, []).append(e)
        self.nodes: list[tuple[int, Label]] = []
        self.index: dict[tuple[int, Label], int] = {}
        self.node_loop: list[Edge | None] = []
        self.edges: list[tuple[int, int, Edge, str]] = []
        self._explored = 0

    def node(self, state: int, label: Label) -> int:
        key = (state, label)
        if key not in self.index:
            self.index[key] = len(self.nodes)
            self.nodes.append(key)
            self.node_loop.append(
                _choose_loop(self.loops.get(state, []), label, self.exclusive, self.full))
        return self.index[key]

    def explore(self, roots: list[int] | None = None) -> None:
        """Breadth-first construction from the initial node, or from the current-state
        nodes ``(q, Label(False))`` of the states ``roots`` (deterministic order); nodes
        already explored keep their ids."""
        for q in [self.b.init] if roots is None else roots:
            self.node(q, Label(False))
        i = self._explored
        while i < len(self.nodes):
            state, label = self.nodes[i]
            loop = self.node_loop[i]
            kind = "f" if loop is None else ("e" if loop.pos == loop.neg == 0 else "d")
            for e in self.moves.get(state, []):
                dst_label = label if e.pos == 0 else Label(True, e.pos, e.neg)
                self.edges.append((i, self.node(e.dst, dst_label), e, kind))
            i += 1
        self._explored = i


def _useful(n: int, edges: list[tuple[int, int, Edge, str]], closes: np.ndarray) -> np.ndarray:
    """Nodes from which a node that can close a lasso (``closes``) is reachable."""
    preds: list[list[int]] = [[] for _ in range(n)]
    for s, d, _, _ in edges:
        preds[d].append(s)
    keep = closes.copy()
    stack = list(np.flatnonzero(closes))
    while stack:
        for p in preds[stack.pop()]:
            if not keep[p]:
                keep[p] = True
                stack.append(p)
    return keep


def _on_cycle(n: int, edges: list[tuple[int, int, Edge, str]]) -> np.ndarray:
    """Nodes lying on a cycle of the graph (bool ``[n]``; G_B has no self edges)."""
    succ: list[list[int]] = [[] for _ in range(n)]
    for s, d, _, _ in edges:
        succ[s].append(d)
    comp = np.array(strongly_connected_components(n, succ), dtype=np.int64)
    return np.bincount(comp, minlength=n)[comp] > 1


class _Terms:
    """Weight rows (edges, then holds) as a base weight plus value-query terms."""

    def __init__(self, full: int, exclusive: bool) -> None:
        self.full, self.exclusive = full, exclusive
        self.base: list[float] = []
        self.queries: dict[tuple[int, int], int] = {}
        self.rows: list[tuple[int, int, bool]] = []

    def add(self, label: Label, pos: int, neg: int, one_step: bool) -> None:
        """Add the row of a move from ``label`` into the cube ``pos ∧ ¬neg``."""
        row = len(self.base)
        if label.implies(pos, neg, self.full, self.exclusive):
            self.base.append(0.0)
            return
        if one_step and (label.labelled or pos):
            self.base.append(np.inf)
            return
        self.base.append(0.0)
        froms = _bit_indices(label.pos) if label.labelled and label.pos else [-1]
        reach = _bit_indices(pos & ~label.pos)
        avoid = [] if reach else _bit_indices(neg & ~label.false_props(self.full, self.exclusive))
        for g_to, is_avoid in [(g, False) for g in reach] + [(g, True) for g in avoid]:
            for g_from in froms:
                q = self.queries.setdefault((g_from, g_to), len(self.queries))
                self.rows.append((row, q, is_avoid))

    def impossible(self) -> None:
        """Add a row of weight ∞."""
        self.base.append(np.inf)


def _frozen(values, dtype) -> np.ndarray:
    a = np.array(values, dtype=dtype)
    a.setflags(write=False)
    return a


def build_graph(b: Buchi, *, exclusive: bool = False, every_state: bool = False,
                can_stay: bool = True) -> GBGraph:
    """Convert a Büchi automaton into G_B (Sec. 3.1).

    The automaton is trimmed first, so dead states never appear. Nodes that
    cannot reach an accepting node on a cycle or with a self-loop are dropped.

    Args:
        b: the automaton.
        exclusive: at most one proposition holds at a time (zones, rooms):
            guards needing two positive literals are dropped.
        every_state: also build a current-state node ``(q, Label(False))`` for every
            state ``q`` and what it reaches (``state_node``), explored after the
            initial node's part, whose node ids and plans are unchanged: an agent
            that tracks the automaton plans from the state it is really in.
        can_stay: the agent can remain inside a proposition's region; False prices
            holds that keep one as a last resort (module docstring).

    Returns:
        The graph, node 0 initial.
    """
    bld = _Builder(trim(b), exclusive)
    bld.explore()
    if every_state:
        bld.explore(list(range(bld.b.n_states)))
    n = len(bld.nodes)
    accepting = np.array([s in bld.b.accepting for s, _ in bld.nodes], dtype=bool)
    has_loop = np.array([lp is not None for lp in bld.node_loop], dtype=bool)
    keep = _useful(n, bld.edges, accepting & (has_loop | _on_cycle(n, bld.edges)))
    new_id = np.cumsum(keep) - 1
    nodes = [i for i in range(n) if keep[i]]
    edges = [(int(new_id[s]), int(new_id[d]), e, k) for s, d, e, k in bld.edges
             if keep[s] and keep[d]]
    if not keep[0]:  # empty under `exclusive`: keep the bare initial node
        nodes, edges = [0], []
    kept = {i: k for k, i in enumerate(nodes)}
    state_node = [kept.get(bld.index.get((q, Label(False)), -1), -1) if every_state else -1
                  for q in range(bld.b.n_states)]
    state_node[bld.b.init] = 0

    terms = _Terms(bld.full, exclusive)
    for s, _, e, kind in edges:
        terms.add(bld.nodes[nodes[s]][1], e.pos, e.neg, one_step=kind == "f")
    for i in nodes:
        loop = bld.node_loop[i]
        if accepting[i] and loop is not None:
            terms.add(bld.nodes[i][1], loop.pos, loop.neg, one_step=False)
        else:
            terms.impossible()

    labels = [bld.nodes[i][1] for i in nodes]
    loops = [bld.node_loop[i] for i in nodes]
    query = sorted(terms.queries, key=terms.queries.get)
    src = [s for s, _, _, _ in edges]
    return GBGraph(
        props=bld.b.props,
        exclusive=exclusive,
        node_state=_frozen([bld.nodes[i][0] for i in nodes], np.int32),
        node_labelled=_frozen([lb.labelled for lb in labels], bool),
        node_pos=_frozen([lb.pos for lb in labels], np.int64),
        node_neg=_frozen([lb.neg for lb in labels], np.int64),
        loop_pos=_frozen([lp.pos if lp else 0 for lp in loops], np.int64),
        loop_neg=_frozen([lp.neg if lp else 0 for lp in loops], np.int64),
        node_fatal=_frozen([_fatal(bld.b, bld.nodes[i][0]) for i in nodes], np.int64),
        has_loop=_frozen([lp is not None for lp in loops], bool),
        accepting=_frozen(accepting[nodes], bool),
        edge_src=_frozen(src, np.int32),
        edge_dst=_frozen([d for _, d, _, _ in edges], np.int32),
        edge_pos=_frozen([e.pos for _, _, e, _ in edges], np.int64),
        edge_neg=_frozen([e.neg for _, _, e, _ in edges], np.int64),
        edge_kind=_frozen([k for _, _, _, k in edges], "<U1"),
        edge_jump=_frozen([e.pos == 0 for _, _, e, _ in edges], bool),
        edge_stay_exit=_frozen([exclusive and _stay_exit(bld.node_loop[nodes[s]], e)
                                for s, _, e, _ in edges], bool),
        hold_in_place=_frozen([not can_stay and bool(accepting[i]) and lp is not None
                               and lp.pos != 0 for i, lp in zip(nodes, loops, strict=True)],
                              bool),
        out_ptr=_frozen(np.searchsorted(src, np.arange(len(nodes) + 1)), np.int32),
        query_from=_frozen([q[0] for q in query], np.int32),
        query_to=_frozen([q[1] for q in query], np.int32),
        base_weight=_frozen(terms.base, np.float64),
        term_row=_frozen([r for r, _, _ in terms.rows], np.int32),
        term_query=_frozen([q for _, q, _ in terms.rows], np.int32),
        term_avoid=_frozen([a for _, _, a in terms.rows], bool),
        automaton=bld.b,
        state_node=_frozen(state_node, np.int32),
    )


def query_values(values: Values, g_from: np.ndarray, g_to: np.ndarray) -> np.ndarray:
    """float64 ``[Q]``: ``values(g_from, g_to)``, checked.

    Raises:
        ValueError: ``values`` returned the wrong shape or a non-finite value.
    """
    v = np.asarray(values(g_from, g_to), np.float64)
    if v.shape != g_from.shape or not np.all(np.isfinite(v)):
        raise ValueError(f"values must return {g_from.shape[0]} finite goal values, "
                         f"got shape {v.shape}")
    return v


def weights(graph: GBGraph, values: Values | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Weights of the edges and of the holds of G_B (Eq. 6 and the rules above).

    Args:
        graph: the graph.
        values: ``values(g_from, g_to)`` evaluated at the current state, called
            at most once with all queries (int32 arrays ``[Q]``; ``-1`` = the
            current state), returning goal values ``[Q]``. None: uniform
            weights, every move that is not already satisfied weighs 1.

    Returns:
        ``(edge_w, hold_w)``: float64 ``[E]`` and ``[N]``, in [0, ∞];
        ``hold_w[n]`` is the cost of staying forever in node ``n`` (∞ unless
        ``n`` is accepting with a self-loop). Stay exits and holds in place weigh
        `STAY_EXIT_COST` more.

    Raises:
        ValueError: ``values`` returned the wrong shape or a non-finite value.
    """
    w = np.array(graph.base_weight, dtype=np.float64)
    if graph.term_row.size:
        if values is None:
            term_w = np.ones(graph.term_row.shape, dtype=np.float64)
        else:
            v = query_values(values, graph.query_from.copy(), graph.query_to.copy())
            v = v[graph.term_query]
            p = np.where(graph.term_avoid, 1.0 - np.clip(v, 0.0, 1.0), v)
            term_w = -np.log(np.clip(p, V_MIN, 1.0))
        np.maximum.at(w, graph.term_row, term_w)
    edge_w = w[: graph.n_edges] + np.where(graph.edge_stay_exit, STAY_EXIT_COST, 0.0)
    hold_w = w[graph.n_edges :] + np.where(graph.hold_in_place, STAY_EXIT_COST, 0.0)
    return edge_w, hold_w


def known_letter(graph: GBGraph, edge_w: np.ndarray, hold_w: np.ndarray,
                 letter: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Weights ``([E], [N])`` with the current state's letter known (replanning).

    An unlabelled node (the current state) weighs a move by 𝒱 from "the current
    state" because its letter is not part of G_B; where the executing agent knows
    it (``letter``: mask of the propositions true now), a move out of such a node
    into a region the letter is already in weighs 0, as from a labelled node
    (L ⇒ ψ): e.g. the hold of an accepting state whose self-loop keeps ``!j``,
    reached while standing outside ``j``, costs nothing, not −log(1 − 𝒱(j)).
    ``letter=None`` leaves the weights as they are.
    """
    if letter is None:
        return edge_w, hold_w
    letter = int(letter)

    def inside(pos: np.ndarray, neg: np.ndarray) -> np.ndarray:
        return ((pos & ~letter) == 0) & ((neg & letter) == 0)

    current = ~np.asarray(graph.node_labelled, bool)
    edges = current[graph.edge_src] & inside(graph.edge_pos, graph.edge_neg)
    holds = current & inside(graph.loop_pos, graph.loop_neg) & np.isfinite(hold_w)
    return np.where(edges, 0.0, edge_w), np.where(holds, 0.0, hold_w)

