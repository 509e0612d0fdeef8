"""Train independent agents: one per seed, each a full `gcrl-ltl train` run.

    python scripts/train_seeds.py ENV --seeds 3 [--first-seed 0] [--preset P]
        [--set KEY=VALUE ...] [--out runs] [--name NAME] [--no-progress]

Seed k sets the learner's seed (``ppo.seed`` or ``gcsl.seed``, whichever the preset's
algorithm uses) and the 𝒱 regression's (``goal_value.seed``) to k and writes
``OUT/NAME_s{k}.npz``; an interrupted seed resumes (``--resume``), a finished one is
skipped. The table scripts take the results as ``--agents OUT/NAME_s0.npz OUT/NAME_s1.npz ...``
and print mean ± sd.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from gcrl_ltl.commands.agent_cli import integer
from gcrl_ltl.training import config as C
from gcrl_ltl.training.train import train_goal_conditioned
from gcrl_ltl.training.validation import ConfigError


def seed_overrides(env_name: str, preset: str | None, overrides: list[str],
                   seed: int) -> list[str]:
    """``overrides`` plus the learner's and 𝒱's seed for ``seed``."""
    cfg = C.apply_overrides(C.get_preset(preset or C.default_preset(env_name), env_name),
                            overrides)
    return [*overrides, f"{cfg.algorithm}.seed={seed}", f"goal_value.seed={seed}"]


def main(argv: list[str] | None = None) -> list[Path]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("env")
    p.add_argument("--seeds", type=integer(1), default=3, help="number of agents (default: 3)")
    p.add_argument("--first-seed", type=integer(0), default=0)
    p.add_argument("--preset")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", default="runs")
    p.add_argument("--name")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    name = args.name or args.env
    saved = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        overrides = seed_overrides(args.env, args.preset, list(args.set), seed)
        out = Path(args.out)
        if (out / f"{name}_s{seed}.npz").exists():
            print(f"# seed {seed}: {out / f'{name}_s{seed}.npz'} exists, skipped", flush=True)
            saved.append(out / f"{name}_s{seed}.npz")
            continue
        resume = (out / f"{name}_s{seed}.train.npz").exists()
        command = ["gcrl-ltl", "train", args.env, *(["--preset", args.preset] if args.preset
                                                     else []),
                   *(a for o in overrides for a in ("--set", o)), "--out", str(out),
                   "--name", f"{name}_s{seed}", *(["--resume"] if resume else [])]
        print(f"# seed {seed}: {shlex.join(command)}", flush=True)
        saved.append(train_goal_conditioned(args.env, args.preset, overrides, out, resume,
                                            not args.no_progress, f"{name}_s{seed}"))
        print(saved[-1], flush=True)
    return saved


if __name__ == "__main__":
    try:
        main()
    except ConfigError as e:
        sys.exit(f"error: {e}")
