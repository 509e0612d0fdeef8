"""Planning and monitoring for conjunctions too large for one automaton.

A conjunction of ``n`` independent sequences, ``F(a & F(b & …)) & F(c & …) & …``,
has a Büchi automaton whose size is the *product* of its conjuncts' sizes:
LTL2Action's "12 conjunctions" tasks would need millions of states. Here the
product is never built. Each top-level conjunct is translated on its own and
determinised over the letters an environment visits one at a time (``∅`` and
each single proposition); the product is explored lazily by a beam search
over tuples of conjunct states.

Plan model (the agent walks on empty cells between targets):

* a step from product state ``S`` targets one proposition ``p``; it is
  *fatal* if some conjunct has no run left after ``p`` followed by ``∅``
  letters, and it must change ``S``;
* the avoid set of a step is every proposition that is fatal at ``S``;
* a state is *final* when every conjunct accepts ``∅^ω`` from it (the agent
  may idle forever, avoiding what is fatal there): the plan's empty cycle.

The cost of a plan is that of Eq. 6 along its targets (``-log V`` from the
current state, then ``-log 𝒱`` between consecutive targets); the beam keeps the
:data:`BEAM_WIDTH` cheapest partial plans per number of steps, so plans are
the least-cost ones whenever the beam holds every partial plan, and good ones
otherwise. Formulas that need a cycle (``GF``) are not planned here.

:class:`ConjunctionMonitor` judges traces conjunct by conjunct: *satisfied*
iff every conjunct is (exact), *violated* when a conjunct is (so conjuncts
that only contradict each other show as undecided), finite success iff every
conjunct's finite success, accepting visits the least over the conjuncts.

:func:`planner_for` and :func:`monitor_for` pick this path when the product of
the conjuncts' automata exceeds :data:`PRODUCT_LIMIT` states, and the exact
one (:class:`planner.planning.search.Planner`, :class:`planner.planning.monitor.Monitor`) otherwise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from planner.automata.buchi import Buchi, is_empty, live_states, trim
from planner.automata.translation import translate
from planner.formulas import And, Formula, parse, simplify, to_string
from planner.formulas.simplifier import operands
from planner.planning.graph import V_MIN, Values, query_values
from planner.planning.monitor import SATISFIED, UNDECIDED, VIOLATED, Judgement, Monitor, Verdicts
from planner.planning.search import (
    NoExecutablePlanError,
    Plan,
    Planner,
    PlanStep,
    UnsatisfiableError,
)
from planner.planning.spec import Spec, checked_props

#: Largest product of the conjuncts' automaton sizes that is still translated whole.
PRODUCT_LIMIT = 16
#: Partial plans kept per number of steps by the beam search.
BEAM_WIDTH = 256


# ------------------------------------------------------------------ conjuncts
@lru_cache(maxsize=4096)
def _parsed(formula: str | Formula) -> Formula:
    """The parsed formula of a text (once per text; a formula as it is)."""
    return parse(formula) if isinstance(formula, str) else formula


@lru_cache(maxsize=4096)
def _conjuncts(formula: str | Formula, props: tuple[str, ...]):
    """``(formula, conjuncts, automata)`` when the conjunction is too large to
    translate whole, else ``(formula, None, None)``."""
    f = _parsed(formula)
    checked_props(f, props)
    g = simplify(f)
    if not isinstance(g, And):
        return f, None, None
    parts = tuple(operands(And, g))
    automata = tuple(trim(translate(p, props)) for p in parts)
    size = int(np.prod([max(b.n_states, 1) for b in automata], dtype=np.float64))
    if size <= PRODUCT_LIMIT:
        return f, None, None
    return f, parts, automata


def is_large_conjunction(formula: str | Formula, props: Sequence[str]) -> bool:
    """Whether ``formula`` is a conjunction whose product automaton would
    exceed :data:`PRODUCT_LIMIT` states (then it is planned and monitored here)."""
    return _conjuncts(formula, tuple(props))[1] is not None


# ------------------------------------------------------------------ components
@dataclass(frozen=True)
class _Component:
    """One conjunct's automaton, determinised over the letters ``∅, p_0 … p_{P-1}``.

    Attributes:
        next: int32 ``[K, P + 1]`` state after a letter and the ``∅`` letters that
            follow it (column 0: ``∅``, column ``i + 1``: ``props[i]``); -1: dead.
        idle_ok: bool ``[K]``: ``∅^ω`` is accepted from the state.
    """

    next: np.ndarray
    idle_ok: np.ndarray


def _idle_accepting(b: Buchi) -> frozenset[int]:
    """States of ``b`` from which the word ``∅^ω`` has an accepting run: the live
    states of ``b`` restricted to the edges that the empty letter enables."""
    idle = tuple(e for e in b.edges if e.pos == 0)
    return live_states(Buchi(b.props, b.n_states, b.init, b.accepting, idle))


def _enabling_columns(pos: int, neg: int, n_props: int) -> list[int]:
    """The letters ``∅, p_0 … p_{P-1}`` (columns ``0 … P``) on which the guard
    ``(pos, neg)`` holds: ``∅`` iff no positive literal; ``p_i`` iff the positive
    literals are at most ``p_i`` and ``p_i`` is not negated."""
    if pos == 0:
        return [0] + [i + 1 for i in range(n_props) if not neg >> i & 1]
    if pos & (pos - 1) == 0:  # one positive literal
        i = pos.bit_length() - 1
        return [i + 1] if i < n_props and not neg >> i & 1 else []
    return []


def _component(b: Buchi) -> _Component:
    """Subset construction of ``b`` over the single-proposition letters, with the
    ``∅`` letters after each letter folded in; state 0 is the start.

    Sets of states are int bit masks (bit ``q``: state ``q``), stepped through
    per-letter successor masks of each state; the subsets are numbered in the order
    a breadth-first search over the letters ``∅, p_0 … p_{P-1}`` finds them.
    """
    letters = [0] + [1 << i for i in range(len(b.props))]
    succ = [[0] * max(b.n_states, b.init + 1) for _ in letters]  # [c][q]: q's successors
    for e in b.edges:
        for c in _enabling_columns(e.pos, e.neg, len(b.props)):
            succ[c][e.src] |= 1 << e.dst
    stepped: dict[tuple[int, int], int] = {}

    def step(states: int, c: int) -> int:
        key = (states, c)
        if key not in stepped:
            after, rest, row = 0, states, succ[c]
            while rest:
                low = rest & -rest
                after |= row[low.bit_length() - 1]
                rest ^= low
            stepped[key] = after
        return stepped[key]

    def settle(states: int) -> int | None:
        seen = []
        while states not in seen:
            seen.append(states)
            after = step(states, 0)
            if after == states:
                return states
            states = after
        return None  # ∅ letters cycle between sets: no state to travel in

    start = settle(1 << b.init)
    if not start:
        raise NoExecutablePlanError("a conjunct has no run on empty letters")
    index = {start: 0}
    order = [start]
    rows: list[list[int]] = []
    while len(rows) < len(order):
        states = order[len(rows)]
        row = []
        for c in range(len(letters)):
            after = settle(step(states, c))
            if not after:
                row.append(-1)
                continue
            if after not in index:
                index[after] = len(order)
                order.append(after)
            row.append(index[after])
        rows.append(row)
    ok = sum(1 << q for q in _idle_accepting(b))
    idle_ok = np.array([bool(s & ok) for s in order])
    return _Component(np.array(rows, np.int32), idle_ok)


class _Stacked(NamedTuple):
    """The conjuncts' tables stacked, for lookups of all conjuncts at once.

    Row ``offset[i] + s`` is state ``s`` of conjunct ``i`` (``n`` conjuncts, ``R`` rows
    in all, ``P`` propositions).

    Attributes:
        offset: int64 ``[n]`` first row of each conjunct.
        next: int32 ``[R, P]`` the conjunct's state after proposition ``p``
            (``_Component.next[:, 1:]``), -1: dead.
        idle_ok: bool ``[R]``.
        alive: int64 ``[R]`` bit ``p`` set where proposition ``p`` is not dead
            (None when ``P`` exceeds 62 bits).
        moves: int64 ``[R]`` bit ``p`` set where proposition ``p`` leads elsewhere
            (to another state, or dead); None with ``alive``.
    """

    offset: np.ndarray
    next: np.ndarray
    idle_ok: np.ndarray
    alive: np.ndarray | None
    moves: np.ndarray | None


def _stacked(components: Sequence[_Component]) -> _Stacked:
    """The :class:`_Stacked` tables of the conjuncts."""
    sizes = [c.next.shape[0] for c in components]
    offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    nxt = np.concatenate([c.next[:, 1:] for c in components]).astype(np.int32)
    idle = np.concatenate([c.idle_ok for c in components]).astype(bool)
    n_props = nxt.shape[1]
    if n_props > 62:
        return _Stacked(offset, nxt, idle, None, None)
    own = np.concatenate([np.arange(k) for k in sizes])[:, None]
    bits = np.int64(1) << np.arange(n_props, dtype=np.int64)
    alive = ((nxt >= 0) * bits).sum(1)
    moves = ((nxt != own) * bits).sum(1)
    return _Stacked(offset, nxt, idle, alive, moves)


def _first_occurrences(keys: np.ndarray) -> np.ndarray:
    """Sorted positions of the first occurrence of each distinct key (int64 ``[M]``, or
    rows ``[M, k]``): ``np.sort(np.unique(keys, axis=0, return_index=True)[1])``."""
    if keys.ndim > 1:
        return np.sort(np.unique(keys, axis=0, return_index=True)[1])
    by_key = np.argsort(keys, kind="stable")
    sorted_keys = keys[by_key]
    first = np.empty(keys.shape[0], bool)
    first[:1] = True
    np.not_equal(sorted_keys[1:], sorted_keys[:-1], out=first[1:])
    return np.sort(by_key[first])


# ------------------------------------------------------------------ planner
class ConjunctionPlanner:
    """Plans for a large conjunction by a beam search over its conjuncts' states.

    Same interface as :class:`planner.planning.search.Planner` (``plan``, ``props``); the
    ``node`` of a plan step numbers product states, so ``start=`` replans from
    where an episode is. The search's letters are single propositions whether or
    not the environment is ``exclusive`` (a plan never needs two at once).

    Raises:
        UnsatisfiableError: a conjunct is unsatisfiable.
    """

    def __init__(self, formula: str | Formula, props: Sequence[str], *,
                 exclusive: bool = True, omega: float = 5.0) -> None:
        f, parts, automata = _conjuncts(formula, tuple(props))
        if parts is None:
            raise ValueError(f"'{to_string(f)}' is small enough for planner.Planner")
        self.formula, self.props, self.omega = f, tuple(props), float(omega)
        for part, b in zip(parts, automata, strict=True):
            if is_empty(b):
                raise UnsatisfiableError(f"'{to_string(f)}' is unsatisfiable: its conjunct "
                                         f"'{to_string(part)}' has no behaviour")
        self.components = []
        for part, b in zip(parts, automata, strict=True):
            try:
                self.components.append(_component(b))
            except NoExecutablePlanError:
                raise NoExecutablePlanError(
                    f"no executable plan for '{to_string(f)}': its conjunct "
                    f"'{to_string(part)}' needs a proposition at a fixed step "
                    "(now, or after X)") from None
        self._tables = _stacked(self.components)
        radix = [c.next.shape[0] for c in self.components] + [len(self.props)]
        self._radix_fits = np.prod(np.array(radix, np.float64)) < 2.0 ** 62
        # mixed-radix place values of (conjunct states, last target), see _keys
        self._place = np.cumprod(np.array([1] + radix[:0:-1], np.int64))[::-1].copy()
        self._nodes: dict[tuple[int, ...], int] = {(0,) * len(self.components): 0}
        self._states: list[tuple[int, ...]] = [(0,) * len(self.components)]
        self.plan(None)  # fail now, not mid-run, if nothing is found

    def _node(self, state: tuple[int, ...]) -> int:
        if state not in self._nodes:
            self._nodes[state] = len(self._states)
            self._states.append(state)
        return self._nodes[state]

    def _fatal(self, state: np.ndarray) -> np.ndarray:
        """bool ``[B, P]``: proposition ``i`` kills some conjunct from ``state [B, n]``."""
        t = self._tables
        return (t.next[state + t.offset] < 0).any(1)

    def _final(self, state: np.ndarray) -> np.ndarray:
        """bool ``[B]``: every conjunct accepts ``∅^ω`` from ``state [B, n]``."""
        t = self._tables
        return t.idle_ok[state + t.offset].all(-1)

    def _keys(self, state: np.ndarray, target: np.ndarray) -> np.ndarray:
        """One int64 per (product state ``[B, n]``, last target ``[B]``), the mixed-radix
        number of the row ``(state, target)``, when it fits, else the rows
        ``[B, n + 1]`` themselves."""
        if not self._radix_fits:
            return np.concatenate([state, target[:, None]], 1)
        return state.astype(np.int64) @ self._place[:-1] + target

    def _weights(self, values: Values | None) -> np.ndarray:
        """float64 ``[P + 1, P]``: Eq. 6 cost of reaching ``p`` from the current state
        (row 0) or from proposition ``q`` (row ``q + 1``)."""
        p = len(self.props)
        if values is None:
            return np.ones((p + 1, p))
        g_from = np.repeat(np.arange(-1, p, dtype=np.int32), p)
        g_to = np.tile(np.arange(p, dtype=np.int32), p + 1)
        v = query_values(values, g_from, g_to)
        return -np.log(np.clip(v, V_MIN, 1.0)).reshape(p + 1, p)

    def plan(self, values: Values | None = None, *, random_path: bool = False,
             rng: np.random.Generator | int | None = None, start: int = 0) -> Plan:
        """The cheapest plan the beam finds (or a random one), see :class:`Planner.plan`.

        Raises:
            NoExecutablePlanError: no plan ending in a final state was found.
        """
        if not 0 <= start < len(self._states):
            raise ValueError(f"start must be a known product state (0..{len(self._states) - 1})")
        w = self._weights(values)
        width = 1 if random_path else BEAM_WIDTH
        gen = np.random.default_rng(rng) if random_path else None
        state = np.array(self._states[start], np.int32)
        steps = self._search(state, w, width, gen)
        if steps is None:
            raise NoExecutablePlanError(
                f"no executable plan for '{to_string(self.formula)}': the search over its "
                f"{len(self.components)} conjuncts reached no state where all of them are "
                "done (they may contradict each other, or need to repeat forever)")
        return self._to_plan(state, steps, w)

    def _search(self, state: np.ndarray, w: np.ndarray, width: int,
                rng: np.random.Generator | None) -> list[tuple[np.ndarray, int]] | None:
        """Beam search; the steps ``(state before, target proposition)`` of the best plan.

        Level ``L`` of the search holds the partial plans of ``L`` steps: their
        states ``[B, n]``, the target of their last step, their cost, and the index
        of their parent in level ``L - 1``.
        """
        beams = [state[None]]
        parents = [np.zeros(1, np.int64)]
        targets = [np.array([-1])]
        cost = np.zeros(1)
        best: tuple[float, int, int, int] | None = None  # (cost, level, parent, target)
        if self._final(beams[0])[0]:
            return []
        max_levels = sum(c.next.shape[0] for c in self.components) + 1
        t = self._tables
        for level in range(max_levels):
            beam, last = beams[-1], targets[-1]
            rows = beam + t.offset  # [B, n]
            b_idx, p_idx = np.nonzero(self._moves(rows))
            if b_idx.size == 0:
                break
            if rng is not None:  # random path: one uniformly random move
                pick = int(rng.integers(b_idx.size))
                b_idx, p_idx = b_idx[pick:pick + 1], p_idx[pick:pick + 1]
            new_cost = cost[b_idx] + w[last[b_idx] + 1, p_idx]
            if best is not None:  # no dearer plan is kept below (nor can it be best)
                cheaper = np.flatnonzero(new_cost < best[0])
                b_idx, p_idx, new_cost = b_idx[cheaper], p_idx[cheaper], new_cost[cheaper]
                if b_idx.size == 0:
                    break
            new_state = t.next[rows[b_idx], p_idx[:, None]]  # [M, n]
            # one partial plan per (state, last target): the cheapest (ties: first found)
            if new_cost[0] == new_cost.min() == new_cost.max():  # uniform weights
                order = np.arange(new_cost.size)
            else:
                order = np.argsort(new_cost, kind="stable")
            keep = order[_first_occurrences(self._keys(new_state, p_idx)[order])]
            final = self._final(new_state[keep])
            if final.any():
                j = keep[int(np.flatnonzero(final)[0])]
                if best is None or new_cost[j] < best[0]:
                    best = (float(new_cost[j]), level, int(b_idx[j]), int(p_idx[j]))
            keep = keep[~final]
            if best is not None:
                keep = keep[new_cost[keep] < best[0]]
            keep = keep[:width]
            if keep.size == 0:
                break
            beams.append(new_state[keep])
            parents.append(b_idx[keep])
            targets.append(p_idx[keep])
            cost = new_cost[keep]
        if best is None:
            return None
        _, level, j, p = best
        steps = [(beams[level][j], p)]
        for lv in range(level, 0, -1):
            steps.append((beams[lv - 1][parents[lv][j]], int(targets[lv][j])))
            j = parents[lv][j]
        return steps[::-1]

    def _moves(self, rows: np.ndarray) -> np.ndarray:
        """bool ``[B, P]``: proposition ``p`` is a move from product states whose
        stacked rows are ``rows [B, n]``: no conjunct dies and some conjunct changes."""
        t = self._tables
        if t.alive is None:
            nxt = t.next[rows]  # [B, n, P]
            own = rows - t.offset
            return (nxt >= 0).all(1) & (nxt != own[:, :, None]).any(1)
        bits = (np.bitwise_and.reduce(t.alive[rows], axis=1)
                & np.bitwise_or.reduce(t.moves[rows], axis=1))
        return (bits[:, None] >> np.arange(len(self.props), dtype=np.int64)) & 1 != 0

    def _avoid(self, state: np.ndarray) -> int:
        """Bit mask of the propositions fatal at product state ``state [n]``."""
        bits = 1 << np.arange(len(self.props), dtype=np.int64)
        return int(bits[self._fatal(state[None])[0]].sum())

    def _to_plan(self, start: np.ndarray, steps: list[tuple[np.ndarray, int]],
                 w: np.ndarray) -> Plan:
        out, cost, last, state = [], 0.0, -1, start
        for before, p in steps:
            state = np.array([c.next[before[i], p + 1] for i, c in enumerate(self.components)])
            out.append(PlanStep(target_pos=1 << p, target_neg=0,
                                avoid=self._avoid(before) & ~(1 << p), stay=0, kind="reach",
                                node=self._node(tuple(state.tolist()))))
            cost += w[last + 1, p]
            last = p
        return Plan(props=self.props, prefix=tuple(out), cycle=(), cost=float(cost),
                    hold_avoid=self._avoid(state))


# ------------------------------------------------------------------ monitor
class ConjunctionMonitor(Verdicts):
    """Judges traces of a large conjunction conjunct by conjunct (see the module
    docstring for how the verdicts combine); the API of :class:`Monitor`."""

    def __init__(self, formula: str | Formula, props: Sequence[str]) -> None:
        f, parts, _ = _conjuncts(formula, tuple(props))
        if parts is None:
            raise ValueError(f"'{to_string(f)}' is small enough for planner.Monitor")
        self.formula, self.props = f, tuple(props)
        self.monitors = [Monitor(p, self.props) for p in parts]

    def runs(self) -> tuple[Monitor, ...]:
        """The conjuncts' monitors (:func:`planner.planning.monitor.judge_batch`)."""
        return tuple(self.monitors)

    def combine(self, parts: Sequence[Judgement]) -> Judgement:
        """What :meth:`Monitor.judge` says, combined over the conjuncts' judgements."""
        verdicts = np.stack([j.verdict for j in parts])
        steps = np.stack([j.verdict_step for j in parts])
        satisfied = (verdicts == SATISFIED).all(0)
        violated = (verdicts == VIOLATED).any(0)
        verdict = np.where(violated, VIOLATED, np.where(satisfied, SATISFIED, UNDECIDED))
        first_violation = np.where(verdicts == VIOLATED, steps, np.iinfo(np.int64).max).min(0)
        step = np.where(violated, first_violation, np.where(satisfied, steps.max(0), -1))
        success = np.stack([j.success for j in parts]).all(0)
        success_step = np.where(success, np.stack([j.success_step for j in parts]).max(0), -1)
        visits = np.stack([j.accepting_visits for j in parts]).min(0)
        return Judgement(verdict.astype(np.int8), step.astype(np.int64), success,
                         success_step.astype(np.int64), visits)


