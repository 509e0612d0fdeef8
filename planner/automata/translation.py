"""LTL to state-based Büchi automaton, in process (no external tool).

Pipeline (Gastin & Oddoux 2001, with the reductions of Spot and LTL2BA):

1. :func:`planner.formulas.simplify` rewrites the formula (NNF, eventual/universal
   rules, syntactic implication); top-level conjuncts that are valid and
   disjuncts that are unsatisfiable are dropped after an emptiness check of
   their own automaton (Spot's containment checks, at the top level only);
2. :mod:`planner.automata.vwaa` builds a very weak alternating automaton;
3. :mod:`planner.automata.tgba` turns it into a transition-based generalised Büchi
   automaton, merged by bisimulation (:mod:`planner.automata.reduce`);
4. :mod:`planner.automata.degen` degeneralises it SCC by SCC into state-based Büchi
   automata (one per order of acceptance sets tried);
5. :func:`planner.automata.reduce.reduce_buchi` trims and reduces them (bisimulation,
   direct simulation); the smallest is returned.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

from planner.automata.buchi import Buchi, Edge, is_empty
from planner.automata.degen import (
    degeneralizations,
    degeneralize_any_order,
    degeneralize_each_order,
)
from planner.automata.reduce import merge_bisimilar_tgba, reduce_buchi
from planner.automata.sequences import sequence_automaton
from planner.automata.tgba import TGBA, build_tgba
from planner.automata.vwaa import VWAA, build_vwaa
from planner.errors import PropositionError
from planner.formulas import And, Formula, Or, atomic_propositions, negate, parse, simplify
from planner.formulas.ast import Binary, Prop, Unary
from planner.formulas.deep import call_deep
from planner.formulas.implication import is_boolean
from planner.formulas.simplifier import mk_and, mk_or, operands


def translate(formula: str | Formula, props: Sequence[str] | None = None) -> Buchi:
    """A state-based Büchi automaton accepting exactly the words satisfying ``formula``.

    Args:
        formula: a formula or its text in Spot's syntax.
        props: the automaton's propositions, in bit order (bit ``i`` of a
            letter is ``props[i]``); must contain every proposition of the
            formula and may contain more. Default: the formula's propositions,
            sorted.

    Returns:
        The automaton; an unsatisfiable formula gives one state and no edge.

    Raises:
        LTLSyntaxError: if ``formula`` is text that does not parse.
        PropositionError: if ``props`` lacks a proposition of the formula or repeats one.
    """
    f = parse(formula) if isinstance(formula, str) else formula
    used = atomic_propositions(f)
    if props is None:
        props = used
    props = tuple(props)
    if len(set(props)) != len(props):
        raise PropositionError(f"repeated propositions in {props}")
    missing = sorted(set(used) - set(props))
    if missing:
        raise PropositionError(
            f"propositions of the formula missing from props: {', '.join(missing)}")
    fast = sequence_automaton(f, props)  # F-sequences and their negations, directly
    if fast is not None:
        return fast
    return call_deep(f._depth, _translate_formula, f, props)


def translate_any_order(formula: str | Formula, props: Sequence[str] | None = None) -> Buchi:
    """:func:`translate` for planning: where an accepting SCC tracks several acceptance
    sets (``GF a & GF b & GF c``), an automaton whose runs may meet them in any order
    (:func:`planner.automata.degen.degeneralize_any_order`), so that a planner chooses
    the order of a cycle by its weights as it chooses a prefix; the automaton of
    :func:`translate` otherwise. Same language, same arguments and errors."""
    f = parse(formula) if isinstance(formula, str) else formula
    default = translate(f, props)
    if _single_order(f, default):
        return default
    return call_deep(f._depth, _translate_formula, f, default.props, "any") or default


def translate_each_order(formula: str | Formula, props: Sequence[str] | None = None
                         ) -> tuple[Buchi, ...]:
    """Automata with the language of ``formula``, one per order in which a run meets the
    acceptance sets (:func:`planner.automata.degen.degeneralize_each_order`): the most
    accepting visits over them counts the rounds of ``GF a & GF b & GF c`` made in any
    one order. Just :func:`translate`'s automaton where the order cannot matter."""
    f = parse(formula) if isinstance(formula, str) else formula
    default = translate(f, props)
    if _single_order(f, default):
        return (default,)
    return call_deep(f._depth, _translate_formula, f, default.props, "each") or (default,)


