"""Judge label traces against an LTL formula (or a Büchi automaton), independently of any plan.

A finite trace ``u`` (one letter per environment step) is judged in the LTL3
sense: *violated* when no infinite continuation of ``u`` satisfies φ,
*satisfied* when every continuation does, *undecided* otherwise. The monitor
runs the trimmed automata of φ and ¬φ on the trace as sets of states (bool
arrays, vectorised over traces): in a trimmed automaton every state starts an
accepting run, so a non-empty set of φ-states means some continuation
satisfies φ, and an empty set of ¬φ-states means none violates it.

A monitor built from an automaton alone has no automaton of ¬φ: see
:class:`Monitor` for what it can still say.

:func:`judge_batch` judges a batch of traces each with its own monitor in one walk
over time (the state sets of all traces, padded to a few sizes, advance together):
what an agent needs for a batch of episodes with different tasks.

For ω-formulas (``GF(a & XF b)``, ``FG a``), :meth:`Monitor.accepting_visits`
counts progress: the largest number of accepting-state visits of a run of
the trimmed automaton of φ on the trace. A formula whose automaton meets
several acceptance sets in a fixed order is counted on one automaton per order
(:func:`planner.automata.translation.translate_each_order`, the same language),
the most visits over them: a trace cycling a → c → b makes one round of
``GF a & GF b & GF c`` per cycle, where the automaton of the order a → b → c alone
counts one every two cycles.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from planner.automata.buchi import Buchi, is_empty, trim
from planner.automata.simulation import MAX_PROPS, letters_over
from planner.automata.translation import translate, translate_each_order
from planner.formulas import negate, parse
from planner.planning.spec import Spec, checked_props, task_automaton

SATISFIED, UNDECIDED, VIOLATED = 1, 0, -1


class _Runner:
    """A trimmed Büchi automaton with transition matrices per letter."""

    def __init__(self, b: Buchi) -> None:
        b = trim(b)
        self.universal = np.zeros(b.n_states, bool)
        self.universal[sorted(universal_states(b))] = True
        self.n = b.n_states
        self.empty = is_empty(b)
        self.init = b.init
        self.accepting = np.zeros(self.n, bool)
        self.accepting[list(b.accepting)] = True
        self.src = np.array([e.src for e in b.edges], np.int64)
        self.dst = np.array([e.dst for e in b.edges], np.int64)
        self.pos = np.array([e.pos for e in b.edges], np.int64)
        self.neg = np.array([e.neg for e in b.edges], np.int64)

    def matrices(self, letters: np.ndarray) -> np.ndarray:
        """bool ``[U, S, S]``: ``m[u, s, t]`` iff ``s -> t`` is enabled on ``letters[u]``."""
        lt = letters[:, None]
        on = ((lt & self.pos) == self.pos) & ((lt & self.neg) == 0)  # [U, E]
        m = np.zeros((letters.shape[0], self.n, self.n), bool)
        for e in range(self.src.shape[0]):
            m[:, self.src[e], self.dst[e]] |= on[:, e]
        return m

    def start(self, n: int) -> np.ndarray:
        """bool ``[n, S]``: the initial state sets (empty for an empty language)."""
        s = np.zeros((n, self.n), bool)
        if not self.empty:
            s[:, self.init] = True
        return s


def universal_states(b: Buchi) -> frozenset[int]:
    """Accepting states from which every word is accepted by staying among them.

    The greatest set ``U`` of accepting states such that from each state of
    ``U`` every letter has an edge into ``U``: a sound, incomplete test that
    every continuation is accepted (the ``true`` loop of a finished task is in
    it; the states of ``GF a | GF !a`` are not, though that formula is valid).
    """
    full = (1 << len(b.props)) - 1
    chosen = set(b.accepting)
    changed = True
    while changed:
        changed = False
        for q in sorted(chosen):
            cubes = [(e.pos, e.neg) for e in b.out_edges(q) if e.dst in chosen]
            if not _covers_every_letter(cubes, full):
                chosen.discard(q)
                changed = True
    return frozenset(chosen)


def _covers_every_letter(cubes: list[tuple[int, int]], full: int) -> bool:
    """Whether the union of the cubes is every letter over the bits of ``full``."""
    if (0, 0) in cubes:
        return True
    if full.bit_length() > MAX_PROPS:
        return False  # too many letters to enumerate: not proved
    letters = letters_over(full.bit_length())
    union = 0
    for cube in cubes:
        union |= letters.of_cube(cube)
    return union == letters.full


class Judgement(NamedTuple):
    """What :meth:`Monitor.judge` says about each trace (arrays of the batch shape).

    Attributes:
        verdict: int8, 1 satisfied / 0 undecided / -1 violated (LTL3).
        verdict_step: int64, the letter after which the verdict became final; -1: undecided.
        success: bool, :meth:`Monitor.finite_success`.
        success_step: int64, the letter after which success held for good; -1: none.
        accepting_visits: int64, :meth:`Monitor.accepting_visits`.
    """

    verdict: np.ndarray
    verdict_step: np.ndarray
    success: np.ndarray
    success_step: np.ndarray
    accepting_visits: np.ndarray


class Verdicts:
    """The monitor's questions, all answered from ``judge(traces) -> Judgement``
    (which subclasses define)."""

    props: tuple[str, ...]

    def judge(self, traces: np.ndarray) -> Judgement:
        """Everything said about each trace of ``traces`` (``[T, P]`` or ``[N, T, P]``).

        Returns:
            A :class:`Judgement` of arrays of the batch shape (``()`` or ``[N]``).
        """
        t, batch = _as_batch(traces, self.props)
        j = judge_batch([self] * t.shape[0], t)
        return Judgement(*(x.reshape(batch) for x in j))

    def runs(self) -> tuple[Monitor, ...]:
        """The exact monitors whose judgements :meth:`combine` turns into this one's."""
        raise NotImplementedError

    def combine(self, parts: Sequence[Judgement]) -> Judgement:
        """This monitor's judgement from those of :meth:`runs` on the same traces
        (``parts[k]``: run ``k``'s, arrays ``[N]``)."""
        raise NotImplementedError

    def evaluate(self, traces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Verdicts and the steps at which they became final.

        Args:
            traces: bool ``[T, P]`` or ``[N, T, P]``, columns in ``props`` order.

        Returns:
            ``(verdict, step)`` of the batch shape (``()`` or ``[N]``):
            ``verdict`` int8, 1 satisfied / 0 undecided / -1 violated;
            ``step`` int64, the index of the letter after which the verdict
            became final (0 also when it was final before any letter, for an
            unsatisfiable or valid formula), -1 while undecided.
        """
        j = self.judge(traces)
        return j.verdict, j.verdict_step

    def verdict(self, traces: np.ndarray) -> np.ndarray:
        """int8 verdicts of the batch shape: 1 satisfied / 0 undecided / -1 violated."""
        return self.judge(traces).verdict

    def verdict_step(self, traces: np.ndarray) -> np.ndarray:
        """int64 index of the letter that made the verdict final (-1: undecided)."""
        return self.judge(traces).verdict_step

    def accepting_visits(self, traces: np.ndarray) -> np.ndarray:
        """Largest number of accepting-state visits of a run on each trace.

        A visit is a position ``t`` after which the run is in an accepting
        state of the trimmed automaton of φ; runs must read the whole trace
        (a violated trace has no run and counts 0). For ``FG a`` this is the
        length of the final stretch in ``a``; for ``GF(a & XF b)`` it grows by
        one per round, and for ``GF a & GF b & GF c`` by one per round meeting
        a, b and c in the same order, whichever (module docstring).

        Args:
            traces: bool ``[T, P]`` or ``[N, T, P]``.

        Returns:
            int64 of the batch shape.
        """
        return self.judge(traces).accepting_visits

    def finite_success(self, traces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Success of a finite-horizon episode, and the step at which it was reached.

        A trace succeeds when it is *satisfied* (LTL3), or when it is not
        violated and it ends inside an accepting state of φ's trimmed automaton
        (the automaton read as one on finite words). The second case is what a
        finite episode can show for formulas whose safety part no finite trace
        settles: ``F(a & X(!b U c)) & G!d`` is never LTL3-satisfied, but a trace
        that reached ``c`` as required and never touched ``d`` ends accepting.

        Args:
            traces: bool ``[T, P]`` or ``[N, T, P]``.

        Returns:
            ``(success, step)`` of the batch shape: bool, and int64 the index of
            the letter after which success held for good (the LTL3 verdict step,
            else the start of the final stretch of accepting positions); -1 when
            not successful.
        """
        j = self.judge(traces)
        return j.success, j.success_step


class Monitor(Verdicts):
    """Judges label traces of one task.

    Args:
        formula: LTL formula (Spot syntax), a parsed formula, or a Büchi
            automaton (e.g. :func:`planner.from_hoa` of a file).
        props: column order of the traces; default the formula's propositions,
            sorted (the automaton's own order for an automaton). Must contain
            every proposition of the formula or automaton.
        negation: for an automaton, optionally the automaton of its complement
            (what a formula's monitor gets from translating ``!f``). Without
            it *violated* is still exact, but *satisfied* is only reported
            once the trace reaches a state from which every continuation is
            accepted by staying in accepting states (:func:`universal_states`,
            e.g. the ``true`` loop of a finished task).

    Raises:
        LTLSyntaxError: the formula does not parse.
        UnknownPropositionError: a proposition of the task is not in ``props``.
    """

    def __init__(self, formula: Spec, props: Sequence[str] | None = None, *,
                 negation: Buchi | None = None) -> None:
        if isinstance(formula, Buchi):
            self.formula = None
            self.automaton = task_automaton(formula, props)
            self.props = self.automaton.props
            not_phi = None if negation is None else task_automaton(negation, self.props)
        else:
            if negation is not None:
                raise TypeError("negation= is for automata; a formula's is translated")
            f = parse(formula) if isinstance(formula, str) else formula
            self.formula = f
            self.props = checked_props(f, props)
            self.automaton = translate(f, self.props)
            not_phi = translate(negate(f), self.props)
        self._phi = _Runner(self.automaton)
        orders = () if self.formula is None else translate_each_order(f, self.props)
        # with several orders the accepting visits are counted on these instead of φ
        self._order_runners = tuple(_Runner(b) for b in orders) if len(orders) > 1 else ()
        self._not_phi = None if not_phi is None else _Runner(not_phi)

    def runs(self) -> tuple[Monitor, ...]:
        return (self,)

    def combine(self, parts: Sequence[Judgement]) -> Judgement:
        return parts[0]


def _as_batch(traces: np.ndarray, props: tuple[str, ...]) -> tuple[np.ndarray, tuple[int, ...]]:
    """bool ``[N, T, P]`` traces and the batch shape (``()`` for one ``[T, P]`` trace)."""
    t = np.asarray(traces, dtype=bool)
    if t.ndim not in (2, 3) or t.shape[-1] != len(props):
        raise ValueError(
            f"traces must be bool [T, P] or [N, T, P] with P = {len(props)} "
            f"({', '.join(props)}), got shape {t.shape}"
        )
    batch = t.shape[:-2]
    return t.reshape((int(np.prod(batch)),) + t.shape[-2:]), batch


def judge_batch(monitors: Sequence[Verdicts], traces: np.ndarray) -> Judgement:
    """Judge trace ``i`` with ``monitors[i]``, all traces in one walk over time.

    The same as ``monitors[i].judge(traces[i])`` for every ``i``; the runs of every
    monitor (one automaton pair per :class:`Monitor`, one per conjunct of a
    :class:`~planner.planning.conjunctions.ConjunctionMonitor`) advance together as
    padded state sets, grouped by size.

    Args:
        monitors: ``N`` monitors over the same propositions (repeats share their work).
        traces: bool ``[N, T, P]``, columns in the monitors' ``props`` order.

    Returns:
        A :class:`Judgement` of arrays ``[N]``.
    """
    n = len(monitors)
    if n == 0:
        return _empty_judgement()
    props = monitors[0].props
    if any(m.props != props for m in monitors):
        raise ValueError("judge_batch needs monitors over the same propositions")
    t, _ = _as_batch(traces, props)
    if t.shape[0] != n:
        raise ValueError(f"{n} monitors for {t.shape[0]} traces")
    weights = np.left_shift(np.int64(1), np.arange(t.shape[-1], dtype=np.int64))
    letters = (t.astype(np.int64) * weights).sum(-1)  # [N, T]
    groups: dict[int, tuple[Verdicts, list[int]]] = {}
    for i, m in enumerate(monitors):
        groups.setdefault(id(m), (m, []))[1].append(i)
    # (φ, ¬φ) runners of each distinct exact monitor, then (order automaton, None) for
    # each automaton of one order that counts the monitor's accepting visits
    pairs: list[tuple[_Runner, _Runner | None]] = []
    pair_of: dict[int, int] = {}
    which, trace_of = [], []

    def add(key: object, pair: tuple[_Runner, _Runner | None], idx: list[int]) -> None:
        if id(key) not in pair_of:
            pair_of[id(key)] = len(pairs)
            pairs.append(pair)
        which.append(np.full(len(idx), pair_of[id(key)]))
        trace_of.append(np.asarray(idx))

    for m, idx in groups.values():
        for run in m.runs():
            add(run, (run._phi, run._not_phi), idx)
            for order in run._order_runners:
                add(order, (order, None), idx)
    flat = _walk(pairs, np.concatenate(which), letters, np.concatenate(trace_of))
    out = [np.empty(n, dtype) for dtype in (np.int8, np.int64, bool, np.int64, np.int64)]
    row = 0

    def take(count: int) -> Judgement:
        nonlocal row
        part = Judgement(*(x[row:row + count] for x in flat))
        row += count
        return part

    for m, idx in groups.values():
        parts = []
        for run in m.runs():
            part = take(len(idx))
            orders = [take(len(idx)).accepting_visits for _ in run._order_runners]
            if orders:  # the most visits over the orders (module docstring)
                part = part._replace(accepting_visits=np.max(orders, axis=0))
            parts.append(part)
        for o, x in zip(out, m.combine(parts), strict=True):
            o[idx] = x
    return Judgement(*out)


def _empty_judgement() -> Judgement:
    return Judgement(np.zeros(0, np.int8), np.zeros(0, np.int64), np.zeros(0, bool),
                     np.zeros(0, np.int64), np.zeros(0, np.int64))


#: Runs walked together at most (bounds the gathered letters, ``[runs, T]`` int64).
WALK_CHUNK = 8192


def _walk(pairs: Sequence[tuple[_Runner, _Runner | None]], which: np.ndarray,
          letters: np.ndarray, trace_of: np.ndarray) -> Judgement:
    """Run ``R`` (automaton pair, trace) runs, grouped by padded state count and in
    chunks of at most :data:`WALK_CHUNK` runs.

    Args:
        pairs: ``K`` distinct ``(φ, ¬φ)`` runners (¬φ None: no complement automaton).
        which: int ``[R]`` each run's pair.
        letters: int64 ``[N, T]`` letter masks of the traces; trace_of: int ``[R]`` each
            run's trace.

    Returns:
        A :class:`Judgement` of arrays ``[R]``.
    """
    size = np.array([max(p.n, 0 if q is None else q.n, 1) for p, q in pairs])
    bucket = 1 << np.ceil(np.log2(size)).astype(np.int64)  # few padded shapes
    out = [np.empty(len(which), dtype) for dtype in (np.int8, np.int64, bool, np.int64, np.int64)]
    for b in np.unique(bucket[which]) if len(which) else []:
        in_bucket = np.flatnonzero(bucket[which] == b)
        for lo in range(0, len(in_bucket), WALK_CHUNK):
            rows = in_bucket[lo:lo + WALK_CHUNK]
            members = np.unique(which[rows])
            local = np.searchsorted(members, which[rows])
            j = _walk_padded([pairs[k] for k in members], local, letters[trace_of[rows]],
                             int(b))
            for o, x in zip(out, j, strict=True):
                o[rows] = x
    return Judgement(*out)


def _walk_padded(pairs: Sequence[tuple[_Runner, _Runner | None]], which: np.ndarray,
                 letters: np.ndarray, s: int) -> Judgement:
    """:func:`_walk` for pairs of at most ``s`` states each: the state sets of every
    trace advance together, one letter per step (padded states are never entered)."""
    n, t_len = letters.shape
    uniq, inv = np.unique(letters, return_inverse=True)
    inv = inv.reshape(letters.shape)
    k, u = len(pairs), len(uniq)
    mats = np.zeros((k, u, s, s), bool)
    not_mats = np.zeros((k, u, s, s), bool)
    accepting = np.zeros((k, s), bool)
    universal = np.zeros((k, s), bool)
    start = np.zeros((k, s), bool)
    not_start = np.zeros((k, s), bool)
    has_not = np.zeros(k, bool)
    for i, (phi, not_phi) in enumerate(pairs):
        mats[i, :, : phi.n, : phi.n] = phi.matrices(uniq)
        accepting[i, : phi.n] = phi.accepting
        universal[i, : phi.n] = phi.universal
        start[i, : phi.n] = phi.start(1)[0]
        if not_phi is not None:
            has_not[i] = True
            not_mats[i, :, : not_phi.n, : not_phi.n] = not_phi.matrices(uniq)
            not_start[i, : not_phi.n] = not_phi.start(1)[0]
    acc, univ, with_not = accepting[which], universal[which], has_not[which]
    sets, not_sets = start[which], not_start[which]
    verdict = np.zeros(n, np.int8)
    step = np.full(n, -1, np.int64)
    best = np.where(sets, 0, -1).astype(np.int64)  # accepting visits, -1 = unreachable
    stretch = np.full(n, -1, np.int64)  # start of the current accepting stretch

    def decide(t: int) -> None:
        new = (verdict == UNDECIDED) & ~sets.any(1)
        verdict[new], step[new] = VIOLATED, t
        # with ¬φ: no continuation violates the formula; without: a state from
        # which every continuation is accepted
        done = np.where(with_not, ~not_sets.any(1), (sets & univ).any(1))
        new = (verdict == UNDECIDED) & done
        verdict[new], step[new] = SATISFIED, t

    decide(0)
    for t in range(t_len):
        m = mats[which, inv[:, t]]
        sets = (sets[:, :, None] & m).any(1)
        if (verdict == UNDECIDED).any():
            not_sets = (not_sets[:, :, None] & not_mats[which, inv[:, t]]).any(1)
            decide(t)
        accepting_now = (sets & acc).any(1)
        stretch = np.where(accepting_now, np.where(stretch < 0, t, stretch), -1)
        best = np.where(m, best[:, :, None], -1).max(1)
        best = np.where(best >= 0, best + acc, -1)
    satisfied = verdict == SATISFIED
    ends_accepting = (verdict != VIOLATED) & (stretch >= 0)
    success = satisfied | ends_accepting
    success_step = np.where(satisfied, step, np.where(ends_accepting, stretch, -1))
    visits = np.maximum(best.max(1, initial=-1), 0)
    return Judgement(verdict, step, success, success_step, visits)
