"""The release sweep: :func:`~planner.verify.differential.check` over many formulas.

:func:`sweep_formulas` draws a reproducible set: the Dwyer, Etessami–Holzmann
and Somenzi–Bloem patterns as published, their templates instantiated with
random small Boolean formulas over three propositions, and random formulas
of growing size (1 to 12 leaves over three propositions, 1 to 8 over four).
:func:`run` checks them, in several processes if asked.

Run it with ``python -m planner.verify`` (see ``--help``). At 12269d6 it
checked 20 000 formulas (seed 0), 217 826 874 words in all against every stage,
with no disagreement: 4 636 s in one process on the project's 2-core CPU
(``python -m planner.verify --jobs 1``).
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass, field

from planner.formulas.ast import Formula
from planner.formulas.families import (
    dwyer,
    etessami_holzmann,
    instances,
    pattern_formulas,
    random_formula,
    somenzi_bloem,
)
from planner.verify.differential import Report, check

#: Shares of the sweep, after the published patterns.
SHARES = {"dwyer-instance": 0.3, "eh-sb-instance": 0.1, "random-3": 0.5, "random-4": 0.1}


def sweep_formulas(count: int, seed: int = 0) -> list[tuple[str, Formula]]:
    """``count`` distinct formulas as ``(family, formula)``: the 94 published
    patterns first, then :data:`SHARES` of the rest (duplicates are redrawn)."""
    rng = random.Random(seed)
    out: list[tuple[str, Formula]] = []
    seen: set[Formula] = set()

    def add(family: str, f: Formula) -> None:
        if f not in seen and len(out) < count:
            seen.add(f)
            out.append((family, f))

    for name, f in pattern_formulas():
        add(name, f)
    rest = count - len(out)
    templates = {"dwyer-instance": [f for _, f in dwyer()],
                 "eh-sb-instance": [f for _, f in etessami_holzmann() + somenzi_bloem()]}
    for family, share in SHARES.items():
        target = len(out) + int(round(share * rest))
        attempts = 0
        while len(out) < min(target, count) and attempts < 50 * count:
            attempts += 1
            if family in templates:
                add(family, instances(templates[family], rng, 1, "abc")[0])
            elif family == "random-3":
                add(family, random_formula(rng, 1 + attempts % 12, "abc"))
            else:
                add(family, random_formula(rng, 1 + attempts % 8, "abcd"))
    while len(out) < count:  # rounding: top up with random formulas
        add("random-3", random_formula(rng, rng.randint(1, 12), "abc"))
    return out


@dataclass
class SweepResult:
    """What :func:`run` found.

    Attributes:
        formulas: how many formulas were checked.
        words: lasso words checked in all (each against every stage).
        bounds: number of propositions -> the bound used for them.
        failures: the reports with a disagreement.
    """

    formulas: int = 0
    words: int = 0
    bounds: dict[int, int] = field(default_factory=dict)
    failures: list[tuple[str, Report]] = field(default_factory=list)


def _check(item: tuple[str, Formula]) -> tuple[str, Report]:
    return item[0], check(item[1])


def run(formulas: Sequence[tuple[str, Formula]], jobs: int = 1,
        progress: Callable[[SweepResult], None] | None = None, every: int = 1000
        ) -> SweepResult:
    """Check every formula at its default bound, in ``jobs`` processes; call
    ``progress`` with the result so far after every ``every`` formulas."""
    result = SweepResult()
    with ExitStack() as stack:
        reports: Iterable[tuple[str, Report]] = map(_check, formulas)
        if jobs > 1:
            pool = stack.enter_context(ProcessPoolExecutor(jobs))
            reports = pool.map(_check, formulas, chunksize=4)
        for family, report in reports:
            result.formulas += 1
            result.words += report.words
            result.bounds[len(report.props)] = report.bound
            if not report.ok:
                result.failures.append((family, report))
            if progress is not None and result.formulas % every == 0:
                progress(result)
    return result
