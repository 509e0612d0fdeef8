"""Training throughput: env steps per second of the jitted PPO update on an environment.

    python scripts/bench_train.py                       # LetterWorld, the "letters" preset
    python scripts/bench_train.py --updates 20 ppo.num_envs=256

Times ``--updates`` updates (rollout + GAE + epochs x minibatches of Adam) after one
warm-up update that compiles, and prints env steps/s with the device and the seed.
"""

from __future__ import annotations

import argparse
import time

import jax

from gcrl_ltl import config as C
from gcrl_ltl.ppo import make_trainer
from gcrl_ltl.train import build_env


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("overrides", nargs="*", help="config overrides key=value")
    p.add_argument("--env", default="letters")
    p.add_argument("--preset", default=None)
    p.add_argument("--updates", type=int, default=10)
    args = p.parse_args()
    cfg = C.get_preset(args.preset or C.default_preset(args.env), args.env)
    cfg = C.apply_overrides(cfg, args.overrides)
    env = build_env(cfg.env)
    trainer = make_trainer(env, cfg.ppo, discrete=cfg.env.discrete)
    ts = trainer.init(jax.random.key(cfg.ppo.seed))
    t0 = time.perf_counter()
    ts, m = trainer.update(ts)
    jax.block_until_ready(m)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(args.updates):
        ts, m = trainer.update(ts)
    jax.block_until_ready((ts, m))
    elapsed = time.perf_counter() - t0
    steps = args.updates * cfg.ppo.steps_per_update
    dev = jax.devices()[0]
    print(f"env={args.env} device={dev.platform}:{dev.device_kind} x{jax.device_count()} "
          f"seed={cfg.ppo.seed}")
    print(f"num_envs={cfg.ppo.num_envs} rollout_len={cfg.ppo.rollout_len} "
          f"epochs={cfg.ppo.epochs} minibatch={cfg.ppo.minibatch_size} "
          f"hidden={cfg.ppo.policy_hidden}")
    print(f"compile+first update: {compile_s:.1f} s")
    print(f"{steps} env steps in {elapsed:.2f} s: {steps / elapsed:,.0f} env steps/s "
          f"(training, incl. {cfg.ppo.epochs} epochs of updates)")


if __name__ == "__main__":
    main()
