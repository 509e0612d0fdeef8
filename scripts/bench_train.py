"""Training throughput next to the env's own stepping, per preset; our PPO against Brax PPO.

    python scripts/bench_train.py                             # zones_cpu and letters
    python scripts/bench_train.py --preset zones_cpu --updates 2 --rounds 3
    python scripts/bench_train.py --preset letters ppo.num_envs=256
    python scripts/bench_train.py --vs-brax                   # continuous ZoneEnv goal reaching

For each preset, two jitted loops run in the same process, interleaved for ``--rounds``
rounds (the CPU may be shared; the fastest round of each counts):

* ``env``: ``rollout_len`` steps of the preset's training env (goal wrapper, auto-reset,
  primitives where the preset has them) at its batch ``num_envs``, with uniformly random
  actions: what the physics and the env code cost;
* ``train``: ``--updates`` PPO updates (rollout with the policy + GAE + epochs x
  minibatches of Adam), the same env steps per update.

It prints env steps/s of both and ``train / env`` (1.0 would be a free learner).

``--vs-brax`` times our PPO against Brax's (``brax.training.agents.ppo.train``) on
the same continuous task (ZoneEnv goal reaching with 2-D actions, the goal wrapper's
reward and termination; Brax runs it under its own episode and auto-reset wrappers),
the same batch (envs x unroll length, minibatches, epochs) and networks (relu MLPs of
``ppo.policy_hidden`` / ``ppo.value_hidden``), and prints both env steps/s and the ratio.
Brax's number is its own ``training/sps``, the best of ``--rounds`` training epochs of two
updates each after the two epochs that compile (its evaluations are off); ours is the
best of ``--rounds`` updates timed before and again after Brax's run.
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from typing import Any

# isort: off
import envs_mjx  # noqa: F401  (first: its import hook keeps MJX's Warp probe off stdout)
# isort: on
import jax
import jax.numpy as jnp
from brax.envs.base import Env as BraxEnv

from gcrl_ltl.rl.ppo import make_trainer
from gcrl_ltl.rl.wrappers import batched_step
from gcrl_ltl.training import config as C
from gcrl_ltl.training.train import build_env

DEFAULT_PRESETS = ("zones_cpu", "letters")


def env_loop(env: Any, num_envs: int, length: int, discrete: bool, seed: int):
    """A jitted no-argument callable running ``length`` random-action steps of ``num_envs``
    envs (compiled and warmed up)."""
    v_step = batched_step(env)  # as the trainer steps it
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(seed), num_envs))

    def body(carry, _):
        s, key = carry
        key, sub = jax.random.split(key)
        if discrete:
            a = jax.random.randint(sub, (num_envs,), 0, env.action_size)
        else:
            a = jax.random.uniform(sub, (num_envs, env.action_size), jnp.float32, -1.0, 1.0)
        return (v_step(s, a), key), None

    run = jax.jit(lambda c: jax.lax.scan(body, c, None, length=length)[0])
    carry = (state, jax.random.key(seed + 1))
    jax.block_until_ready(run(carry))
    return lambda: jax.block_until_ready(run(carry))


def bench_preset(cfg: C.TrainConfig, updates: int, rounds: int) -> dict[str, float]:
    """``{"env": env steps/s, "train": env steps/s, "compile_s": ...}`` of one preset."""
    p = cfg.ppo
    env = build_env(cfg.env)
    trainer = make_trainer(env, p, discrete=cfg.env.discrete)
    t0 = time.perf_counter()
    ts = trainer.init(jax.random.key(p.seed))
    ts, m = trainer.update(ts)
    jax.block_until_ready((ts, m))
    compile_s = time.perf_counter() - t0
    run_env = env_loop(env, p.num_envs, p.rollout_len, trainer.nets.discrete, p.seed)
    best = {"env": float("inf"), "train": float("inf")}
    for _ in range(rounds):
        t0 = time.perf_counter()
        run_env()
        best["env"] = min(best["env"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        for _ in range(updates):
            ts, m = trainer.update(ts)
        jax.block_until_ready((ts, m))
        best["train"] = min(best["train"], (time.perf_counter() - t0) / updates)
    steps = p.steps_per_update
    return {"env": steps / best["env"], "train": steps / best["train"], "compile_s": compile_s}


# ----------------------------------------------------------------------------- Brax


def _shim_device_put_replicated() -> None:
    """Brax 0.14.2's ``train`` calls ``jax.device_put_replicated``, gone from new JAX."""
    if not hasattr(jax, "device_put_replicated"):
        jax.device_put_replicated = lambda x, devices: jax.tree.map(  # type: ignore[attr-defined]
            lambda a: jax.device_put(jnp.stack([a] * len(devices))), x)


