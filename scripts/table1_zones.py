"""Table 1, ZoneEnv rows: avoidance, avoid-more and goal chaining with the shipped agent.

    python scripts/table1_zones.py [--episodes 1000] [--seed 0] [--replan-every H]

Fresh random layouts and colour assignments per episode, timeouts 1000 / 1000 /
2000, σ = the agent's default (0.92; the paper used 0.85: ``--sigma 0.85``).
Success is the monitor's judgement of the trajectory. Paper:
0.958 (0.632), 0.928 (0.543), 0.926 (0.220).
"""

from __future__ import annotations

import argparse

from gcrl_ltl.suites import run_table, suites

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="zones")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--replan-every", type=int)
    parser.add_argument("--sigma", type=float, help="danger threshold (default: the agent's)")
    args = parser.parse_args()
    run_table(args.agent, suites("zones")["paper"], args.episodes, args.seed,
              replan_every=args.replan_every, sigma=args.sigma)
