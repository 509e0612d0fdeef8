"""The PPO update's FLOPs against this CPU's matmul throughput, measured in one process.

    python scripts/flops_train.py                  # the --vs-brax settings of bench_train
    python scripts/flops_train.py --rounds 3 ppo.epochs=4
    python scripts/flops_train.py --brax-sps 8649  # also Brax's fraction of the peak

Settings: ``bench_train.py --vs-brax``'s (the ``zones_cpu`` preset's batch, epochs,
minibatches and (256, 256) relu MLPs on continuous ZoneEnv goal reaching, no Q head).

Counted FLOPs (multiply-adds x 2, matmuls only; elementwise work is left out):

* per sample and Adam step, for each MLP of layer sizes ``(O, h1, h2, out)``: forward
  ``2 sum(in out)``, weight gradients the same again, input gradients of every layer
  but the first once more;
* one update: ``epochs x N`` samples through the policy and the critic forward and
  backward (the same for Brax's PPO, whose loss runs both networks forward and
  backward on every sample of every minibatch and takes its GAE baseline from the same
  critic forward), plus, for ours, the critic's forward on the ``N`` observations and
  the ``N`` final observations for GAE before the epochs (Brax: only the last step's
  bootstrap value per minibatch, left out). Neither trains a Q head here (continuous
  actions).

XLA's own count (``cost_analysis``, which counts a loop's body once: one Adam step) is
printed next to it.

Peak: a jitted ``lax.scan`` of f32 ``[mb, h] x [h, h]`` and ``[mb, O] x [O, h]``
products, the update's own shapes, timed in rounds interleaved with one epoch of our
update (``Trainer.phases.epoch``) and the whole update; the fastest round of each counts.
Prints GFLOP/s of each and the fraction of the peak; ``--brax-sps`` (Brax PPO's env
steps/s from ``bench_train.py --vs-brax``, measured at a similar load) gives Brax's,
and the fastest any learner of these FLOPs could train at this peak with the env's
own stepping time (``bench_train``'s ``env`` loop) added.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

# isort: off
import envs_mjx  # noqa: F401  (first: keeps MJX's Warp probe off stdout)
# isort: on
import jax
import jax.numpy as jnp

from gcrl_ltl.rl.ppo import SGDCarry, make_trainer
from gcrl_ltl.training import config as C
from gcrl_ltl.training.train import build_env

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from bench_train import env_loop  # noqa: E402


def mlp_flops(sizes: Sequence[int], backward: bool = True) -> int:
    """Matmul FLOPs of one sample through an MLP of layer ``sizes`` (forward [+ backward])."""
    macs = [a * b for a, b in zip(sizes[:-1], sizes[1:], strict=False)]
    fwd = 2 * sum(macs)
    return fwd + (fwd + 2 * sum(macs[1:]) if backward else 0)


def matmul_peak(mb: int, obs: int, hidden: int, reps: int = 64):
    """``(flops, run)``: a jitted scan of ``reps`` pairs of ``[mb, obs] x [obs, hidden]``
    and ``[mb, hidden] x [hidden, hidden]`` f32 products (each a real dependency)."""
    k1, k2, k3 = jax.random.split(jax.random.key(0), 3)
    x = jax.random.normal(k1, (mb, obs), jnp.float32)
    w0 = jax.random.normal(k2, (obs, hidden), jnp.float32) / obs**0.5
    w1 = jax.random.normal(k3, (hidden, hidden), jnp.float32) / hidden**0.5

    def body(h, _):
        h = jnp.tanh(x @ w0 + h @ w1)  # tanh keeps values bounded; its cost is counted 0
        return h, None

    fn = jax.jit(lambda h: jax.lax.scan(body, h, None, length=reps)[0])
    h0 = jnp.zeros((mb, hidden), jnp.float32)
    jax.block_until_ready(fn(h0))
    flops = reps * 2 * mb * hidden * (obs + hidden)
    return flops, lambda: jax.block_until_ready(fn(h0))


def best(fn, seconds: dict, key: str) -> None:
    t0 = time.perf_counter()
    fn()
    seconds[key] = min(seconds.get(key, float("inf")), time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("overrides", nargs="*", help="config overrides key=value")
    ap.add_argument("--preset", default="zones_cpu")
    ap.add_argument("--rounds", type=int, default=2, help="interleaved timed rounds")
    ap.add_argument("--brax-sps", type=float, default=None,
                    help="Brax PPO's env steps/s at these settings (bench_train --vs-brax)")
    args = ap.parse_args(argv)
    cfg = C.validate(C.apply_overrides(C.get_preset(args.preset), args.overrides))
    cfg = C.replace(cfg, env=C.replace(cfg.env, primitives=None, discrete=False))
    p = cfg.ppo
    env = build_env(cfg.env)
    trainer = make_trainer(env, p, discrete=False)
    nets, n, mb = trainer.nets, p.steps_per_update, p.minibatch_size
    o, a = env.observation_size, env.action_size
    pi_sizes, v_sizes = (o, *p.policy_hidden, a), (o, *p.value_hidden, 1)
    per_sample = mlp_flops(pi_sizes) + mlp_flops(v_sizes)
    epochs_flops = p.epochs * n * per_sample
    ours_flops = epochs_flops + 2 * n * mlp_flops(v_sizes, backward=False)
    brax_flops = epochs_flops
    print(f"devices: {jax.devices()}, jax {jax.__version__}; obs {o}, actions {a}, "
          f"params {sum(x.size for x in jax.tree.leaves(trainer.init(jax.random.key(0)).params))}"
          f"; Q head: {nets.q is not None}")
    print(f"{n} samples x {p.epochs} epochs, minibatch {mb}; per sample and Adam step "
          f"{per_sample / 1e6:.3f} MFLOP (policy {pi_sizes}, critic {v_sizes})")
    print(f"update: ours {ours_flops / 1e9:.1f} GFLOP, Brax {brax_flops / 1e9:.1f} GFLOP "
          f"(epochs alone {epochs_flops / 1e9:.1f})")

    ts = trainer.init(jax.random.key(p.seed))
    ph = trainer.phases
    _, tr, _ = jax.jit(ph.rollout)(ts)
    adv = jax.jit(ph.advantages)(ts.params, tr)
    batch = jax.jit(ph.batch)(tr, adv, ph.q_targets(ts.params, tr, adv.next_values))
    epoch = jax.jit(ph.epoch)
    carry = SGDCarry(ts.params, ts.opt_state)
    key = jax.random.key(1)
    step_cost = epoch.lower(carry, key, batch).compile().cost_analysis()
    step_cost = step_cost[0] if isinstance(step_cost, list) else step_cost
    xla_flops = step_cost.get("flops", float("nan")) if step_cost else float("nan")
    print(f"XLA's count of the epoch's loop body (one Adam step, all ops): "
          f"{xla_flops / 1e9:.2f} GFLOP (matmuls counted here: {mb * per_sample / 1e9:.2f})")
    jax.block_until_ready(epoch(carry, key, batch))
    peak_flops, peak = matmul_peak(mb, o, max(p.policy_hidden))
    run_env = env_loop(env, p.num_envs, p.rollout_len, False, p.seed)
    jax.block_until_ready(trainer.update(ts))
    t: dict[str, float] = {}
    for _ in range(args.rounds):
        best(peak, t, "peak")
        best(lambda: jax.block_until_ready(epoch(carry, key, batch)), t, "epoch")
        best(peak, t, "peak")
        best(lambda: jax.block_until_ready(trainer.update(ts)), t, "update")
        best(run_env, t, "env")
    peak_gfs = peak_flops / t["peak"] / 1e9
    epoch_gfs = n * per_sample / t["epoch"] / 1e9
    learner_s = t["update"] - t["env"]
    print(f"matmul peak {peak_gfs:.1f} GFLOP/s ([{mb}, {o}]x[{o}, h] + [{mb}, h]x[h, h])")
    print(f"ours: epoch {t['epoch']:.3f} s = {epoch_gfs:.1f} GFLOP/s "
          f"({epoch_gfs / peak_gfs:.2f} of peak); update {t['update']:.3f} s "
          f"({n / t['update']:,.0f} env steps/s), env loop alone {t['env']:.3f} s; "
          f"update minus env {learner_s:.3f} s = {ours_flops / learner_s / 1e9:.1f} GFLOP/s "
          f"({ours_flops / learner_s / 1e9 / peak_gfs:.2f} of peak)")
    ideal_s = t["env"] + ours_flops / (peak_flops / t["peak"])
    print(f"learner at the peak + env: {ideal_s:.3f} s per update = {n / ideal_s:,.0f} "
          f"env steps/s at most")
    if args.brax_sps:
        brax_s = n / args.brax_sps
        brax_learner = brax_s - t["env"]
        print(f"Brax: {args.brax_sps:,.0f} env steps/s = {brax_s:.3f} s per update; minus env "
              f"{brax_learner:.3f} s = {brax_flops / brax_learner / 1e9:.1f} GFLOP/s "
              f"({brax_flops / brax_learner / 1e9 / peak_gfs:.2f} of peak); 2x Brax needs "
              f"{2 * args.brax_sps:,.0f}, the peak bound is {n / ideal_s / args.brax_sps:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