class PlainGoalTask(BraxEnv):
    """A goal-conditioned env as a plain Brax ``Env`` (no episode bookkeeping, no
    auto-reset): ``reset`` is the goal wrapper's episode start, ``step`` the env's step
    with the wrapper's reward and termination. Brax's trainer adds its own wrappers."""

    def __init__(self, goal_env: Any):
        self.goal_env = goal_env

    observation_size = property(lambda self: self.goal_env.observation_size)
    action_size = property(lambda self: self.goal_env.action_size)
    backend = property(lambda self: "mjx")

    def reset(self, rng: jax.Array):
        s = self.goal_env.reset_episode(rng)
        zero = jnp.zeros((), jnp.float32)
        return s.replace(reward=zero, done=zero, metrics={})

    def step(self, state, action):
        inner = self.goal_env.env.step(state, action)
        nxt, reward, terminated = self.goal_env.transition(state, inner, action,
                                                           jax.random.key(0))
        return nxt.replace(reward=jnp.asarray(reward, jnp.float32),
                           done=terminated.astype(jnp.float32), metrics={})


def vs_brax(cfg: C.TrainConfig, rounds: int) -> dict[str, float]:
    """Env steps/s of our PPO and Brax PPO on continuous ZoneEnv goal reaching."""
    from brax.training.agents.ppo import networks as brax_nets
    from brax.training.agents.ppo import train as brax_ppo

    _shim_device_put_replicated()
    p = cfg.ppo
    env_cfg = C.replace(cfg.env, primitives=None, discrete=False)
    ours = bench_preset(C.replace(cfg, env=env_cfg), 1, rounds)
    goal_env = build_env(env_cfg)
    steps_per_epoch = p.steps_per_update * 2  # two updates per Brax training epoch
    # one epoch per round after two that compile (Brax times its epochs itself)
    sps: list[float] = []

    def progress(step: int, metrics: dict) -> None:
        if "training/sps" in metrics:
            sps.append(float(metrics["training/sps"]))

    network_factory = functools.partial(
        brax_nets.make_ppo_networks, policy_hidden_layer_sizes=p.policy_hidden,
        value_hidden_layer_sizes=p.value_hidden, activation=jax.nn.relu)
    brax_ppo.train(
        environment=PlainGoalTask(goal_env), num_timesteps=steps_per_epoch * (rounds + 2),
        num_evals=rounds + 3, episode_length=cfg.env.episode_length,
        num_envs=p.num_envs, unroll_length=p.rollout_len, num_minibatches=p.minibatches,
        batch_size=p.num_envs // p.minibatches, num_updates_per_batch=p.epochs,
        learning_rate=p.lr, entropy_cost=p.ent_coef, discounting=p.gamma,
        gae_lambda=p.gae_lambda, clipping_epsilon=p.clip_eps, max_grad_norm=p.max_grad_norm,
        normalize_observations=False, reward_scaling=1.0, seed=p.seed, num_eval_envs=p.minibatches,
        network_factory=network_factory, progress_fn=progress, run_evals=False)
    again = bench_preset(C.replace(cfg, env=env_cfg), 1, rounds)  # the load may have moved
    return {"ours": max(ours["train"], again["train"]), "env": max(ours["env"], again["env"]),
            "brax": max(sps[2:])}


# ----------------------------------------------------------------------------- CLI


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 epilog=__doc__.split("\n\n", 1)[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("overrides", nargs="*", help="config overrides key=value")
    ap.add_argument("--preset", nargs="+", default=None,
                    help=f"presets to time (default: {' '.join(DEFAULT_PRESETS)}; "
                    "with --vs-brax: zones_cpu)")
    ap.add_argument("--updates", type=int, default=1, help="updates timed per round")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved timed rounds")
    ap.add_argument("--vs-brax", action="store_true",
                    help="our PPO against Brax PPO on continuous ZoneEnv goal reaching")
    args = ap.parse_args(argv)
    presets = args.preset or (["zones_cpu"] if args.vs_brax else list(DEFAULT_PRESETS))
    known = C.presets()
    bad = [x for x in presets if x not in known]
    if bad:
        print(f"error: unknown preset {bad[0]!r}; known: {', '.join(known)}", file=sys.stderr)
        return 2
    if args.updates < 1 or args.rounds < 1:
        print("error: --updates and --rounds must be at least 1", file=sys.stderr)
        return 2
    print(f"devices: {jax.devices()} ({jax.default_backend()}), jax {jax.__version__}")
    for preset in presets:
        try:
            cfg = C.validate(C.apply_overrides(C.get_preset(preset), args.overrides))
        except (KeyError, ValueError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        p = cfg.ppo
        print(f"\npreset {preset} (env {cfg.env.name}, seed {p.seed}): {p.num_envs} envs x "
              f"{p.rollout_len} steps per update, {p.epochs} epochs x {p.minibatches} "
              f"minibatches of {p.minibatch_size}, hidden {p.policy_hidden}")
        if args.vs_brax:
            r = vs_brax(cfg, args.rounds)
            print(f"continuous goal reaching: our PPO {r['ours']:,.0f} env steps/s, Brax PPO "
                  f"{r['brax']:,.0f} env steps/s: ours / Brax = {r['ours'] / r['brax']:.2f}x "
                  f"(env alone {r['env']:,.0f} env steps/s)")
            continue
        r = bench_preset(cfg, args.updates, args.rounds)
        print(f"compile + first update: {r['compile_s']:.1f} s")
        print(f"env {r['env']:,.0f} env steps/s, training {r['train']:,.0f} env steps/s: "
              f"train / env = {r['train'] / r['env']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
