"""Exhaustive differential check of the translator on bounded lasso words.

:func:`check` takes a formula ``f`` over ``n`` propositions and every
canonical lasso word of length at most ``L`` over them
(:mod:`planner.verify.words`), computes the truth of ``f`` on each with the
reference semantics (:mod:`planner.verify.semantics`, checked against
:func:`planner.formulas.holds` by the tests) and compares it with every step
of the translation (:func:`planner.automata.translation.stages`):

``simplified``, ``pruned``
    the rewritten formulas (same truth);
``vwaa``, ``tgba``, ``tgba-bisim``
    the alternating automaton, the TGBA, the TGBA after the bisimulation merge;
``degen-i``, ``reduced-i``
    each degeneralisation, and the reduction of each (trim, bisimulation or
    direct simulation);
``translate``, ``translate-negation``
    :func:`planner.translate` of ``f`` and of ``!f``: exactly one accepts;
``hoa``, ``hoa-tgba``
    ``from_hoa(to_hoa(...))`` of the final Büchi automaton and of the TGBA
    (transition-based generalised Büchi, degeneralised on the way in).

Each stage is compared with the truth, so the first stage that disagrees is
the step that changed the language.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from planner.automata.buchi import Buchi
from planner.automata.hoa import from_hoa, to_hoa
from planner.automata.translation import stages, translate
from planner.automata.vwaa import VWAA
from planner.formulas.ast import Formula, Not, atomic_propositions
from planner.formulas.parser import parse
from planner.verify.acceptance import Acceptor, vwaa_accepts
from planner.verify.semantics import truth
from planner.verify.words import LassoBatch, lasso_words, max_length_for

#: Words per formula for up to 3 propositions (see :func:`default_bound`).
WORD_BUDGET = 16_000


def default_bound(n_props: int) -> int:
    """The release bound on ``|prefix| + |cycle|`` for ``n_props`` propositions:
    the longest length with at most :data:`WORD_BUDGET` canonical words for 0–3
    propositions (8, 8, 5, 4: 1, 1 716, 4 732, 15 744 words), 3 for 4–6
    (12 016, 97 248, 782 272 words), 2 beyond."""
    if n_props <= 3:
        return max_length_for(n_props, WORD_BUDGET)
    return 3 if n_props <= 6 else 2


@dataclass(frozen=True)
class Disagreement:
    """A word on which a stage of the translation disagrees with the formula.

    Attributes:
        stage: the stage's name (see the module docstring).
        prefix, cycle: the word, letters as sorted tuples of proposition names.
        expected: the formula's truth on the word (for ``translate-negation``:
            the truth of ``!f``).
    """

    stage: str
    prefix: tuple[tuple[str, ...], ...]
    cycle: tuple[tuple[str, ...], ...]
    expected: bool

    def __str__(self) -> str:
        def letters(word: tuple[tuple[str, ...], ...]) -> str:
            return "".join("{" + ",".join(x) + "}" for x in word)

        verdict = "accepts a word outside" if not self.expected else "rejects a word of"
        return f"{self.stage} {verdict} the language: {letters(self.prefix)}" \
               f"({letters(self.cycle)})^ω"


@dataclass
class Report:
    """The outcome of :func:`check` for one formula.

    Attributes:
        formula: the formula, as text.
        props: its propositions (the letters' bits, in order).
        bound: the maximal lasso length checked.
        words: how many words were checked.
        disagreements: at most one per stage (the first word found).
    """

    formula: str
    props: tuple[str, ...]
    bound: int
    words: int = 0
    disagreements: list[Disagreement] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """No stage disagrees."""
        return not self.disagreements


@dataclass(frozen=True)
class _Stage:
    name: str
    accepts: Callable[[LassoBatch], np.ndarray]
    negated: bool = False  # accepts the negation of the formula


def _stages(f: Formula, props: tuple[str, ...]) -> list[_Stage]:
    """Every checked stage of the translation of ``f`` (see the module docstring)."""
    s = stages(f, props)
    acceptors: dict[Buchi, Acceptor] = {}  # equal automata (often) share one acceptor

    def buchi(b: Buchi) -> Acceptor:
        if b not in acceptors:
            acceptors[b] = Acceptor.of_buchi(b)
        return acceptors[b]

    out = [_Stage("simplified", _formula(s.simplified, props)),
           _Stage("pruned", _formula(s.pruned, props)),
           _Stage("vwaa", _vwaa(s.vwaa)),
           _Stage("tgba", Acceptor.of_tgba(s.tgba)),
           _Stage("tgba-bisim", Acceptor.of_tgba(s.merged))]
    for i, (d, r) in enumerate(zip(s.degeneralized, s.reduced, strict=True)):
        out.append(_Stage(f"degen-{i}", buchi(d)))
        out.append(_Stage(f"reduced-{i}", buchi(r)))
    final, negation = translate(f, props), translate(Not(f), props)
    hoa_tgba = from_hoa(to_hoa(s.merged))
    return out + [
        _Stage("translate", buchi(final)),
        _Stage("translate-negation", buchi(negation), negated=True),
        _Stage("hoa", buchi(from_hoa(to_hoa(final)))),
        _Stage("hoa-tgba", buchi(hoa_tgba)),
    ]


def _formula(g: Formula, props: tuple[str, ...]) -> Callable[[LassoBatch], np.ndarray]:
    return lambda batch: truth(g, batch, props)


def _vwaa(v: VWAA) -> Callable[[LassoBatch], np.ndarray]:
    return lambda batch: vwaa_accepts(v, batch)


def check(formula: str | Formula, bound: int | None = None) -> Report:
    """Compare every stage of the translation of ``formula`` with its truth on
    every canonical lasso word of length at most ``bound`` over its propositions.

    Args:
        formula: the formula or its text.
        bound: maximal ``|prefix| + |cycle|``; default :func:`default_bound`.

    Returns:
        The :class:`Report`; ``report.ok`` iff no stage disagrees.
    """
    f = parse(formula) if isinstance(formula, str) else formula
    props = atomic_propositions(f)
    bound = default_bound(len(props)) if bound is None else bound
    report = Report(str(f), props, bound)
    checks = _stages(f, props)
    failed: set[str] = set()
    for batch in lasso_words(len(props), bound):
        expected = truth(f, batch, props)
        report.words += batch.size
        for c in checks:
            if c.name in failed:
                continue
            wrong = np.flatnonzero(c.accepts(batch) != (expected ^ c.negated))
            if wrong.size:
                failed.add(c.name)
                prefix, cycle = batch.word(int(wrong[0]))
                report.disagreements.append(Disagreement(
                    c.name, _names(prefix, props), _names(cycle, props),
                    bool(expected[wrong[0]] ^ c.negated)))
    order = {c.name: i for i, c in enumerate(checks)}
    report.disagreements.sort(key=lambda d: order[d.stage])
    return report


def _names(word: list[int], props: tuple[str, ...]) -> tuple[tuple[str, ...], ...]:
    return tuple(tuple(p for i, p in enumerate(props) if x >> i & 1) for x in word)


def counterexample(formula: str | Formula, automaton: Buchi,
                   bound: int | None = None) -> Disagreement | None:
    """The first word of length at most ``bound`` on which ``automaton`` and
    ``formula`` disagree, or None.

    The words range over the automaton's propositions, which must include the
    formula's (default bound: :func:`default_bound` of their number).
    """
    f = parse(formula) if isinstance(formula, str) else formula
    props = automaton.props
    bound = default_bound(len(props)) if bound is None else bound
    accepts = Acceptor.of_buchi(automaton)
    for batch in lasso_words(len(props), bound):
        expected = truth(f, batch, props)
        wrong = np.flatnonzero(accepts(batch) != expected)
        if wrong.size:
            prefix, cycle = batch.word(int(wrong[0]))
            return Disagreement("automaton", _names(prefix, props), _names(cycle, props),
                                bool(expected[wrong[0]]))
    return None
