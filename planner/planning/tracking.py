"""Following a task's automaton along a trace, as a table an agent can look up.

An agent that executes a plan must know where the automaton really is: a
letter the plan did not foresee can add obligations or end every run. The set
of states of the (trimmed, nondeterministic) Büchi automaton reached by the
letters seen so far is one state of its subset construction; here that
construction is built once per task over the letters the environment can show,
so that following the automaton is one table lookup per step.

Letters are columns: under ``exclusive`` (at most one proposition at a time)
column 0 is the empty letter and column ``i + 1`` the letter ``{props[i]}``;
otherwise column ``m`` is the letter with bit mask ``m`` (all ``2^P`` of them,
for at most :data:`MAX_PROPS_ALL_LETTERS` propositions). Row 0 is ``{init}``;
the last row is the empty set (every run ended), which maps onto itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.automata.buchi import Buchi

#: Most propositions for which every letter (``2^P`` columns) is tabulated.
MAX_PROPS_ALL_LETTERS = 10
#: Most subsets tabulated; a larger construction is not built.
MAX_SUBSETS = 4096


@dataclass(frozen=True, eq=False)
class Tracker:
    """The subset construction of an automaton over an environment's letters.

    Attributes:
        next: int32 ``[D, C]`` the subset after reading the letter of column ``c``.
        states: bool ``[D, S]`` the automaton states of each subset (row ``D - 1`` is
            the empty set).
        exclusive: how letters map to columns (module docstring).
    """

    next: np.ndarray
    states: np.ndarray
    exclusive: bool

    @property
    def dead(self) -> int:
        """The row of the empty set."""
        return self.next.shape[0] - 1

    def column(self, letter: int) -> int:
        """The column of a letter (int bit mask); under ``exclusive`` a letter with
        several propositions reads as its lowest one (it cannot occur there)."""
        if not self.exclusive:
            return int(letter)
        return 0 if letter == 0 else (letter & -letter).bit_length()

    def step(self, row: int, letter: int) -> int:
        """The subset after ``letter`` from subset ``row``."""
        return int(self.next[row, self.column(letter)])

    def run(self, letters: np.ndarray) -> int:
        """The subset after reading ``letters`` (int masks ``[T]``) from ``{init}``."""
        row = 0
        for letter in np.asarray(letters).tolist():
            row = self.step(row, letter)
        return row


def _letters(n_props: int, exclusive: bool) -> list[int]:
    if exclusive:
        return [0] + [1 << i for i in range(n_props)]
    return list(range(1 << n_props))


def tracker(b: Buchi, exclusive: bool) -> Tracker | None:
    """The :class:`Tracker` of ``b`` (trimmed: every state it names can still accept),
    or None when the letters or subsets would be too many to tabulate."""
    if not exclusive and len(b.props) > MAX_PROPS_ALL_LETTERS:
        return None
    letters = _letters(len(b.props), exclusive)
    src = np.array([e.src for e in b.edges], np.int64)
    dst = np.array([e.dst for e in b.edges], np.int64)
    pos = np.array([e.pos for e in b.edges], np.int64)
    neg = np.array([e.neg for e in b.edges], np.int64)
    lt = np.array(letters, np.int64)[:, None]
    on = ((lt & pos) == pos) & ((lt & neg) == 0)  # [C, E]
    start = frozenset([b.init]) if b.n_states else frozenset()
    order, index, rows = [start], {start: 0}, []
    while len(rows) < len(order):
        current = order[len(rows)]
        from_here = np.isin(src, list(current))
        row = []
        for c in range(len(letters)):
            after = frozenset(dst[from_here & on[c]].tolist())
            if after not in index:
                if len(order) >= MAX_SUBSETS:
                    return None
                index[after] = len(order)
                order.append(after)
            row.append(index[after])
        rows.append(row)
    empty = frozenset()
    if empty not in index:  # keep the empty set as the last row
        index[empty] = len(order)
        order.append(empty)
        rows.append([index[empty]] * len(letters))
    last = index[empty]
    perm = [i for i in range(len(order)) if i != last] + [last]
    new = np.empty(len(order), np.int64)
    new[perm] = np.arange(len(order))
    table = new[np.array(rows, np.int64)][perm].astype(np.int32)
    states = np.zeros((len(order), b.n_states), bool)
    for i, subset in enumerate(order):
        states[new[i], list(subset)] = True
    return Tracker(table, states, exclusive)
