"""Which words of a batch an automaton accepts (NumPy, vectorised over words).

* :class:`Acceptor` (:func:`buchi_accepts`, :func:`tgba_accepts`): for a lasso
  ``u · v^ω``, the state set after ``u``; the word is accepted iff from one
  of those states the product of the automaton with the cycle reaches a
  strongly connected component with an edge of every acceptance set inside
  (see the class). It never degeneralises, so it also checks
  :mod:`planner.automata.degen`.
* :func:`vwaa_accepts`: the very weak alternating automaton evaluated like a
  formula: each state's truth at each position is a least (eventualities) or
  greatest fixpoint of its transitions, states below it evaluated first (a
  Büchi state ``G F b`` by the nested fixpoint of ``GF b``).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from planner.automata.buchi import Buchi
from planner.automata.tgba import TGBA
from planner.automata.vwaa import VWAA
from planner.verify.words import LassoBatch

#: Most product-graph nodes (cycles × cycle length × states) built at once.
CHUNK_NODES = 1 << 19


class Acceptor:
    """``acceptor(batch) -> bool [W]``: which words of a batch a (generalised)
    Büchi automaton accepts, acceptance marks on edges.

    Per word ``u · v^ω``: the states after ``u`` (once per prefix), and the
    states at a loop start from which ``v^ω`` is accepted (once per cycle, and
    kept per cycle array, which :func:`~planner.verify.words.lasso_words`
    shares between shapes). The latter come from the product of the automaton
    with the cycle, nodes ``(position, state)``, built for many cycles at once
    as one sparse graph: a node is good iff it reaches a strongly connected
    component that has, for every acceptance set, an edge of that set inside
    it (for no set: any edge inside it).

    Build it with :meth:`of_buchi` or :meth:`of_tgba`.
    """

    def __init__(self, n_props: int, n_states: int, init: int,
                 edges: list[tuple[int, int, int, int, int]], n_sets: int) -> None:
        self.n_states, self.init, self.n_sets = n_states, init, n_sets
        letters = np.arange(1 << n_props)
        # Per letter: the enabled edges as arrays (src, dst, marks).
        self.by_letter = []
        for a in letters.tolist():
            on = [(s, d, m) for s, d, pos, neg, m in edges if a & pos == pos and not a & neg]
            arr = np.array(on, np.int64).reshape(-1, 3)
            self.by_letter.append((arr[:, 0], arr[:, 1], arr[:, 2]))
        self._good: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    @classmethod
    def of_buchi(cls, b: Buchi) -> Acceptor:
        """A state-based Büchi automaton: one set, the edges leaving accepting states."""
        edges = [(e.src, e.dst, e.pos, e.neg, int(e.src in b.accepting)) for e in b.edges]
        return cls(len(b.props), b.n_states, b.init, edges, 1)

    @classmethod
    def of_tgba(cls, g: TGBA) -> Acceptor:
        """A transition-based generalised Büchi automaton."""
        edges = [(s, d, pos, neg, marks) for s, d, (pos, neg), marks in g.edges]
        return cls(len(g.props), g.n_states, g.init, edges, g.n_acc)

    def __call__(self, batch: LassoBatch) -> np.ndarray:
        after = self._after(batch.prefixes)  # [P, K]
        good = self._good_states(batch.cycles)  # [C, K]
        return (after[batch.prefix_index] & good[batch.cycle_index]).any(axis=1)

    def _after(self, prefixes: np.ndarray) -> np.ndarray:
        """bool ``[P, K]``: the states reached from the initial state by each prefix."""
        states = np.zeros((prefixes.shape[0], self.n_states), bool)
        states[:, self.init] = True
        for t in range(prefixes.shape[1]):
            new = np.zeros_like(states)
            for a in np.unique(prefixes[:, t]).tolist():
                rows = np.flatnonzero(prefixes[:, t] == a)
                src, dst, _ = self.by_letter[a]
                hit = states[rows][:, src]  # [R, E]: the edge's source is current
                r, e = np.nonzero(hit)
                new[rows[r], dst[e]] = True
            states = new
        return states

    def _good_states(self, cycles: np.ndarray) -> np.ndarray:
        """bool ``[C, K]``: the states at a loop start from which each ``cycle^ω`` is accepted."""
        key = id(cycles)
        if key not in self._good or self._good[key][0] is not cycles:
            step = max(1, CHUNK_NODES // max(1, cycles.shape[1] * self.n_states))
            parts = [self._good_chunk(cycles[i : i + step])
                     for i in range(0, cycles.shape[0], step)]
            self._good[key] = (cycles, np.concatenate(parts))
        return self._good[key][1]

    def _good_chunk(self, cycles: np.ndarray) -> np.ndarray:
        c, j, k = cycles.shape[0], cycles.shape[1], self.n_states
        n = c * j * k  # node (cycle, position, state) is (cycle * j + position) * k + state
        srcs, dsts, marks = [], [], []
        slots = np.arange(c * j)  # (cycle, position) pairs, as cycle * j + position
        letter_of = cycles.reshape(-1)
        nxt = (slots // j) * j + (slots % j + 1) % j
        for a in np.unique(letter_of).tolist():
            src, dst, mark = self.by_letter[a]
            if not src.size:
                continue
            here = slots[letter_of == a]
            srcs.append((here[:, None] * k + src[None, :]).reshape(-1))
            dsts.append((nxt[here][:, None] * k + dst[None, :]).reshape(-1))
            marks.append(np.broadcast_to(mark, (here.size, mark.size)).reshape(-1))
        good = np.zeros(n, bool)
        if srcs:
            src, dst, mark = np.concatenate(srcs), np.concatenate(dsts), np.concatenate(marks)
            graph = csr_matrix((np.ones(src.size, np.int8), (src, dst)), shape=(n, n))
            n_comp, label = connected_components(graph, directed=True, connection="strong")
            inside = label[src] == label[dst]
            accepting = np.zeros(n_comp, bool)
            accepting[label[src[inside]]] = True  # a component with an edge inside
            for i in range(self.n_sets):
                has = np.zeros(n_comp, bool)
                has[label[src[inside & (mark >> i & 1 == 1)]]] = True
                accepting &= has
            good = _reaching(dst, src, n, accepting[label])
        return good.reshape(c, j, k)[:, 0, :]


def _reaching(src: np.ndarray, dst: np.ndarray, n: int, targets: np.ndarray) -> np.ndarray:
    """bool ``[n]``: the nodes from which a target can be reached, given the edges
    reversed (``src -> dst`` here is ``dst -> src`` in the graph)."""
    if not targets.any():
        return targets
    hub = n  # a node with an edge to every target
    starts = np.flatnonzero(targets)
    rows = np.concatenate([src, np.full(starts.size, hub)])
    cols = np.concatenate([dst, starts])
    graph = csr_matrix((np.ones(rows.size, np.int8), (rows, cols)), shape=(n + 1, n + 1))
    reached = np.zeros(n + 1, bool)
    reached[breadth_first_order(graph, hub, directed=True, return_predecessors=False)] = True
    return reached[:n]


def buchi_accepts(b: Buchi, batch: LassoBatch) -> np.ndarray:
    """bool ``[W]``: whether ``b`` accepts each word of ``batch`` (letters over ``b.props``)."""
    return Acceptor.of_buchi(b)(batch)


def tgba_accepts(g: TGBA, batch: LassoBatch) -> np.ndarray:
    """bool ``[W]``: whether the TGBA ``g`` accepts each word of ``batch``."""
    return Acceptor.of_tgba(g)(batch)


def vwaa_accepts(v: VWAA, batch: LassoBatch) -> np.ndarray:
    """bool ``[W]``: whether the very weak alternating automaton ``v`` accepts
    each word of ``batch``."""
    letters, succ = batch.letters, batch.succ
    eventual = set(v.eventualities)
    buchi = dict(v.buchi)
    value: dict[int, np.ndarray] = {}

    def enabled(cube: tuple[int, int]) -> np.ndarray:
        return ((letters & cube[0]) == cube[0]) & ((letters & cube[1]) == 0)

    def buchi_state(q: int) -> np.ndarray:
        """``G F b``: stay forever (the loop on true), reading b infinitely often:
        ``νX. μY. (b ∧ X∘succ) ∨ Y∘succ``."""
        b = np.zeros(letters.shape, bool)
        for cube in buchi[q]:
            b |= enabled(cube)
        outer = np.ones(letters.shape, bool)
        while True:
            inner = np.zeros(letters.shape, bool)
            while True:
                new = (b & outer[:, succ]) | inner[:, succ]
                if np.array_equal(new, inner):
                    break
                inner = new
            if np.array_equal(inner, outer):
                return outer
            outer = inner

    def state(q: int) -> np.ndarray:
        if q in value:
            return value[q]
        if q in buchi:
            value[q] = buchi_state(q)
            return value[q]
        parts = []  # per transition: (enabled and other targets true, self in target)
        for (pos, neg), target in v.delta[q]:
            ok = ((letters & pos) == pos) & ((letters & neg) == 0)
            rest = target & ~(1 << q)
            while rest:
                r = (rest & -rest).bit_length() - 1
                rest &= rest - 1
                ok = ok & state(r)[:, succ]
            parts.append((ok, bool(target >> q & 1)))
        current = np.full(letters.shape, q not in eventual)
        for _ in range(letters.shape[1] + 1):
            nxt = current[:, succ]
            new = np.zeros(letters.shape, bool)
            for ok, loops in parts:
                new |= ok & nxt if loops else ok
            if np.array_equal(new, current):
                break
            current = new
        value[q] = current
        return current

    result = np.zeros(batch.size, bool)
    for conj in v.initial:
        ok = np.ones(batch.size, bool)
        rest = conj
        while rest:
            r = (rest & -rest).bit_length() - 1
            rest &= rest - 1
            ok &= state(r)[:, 0]
        result |= ok
    return result
