"""Table 3: success rate on avoidance tasks for value thresholds σ (Fig. 5).

    python scripts/table3_sigma.py [--env letters|zones] [--episodes 1000] [--seed 0]

Runs the env's ``avoidance`` suite (its spec) at each σ with the shipped agent.

Paper: LetterWorld 0.635 0.788 0.812 0.804 0.845 0.820 and ZoneEnv 0.912 0.958
0.941 0.932 0.902 0.878 for σ = 0.80 0.85 0.87 0.90 0.92 0.95.
"""

from __future__ import annotations

import argparse

import envs_mjx
from gcrl_ltl.evaluation.suites import run_table, suites

SIGMAS = (0.80, 0.85, 0.87, 0.90, 0.92, 0.95, 0.97)  # the paper's, and 0.97

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=envs_mjx.names(), default="letters")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sigmas", type=float, nargs="+", default=SIGMAS)
    args = parser.parse_args()
    for sigma in args.sigmas:
        print(f"# sigma = {sigma}")
        run_table(args.env, suites(args.env)["avoidance"], args.episodes, args.seed,
                  sigma=sigma)
