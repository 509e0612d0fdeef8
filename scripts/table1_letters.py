"""Table 1, LetterWorld rows: success rate and discounted return of the shipped agent.

    python scripts/table1_letters.py [--episodes 1000] [--seed 0] [--agent letters]

Partially-ordered tasks (depth 1-5, 1-4 conjunctions, timeout 75), the
out-of-distribution depth-15 and 12-conjunction tasks (timeout 225), and the
avoidance tasks, each over fresh random layouts and formulas. Success is the
monitor's verdict on the trajectory. Paper: 0.996 (0.423), 0.986 (0.259),
0.992 (0.410).
"""

from __future__ import annotations

import argparse

from gcrl_ltl.suites import run_table, suites

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="letters")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--replan-every", type=int)
    parser.add_argument("--sigma", type=float, help="danger threshold (default: the agent's)")
    args = parser.parse_args()
    run_table(args.agent, suites("letters")["paper"],
              args.episodes, args.seed, replan_every=args.replan_every, sigma=args.sigma)