def _single_order(f: Formula, b: Buchi) -> bool:
    """Whether ``f`` (translated to ``b``) is known to need no order of acceptance sets
    without building its TGBA: an empty automaton, or an F-sequence (or its negation),
    whose automaton :mod:`planner.automata.sequences` builds directly."""
    return (b.n_states <= 1 and not b.edges) or sequence_automaton(f, b.props) is not None


def _translate_formula(f: Formula, props: tuple[str, ...], variant: str = ""):
    """:func:`translate` (``variant`` ``""``), ``"any"`` or ``"each"`` order, cached per
    formula shape; None where the variant is not built."""
    shape, names = _shape(f)
    placeholders = tuple(_PLACEHOLDER.format(i) for i in range(len(names)))
    if variant == "each":
        each = _translate_each_order(shape, placeholders)
        return None if each is None else tuple(_rename(b, names, props) for b in each)
    b = (_translate_any_order if variant == "any" else _translate)(shape, placeholders)
    return None if b is None else _rename(b, names, props)


_PLACEHOLDER = "p{}"


def _shape(f: Formula) -> tuple[Formula, tuple[str, ...]]:
    """``f`` with its propositions renamed ``p0, p1, …`` in order of first appearance
    (left to right), and the original names in that order. Formulas that differ
    only in their proposition names (``F(a & F b)``, ``F(c & F d)``) share a shape,
    and so one translation."""
    names: dict[str, str] = {}

    def walk(g: Formula) -> Formula:
        if isinstance(g, Prop):
            return Prop(names.setdefault(g.name, _PLACEHOLDER.format(len(names))))
        if isinstance(g, Unary):
            return type(g)(walk(g.arg))
        if isinstance(g, Binary):
            left = walk(g.left)
            return type(g)(left, walk(g.right))
        return g

    shape = walk(f)
    return shape, tuple(names)


def _rename(b: Buchi, names: tuple[str, ...], props: tuple[str, ...]) -> Buchi:
    """The automaton ``b`` over placeholders, with placeholder ``i`` = ``names[i]``
    re-expressed over ``props`` (bit ``j`` = ``props[j]``)."""
    bit = [1 << props.index(n) for n in names]

    def mask(m: int) -> int:
        return sum(bit[i] for i in range(len(bit)) if m >> i & 1)

    edges = tuple(sorted(Edge(e.src, e.dst, mask(e.pos), mask(e.neg)) for e in b.edges))
    return Buchi(props, b.n_states, b.init, b.accepting, edges)


@lru_cache(maxsize=2048)
def _translate(f: Formula, props: tuple[str, ...]) -> Buchi:
    """Steps 1 to 5, once per formula shape (see :func:`_shape`): automata are
    immutable, and the planner, the monitor and the conjunction split ask for
    the same ones."""
    return _degeneralized(_tgba(f, props))


@lru_cache(maxsize=512)
def _translate_any_order(f: Formula, props: tuple[str, ...]) -> Buchi | None:
    """The any-order automaton of a formula shape (trimmed and reduced), or None
    where the level copies lose no order (see :func:`translate_any_order`)."""
    b = degeneralize_any_order(_tgba(f, props))
    return None if b is None else reduce_buchi(b)


@lru_cache(maxsize=512)
def _translate_each_order(f: Formula, props: tuple[str, ...]) -> tuple[Buchi, ...] | None:
    """The automata of :func:`translate_each_order` of a formula shape (reduced), or None."""
    each = degeneralize_each_order(_tgba(f, props))
    return None if each is None else tuple(reduce_buchi(b) for b in each)


