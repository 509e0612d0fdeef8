"""Plan quality against an oracle: choice tasks on LetterWorld (exact optimum) and ZoneEnv.

    python scripts/bench_plans.py                      # both envs, defaults (a few minutes)
    python scripts/bench_plans.py --env letters --episodes 1000
    python scripts/bench_plans.py --env zones --episodes 300 --families or seq_or
    python scripts/bench_plans.py --variants all         # + first step critic/𝒱, constant 𝒱
    python scripts/bench_plans.py --env letters --variants planned pairwise random
                                                         # places against pairwise values

Per family and planning variant: success (the monitor's verdict), mean steps of
the successful episodes, the optimum (LetterWorld: exact fewest moves over the
letter instances on the torus; ZoneEnv: a lower bound from the distances between
zone edges and the robot's top speed and acceleration), steps / optimum, and the
share of steps saved against a random accepting path on the episodes both
completed. All variants of a family run on the same layouts and tasks. See
``gcrl_ltl.evaluation.plan_bench`` for the families and variants.
"""

from __future__ import annotations

import argparse
import time

import jax

from gcrl_ltl.acting.agent import LTLAgent
from gcrl_ltl.commands.cli import integer
from gcrl_ltl.evaluation.plan_bench import FAMILIES, HEADER, VARIANTS, format_rows, run_family

DEFAULT_EPISODES = {"letters": 300, "zones": 60}
DEFAULT_VARIANTS = ("planned", "replan", "uniform", "random")
CHECK_EVERY = {"letters": 1, "zones": 10}  # steps between checks for completed sub-goals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=("letters", "zones", "both"), default="both")
    parser.add_argument("--agent", help="checkpoint (default: the shipped one of the env)")
    parser.add_argument("--episodes", type=int, help="per family (default: letters 300, "
                        "zones 60)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--families", nargs="+", help="subset of: or seq_or conj danger")
    parser.add_argument("--variants", nargs="+", default=list(DEFAULT_VARIANTS),
                        choices=(*VARIANTS, "all"), help="default: " + " ".join(DEFAULT_VARIANTS))
    parser.add_argument("--check-every", type=integer(1),
                        help="replan: steps between sub-goal checks; periodic: between replans "
                             "(letters 1, zones 10)")
    args = parser.parse_args()
    envs = ("letters", "zones") if args.env == "both" else (args.env,)
    variants = VARIANTS if "all" in args.variants else tuple(args.variants)
    print(f"# bench_plans: seed {args.seed}, device {jax.devices()[0]}", flush=True)
    for env in envs:
        agent = LTLAgent.load(args.agent or env)
        episodes = args.episodes or DEFAULT_EPISODES[env]
        check = args.check_every or CHECK_EVERY[env]
        print(f"\n## {env} (agent {args.agent or env}, {episodes} episodes per family, "
              f"first step: {agent.goal_value_spec.first_step}, 𝒱 input: "
              f"{agent.goal_value_spec.input})")
        print(HEADER, flush=True)
        start = time.perf_counter()
        for family in FAMILIES[env]:
            if args.families and family.name not in args.families:
                continue
            rows = run_family(agent, family, episodes, args.seed, variants, check)
            for line in format_rows(rows):
                print(line, flush=True)
        print(f"# {env}: {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
