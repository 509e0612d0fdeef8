"""Table 1, LetterWorld rows: success rate and discounted return of the shipped agent.

    python scripts/table1_letters.py [--agents A [B ...]] [--episodes 1000] [--seed 0]
        [--sigmas S ...] [--val-episodes 300] [--val-seed 1]

Partially-ordered tasks (depth 1-5, 1-4 conjunctions, timeout 75), the
out-of-distribution depth-15 and 12-conjunction tasks (timeout 225), and the
avoidance tasks, each over held-out layouts (never seen in training) and fresh
formulas; σ as in ``gcrl_ltl.evaluation.tables`` (``--sigmas``: chosen on validation
layouts and seed); several ``--agents`` give mean ± sd. Success is the
monitor's verdict on the trajectory. Paper: 0.996 (0.423), 0.986 (0.259),
0.992 (0.410).
"""

from __future__ import annotations

from gcrl_ltl.evaluation.tables import table_main

if __name__ == "__main__":
    table_main("letters", "paper", __doc__)
