"""Where a PPO update's time goes: each phase jitted and timed on its own, per preset.

    python scripts/profile_train.py                          # zones_cpu and letters
    python scripts/profile_train.py --preset zones_cpu --repeats 3
    python scripts/profile_train.py --preset letters ppo.epochs=2

Phases (``gcrl_ltl.rl.ppo.Phases``; ``update`` is their composition in one jit):

* ``rollout``: ``rollout_len`` steps of the vmapped training env with the policy
  (with ``ppo.q_all_actions`` this includes branching every state with every action);
* ``Q targets (branching)``: that branching alone (``q_targets_all_actions`` on the
  rollout's first state, times ``rollout_len``), only with ``ppo.q_all_actions``;
* ``critic + GAE``: the critic on the ``T x B`` observations and final observations,
  then the reverse GAE scan;
* ``Q targets``: from the bootstrap values (``ppo.q_bootstrap``);
* ``batch``: the env-major flattening into ``N = T x B`` samples;
* ``epoch k``: one pass of ``minibatches`` Adam steps over the shuffled batch;
* ``update (one jit)``: the whole update, as training runs it;
* ``𝒱 round``: one round of the goal-value regression (``goal_value.*``):
  ``collect`` (``num_envs x length`` env steps of the trained-agent rule) and ``fit``.

Each phase is timed ``--repeats`` times after a compiling call; the best time counts
(the CPU may be shared). Prints the device, the seed and one table per preset.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import Any

import jax

from gcrl_ltl.rl.ppo import SGDCarry, make_trainer, q_targets_all_actions
from gcrl_ltl.training import config as C
from gcrl_ltl.training.train import build_env

DEFAULT_PRESETS = ("zones_cpu", "letters")


def best_time(fn: Callable[[], Any], repeats: int) -> float:
    """Seconds of the fastest of ``repeats`` calls of ``fn`` (after one compiling call)."""
    jax.block_until_ready(fn())
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return best


def profile_ppo(cfg: C.TrainConfig, repeats: int) -> list[tuple[str, float]]:
    """``[(phase, seconds)]`` of one PPO update of ``cfg``."""
    env = build_env(cfg.env)
    trainer = make_trainer(env, cfg.ppo, discrete=cfg.env.discrete)
    ph, p = trainer.phases, cfg.ppo
    ts = trainer.init(jax.random.key(p.seed))
    rows: list[tuple[str, float]] = []

    rollout = jax.jit(ph.rollout)
    rows.append(("rollout", best_time(lambda: rollout(ts), repeats)))
    _, tr, _ = rollout(ts)
    if trainer.nets.discrete and p.q_all_actions:
        branch = jax.jit(lambda prm, s: q_targets_all_actions(
            jax.vmap(env.step), trainer.nets, prm, s, p.gamma, p.q_bootstrap))
        t = best_time(lambda: branch(ts.params, ts.env_state), repeats)
        rows.append(("  of which Q targets (branching)", t * p.rollout_len))
    adv_fn = jax.jit(ph.advantages)
    rows.append(("critic + GAE", best_time(lambda: adv_fn(ts.params, tr), repeats)))
    a = adv_fn(ts.params, tr)
    q_fn = jax.jit(ph.q_targets)
    rows.append(("Q targets", best_time(lambda: q_fn(ts.params, tr, a.next_values), repeats)))
    batch_fn = jax.jit(ph.batch)
    q_tgt = q_fn(ts.params, tr, a.next_values)
    rows.append(("batch", best_time(lambda: batch_fn(tr, a, q_tgt), repeats)))
    batch = batch_fn(tr, a, q_tgt)
    epoch = jax.jit(ph.epoch)
    carry = SGDCarry(ts.params, ts.opt_state)
    keys = jax.random.split(jax.random.key(p.seed + 1), p.epochs)
    jax.block_until_ready(epoch(carry, keys[0], batch))  # compile
    for k in range(p.epochs):
        t0 = time.perf_counter()
        carry, info = epoch(carry, keys[k], batch)
        jax.block_until_ready((carry, info))
        rows.append((f"epoch {k + 1}", time.perf_counter() - t0))
    phases_total = sum(t for name, t in rows if not name.startswith(" "))
    rows.append(("sum of phases", phases_total))
    update = trainer.update
    ts1, _ = update(ts)  # compile; ts stays valid (no donation)
    rows.append(("update (one jit)", best_time(lambda: update(ts), repeats)))
    return rows


def profile_goal_value(cfg: C.TrainConfig, repeats: int) -> list[tuple[str, float]]:
    """``[(phase, seconds)]`` of one 𝒱 regression round (fresh networks: same shapes)."""
    from gcrl_ltl.goal_values.goal_value_train import (
        collect_goal_value_data,
        make_goal_value_trainer,
        rule_act_fn,
    )
    from gcrl_ltl.goal_values.values import value_all_goals
    from gcrl_ltl.rl.networks import act

    env = build_env(cfg.env, on_reach="resample")
    trainer = make_trainer(build_env(cfg.env), cfg.ppo, discrete=cfg.env.discrete)
    params = trainer.init(jax.random.key(cfg.ppo.seed)).params
    gv, name = cfg.goal_value, cfg.ppo.activation

    def act_fn(prm, rng, obs):
        return act(trainer.nets, prm, rng, obs)[0]

    def value_all(prm, base_obs):
        return value_all_goals(prm["value"], base_obs, env.goal_vectors, name)

    init, one_round = make_goal_value_trainer(env, act_fn, value_all, gv, name)
    rule = rule_act_fn(gv.rule, act_fn, name)
    collect = jax.jit(lambda prm, key: collect_goal_value_data(
        env, rule, value_all, prm, key, gv.num_envs, gv.length))
    t_collect = best_time(lambda: collect(params, jax.random.key(0)), repeats)
    gs = init(jax.random.key(gv.seed))
    t_round = best_time(lambda: one_round(gs, params), repeats)
    return [(f"𝒱 collect ({gv.num_envs} x {gv.length} env steps)", t_collect),
            (f"𝒱 fit ({gv.epochs} epochs x {gv.samples_per_round // gv.minibatch_size} "
             f"minibatches)", max(t_round - t_collect, 0.0)),
            (f"𝒱 round (x {gv.rounds} rounds per run)", t_round)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("overrides", nargs="*", help="config overrides key=value")
    ap.add_argument("--preset", nargs="+", default=list(DEFAULT_PRESETS))
    ap.add_argument("--repeats", type=int, default=2, help="timed calls per phase")
    ap.add_argument("--no-goal-value", action="store_true", help="skip the 𝒱 round")
    args = ap.parse_args(argv)
    known = C.presets()
    bad = [p for p in args.preset if p not in known]
    if bad:
        print(f"error: unknown preset {bad[0]!r}; known: {', '.join(known)}", file=sys.stderr)
        return 2
    if args.repeats < 1:
        print("error: --repeats must be at least 1", file=sys.stderr)
        return 2
    dev = jax.devices()
    print(f"devices: {dev} ({jax.default_backend()}), jax {jax.__version__}")
    for preset in args.preset:
        try:
            cfg = C.validate(C.apply_overrides(C.get_preset(preset), args.overrides))
        except (KeyError, ValueError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        p = cfg.ppo
        print(f"\npreset {preset} (env {cfg.env.name}, seed {p.seed}): {p.num_envs} envs x "
              f"{p.rollout_len} steps = {p.steps_per_update} env steps per update, "
              f"{p.epochs} epochs x {p.minibatches} minibatches of {p.minibatch_size}, "
              f"hidden {p.policy_hidden}")
        rows = profile_ppo(cfg, args.repeats)
        if not args.no_goal_value:
            rows += profile_goal_value(cfg, args.repeats)
        update_s = dict(rows)["update (one jit)"]
        print("| phase | seconds | share of the update |\n| --- | ---: | ---: |")
        for name, t in rows:
            share = f"{100 * t / update_s:.0f} %" if not name.startswith("𝒱") else ""
            print(f"| {name.strip()} | {t:.3f} | {share} |")
        print(f"training: {p.steps_per_update / update_s:,.0f} env steps/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
