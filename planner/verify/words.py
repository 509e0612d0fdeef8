"""Every lasso word up to a length, in batches of one shape.

A lasso word ``u · v^ω`` over ``n`` propositions is a prefix ``u`` and a cycle
``v`` (not empty) of letters, each letter an int bit mask below ``2**n``.
Different lassos can spell the same ω-word (``a · (ba)^ω = (ab)^ω``); only
the *canonical* one of each is listed: its cycle is primitive (not a power of
a shorter word) and, when the prefix is not empty, the prefix's last letter
differs from the cycle's last letter (else it could be rolled into the cycle).
Each ω-word with a lasso of length ``|u| + |v| <= L`` is listed exactly once.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LassoBatch:
    """Lasso words of one shape, as pairs of a prefix and a cycle.

    Attributes:
        prefixes: int64 ``[P, i]``: distinct prefixes (``i`` may be 0).
        cycles: int64 ``[C, j]``: distinct cycles (``j >= 1``).
        prefix_index, cycle_index: int64 ``[W]``: word ``w`` is
            ``prefixes[prefix_index[w]] · cycles[cycle_index[w]]^ω``.
    """

    prefixes: np.ndarray
    cycles: np.ndarray
    prefix_index: np.ndarray
    cycle_index: np.ndarray

    @classmethod
    def of_words(cls, prefix_len: int, letters: np.ndarray) -> LassoBatch:
        """The batch of the words ``letters [W, i + j]`` (prefix then cycle) of one shape."""
        def unique(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            if rows.shape[1] == 0:
                return rows[:1], np.zeros(rows.shape[0], np.int64)
            u, inverse = np.unique(rows, axis=0, return_inverse=True)
            return u, inverse.reshape(-1)

        letters = np.asarray(letters, np.int64)
        prefixes, p_index = unique(letters[:, :prefix_len])
        cycles, c_index = unique(letters[:, prefix_len:])
        return cls(prefixes, cycles, p_index, c_index)

    @property
    def prefix_len(self) -> int:
        """``i``, the length of every prefix."""
        return self.prefixes.shape[1]

    @property
    def cycle_len(self) -> int:
        """``j``, the length of every cycle."""
        return self.cycles.shape[1]

    @property
    def size(self) -> int:
        """``W``, the number of words."""
        return self.prefix_index.shape[0]

    @property
    def letters(self) -> np.ndarray:
        """int64 ``[W, i + j]``: each word's prefix then cycle."""
        return np.concatenate([self.prefixes[self.prefix_index],
                               self.cycles[self.cycle_index]], axis=1)

    @property
    def succ(self) -> np.ndarray:
        """int64 ``[n]``: the position after each position (the last goes back to the loop)."""
        n = self.prefix_len + self.cycle_len
        return np.array(list(range(1, n)) + [self.prefix_len], dtype=np.int64)

    def word(self, w: int) -> tuple[list[int], list[int]]:
        """Word ``w`` as ``(prefix, cycle)`` lists of int letters."""
        return (self.prefixes[self.prefix_index[w]].tolist(),
                self.cycles[self.cycle_index[w]].tolist())


def _primitive_count(m: int, j: int) -> int:
    """Number of primitive words of length ``j`` over ``m`` letters (Möbius inversion)."""
    total = 0
    for d in range(1, j + 1):
        if j % d == 0:
            total += _mobius(d) * m ** (j // d)
    return total


def _mobius(n: int) -> int:
    out, p = 1, 2
    while p * p <= n:
        if n % p == 0:
            n //= p
            if n % p == 0:
                return 0
            out = -out
        p += 1
    return -out if n > 1 else out


def count_words(n_props: int, max_len: int) -> int:
    """How many canonical lasso words of length at most ``max_len`` there are."""
    m = 1 << n_props
    total = 0
    for j in range(1, max_len + 1):
        primitive = _primitive_count(m, j)
        total += primitive  # empty prefix
        for i in range(1, max_len - j + 1):
            total += primitive * (m - 1) * m ** (i - 1)
    return total


def _all_sequences(m: int, length: int) -> np.ndarray:
    """int64 ``[m**length, length]``: every sequence of ``length`` letters below ``m``."""
    codes = np.arange(m**length, dtype=np.int64)
    digits = [(codes // m**k) % m for k in reversed(range(length))]
    return np.stack(digits, axis=1) if digits else np.zeros((1, 0), np.int64)


def primitive_cycles(n_props: int, length: int) -> np.ndarray:
    """int64 ``[C, length]``: the words of ``length`` letters that are not a
    power of a shorter word."""
    seq = _all_sequences(1 << n_props, length)
    keep = np.ones(seq.shape[0], bool)
    for d in range(1, length):
        if length % d == 0:  # a power of a word of length d equals its rotation by d
            keep &= (seq != np.roll(seq, d, axis=1)).any(axis=1)
    return seq[keep]


def lasso_words(n_props: int, max_len: int) -> Iterator[LassoBatch]:
    """The canonical lasso words of length ``1 .. max_len`` over ``n_props``
    propositions, one batch per shape ``(|prefix|, |cycle|)``."""
    m = 1 << n_props
    cycles_of = {j: primitive_cycles(n_props, j) for j in range(1, max_len + 1)}
    for total in range(1, max_len + 1):
        for j in range(1, total + 1):
            i = total - j
            prefixes, cycles = _all_sequences(m, i), cycles_of[j]
            p_index, c_index = np.meshgrid(np.arange(prefixes.shape[0]),
                                           np.arange(cycles.shape[0]), indexing="ij")
            p_index, c_index = p_index.reshape(-1), c_index.reshape(-1)
            if i:  # the prefix may not end like the cycle (it would roll into it)
                keep = prefixes[p_index, -1] != cycles[c_index, -1]
                p_index, c_index = p_index[keep], c_index[keep]
            if p_index.size:
                yield LassoBatch(prefixes, cycles, p_index, c_index)


def max_length_for(n_props: int, budget: int, longest: int = 8) -> int:
    """The largest length ``L`` in ``1 .. longest`` whose canonical words number at
    most ``budget`` (1 if even length 1 exceeds it)."""
    length = 1
    while length < longest and count_words(n_props, length + 1) <= budget:
        length += 1
    return length
