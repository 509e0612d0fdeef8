"""Fig. 8: ω-loop and ω-stability on ZoneEnv, counted by the monitor in 1500 steps.

    python scripts/fig8_omega.py [--episodes 100] [--seed 0] [--replan-every H]

ω-loop ``GF(a & XF b) & G!c``: completed a→b rounds (accepting visits of the
formula's automaton) in 1500 steps, counting 0 for an episode that touched c.
ω-stability ``FG a``: steps spent inside a zone of colour a in 1500 steps.
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

from gcrl_ltl.acting.agent import LTLAgent
from gcrl_ltl.evaluation.tasks import sample_tasks

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="zones")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--replan-every", type=int)
    args = parser.parse_args()
    agent = LTLAgent.load(args.agent)
    print(f"# agent {args.agent}, seed {args.seed}, device {jax.devices()[0]}, "
          f"episodes {args.episodes}, replan_every={args.replan_every}")
    loops = sample_tasks("zones_omega_loop", args.episodes, agent.props, args.seed)
    r = agent.run_tasks(loops, seed=args.seed, timeout=1500, replan_every=args.replan_every)
    print(f"omega-loop  GF(a & XF b) & G!c: rounds per episode {r.accepting_visits.mean():.2f} "
          f"(median {np.median(r.accepting_visits):.0f}), violated {np.mean(r.verdicts < 0):.3f}")
    stable = sample_tasks("zones_omega_stability", args.episodes, agent.props, args.seed)
    r = agent.run_tasks(stable, seed=args.seed, timeout=1500, replan_every=args.replan_every)
    goal = np.array([agent.props.index(f.split("(")[-1].rstrip(")")) for f in stable])
    inside = r.traces[np.arange(len(goal)), :, goal].sum(1)
    print(f"omega-stability FG a: steps inside a per episode {inside.mean():.1f} of 1500 "
          f"(median {np.median(inside):.0f})")
