"""Result tables that a reviewer can trust: held-out layouts, σ chosen on validation
episodes, mean ± sd over independently trained agents.

``python scripts/table1_letters.py`` and ``scripts/table1_zones.py`` are
:func:`table_main` for their env's ``paper`` suite. The protocol:

1. Every agent is evaluated on the env's held-out ``"test"`` layouts
   (``envs_mjx.layout_splits``; training used ``"train"``) with the test seed.
2. With ``--sigmas``, σ is chosen per agent on ``"validation"`` layouts with the
   validation seed (highest mean success over the suite, ties by discounted return),
   and only then is the test run made, at that σ.
3. With several ``--agents`` (training seeds), every family's success and return are
   printed as mean ± sd over them.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import numpy as np

from gcrl_ltl.evaluation.suites import HEADER, FamilyResult, evaluate_suite, suites


def mean_sd(values: Sequence[float]) -> str:
    """``mean ± sd`` (sample sd) over seeds; the mean alone for one seed."""
    v = np.asarray(values, float)
    return f"{v.mean():.3f} ± {v.std(ddof=1):.3f}" if len(v) > 1 else f"{v.mean():.3f}"


def suite_score(results: Sequence[FamilyResult]) -> tuple[float, float]:
    """``(mean success, mean discounted return)`` over a suite's families (NaN returns
    of progress-judged families are skipped)."""
    ret = [r.discounted_return for r in results if not np.isnan(r.discounted_return)]
    return (float(np.mean([r.success_rate for r in results])),
            float(np.mean(ret)) if ret else 0.0)


def load_on(agent_name: str, split: str) -> Any:
    """The agent, acting on ``split``'s layouts when its env has layout splits."""
    import envs_mjx
    from gcrl_ltl.acting import agent_envs
    from gcrl_ltl.acting.agent import LTLAgent
    from gcrl_ltl.training import checkpoint as ck

    env_name = ck.read_metadata(agent_envs.resolve(agent_name))["env_name"]
    splits = envs_mjx.spec(env_name).layout_splits
    return LTLAgent.load(agent_name, **({"layout_split": split} if splits else {}))


def choose_sigma(agent_name: str, families: Sequence[str], sigmas: Sequence[float],
                 episodes: int, seed: int, **run_kwargs: Any) -> float:
    """σ of ``sigmas`` with the best :func:`suite_score` on validation layouts and seed,
    printing one line per σ."""
    agent = load_on(agent_name, "validation")
    scores = []
    for sigma in sigmas:
        results = evaluate_suite(agent, families, episodes, seed, progress=False,
                                 sigma=sigma, **run_kwargs)
        scores.append(suite_score(results))
        print(f"#   validation σ = {sigma:.3f}: success {scores[-1][0]:.3f}, "
              f"disc.ret {scores[-1][1]:.3f}", flush=True)
    best = max(range(len(sigmas)), key=lambda i: scores[i])
    return float(sigmas[best])


def run_protocol(agents: Sequence[str], families: Sequence[str], episodes: int, seed: int,
                 sigmas: Sequence[float] | None = None, val_episodes: int = 300,
                 val_seed: int = 1, layouts: str = "test",
                 **run_kwargs: Any) -> dict[str, list[FamilyResult]]:
    """Evaluate each agent (module docstring), printing its rows; returns them by agent."""
    import jax

    print(f"# test: layouts {layouts!r}, seed {seed}, {episodes} episodes per family"
          + (f"; σ chosen from {', '.join(f'{s:g}' for s in sigmas)} on layouts "
             f"'validation', seed {val_seed}, {val_episodes} episodes per family"
             if sigmas else "; σ: the agent's default")
          + f"; device {jax.devices()[0]}", flush=True)
    out = {}
    for name in agents:
        sigma = (choose_sigma(name, families, sigmas, val_episodes, val_seed, **run_kwargs)
                 if sigmas else None)
        agent = load_on(name, layouts)
        sigma = agent.setup.sigma if sigma is None else sigma
        print(f"# agent {name}: σ = {sigma:g}")
        print(HEADER)
        out[name] = evaluate_suite(agent, families, episodes, seed, sigma=sigma, **run_kwargs)
    if len(agents) > 1:
        print(f"# mean ± sd over {len(agents)} agents")
        print(f"{'family':<24} {'success':>15} {'disc.ret':>15}")
        for i, family in enumerate(families):
            rows = [out[a][i] for a in agents]
            print(f"{family:<24} {mean_sd([r.success_rate for r in rows]):>15} "
                  f"{mean_sd([r.discounted_return for r in rows]):>15}")
    return out


def table_main(env_name: str, suite: str, description: str,
               argv: Sequence[str] | None = None) -> dict[str, list[FamilyResult]]:
    """Command line of a table script (``description``: its docstring)."""
    from envs_mjx import layout_splits
    from gcrl_ltl.commands.agent_cli import fraction, integer

    parser = argparse.ArgumentParser(description=description,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--agents", nargs="+", default=[env_name],
                        help="checkpoints (names or paths), one per training seed "
                             "(default: %(default)s)")
    parser.add_argument("--episodes", type=integer(1), default=1000,
                        help="test episodes per family (default: %(default)s)")
    parser.add_argument("--seed", type=integer(0), default=0,
                        help="test seed (default: %(default)s)")
    parser.add_argument("--sigmas", type=fraction, nargs="+",
                        help="choose σ among these on validation episodes "
                             "(default: the agent's σ)")
    parser.add_argument("--val-episodes", type=integer(1), default=300,
                        help="validation episodes per family and σ (default: %(default)s)")
    parser.add_argument("--val-seed", type=integer(0), default=1,
                        help="validation seed (default: %(default)s)")
    parser.add_argument("--layouts", choices=layout_splits.SPLITS, default="test",
                        help="layout split of the reported episodes (default: %(default)s)")
    parser.add_argument("--replan-every", type=integer(0), metavar="H",
                        help="replan every H steps (0: plan once; default: the agent's)")
    args = parser.parse_args(argv)
    if args.sigmas and args.val_seed == args.seed:
        parser.error("--val-seed must differ from --seed (σ is chosen on other episodes)")
    return run_protocol(args.agents, suites(env_name)[suite], args.episodes, args.seed,
                        args.sigmas, args.val_episodes, args.val_seed, args.layouts,
                        replan_every=args.replan_every)
