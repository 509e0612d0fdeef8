"""Seeded samplers of LTL task formulas (Spot syntax) for the evaluation suites.

`sample_tasks(family, n, props, seed, **params)` returns `n` formula strings
that `planner.ltl.parse` reads. `FAMILIES` names the generic samplers and the
task families each environment declares in its `envs_mjx` spec (the paper's
suites, Sec. 4, Table 1, App. D–F, with their parameters and step limits).

LetterWorld suites follow LTL2Action's samplers (`src/ltl_samplers.py`):

* `EventuallySampler` ("Eventually_1_5_1_4": depth 1–5, 1–4 conjunctions) gives
  the *partially ordered* tasks, a conjunction of sequences
  `F(t1 & F(t2 & ... F(tk)))`. The number of conjuncts and each sequence's depth
  k are uniform in their ranges; each term is one proposition, or with
  probability 0.25 the disjunction `(p | q)` of two distinct ones, drawn
  uniformly among the propositions not used by the previous term of the same
  sequence (so consecutive terms share none; a proposition may recur elsewhere).
  LTL2Action nests the conjunction with the newest sequence on the left; so
  does this sampler.
* `UntilTaskSampler` ("Until_1_3_1_2": depth 1–3, 1–2 conjunctions) gives the
  *avoidance* tasks, a conjunction of until-sequences
  `!p1 U (q1 & (!p2 U (q2 & ... (!pk U qk))))`, depth and number of conjuncts
  uniform, all 2·(sum of depths) propositions distinct (it requires
  2·max_depth·max_conjunctions ≤ len(props), as LTL2Action asserts).

LetterWorld's step limit is 75 for both (LTL2Action's 7×7 `LetterEnv`
timeout; Table 1), 225 for the out-of-distribution depth-15 and
12-conjunction suites (Table 1). ZoneEnv suites are fixed shapes over distinct,
shuffled propositions (SPEC, Table 1, App. E).
"""

from __future__ import annotations

import dataclasses
import string
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

Sampler = Callable[..., str]
"""`(rng: np.random.Generator, props: tuple[str, ...], **params) -> formula`."""


# --------------------------------------------------------------------- samplers
def _check_range(name: str, lo: int, hi: int) -> None:
    if not 1 <= lo <= hi:
        raise ValueError(f"need 1 <= min_{name} <= max_{name}, got {lo}, {hi}")


def eventually_sampler(
    rng: np.random.Generator,
    props: tuple[str, ...],
    min_depth: int = 1,
    max_depth: int = 4,
    min_conjunctions: int = 1,
    max_conjunctions: int = 3,
    p_disjunction: float = 0.25,
) -> str:
    """A conjunction of sequences of `F` (LTL2Action's `EventuallySampler`).

    Defaults are LTL2Action's. See the module docstring.
    """
    _check_range("depth", min_depth, max_depth)
    _check_range("conjunctions", min_conjunctions, max_conjunctions)
    if len(props) < 3:
        raise ValueError("the eventually sampler needs at least 3 propositions")
    sequences = []
    for _ in range(rng.integers(min_conjunctions, max_conjunctions + 1)):
        terms, last = [], ()
        for _ in range(rng.integers(min_depth, max_depth + 1)):
            population = [p for p in props if p not in last]
            size = 2 if rng.random() < p_disjunction else 1
            last = tuple(population[i] for i in rng.choice(len(population), size, replace=False))
            terms.append(" | ".join(last))
        formula = f"F({terms[-1]})"
        for term in reversed(terms[:-1]):
            formula = f"F({term if '|' not in term else f'({term})'} & {formula})"
        sequences.append(formula)
    return " & ".join(reversed(sequences))


def until_sampler(
    rng: np.random.Generator,
    props: tuple[str, ...],
    min_depth: int = 1,
    max_depth: int = 2,
    min_conjunctions: int = 1,
    max_conjunctions: int = 2,
) -> str:
    """A conjunction of avoid-until sequences (LTL2Action's `UntilTaskSampler`).

    Defaults are LTL2Action's. See the module docstring.
    """
    _check_range("depth", min_depth, max_depth)
    _check_range("conjunctions", min_conjunctions, max_conjunctions)
    if 2 * max_depth * max_conjunctions > len(props):
        raise ValueError(f"{len(props)} propositions are too few for depth {max_depth} "
                         f"x {max_conjunctions} conjunctions (2 per level)")
    n_conj = rng.integers(min_conjunctions, max_conjunctions + 1)
    depths = rng.integers(min_depth, max_depth + 1, size=n_conj)
    chosen = [props[i] for i in rng.choice(len(props), 2 * int(depths.sum()), replace=False)]
    tasks, b = [], 0
    for depth in depths:
        task = f"!{chosen[b]} U {chosen[b + 1]}"
        b += 2
        for _ in range(1, depth):
            task = f"!{chosen[b]} U ({chosen[b + 1]} & ({task}))"
            b += 2
        tasks.append(task)
    if len(tasks) == 1:
        return tasks[0]
    return " & ".join(f"({t})" for t in reversed(tasks))