@lru_cache(maxsize=512)
def _tgba(f: Formula, props: tuple[str, ...]) -> TGBA:
    """Steps 1 to 3 of a formula shape: the merged TGBA that :func:`_translate` and
    the any-order and each-order variants degeneralise (built once for all three)."""
    return _merged_tgba(_drop_trivial_parts(simplify(f), props), props)


def _merged_tgba(f: Formula, props: tuple[str, ...]) -> TGBA:
    """Steps 2 and 3 for a simplified formula ``f``."""
    return merge_bisimilar_tgba(build_tgba(build_vwaa(f, props)))


def _degeneralized(tgba: TGBA) -> Buchi:
    """Steps 4 and 5: the smallest reduced degeneralisation."""
    candidates = [reduce_buchi(b) for b in degeneralizations(tgba)]
    return min(candidates, key=lambda b: (b.n_states, len(b.edges)))


def _automaton(f: Formula, props: tuple[str, ...]) -> Buchi:
    """Steps 2 to 5 for a simplified formula ``f``."""
    return _degeneralized(_merged_tgba(f, props))


@dataclass(frozen=True)
class Stages:
    """Every intermediate result of the translation of one formula (for checks:
    each must have the formula's language).

    Attributes:
        simplified: step 1's rewriting of the formula.
        pruned: ``simplified`` less its trivial top-level parts.
        vwaa: step 2.
        tgba: step 3 before, and ``merged`` after, the bisimulation merge.
        degeneralized: step 4, one automaton per order of acceptance sets.
        reduced: step 5 applied to each of ``degeneralized``.
        result: the smallest of ``reduced`` (what :func:`translate` returns,
            up to proposition names).
    """

    simplified: Formula
    pruned: Formula
    vwaa: VWAA
    tgba: TGBA
    merged: TGBA
    degeneralized: tuple[Buchi, ...]
    reduced: tuple[Buchi, ...]
    result: Buchi


def stages(formula: str | Formula, props: Sequence[str] | None = None) -> Stages:
    """Run the pipeline of :func:`translate` step by step and keep every result
    (no cache, no renaming of propositions)."""
    f = parse(formula) if isinstance(formula, str) else formula
    props = tuple(atomic_propositions(f) if props is None else props)
    return call_deep(f._depth, _stages, f, props)


def _stages(f: Formula, props: tuple[str, ...]) -> Stages:
    simplified = simplify(f)
    pruned = _drop_trivial_parts(simplified, props)
    vwaa = build_vwaa(pruned, props)
    tgba = build_tgba(vwaa)
    merged = merge_bisimilar_tgba(tgba)
    degeneralized = tuple(degeneralizations(merged))
    reduced = tuple(reduce_buchi(b) for b in degeneralized)
    result = min(reduced, key=lambda b: (b.n_states, len(b.edges)))
    return Stages(simplified, pruned, vwaa, tgba, merged, degeneralized, reduced, result)


def _drop_trivial_parts(f: Formula, props: tuple[str, ...]) -> Formula:
    """Drop the top-level conjuncts that are valid and the top-level disjuncts
    that are unsatisfiable, as shown by the emptiness of an automaton.

    Only disjunctions inside a conjunction (and conjunctions inside a
    disjunction) are checked: the shapes where rewriting misses tautologies
    such as ``(X a U b) | X(!b W !a)``.
    """
    if isinstance(f, And):
        kept = [g for g in operands(And, f) if not (isinstance(g, Or) and _valid(g, props))]
        return f if kept == operands(And, f) else mk_and(kept)
    if isinstance(f, Or):
        kept = [g for g in operands(Or, f) if not (isinstance(g, And) and _valid(negate(g), props))]
        return f if kept == operands(Or, f) else mk_or(kept)
    return f


def _valid(f: Formula, props: tuple[str, ...]) -> bool:
    """Whether the temporal formula ``f`` holds on every word (Boolean ones
    are left to the rewriting, which decides them)."""
    return not is_boolean(f) and is_empty(_automaton(simplify(negate(f)), props))
