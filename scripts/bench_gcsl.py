"""The cost of GCSL's gradient step against the goals each critic row regresses on.

    python scripts/bench_gcsl.py                              # Ant-16rooms, 0 (all), 4, 1
    python scripts/bench_gcsl.py --preset ant16rooms_cpu --goals 0 8 4 --rounds 5
    python scripts/bench_gcsl.py --set env.primitives=ant_primitives_cpu \
        env.goal_space=achieved env.goal_dim=none

One jitted gradient step of :func:`gcrl_ltl.training.gcsl.gcsl_loss` (policy, critic and Q
head; the preset's network widths and minibatch, the env's observation, goal and action
sizes) on a random minibatch, once per ``gcsl.value_goals`` setting (``0``: every goal, the
default). The settings are timed in the same process, interleaved for ``--rounds`` rounds
(the CPU may be shared; the fastest round of each counts). It prints ms per step and the
ratio to the first setting. The step is most of an update's compute on the CPU: the
collection's env steps are not timed here (``scripts/bench_envs.py`` times those).
"""

from __future__ import annotations

import argparse
import time

# isort: off
import envs_mjx  # noqa: F401  (first: its import hook keeps MJX's Warp probe off stdout)
# isort: on
import jax
import jax.numpy as jnp
import numpy as np

from gcrl_ltl.rl.networks import init_params, make_networks
from gcrl_ltl.rl.ppo import PPOConfig
from gcrl_ltl.training import config as C
from gcrl_ltl.training.gcsl import Batch, gcsl_loss
from gcrl_ltl.training.train import build_env


def random_batch(rng: np.random.Generator, m: int, base: int, obs: int, goals: int,
                 actions: int, k: int) -> Batch:
    """A minibatch of ``m`` rows; each critic row regresses ``k`` goals (0: all)."""
    width = k or goals
    f32 = lambda *s: jnp.asarray(rng.normal(size=s), jnp.float32)  # noqa: E731
    v_goals = None if k == 0 else jnp.asarray(
        np.argsort(rng.uniform(size=(m, goals)), axis=-1)[:, :k], jnp.int32)
    return Batch(f32(m, obs), jnp.asarray(rng.integers(0, actions, m), jnp.int32),
                 jnp.ones(m, bool), f32(m, base), jnp.asarray(rng.integers(0, actions, m),
                                                              jnp.int32),
                 jnp.asarray(rng.uniform(size=(m, width)), jnp.float32),
                 jnp.ones((m, width), bool), v_goals)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="ant16rooms")
    ap.add_argument("--preset", default="ant16rooms_cpu")
    ap.add_argument("--set", nargs="*", default=["env.primitives=ant_primitives_cpu"],
                    metavar="KEY=VALUE", help="config overrides, as `gcrl-ltl train --set` "
                    "(default: the committed CPU primitives, as the shipped Ant agent)")
    ap.add_argument("--goals", nargs="+", type=int, default=[0, 4, 1],
                    help="gcsl.value_goals settings to time (0: every goal)")
    ap.add_argument("--steps", type=int, default=10, help="gradient steps per round")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    if args.steps < 1 or args.rounds < 1 or min(args.goals) < 0:
        ap.error("--steps and --rounds must be >= 1, --goals >= 0")

    cfg = C.validate(C.apply_overrides(C.get_preset(args.preset, args.env), args.set))
    env = build_env(cfg.env, on_reach="resample")
    g = cfg.gcsl
    gv = jnp.asarray(env.goal_vectors, jnp.float32)
    n_goals = gv.shape[0]
    nets = make_networks(env.observation_size, env.action_size, True, PPOConfig(
        policy_hidden=g.policy_hidden, value_hidden=g.value_hidden, q_hidden=g.q_hidden,
        activation=g.activation))
    params = init_params(nets, jax.random.key(0))
    grad = jax.jit(jax.grad(lambda p, b: gcsl_loss(p, b, nets, gv, g.activation)[0]))
    rng = np.random.default_rng(0)
    if max(args.goals) > n_goals:
        ap.error(f"--goals: at most {n_goals}, the env's goals")
    ks = args.goals
    batches = {k: random_batch(rng, g.minibatch_size, env.base_observation_size,
                               env.observation_size, n_goals, env.action_size, k) for k in ks}
    for k in ks:  # compile
        jax.block_until_ready(grad(params, batches[k]))
    best = {k: float("inf") for k in ks}
    for r in range(args.rounds):
        for k in ks:
            t = time.perf_counter()
            for _ in range(args.steps):
                out = grad(params, batches[k])
            jax.block_until_ready(out)
            best[k] = min(best[k], (time.perf_counter() - t) / args.steps)
        print(f"round {r + 1}/{args.rounds} done", flush=True)
    dev = jax.devices()[0]
    print(f"# GCSL gradient step: {args.env} ({args.preset}), minibatch {g.minibatch_size}, "
          f"{n_goals} goals, widths {g.value_hidden}, device {dev.platform}:{dev.device_kind}")
    print(f"{'value_goals':>12} {'ms/step':>9} {'ratio':>7}")
    for k in ks:
        print(f"{k or 'all':>12} {best[k] * 1e3:9.1f} {best[k] / best[ks[0]]:7.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