def pattern_sampler(rng: np.random.Generator, props: tuple[str, ...], pattern: str) -> str:
    """Fills the placeholders `{a}`, `{b}`, ... of `pattern` with distinct,
    shuffled propositions."""
    names = sorted({f for _, f, _, _ in string.Formatter().parse(pattern) if f})
    if len(names) > len(props):
        raise ValueError(f"pattern {pattern!r} needs {len(names)} distinct propositions, "
                         f"got {len(props)}")
    chosen = rng.choice(len(props), len(names), replace=False)
    return pattern.format(**{n: props[i] for n, i in zip(names, chosen, strict=True)})


def fixed_sampler(rng: np.random.Generator, props: tuple[str, ...], formula: str) -> str:
    """Always `formula` (props and rng unused)."""
    del rng, props
    return formula


# --------------------------------------------------------------------- registry
@dataclasses.dataclass(frozen=True)
class Family:
    """A named task suite.

    Attributes:
      sampler: function drawing one formula, `(rng, props, **params) -> str`.
      params: its default parameters (`sample_tasks` keyword arguments override).
      timeout: step limit of an episode in the paper's evaluation, if any.
      env: environment the suite belongs to, if any.
      description: one line, for listings.
      rounds: success = at least this many accepting visits (ω-formulas judged by
        progress); 0 = the monitor's finite-trace success.
    """

    sampler: Sampler
    params: Mapping[str, Any]
    timeout: int | None
    env: str | None
    description: str
    rounds: int = 0


SAMPLERS: Mapping[str, Sampler] = MappingProxyType({
    "eventually": eventually_sampler,
    "until": until_sampler,
    "pattern": pattern_sampler,
    "fixed": fixed_sampler,
})
"""The generic samplers, by the name an `envs_mjx.spec.TaskFamily` gives."""

_GENERIC = {
    "eventually": Family(eventually_sampler, MappingProxyType({}), None, None,
                         "LTL2Action EventuallySampler"),
    "until": Family(until_sampler, MappingProxyType({}), None, None,
                    "LTL2Action UntilTaskSampler"),
    "fixed": Family(fixed_sampler, MappingProxyType({}), None, None,
                    "one given formula (formula=...)"),
}


def _registered_families() -> dict[str, Family]:
    """The generic samplers (pass the parameters) and every registered env's families."""
    import envs_mjx

    out = dict(_GENERIC)
    for spec in envs_mjx.specs():
        for name, fam in spec.families.items():
            if name in out:
                raise ValueError(f"task family {name!r} of {spec.name} is declared twice")
            out[name] = Family(SAMPLERS[fam.sampler], fam.params, fam.timeout, spec.name,
                               fam.description, fam.rounds)
    return out


FAMILIES: Mapping[str, Family] = MappingProxyType(_registered_families())
"""Every task family by name: the generic ones and those the environments declare."""


def sample_tasks(
    family: str, n: int, props: Sequence[str], seed: int, **family_params: Any
) -> list[str]:
    """Draws `n` formulas of a family, reproducibly.

    Args:
      family: a key of `FAMILIES`.
      n: number of formulas.
      props: the proposition names to draw from.
      seed: seed of the NumPy generator; the same arguments give the same list,
        and a longer list extends a shorter one.
      **family_params: overrides of the family's parameters (e.g. `max_depth=7`,
        or `formula=` for "fixed"). `among=(...)`, for any sampler, draws only
        from those of `props` (e.g. the rooms an agent can reach).

    Returns:
      `n` formula strings in Spot syntax.

    Raises:
      ValueError: unknown family (the message lists the known ones), or
        parameters the propositions cannot satisfy, or an `among` naming a
        proposition not in `props`.
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown task family {family!r}; known: {', '.join(FAMILIES)}")
    spec = FAMILIES[family]
    params = {**spec.params, **family_params}
    among = params.pop("among", None)
    props = tuple(props)
    if among is not None:
        unknown = [p for p in among if p not in props]
        if unknown:
            raise ValueError(f"task family {family!r}: among= names {', '.join(unknown)}, "
                             f"not propositions of the agent ({', '.join(props)})")
        props = tuple(p for p in props if p in among)
    rng = np.random.default_rng(seed)
    return [spec.sampler(rng, props, **params) for _ in range(n)]
