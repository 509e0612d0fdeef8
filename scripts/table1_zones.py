"""Table 1, ZoneEnv rows: avoidance, avoid-more and goal chaining with the shipped agent.

    python scripts/table1_zones.py [--agents A [B ...]] [--episodes 1000] [--seed 0]
        [--sigmas S ...] [--val-episodes 300] [--val-seed 1] [--replan-every H]

Held-out layouts (never seen in training) and fresh colour assignments per
episode, timeouts 1000 / 1000 / 2000. σ is the agent's default (0.92; the paper
used 0.85), or with ``--sigmas`` the best of those on validation layouts and
seed (``gcrl_ltl.evaluation.tables``); several ``--agents`` give mean ± sd.
Success is the monitor's judgement of the trajectory. Paper:
0.958 (0.632), 0.928 (0.543), 0.926 (0.220).
"""

from __future__ import annotations

from gcrl_ltl.evaluation.tables import table_main

if __name__ == "__main__":
    table_main("zones", "paper", __doc__)
