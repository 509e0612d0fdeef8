"""Equivalence-preserving rewriting of LTL formulas (in the manner of Spot).

The formula is put in negation normal form and rebuilt bottom-up through
smart constructors that apply, until nothing changes:

* constant absorption, idempotence, complements (``a & !a``), ``X true``;
* the basic rules of Spot (``F X f = X F f``, ``F(f U g) = F g``,
  ``G(f W g) = G(f | g)``, ``X f & X g = X(f & g)``, ``F f | F g = F(f | g)``,
  ``(f U g) & (h U g) = (f & h) U g``, ``G f | (f U g) = f W g`` ...);
* the rules for pure eventualities ``e`` and purely universal formulas ``u``
  (``F e = e``, ``f U e = e``, ``G u = u``, ``f R u = u``, ``X q = q``,
  ``G(f | q) = G f | q``, ``F f | q = F(f | q)``, ``F f & q = F(f & q)``,
  ``GF(f & e) = GF f & G e``,
  ``FG(f | u) = FG f | F u``, ``G f | F(!f & e) = f W (!f & e)``);
* rules based on syntactic implication (``f | g = g`` when ``f`` implies ``g``,
  ``f U g = F g`` when ``!f`` implies ``g``, ...).

The result is in negation normal form. Conjunctions under ``G`` are split
(``G(f & g) = G f & G g``) and disjunctions are gathered under ``F``, the
shapes that give small automata.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from functools import lru_cache

from planner.formulas.ast import (
    FALSE,
    TRUE,
    And,
    Binary,
    FalseF,
    Finally,
    Formula,
    Globally,
    Next,
    Or,
    Release,
    StrongRelease,
    TrueF,
    Until,
    WeakUntil,
    negate,
    nnf,
)
from planner.formulas.deep import deep
from planner.formulas.implication import implies, is_eventual, is_suspendable, is_universal

_CACHE = 1 << 16


@deep
def simplify(f: Formula) -> Formula:
    """An equivalent, usually smaller formula, in negation normal form.

    Args:
        f: any formula.

    Returns:
        The rewritten formula, e.g. ``GFa & GFb`` for ``GF(a & XF b)``.
    """
    return _simplify(nnf(f))


@lru_cache(maxsize=_CACHE)
def _simplify(f: Formula) -> Formula:
    if isinstance(f, And | Or):
        parts = [_simplify(g) for g in operands(type(f), f)]
        return mk_and(parts) if isinstance(f, And) else mk_or(parts)
    if isinstance(f, Next):
        return mk_next(_simplify(f.arg))
    if isinstance(f, Finally):
        return mk_finally(_simplify(f.arg))
    if isinstance(f, Globally):
        return mk_globally(_simplify(f.arg))
    if isinstance(f, Binary):
        return _BINARY[type(f)](_simplify(f.left), _simplify(f.right))
    return f  # constants and literals


def operands(op: type[Binary], f: Formula) -> list[Formula]:
    """The operands of a chain of ``op`` (``And`` or ``Or``), left to right;
    ``[f]`` if ``f`` is not an ``op`` node."""
    out: list[Formula] = []
    stack = [f]
    while stack:
        g = stack.pop()
        if isinstance(g, op):
            stack.extend((g.right, g.left))
        else:
            out.append(g)
    return out


def _chain(op: type[Binary], items: Iterable[Formula]) -> Formula:
    result: Formula | None = None
    for g in items:
        result = g if result is None else op(result, g)
    assert result is not None
    return result


# ---------------------------------------------------------------- unary ----


def mk_next(a: Formula) -> Formula:
    """``X a``, simplified."""
    if isinstance(a, TrueF | FalseF) or is_suspendable(a):
        return a
    return Next(a)


def mk_finally(a: Formula) -> Formula:
    """``F a``, simplified."""
    if is_eventual(a):
        return a
    if isinstance(a, Next):
        return mk_next(mk_finally(a.arg))
    if isinstance(a, Until):
        return mk_finally(a.right)
    if isinstance(a, StrongRelease):
        return mk_finally(mk_and([a.left, a.right]))
    if isinstance(a, Globally) and isinstance(a.arg, Or):  # FG(f | u) = FG f | F u
        parts = operands(Or, a.arg)
        universal = [g for g in parts if is_universal(g)]
        if universal and len(universal) < len(parts):
            rest = mk_or([g for g in parts if not is_universal(g)])
            return mk_or([mk_finally(mk_globally(rest))] + [mk_finally(u) for u in universal])
    return Finally(a)


def mk_globally(a: Formula) -> Formula:
    """``G a``, simplified."""
    if is_universal(a):
        return a
    if isinstance(a, Next):
        return mk_next(mk_globally(a.arg))
    if isinstance(a, Release):
        return mk_globally(a.right)
    if isinstance(a, WeakUntil):
        return mk_globally(mk_or([a.left, a.right]))
    if isinstance(a, And):
        return mk_and([mk_globally(g) for g in operands(And, a)])
    if isinstance(a, Or):  # G(f | q) = G f | q
        parts = operands(Or, a)
        suspendable = [g for g in parts if is_suspendable(g)]
        if suspendable:
            rest = mk_or([g for g in parts if not is_suspendable(g)])
            return mk_or([mk_globally(rest)] + suspendable)
    if isinstance(a, Finally) and isinstance(a.arg, And):  # GF(f & e) = GF f & G e
        parts = operands(And, a.arg)
        eventual = [g for g in parts if is_eventual(g)]
        if eventual:
            rest = mk_and([g for g in parts if not is_eventual(g)])
            return mk_and([mk_globally(mk_finally(rest))] + [mk_globally(e) for e in eventual])
    return Globally(a)


# --------------------------------------------------------------- binary ----


def mk_until(a: Formula, b: Formula) -> Formula:
    """``a U b``, simplified."""
    if isinstance(b, TrueF | FalseF) or isinstance(a, FalseF) or a == b or is_eventual(b):
        return b
    if isinstance(a, TrueF) or implies(negate(a), b):
        return mk_finally(b)
    if implies(a, b):
        return b
    if isinstance(a, Next) and isinstance(b, Next):
        return mk_next(mk_until(a.arg, b.arg))
    if b == Globally(a):
        return b
    if isinstance(b, Or) and Globally(a) in operands(Or, b):  # f U (g | G f) = f W g
        return mk_weak_until(a, mk_or([g for g in operands(Or, b) if g != Globally(a)]))
    if isinstance(b, And) and a in operands(And, b):  # f U (g & f) = g M f
        return mk_strong_release(mk_and([g for g in operands(And, b) if g != a]), a)
    if isinstance(b, Until | WeakUntil) and implies(a, b.left):  # f U (g U h) = g U h
        return b
    if isinstance(b, Until) and implies(b.left, a):  # f U (g U h) = f U h
        return mk_until(a, b.right)
    return Until(a, b)


def mk_release(a: Formula, b: Formula) -> Formula:
    """``a R b``, simplified."""
    if isinstance(b, TrueF | FalseF) or isinstance(a, TrueF) or a == b or is_universal(b):
        return b
    if isinstance(a, FalseF) or implies(b, negate(a)):
        return mk_globally(b)
    if implies(b, a):
        return b
    if isinstance(a, Next) and isinstance(b, Next):
        return mk_next(mk_release(a.arg, b.arg))
    if b == Finally(a):
        return b
    if isinstance(b, And) and Finally(a) in operands(And, b):  # f R (g & F f) = f M g
        return mk_strong_release(a, mk_and([g for g in operands(And, b) if g != Finally(a)]))
    if isinstance(b, Or) and a in operands(Or, b):  # f R (g | f) = g W f
        return mk_weak_until(mk_or([g for g in operands(Or, b) if g != a]), a)
    if isinstance(b, Release | StrongRelease) and implies(b.left, a):  # f R (g R h) = g R h
        return b
    if isinstance(b, Release) and implies(a, b.left):  # f R (g R h) = f R h
        return mk_release(a, b.right)
    return Release(a, b)


def mk_weak_until(a: Formula, b: Formula) -> Formula:
    """``a W b``, simplified."""
    if isinstance(b, TrueF) or isinstance(a, FalseF) or a == b:
        return b
    if isinstance(a, TrueF) or implies(negate(a), b):
        return TRUE
    if isinstance(b, FalseF):
        return mk_globally(a)
    if is_universal(a):
        return mk_or([a, b])
    if implies(a, b):
        return b
    if isinstance(a, Next) and isinstance(b, Next):
        return mk_next(mk_weak_until(a.arg, b.arg))
    if b == Globally(a):
        return b
    if isinstance(b, Or) and Globally(a) in operands(Or, b):
        return mk_weak_until(a, mk_or([g for g in operands(Or, b) if g != Globally(a)]))
    if isinstance(b, And) and a in operands(And, b):  # f W (g & f) = g R f
        return mk_release(mk_and([g for g in operands(And, b) if g != a]), a)
    if isinstance(b, WeakUntil) and implies(a, b.left):  # f W (g W h) = g W h
        return b
    if isinstance(b, Until | WeakUntil) and implies(b.left, a):  # f W (g U h) = f W h
        return mk_weak_until(a, b.right)
    return WeakUntil(a, b)


def mk_strong_release(a: Formula, b: Formula) -> Formula:
    """``a M b``, simplified."""
    if isinstance(b, FalseF) or isinstance(a, TrueF) or a == b:
        return b
    if isinstance(a, FalseF) or implies(b, negate(a)):
        return FALSE
    if isinstance(b, TrueF):
        return mk_finally(a)
    if is_eventual(a):
        return mk_and([a, b])
    if implies(b, a):
        return b
    if isinstance(a, Next) and isinstance(b, Next):
        return mk_next(mk_strong_release(a.arg, b.arg))
    if b == Finally(a):
        return b
    if isinstance(b, And) and Finally(a) in operands(And, b):
        return mk_strong_release(a, mk_and([g for g in operands(And, b) if g != Finally(a)]))
    if isinstance(b, Or) and a in operands(Or, b):  # f M (g | f) = g U f
        return mk_until(mk_or([g for g in operands(Or, b) if g != a]), a)
    if isinstance(b, StrongRelease) and implies(b.left, a):  # f M (g M h) = g M h
        return b
    if isinstance(b, StrongRelease | Release) and implies(a, b.left):  # f M (g R h) = f M h
        return mk_strong_release(a, b.right)
    return StrongRelease(a, b)


_BINARY: dict[type[Formula], Callable[[Formula, Formula], Formula]] = {
    Until: mk_until,
    Release: mk_release,
    WeakUntil: mk_weak_until,
    StrongRelease: mk_strong_release,
}

# ---------------------------------------------------------------- n-ary ----


def mk_and(items: Iterable[Formula]) -> Formula:
    """The conjunction of ``items``, simplified."""
    return _nary(And, tuple(items))


def mk_or(items: Iterable[Formula]) -> Formula:
    """The disjunction of ``items``, simplified."""
    return _nary(Or, tuple(items))


@lru_cache(maxsize=_CACHE)
def _nary(op: type[Binary], items: tuple[Formula, ...]) -> Formula:
    conj = op is And
    unit, zero = (TRUE, FALSE) if conj else (FALSE, TRUE)
    flat: list[Formula] = []
    for g in items:
        for h in operands(op, g):
            if h == zero:
                return zero
            if h != unit and h not in flat:
                flat.append(h)
    if not flat:
        return unit
    present = set(flat)
    if any(negate(g) in present for g in flat):
        return zero
    rewritten = _rewrite_nary(conj, flat)
    if rewritten is not None:
        return _nary(op, tuple(rewritten))
    return _chain(op, flat)


def _rewrite_nary(conj: bool, ops: list[Formula]) -> list[Formula] | None:
    """One rewriting step on the operands of a conjunction (``conj``) or a
    disjunction; None when no rule applies."""
    mk = mk_and if conj else mk_or
    zero = FALSE if conj else TRUE
    for i, f in enumerate(ops):
        for j, g in enumerate(ops):
            if i == j:
                continue
            # Keep the stronger (conjunction) or the weaker (disjunction) operand.
            if implies(f, g) if conj else implies(g, f):
                return ops[:j] + ops[j + 1 :]
            if implies(f, negate(g)) if conj else implies(negate(f), g):
                return [zero]
            merged = _merge_pair(conj, f, g)
            if merged is not None:
                rest = [h for k, h in enumerate(ops) if k not in (i, j)]
                return rest + [merged]
    # Gather X operands, and F (disjunction) or F-of-universal (conjunction) operands.
    nexts = [g for g in ops if isinstance(g, Next)]
    if len(nexts) >= 2:
        rest = [g for g in ops if not isinstance(g, Next)]
        return rest + [mk_next(mk([g.arg for g in nexts]))]
    if conj:
        fs = [g for g in ops if isinstance(g, Finally) and is_universal(g.arg)]
        if len(fs) >= 2:  # F u1 & F u2 = F(u1 & u2)
            return [g for g in ops if g not in fs] + [mk_finally(mk_and([g.arg for g in fs]))]
        first = next((g for g in ops if isinstance(g, Finally)), None)
        suspendable = [g for g in ops if g is not first and is_suspendable(g)]
        if first is not None and suspendable:  # F f & q = F(f & q): q waits for f
            rest = [g for g in ops if g is not first and g not in suspendable]
            return rest + [mk_finally(mk_and([first.arg] + suspendable))]
    else:
        fs = [g for g in ops if isinstance(g, Finally)]
        if len(fs) >= 2:
            return [g for g in ops if g not in fs] + [mk_finally(mk_or([g.arg for g in fs]))]
        if fs and len(ops) >= 2 and all(g in fs or is_suspendable(g) for g in ops):
            # F f | q = F(f | q) for suspendable q: one waiting state for all
            return [mk_finally(mk_or([g.arg if g in fs else g for g in ops]))]
        gs = [g for g in ops if isinstance(g, Globally) and is_eventual(g.arg)]
        if len(gs) >= 2:  # G e1 | G e2 = G(e1 | e2)
            return [g for g in ops if g not in gs] + [mk_globally(mk_or([g.arg for g in gs]))]
    # q & X f = X(q & f), q | X f = X(q | f) for suspendable q.
    if len(nexts) == 1:
        suspendable = [g for g in ops if is_suspendable(g)]
        if suspendable:
            rest = [g for g in ops if g is not nexts[0] and g not in suspendable]
            return rest + [mk_next(mk([nexts[0].arg] + suspendable))]
    return None


def _first_then(
    op: type[Binary], first: Formula, g: Formula, closed: Callable[[Formula], bool]
) -> bool:
    """Whether ``g`` is ``first`` combined by ``op`` with operands that are all
    ``closed`` (pure eventualities for ``And``, purely universal for ``Or``).

    Then ``F g`` is reached at the first position where ``first`` holds, which
    gives ``G f | F(!f & e) = f W (!f & e)`` and its dual."""
    parts = operands(op, g)
    return first in parts and all(closed(h) for h in parts if h != first)


def _merge_pair(conj: bool, f: Formula, g: Formula) -> Formula | None:
    """Merge two operands of a conjunction (``conj``) or disjunction into one."""
    if not (isinstance(f, Binary) and isinstance(g, Binary)):
        if conj and isinstance(f, Finally) and isinstance(g, Until | WeakUntil):
            if g.right == f.arg:  # F g & (f U g) = f U g;  F g & (f W g) = f U g
                return mk_until(g.left, g.right)
        if conj and isinstance(f, Finally) and isinstance(g, Release | StrongRelease):
            if g.left == f.arg:  # F f & (f R g) = f M g
                return mk_strong_release(g.left, g.right)
        if not conj and isinstance(f, Globally) and isinstance(g, Until | WeakUntil):
            if g.left == f.arg:  # G f | (f U g) = f W g
                return mk_weak_until(g.left, g.right)
        if not conj and isinstance(f, Globally) and isinstance(g, Release | StrongRelease):
            if g.right == f.arg:  # G g | (f M g) = f R g
                return mk_release(g.left, g.right)
        if not conj and isinstance(f, Globally) and isinstance(g, Finally):
            if _first_then(And, negate(f.arg), g.arg, is_eventual):  # G f | F(!f & e)
                return mk_weak_until(f.arg, g.arg)  # = f W (!f & e)
        if conj and isinstance(f, Finally) and isinstance(g, Globally):
            if _first_then(Or, negate(f.arg), g.arg, is_universal):  # F f & G(!f | u)
                return mk_strong_release(f.arg, g.arg)  # = f M (!f | u)
        return None
    a, b, c, d = f.left, f.right, g.left, g.right
    tf, tg = type(f), type(g)
    if conj:
        if tf in (Until, WeakUntil) and tg in (Until, WeakUntil) and b == d:
            both_weak = tf is WeakUntil and tg is WeakUntil
            return (mk_weak_until if both_weak else mk_until)(mk_and([a, c]), b)
        if tf in (Release, StrongRelease) and tg in (Release, StrongRelease) and a == c:
            both_weak = tf is Release and tg is Release
            return (mk_release if both_weak else mk_strong_release)(a, mk_and([b, d]))
    else:
        if tf in (Until, WeakUntil) and tg in (Until, WeakUntil) and a == c:
            both_strong = tf is Until and tg is Until
            return (mk_until if both_strong else mk_weak_until)(a, mk_or([b, d]))
        if tf in (Release, StrongRelease) and tg in (Release, StrongRelease) and b == d:
            both_strong = tf is StrongRelease and tg is StrongRelease
            return (mk_strong_release if both_strong else mk_release)(mk_or([a, c]), b)
    return None