# ------------------------------------------------------------------ choice
def _props_of(formula: str | Formula, props: Sequence[str] | None) -> tuple[str, ...]:
    return _checked_props(formula, None if props is None else tuple(props))


@lru_cache(maxsize=4096)
def _checked_props(formula: str | Formula, props: tuple[str, ...] | None) -> tuple[str, ...]:
    return checked_props(_parsed(formula), props)


def planner_for(formula: Spec, props: Sequence[str] | None = None, *,
                exclusive: bool = False, omega: float = 5.0,
                every_state: bool = False, can_stay: bool = True
                ) -> Planner | ConjunctionPlanner:
    """The exact :class:`Planner`, or a :class:`ConjunctionPlanner` for a large conjunction
    (an automaton always gets the exact one).

    Arguments and errors as for :class:`planner.planning.search.Planner` (``every_state``
    and ``can_stay`` only for the exact one).
    """
    if isinstance(formula, Buchi):
        return Planner(formula, props, exclusive=exclusive, omega=omega,
                       every_state=every_state, can_stay=can_stay)
    props = _props_of(formula, props)
    if is_large_conjunction(formula, props):
        return _conjunction_planner(formula, props, exclusive, omega)
    return Planner(formula, props, exclusive=exclusive, omega=omega, every_state=every_state,
                   can_stay=can_stay)


@lru_cache(maxsize=4096)
def _conjunction_planner(formula, props, exclusive, omega) -> ConjunctionPlanner:
    return ConjunctionPlanner(formula, props, exclusive=exclusive, omega=omega)


def monitor_for(formula: Spec,
                props: Sequence[str] | None = None) -> Monitor | ConjunctionMonitor:
    """The exact :class:`Monitor`, or a :class:`ConjunctionMonitor` for a large conjunction
    (an automaton always gets the exact one)."""
    if isinstance(formula, Buchi):
        return Monitor(formula, props)
    props = _props_of(formula, props)
    if is_large_conjunction(formula, props):
        return ConjunctionMonitor(formula, props)
    return Monitor(formula, props)
