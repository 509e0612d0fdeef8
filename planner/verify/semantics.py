"""LTL truth on a batch of lasso words at once (NumPy), for exhaustive checks.

The same fixpoint semantics as :func:`planner.formulas.holds`, vectorised over
the words of a :class:`~planner.verify.words.LassoBatch`: each subformula
becomes a bool array ``[W, n]`` (word, position), ``U``/``M``/``F`` least and
``R``/``W``/``G`` greatest fixpoints of their one-step expansions. Tests
check it against :func:`~planner.formulas.holds` word by word.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planner.formulas.ast import (
    And,
    Equiv,
    FalseF,
    Finally,
    Formula,
    Globally,
    Implies,
    Next,
    Not,
    Or,
    Prop,
    Release,
    StrongRelease,
    TrueF,
    Until,
    WeakUntil,
    Xor,
)
from planner.verify.words import LassoBatch


def _fixpoint(f: np.ndarray, g: np.ndarray, succ: np.ndarray, until: bool,
              start: bool) -> np.ndarray:
    """Solve ``v = g | (f & v∘succ)`` (``until``) or ``v = g & (f | v∘succ)``,
    iterating from ``v = start``; at most ``n + 1`` rounds."""
    v = np.full(g.shape, start)
    for _ in range(g.shape[1] + 1):
        nxt = v[:, succ]
        new = (g | (f & nxt)) if until else (g & (f | nxt))
        if np.array_equal(new, v):
            break
        v = new
    return v


def truth(f: Formula, batch: LassoBatch, props: Sequence[str]) -> np.ndarray:
    """bool ``[W]``: whether each word of ``batch`` satisfies ``f`` at position 0.

    Args:
        f: the formula (any operators).
        batch: the words; bit ``i`` of a letter is ``props[i]``.
        props: names of the letter bits; must contain the formula's propositions.
    """
    bit = {p: 1 << i for i, p in enumerate(props)}
    succ, letters = batch.succ, batch.letters
    memo: dict[Formula, np.ndarray] = {}

    def ev(g: Formula) -> np.ndarray:
        if g in memo:
            return memo[g]
        shape = letters.shape
        if isinstance(g, TrueF):
            v = np.ones(shape, bool)
        elif isinstance(g, FalseF):
            v = np.zeros(shape, bool)
        elif isinstance(g, Prop):
            v = (letters & bit[g.name]) != 0
        elif isinstance(g, Not):
            v = ~ev(g.arg)
        elif isinstance(g, Next):
            v = ev(g.arg)[:, succ]
        elif isinstance(g, Finally):
            v = _fixpoint(np.ones(shape, bool), ev(g.arg), succ, True, False)
        elif isinstance(g, Globally):
            v = _fixpoint(np.zeros(shape, bool), ev(g.arg), succ, False, True)
        else:
            a, b = ev(g.left), ev(g.right)  # type: ignore[attr-defined]
            v = _binary(g, a, b, succ)
        memo[g] = v
        return v

    return ev(f)[:, 0]


def _binary(g: Formula, a: np.ndarray, b: np.ndarray, succ: np.ndarray) -> np.ndarray:
    if isinstance(g, And):
        return a & b
    if isinstance(g, Or):
        return a | b
    if isinstance(g, Implies):
        return ~a | b
    if isinstance(g, Equiv):
        return a == b
    if isinstance(g, Xor):
        return a != b
    if isinstance(g, Until):
        return _fixpoint(a, b, succ, True, False)
    if isinstance(g, WeakUntil):
        return _fixpoint(a, b, succ, True, True)
    if isinstance(g, Release):
        return _fixpoint(a, b, succ, False, True)
    if isinstance(g, StrongRelease):
        return _fixpoint(a, b, succ, False, False)
    raise TypeError(f"not a formula: {g!r}")
