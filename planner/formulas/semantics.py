"""Reference semantics of LTL on lasso words ``prefix · cycle^ω``.

A lasso word has finitely many distinct suffixes: positions ``0 .. n-1`` with
``n = len(prefix) + len(cycle)``, where the successor of the last position is
``len(prefix)``. Every subformula is evaluated to its truth value at each of
these positions; ``U`` and ``M`` are least fixpoints and ``R``, ``W``, ``G``
greatest fixpoints of their one-step expansions, iterated to stability.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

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
from planner.formulas.deep import call_deep
from planner.formulas.parser import parse

Letter = Collection[str]


def _fixpoint(
    n: int, succ: list[int], start: bool, step: tuple[list[bool], list[bool]], until: bool
) -> list[bool]:
    """Solve ``v[i] = g[i] or (f[i] and v[succ i])`` (``until``) or the dual
    ``v[i] = g[i] and (f[i] or v[succ i])``, from ``v = [start] * n``."""
    f, g = step
    v = [start] * n
    changed = True
    while changed:
        changed = False
        for i in reversed(range(n)):
            nxt = v[succ[i]]
            new = (g[i] or (f[i] and nxt)) if until else (g[i] and (f[i] or nxt))
            if new != v[i]:
                v[i] = new
                changed = True
    return v


def _evaluate(
    f: Formula, letters: Sequence[Letter], succ: list[int], memo: dict[Formula, list[bool]]
) -> list[bool]:
    if f in memo:
        return memo[f]
    n = len(letters)
    if isinstance(f, TrueF):
        v = [True] * n
    elif isinstance(f, FalseF):
        v = [False] * n
    elif isinstance(f, Prop):
        v = [f.name in letter for letter in letters]
    elif isinstance(f, Not):
        v = [not x for x in _evaluate(f.arg, letters, succ, memo)]
    elif isinstance(f, Next):
        a = _evaluate(f.arg, letters, succ, memo)
        v = [a[succ[i]] for i in range(n)]
    elif isinstance(f, Finally):
        v = _fixpoint(n, succ, False, ([True] * n, _evaluate(f.arg, letters, succ, memo)), True)
    elif isinstance(f, Globally):
        v = _fixpoint(n, succ, True, ([False] * n, _evaluate(f.arg, letters, succ, memo)), False)
    else:
        a = _evaluate(f.left, letters, succ, memo)  # type: ignore[attr-defined]
        b = _evaluate(f.right, letters, succ, memo)  # type: ignore[attr-defined]
        if isinstance(f, And):
            v = [x and y for x, y in zip(a, b, strict=True)]
        elif isinstance(f, Or):
            v = [x or y for x, y in zip(a, b, strict=True)]
        elif isinstance(f, Implies):
            v = [(not x) or y for x, y in zip(a, b, strict=True)]
        elif isinstance(f, Equiv):
            v = [x == y for x, y in zip(a, b, strict=True)]
        elif isinstance(f, Xor):
            v = [x != y for x, y in zip(a, b, strict=True)]
        elif isinstance(f, Until):
            v = _fixpoint(n, succ, False, (a, b), True)
        elif isinstance(f, WeakUntil):
            v = _fixpoint(n, succ, True, (a, b), True)
        elif isinstance(f, Release):
            v = _fixpoint(n, succ, True, (a, b), False)
        elif isinstance(f, StrongRelease):
            v = _fixpoint(n, succ, False, (a, b), False)
        else:
            raise TypeError(f"not a formula: {f!r}")
    memo[f] = v
    return v


def holds(formula: Formula | str, prefix: Sequence[Letter], cycle: Sequence[Letter]) -> bool:
    """Whether the lasso word ``prefix · cycle^ω`` satisfies ``formula``.

    Args:
        formula: a formula or its text.
        prefix: the letters before the loop; each letter is the collection of
            the names of the propositions that hold (a ``set``, ``frozenset``...).
        cycle: the letters repeated forever; must not be empty.

    Returns:
        True iff the word satisfies the formula at position 0.
    """
    if isinstance(formula, str):
        formula = parse(formula)
    if not cycle:
        raise ValueError("the cycle of a lasso word must not be empty")
    letters = list(prefix) + list(cycle)
    n = len(letters)
    succ = list(range(1, n)) + [len(prefix)]
    return call_deep(formula._depth, _evaluate, formula, letters, succ, {})[0]
