"""What a task is given as: an LTL formula (text or tree) or a Büchi automaton.

:func:`task_automaton` turns either into the automaton the monitor works on,
:func:`planning_automaton` into the one the planner works on (the same language; a
formula's acceptance sets may be met in any order), over a checked proposition
order; :func:`checked_props` and :func:`automaton_props` check that order.
"""

from __future__ import annotations

from collections.abc import Sequence

from planner.automata.buchi import Buchi, with_props
from planner.automata.translation import translate, translate_any_order
from planner.errors import UnknownPropositionError
from planner.formulas import Formula, atomic_propositions, parse, to_string

#: A task: formula text, a parsed formula, or an automaton (e.g. from :func:`planner.from_hoa`).
Spec = str | Formula | Buchi


def checked_props(f: Formula, props: Sequence[str] | None) -> tuple[str, ...]:
    """``props`` as a tuple (default: the formula's propositions, sorted).

    Raises:
        UnknownPropositionError: a proposition of ``f`` is not in ``props``.
    """
    if props is None:
        return atomic_propositions(f)
    props = tuple(props)
    unknown = [p for p in atomic_propositions(f) if p not in props]
    if unknown:
        raise UnknownPropositionError(
            f"unknown proposition{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} "
            f"in '{to_string(f)}'; known: {', '.join(props) or '(none)'}"
        )
    return props


def automaton_props(b: Buchi, props: Sequence[str] | None) -> tuple[str, ...]:
    """``props`` as a tuple (default: the automaton's own order).

    Raises:
        UnknownPropositionError: a proposition of ``b`` is not in ``props``.
    """
    if props is None:
        return b.props
    props = tuple(props)
    unknown = [p for p in b.props if p not in props]
    if unknown:
        raise UnknownPropositionError(
            f"unknown proposition{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} "
            f"in the automaton; known: {', '.join(props) or '(none)'}"
        )
    return props


def describe(spec: Spec) -> str:
    """The task as messages name it: ``'F a'``, or ``the automaton``."""
    if isinstance(spec, Buchi):
        return f"the automaton ({spec.n_states} states)"
    return f"'{spec if isinstance(spec, str) else to_string(spec)}'"


def task_automaton(spec: Spec, props: Sequence[str] | None) -> Buchi:
    """The Büchi automaton of ``spec`` over the proposition order ``props``
    (default: the formula's propositions sorted, or the automaton's own).

    Raises:
        LTLSyntaxError: formula text that does not parse.
        UnknownPropositionError: a proposition of ``spec`` is not in ``props``.
    """
    if isinstance(spec, Buchi):
        return with_props(spec, automaton_props(spec, props))
    f = parse(spec) if isinstance(spec, str) else spec
    return translate(f, checked_props(f, props))


def planning_automaton(spec: Spec, props: Sequence[str] | None) -> Buchi:
    """:func:`task_automaton` for the planner: a formula whose automaton tracks several
    acceptance sets (``GF a & GF b & GF c``) gets the automaton that meets them in any
    order (:func:`planner.automata.translation.translate_any_order`), so that the
    cycle's order is chosen by the values; an automaton is taken as given.

    Raises:
        as :func:`task_automaton`.
    """
    if isinstance(spec, Buchi):
        return task_automaton(spec, props)
    f = parse(spec) if isinstance(spec, str) else spec
    return translate_any_order(f, checked_props(f, props))
