"""Goal-conditioned PPO with a Q head (App. B.1, Alg. 1), one jitted update.

``update(train_state) -> (train_state, metrics)`` runs, inside one ``jax.jit``:
rollout ``lax.scan`` over the vmapped env -> critic on the batch -> GAE (reverse
scan) -> ``epochs x minibatches`` nested ``lax.scan`` of Adam steps on the
clipped PPO loss + value loss + Q loss - entropy bonus.

Networks (:mod:`gcrl_ltl.rl.networks`) are separate MLPs in one params pytree; for
discrete actions the Q head ``Q(s, g, .) in R^|A|`` is regressed to
``r + gamma (1 - term) v(s', g)`` with ``v`` held fixed: the critic ``V`` (Alg. 1) or
``max_a' Q(s', g, a')`` (``PPOConfig.q_bootstrap``), for the action taken or, by
branching the env state, for every action (``PPOConfig.q_all_actions``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from gcrl_ltl.rl import adam
from gcrl_ltl.rl.gae import compute_gae
from gcrl_ltl.rl.losses import clipped_policy_loss, normalize, q_loss, q_targets, value_loss
from gcrl_ltl.rl.networks import ActorCritic, act, critic, init_params, make_networks, policy_dist
from gcrl_ltl.rl.rollout import (
    EpisodeStats,
    EpisodeSummary,
    RolloutCarry,
    episode_stats_init,
    rollout,
    split_done,
)
from gcrl_ltl.rl.wrappers import batched_step


@dataclass(frozen=True)
class PPOConfig:
    """Hyper-parameters of goal-conditioned PPO."""

    num_envs: int = 64
    """Environments stepped in parallel (the batch ``B``)."""
    rollout_len: int = 32
    """Steps per environment per update (``T``); an update consumes ``B * T`` env steps."""
    total_steps: int = 1_000_000
    """Env steps to train for; rounded down to whole updates."""
    epochs: int = 4
    """Passes over each rollout batch."""
    minibatches: int = 8
    """Minibatches per epoch; minibatch size = ``B * T / minibatches``."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_eps: float = 0.2
    """PPO clip range epsilon."""
    ent_coef: float = 0.01
    """Weight of the entropy bonus."""
    vf_coef: float = 0.5
    """Weight of the critic's squared error."""
    q_coef: float = 0.5
    """Weight of the Q head's squared error (discrete actions only)."""
    q_all_actions: bool = False
    """Regress ``Q(s, g, a)`` for every action, not only the one taken (Alg. 1): each
    state is branched with every action (envs are pure functions), costing ``|A|`` extra
    env steps and critic evaluations per step, so that actions the policy rarely takes
    get accurate values too (argmax-Q execution depends on them)."""
    q_bootstrap: str = "critic"
    """Value of the reached state in the Q targets: ``"critic"``, ``V(s', g)`` (Alg. 1: Q of
    the PPO policy); ``"max_q"``, ``max_a' Q(s', g, a')`` of the Q head before the update
    (one fitted-Q-iteration backup per update: Q tends to the optimal Q*, the values of
    the greedy argmax-Q execution)."""
    lr: float = 3e-4
    """Adam learning rate (peak, if annealed)."""
    lr_schedule: str = "linear"
    """``"linear"`` (to 0 over training), ``"cosine"`` (to 0) or ``"constant"``."""
    adam_eps: float = 1e-5
    """Adam denominator epsilon."""
    max_grad_norm: float = 0.5
    """Global-norm clip, applied to each network's gradient separately."""
    normalize_advantages: bool = True
    """Standardise advantages per minibatch."""
    policy_hidden: tuple[int, ...] = (128, 128)
    """Hidden widths of the policy MLP."""
    value_hidden: tuple[int, ...] = (128, 128)
    """Hidden widths of the critic MLP ``V(s, g)``."""
    q_hidden: tuple[int, ...] = (128, 128)
    """Hidden widths of the Q-head MLP ``Q(s, g, .)`` (discrete actions)."""
    activation: str = "relu"
    """Hidden activation of every network (a key of ``nn.ACTIVATIONS``)."""
    init_log_std: float = -0.5
    """Initial log-std of the Gaussian policy (continuous actions)."""
    seed: int = 0
    """Seed of parameters, environments and sampling."""
    data_parallel: bool = True
    """Shard the env batch (and each minibatch) over ``jax.devices()`` when there are
    several and ``num_envs`` divides evenly; parameters are replicated."""

    @property
    def steps_per_update(self) -> int:
        return self.num_envs * self.rollout_len

    @property
    def num_updates(self) -> int:
        return max(self.total_steps // self.steps_per_update, 1)

    @property
    def minibatch_size(self) -> int:
        return self.steps_per_update // self.minibatches


def bootstrap_value(nets: ActorCritic, params: dict[str, Any], obs: jax.Array,
                    how: str = "critic") -> jax.Array:
    """Value of reached states ``obs[..., O]`` for the Q targets (``PPOConfig.q_bootstrap``)."""
    if how == "critic":
        return critic(nets, params, obs)
    if how == "max_q":
        return jnp.max(nets.q.apply(params["q"], obs), axis=-1)
    raise ValueError(f"unknown q_bootstrap {how!r}")


def q_targets_all_actions(step_fn: Any, nets: ActorCritic, params: dict[str, Any],
                          state: Any, gamma: float, how: str = "critic") -> jax.Array:
    """``r + gamma (1 - term) v(s'_a, g)`` for every action ``a`` by branching ``state[B]``,
    ``v`` from :func:`bootstrap_value`.

    Returns:
        ``[B, A]``.
    """
    batch = state.obs.shape[0]

    def branch(a: jax.Array) -> jax.Array:
        nxt = step_fn(state, jnp.full((batch,), a, jnp.int32))
        termination, _ = split_done(nxt)
        next_value = bootstrap_value(nets, params, nxt.info["final_obs"], how)
        return q_targets(nxt.reward.astype(jnp.float32), next_value, termination, gamma)

    return jax.vmap(branch, out_axes=-1)(jnp.arange(nets.action_size))


# ----------------------------------------------------------------------------- loss


class Batch(NamedTuple):
    """Training samples, ``[N, ...]`` (flattened ``T x B``); ``q_target`` is ``[N]`` (the
    action taken) or ``[N, A]`` (every action, ``PPOConfig.q_all_actions``)."""

    obs: jax.Array
    action: jax.Array
    log_prob: jax.Array
    advantage: jax.Array
    target: jax.Array
    q_target: jax.Array


class LossInfo(NamedTuple):
    """Scalar diagnostics of one minibatch step."""

    total: jax.Array
    policy: jax.Array
    value: jax.Array
    q: jax.Array
    entropy: jax.Array
    approx_kl: jax.Array
    clip_fraction: jax.Array
    grad_norm: jax.Array


def ppo_loss(
    params: dict[str, Any], batch: Batch, nets: ActorCritic, cfg: PPOConfig
) -> tuple[jax.Array, LossInfo]:
    """Total loss ``L_clip + vf_coef L_V + q_coef L_Q - ent_coef H`` on one minibatch."""
    dp = policy_dist(nets, params, batch.obs)
    log_prob = nets.dist.log_prob(dp, batch.action)
    adv = normalize(batch.advantage) if cfg.normalize_advantages else batch.advantage
    pi_loss, clip_frac = clipped_policy_loss(log_prob, batch.log_prob, adv, cfg.clip_eps)
    v_loss = value_loss(critic(nets, params, batch.obs), batch.target)
    if nets.discrete:
        qv = nets.q.apply(params["q"], batch.obs)
        qh_loss = q_loss(qv, batch.action, batch.q_target)
    else:
        qh_loss = jnp.zeros(())
    entropy = jnp.mean(nets.dist.entropy(dp))
    total = pi_loss + cfg.vf_coef * v_loss + cfg.q_coef * qh_loss - cfg.ent_coef * entropy
    log_ratio = log_prob - batch.log_prob
    approx_kl = jnp.mean(jnp.exp(log_ratio) - 1.0 - log_ratio)
    info = LossInfo(total, pi_loss, v_loss, qh_loss, entropy, approx_kl, clip_frac, jnp.zeros(()))
    return total, info


# ----------------------------------------------------------------------------- update


class TrainState(NamedTuple):
    """Everything the update carries from one call to the next."""

    params: dict[str, Any]
    opt_state: adam.AdamState
    env_state: Any
    episode: EpisodeStats
    rng: jax.Array
    update: jax.Array


class Metrics(NamedTuple):
    """Per-update metrics (scalars). Episode metrics cover episodes finished in the rollout."""

    episodes: jax.Array
    episode_return: jax.Array
    success_rate: jax.Array
    steps_to_goal: jax.Array
    loss: LossInfo
    lr: jax.Array
    value_mean: jax.Array


class SGDCarry(NamedTuple):
    """Carry of the Adam steps: parameters and optimiser state."""

    params: dict[str, Any]
    opt_state: adam.AdamState


class Phases(NamedTuple):
    """The update's phases as pure (un-jitted) functions; ``update`` is their composition.

    For profiling (``scripts/profile_train.py`` jits and times each) and tests.

    Attributes:
        rollout: ``TrainState -> (RolloutCarry, Transition[T, B], EpisodeSummary)``.
        advantages: ``(params, Transition) -> Advantages`` (critic on the batch + GAE).
        q_targets: ``(params, Transition, next_values[T, B]) -> [T, B]`` or ``[T, B, A]``.
        batch: ``(Transition, Advantages, q_target) -> Batch[N]`` (env-major flattening).
        epoch: ``(SGDCarry, key, Batch) -> (SGDCarry, LossInfo[minibatches])``: one pass.
    """

    rollout: Any
    advantages: Any
    q_targets: Any
    batch: Any
    epoch: Any


class Advantages(NamedTuple):
    """Critic values and GAE of a rollout, ``[T, B]`` each."""

    values: jax.Array
    next_values: jax.Array
    advantage: jax.Array
    target: jax.Array


class Trainer(NamedTuple):
    """``init(rng) -> TrainState`` and jitted ``update(TrainState) -> (TrainState, Metrics)``."""

    init: Any
    update: Any
    nets: ActorCritic
    cfg: PPOConfig
    phases: Phases | None = None


def lr_schedule(cfg: PPOConfig):
    """``count -> lr`` over all ``num_updates * epochs * minibatches`` Adam steps."""
    steps = cfg.num_updates * cfg.epochs * cfg.minibatches
    if cfg.lr_schedule == "linear":
        return adam.linear_schedule(cfg.lr, 0.0, steps)
    if cfg.lr_schedule == "cosine":
        return adam.cosine_schedule(cfg.lr, 0.0, steps)
    if cfg.lr_schedule == "constant":
        return adam.constant_schedule(cfg.lr)
    raise ValueError(f"unknown lr_schedule {cfg.lr_schedule!r}")


def _summary_metrics(s: EpisodeSummary) -> tuple[jax.Array, jax.Array, jax.Array]:
    n = jnp.maximum(s.episodes, 1.0)
    return s.returns / n, s.successes / n, s.success_steps / jnp.maximum(s.successes, 1.0)


def env_action_spec(env: Any, discrete: bool | None = None) -> tuple[bool, tuple[float, float]]:
    """``(discrete, (low, high))`` of an env.

    ``discrete`` defaults to ``env.discrete_actions``; the range (continuous actions) to
    ``env.action_range`` or ``(-1, 1)``.

    Raises:
        ValueError: ``discrete`` is None and the env does not say.
    """
    if discrete is None:
        discrete = getattr(env, "discrete_actions", None)
    if discrete is None:
        raise ValueError("cannot tell whether the env's actions are discrete: pass `discrete`")
    return bool(discrete), tuple(getattr(env, "action_range", (-1.0, 1.0)))


def batch_sharding(num_envs: int, enabled: bool = True):
    """``constrain(tree, axis)``: shard every leaf's ``axis`` over ``jax.devices()``.

    Identity when disabled, with one device, or when ``num_envs`` does not divide evenly.
    Inside ``jit`` this is all data parallelism needs: XLA partitions the vmapped env
    steps and the minibatch gradients along the batch axis and all-reduces the gradients
    of the replicated parameters.
    """
    devices = jax.devices()
    if not enabled or len(devices) < 2 or num_envs % len(devices):
        return lambda tree, axis=0: tree
    mesh = Mesh(np.asarray(devices), ("data",))

    def constrain(tree: Any, axis: int = 0) -> Any:
        def one(x):
            spec = [None] * x.ndim
            spec[axis] = "data"
            return jax.lax.with_sharding_constraint(x, NamedSharding(mesh, P(*spec)))

        return jax.tree.map(one, tree)

    return constrain


def make_trainer(env: Any, cfg: PPOConfig, discrete: bool | None = None) -> Trainer:
    """Build ``init`` and the jitted ``update`` for ``env`` (one instance; vmapped here).

    Args:
        env: Brax-style env with ``reset``, ``step``, ``observation_size``, ``action_size``
            and an auto-resetting episode wrapper (``info["truncation"]``, ``info["final_obs"]``).
        cfg: hyper-parameters.
        discrete: whether actions are categorical (default: ``env.discrete_actions``).
    """
    discrete, action_range = env_action_spec(env, discrete)
    nets = make_networks(env.observation_size, env.action_size, discrete, cfg, action_range)
    schedule = lr_schedule(cfg)
    v_reset, v_step = jax.vmap(env.reset), batched_step(env)
    v_step_each = jax.vmap(env.step)  # inside the vmap over actions of the Q targets
    n, mb = cfg.steps_per_update, cfg.minibatch_size
    branch_q = discrete and cfg.q_all_actions
    shard = batch_sharding(cfg.num_envs, cfg.data_parallel)

    def init(rng: jax.Array) -> TrainState:
        k_params, k_env, k_run = jax.random.split(rng, 3)
        params = init_params(nets, k_params)
        env_state = v_reset(jax.random.split(k_env, cfg.num_envs))
        return TrainState(params, adam.adam_init(params), shard(env_state),
                          shard(episode_stats_init(cfg.num_envs)), k_run,
                          jnp.zeros((), jnp.int32))

    def sgd_step(c: SGDCarry, minibatch: Batch) -> tuple[SGDCarry, LossInfo]:
        grads, info = jax.grad(ppo_loss, has_aux=True)(c.params, minibatch, nets, cfg)
        clipped = {k: adam.clip_by_global_norm(g, cfg.max_grad_norm) for k, g in grads.items()}
        grads = {k: g for k, (g, _) in clipped.items()}
        norm = adam.global_norm([nrm for _, nrm in clipped.values()])
        params, opt_state = adam.adam_update(
            grads, c.opt_state, c.params, schedule(c.opt_state.count), eps=cfg.adam_eps)
        return SGDCarry(params, opt_state), info._replace(grad_norm=norm)

    def epoch(c: SGDCarry, key: jax.Array, batch: Batch) -> tuple[SGDCarry, LossInfo]:
        perm = jax.random.permutation(key, n)[: cfg.minibatches * mb]
        shuffled = jax.tree.map(lambda x: x[perm].reshape(cfg.minibatches, mb, *x.shape[1:]),
                                batch)
        return jax.lax.scan(sgd_step, c, shard(shuffled, axis=1))

    def collect(ts: TrainState, key: jax.Array) -> tuple[RolloutCarry, Any, EpisodeSummary]:
        policy_fn = lambda k, obs: act(nets, ts.params, k, obs)  # noqa: E731
        extras_fn = (lambda s: q_targets_all_actions(v_step_each, nets, ts.params, s, cfg.gamma,
                                                     cfg.q_bootstrap)) if branch_q else None
        return rollout(v_step, policy_fn, RolloutCarry(ts.env_state, ts.episode, key),
                       cfg.rollout_len, extras_fn)

    def advantages(params: dict[str, Any], tr: Any) -> Advantages:
        values = critic(nets, params, tr.obs)
        next_values = critic(nets, params, tr.final_obs)
        adv, targets = compute_gae(tr.reward, values, next_values, tr.termination,
                                   tr.truncation, cfg.gamma, cfg.gae_lambda)
        return Advantages(values, next_values, adv, targets)

    def q_head_targets(params: dict[str, Any], tr: Any, next_values: jax.Array) -> jax.Array:
        if branch_q:
            return tr.extras
        if nets.discrete:
            boot = (next_values if cfg.q_bootstrap == "critic"
                    else bootstrap_value(nets, params, tr.final_obs, cfg.q_bootstrap))
            return q_targets(tr.reward, boot, tr.termination, cfg.gamma)
        return jnp.zeros_like(tr.reward)

    def make_batch(tr: Any, a: Advantages, q_tgt: jax.Array) -> Batch:
        # env-major flattening keeps each device's envs contiguous
        return shard(jax.tree.map(lambda x: x.swapaxes(0, 1).reshape(n, *x.shape[2:]),
                                  Batch(tr.obs, tr.action, tr.log_prob, a.advantage, a.target,
                                        q_tgt)))

    def update(ts: TrainState) -> tuple[TrainState, Metrics]:
        rng, k_roll, k_sgd = jax.random.split(ts.rng, 3)
        carry, tr, summary = collect(ts, k_roll)
        a = advantages(ts.params, tr)
        batch = make_batch(tr, a, q_head_targets(ts.params, tr, a.next_values))
        sgd, infos = jax.lax.scan(lambda c, k: epoch(c, k, batch),
                                  SGDCarry(ts.params, ts.opt_state),
                                  jax.random.split(k_sgd, cfg.epochs))
        ret, success, steps = _summary_metrics(summary)
        metrics = Metrics(summary.episodes, ret, success, steps,
                          jax.tree.map(jnp.mean, infos), schedule(ts.opt_state.count),
                          jnp.mean(a.values))
        new_ts = TrainState(sgd.params, sgd.opt_state, shard(carry.env_state),
                            shard(carry.episode), rng, ts.update + 1)
        return new_ts, metrics

    phases = Phases(rollout=lambda ts: collect(ts, jax.random.split(ts.rng, 3)[1]),
                    advantages=advantages, q_targets=q_head_targets, batch=make_batch,
                    epoch=epoch)
    return Trainer(init=jax.jit(init), update=jax.jit(update), nets=nets, cfg=cfg,
                   phases=phases)
