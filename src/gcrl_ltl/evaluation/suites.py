"""Evaluation suites: the paper's task families run through the LTL agent.

Every number here is the monitor's verdict on the trajectory (success rate)
and ``γ^steps`` of the satisfied episodes (discounted return, 0 otherwise),
over freshly drawn layouts and formulas, with the seed recorded.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcrl_ltl.evaluation.tasks import FAMILIES, Family, sample_tasks


def suites(env_name: str) -> Mapping[str, tuple[str, ...]]:
    """The named suites an environment declares (tuples of :data:`FAMILIES` keys)."""
    import envs_mjx

    return envs_mjx.spec(env_name).suites


@dataclass(frozen=True)
class FamilyResult:
    """Outcome of one task family.

    Attributes:
        family: the family name.
        episodes: number of episodes (one formula and one layout each).
        timeout: env steps per episode.
        success_rate: fraction satisfied (monitor verdict).
        discounted_return: mean of ``γ^steps`` (0 for unsatisfied episodes).
        accepting_visits: mean accepting-state visits (progress on ω-formulas); NaN
            where every task is finite, whose success and steps say it all.
        seconds: wall time of planning + rollout + judging.
        seed: the seed.
    """

    family: str
    episodes: int
    timeout: int
    success_rate: float
    discounted_return: float
    accepting_visits: float
    seconds: float
    seed: int


def suite_families(env_name: str, suite: str) -> tuple[str, ...]:
    """The families of a suite, or a single family name; ``ValueError`` if unknown."""
    named = suites(env_name)
    if suite in named:
        return named[suite]
    if suite in FAMILIES:
        return (suite,)
    raise ValueError(f"unknown suite {suite!r} for {env_name}; suites: {', '.join(named)}; "
                     f"or a task family: {', '.join(FAMILIES)}")


def evaluate_family(agent: Any, family: str, episodes: int = 1000, seed: int = 0,
                    timeout: int | None = None, **run_kwargs: Any) -> FamilyResult:
    """Run one family: ``episodes`` formulas drawn with ``seed``, one layout each."""
    spec = FAMILIES[family]
    timeout = timeout or spec.timeout or agent.setup.timeout
    formulas = sample_tasks(family, episodes, agent.props, seed)
    start = time.perf_counter()
    result = agent.run_tasks(formulas, seed=seed, timeout=timeout, **run_kwargs)
    success, ret = family_success(spec, result)
    finite = not spec.rounds and bool(result.plans) and all(
        plan.kind == "finite" for plan in result.plans)
    visits = float("nan") if finite else float(result.accepting_visits.mean())
    return FamilyResult(family, episodes, timeout, float(success.mean()), ret, visits,
                        time.perf_counter() - start, seed)


def family_success(family: Family, result: Any) -> tuple[np.ndarray, float]:
    """Per-episode success bool ``[N]`` and the mean discounted return under a family's rule.

    Finite-trace success (the monitor's) by default; for families judged by progress
    (``family.rounds > 0``) at least that many accepting visits, and the discounted
    return is not defined (NaN).
    """
    if family.rounds:
        return result.accepting_visits >= family.rounds, float("nan")
    return result.success, result.mean_discounted_return


def evaluate_suite(agent: Any, families: Sequence[str], episodes: int = 1000, seed: int = 0,
                   progress: bool = True, **run_kwargs: Any) -> list[FamilyResult]:
    """Run several families, printing one line per family as it finishes."""
    results = []
    for family in families:
        r = evaluate_family(agent, family, episodes, seed, **run_kwargs)
        if progress:
            print(format_row(r), flush=True)
        results.append(r)
    return results


HEADER = (f"{'family':<24} {'episodes':>8} {'timeout':>7} {'success':>8} {'disc.ret':>8} "
          f"{'acc.visits':>10} {'seconds':>8}")


def format_row(r: FamilyResult) -> str:
    """One aligned line of a result table (see :data:`HEADER`)."""
    visits = "-" if np.isnan(r.accepting_visits) else f"{r.accepting_visits:.2f}"
    return (f"{r.family:<24} {r.episodes:>8d} {r.timeout:>7d} {r.success_rate:>8.3f} "
            f"{r.discounted_return:>8.3f} {visits:>10} {r.seconds:>8.1f}")


def run_table(agent: Any, families: Sequence[str], episodes: int = 1000, seed: int = 0,
              **run_kwargs: Any) -> list[FamilyResult]:
    """Print a header (agent, seed, device, settings) and one row per family.

    Args:
        agent: an :class:`~gcrl_ltl.acting.agent.LTLAgent` or the name/path of a checkpoint.
    """
    import jax

    from gcrl_ltl.acting.agent import LTLAgent

    agent_name = agent if isinstance(agent, str) else agent.setup.name
    if isinstance(agent, str):
        agent = LTLAgent.load(agent)
    settings = ", ".join(f"{k}={v}" for k, v in run_kwargs.items() if v is not None)
    print(f"# agent {agent_name}, seed {seed}, device {jax.devices()[0]}"
          + (f", {settings}" if settings else ""))
    print(HEADER)
    return evaluate_suite(agent, families, episodes, seed, **run_kwargs)
