"""Goal-conditioned supervised learning with the goal graph and 𝒱 (Alg. 2, App. B.2).

``update(state) -> (state, metrics)`` is one jitted function:

1. **collect** (``lax.scan`` over the vmapped env): every env starts a fresh episode of
   ``horizon`` steps; its goal ``g`` is the one the env drew at reset. It first travels
   the goal graph (:mod:`gcrl_ltl.training.goal_graph`) to the node ``g'`` closest to ``g``,
   chasing at each step the next hop of the shortest path from the last reached
   node, for at most ``graph_budget * horizon`` steps; then it runs ``π(.|s, g)``;
2. **relabel** every step with each proposition's first later occurrence
   (:mod:`gcrl_ltl.training.gcsl_data`) and **insert** the trajectories into the ring buffer;
   the goals reached become graph nodes (in an achieved-goal space a share
   ``achieved_goals`` of the policy tuples takes a later state's goal instead);
3. ``epochs x minibatches`` Adam steps (``lax.scan``), each on fresh samples of the
   whole buffer: the policy by maximum likelihood of ``a_t`` given ``(s_t, g)`` for the
   relabelled goals; the critic ``V(s_t, g)`` and the Q head ``Q(s_t, g, a_t)`` (every
   goal at once) regressed to the hindsight return ``gamma^(h-1)``, 0 where ``g`` never
   holds later (optionally also on the goals later states achieve, ``achieved_values``,
   and on ``value_goals`` goals per row instead of all); 𝒱(s_j, g_t, g_k) towards
   ``V(s_t, g_k)`` (Eq. 5, with its own Adam, learning rate and minibatch, App. G.4).

Bias of the zero targets: a goal reached only after the stored trajectory ends
counts as never reached, so V and Q underestimate, by at most ``gamma^left`` where
``left`` is the number of steps observed after ``t``: negligible except in the last
``~1/(1 - gamma)`` steps of a trajectory, and it is the value of reaching ``g``
within the remaining budget, which is what a timed-out agent gets.
``censor_horizon`` drops the zeros of those last steps. (V and Q are the values of
the behaviour that collected the data, which chased other goals too: pessimistic
for ``π(.|s, g)`` as well; the LTL agent uses them to rank goals and to flag
dangers, not as calibrated probabilities.)

The output ``params`` are ``{"policy", "value", "q", "goal_value"}`` with the
conventions of :mod:`gcrl_ltl.rl.networks` and :mod:`gcrl_ltl.goal_values.values`, as the LTL
agent and :func:`gcrl_ltl.training.checkpoint.save_checkpoint` expect.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from gcrl_ltl.goal_values.goal_value_train import goal_value_loss
from gcrl_ltl.goal_values.values import (
    goal_value_table,
    init_goal_value,
    q_all_goals,
    value_all_goals,
)
from gcrl_ltl.rl import adam
from gcrl_ltl.rl.networks import (
    ActorCritic,
    act,
    critic,
    init_params,
    make_networks,
    policy_dist,
    to_env_action,
)
from gcrl_ltl.rl.ppo import PPOConfig
from gcrl_ltl.rl.rollout import split_done
from gcrl_ltl.rl.wrappers import GOAL, LABELS, batched_step
from gcrl_ltl.training.gcsl_data import (
    Indices,
    ReplayBuffer,
    Steps,
    buffer_init,
    buffer_insert,
    hindsight_targets,
    relabel,
    sample_indices,
)
from gcrl_ltl.training.goal_graph import GraphPlan, graph_step, plan_episode

GOAL_VALUE_FITS = ("alg2", "legs")
"""``GCSLConfig.goal_value_fit`` choices."""


@dataclass(frozen=True)
class GCSLConfig:
    """Hyper-parameters of GCSL (defaults: App. G.4's Ant-16rooms settings where given)."""

    num_envs: int = 256
    """Episodes collected in parallel per update."""
    horizon: int = 1000
    """Steps per collected episode ``T`` (the paper's 1000-step budget); at most the env's
    ``episode_length``. An update consumes ``num_envs * horizon`` env steps."""
    total_steps: int = 3_000_000
    """Env steps to train for (Table 2: 3e6); rounded down to whole updates."""
    use_graph: bool = True
    """Travel the goal graph towards ``g'`` first (Alg. 2); False: plain GCSL."""
    graph_budget: float = 0.5
    """Share of ``horizon`` an episode may spend travelling to ``g'``."""
    action_persistence: float = 0.0
    """Probability that the collecting behaviour repeats its previous action instead of
    sampling ``π`` (0: every step sampled, as Alg. 2). With one high-level action per env
    step, a nearly uniform early policy makes the robot jitter in place, and hindsight
    has little motion to relabel; repeated actions travel (runs of ``1 / (1 - p)`` steps
    on average). Only collection changes: the policy still decides every step."""
    decision_tuples: bool = False
    """Imitate only the steps where the collecting behaviour drew its action from ``π``
    (False: every step, the repeated actions too). With ``action_persistence`` the action
    of a repeated step is the previous one, which the state's velocities reveal, so a
    policy fitted on every step learns to go on with whatever it was doing (on the Ant
    its entropy fell to 0.12 of log 16 = 2.77); a drawn action depends on the state and
    the goal only. Critic and Q still regress every step."""
    buffer_size: int = 20_000_000
    """Replay capacity in env steps (App. G.4: 2e7); holds ``buffer_size // horizon``
    trajectories, at least ``num_envs``."""
    epochs: int = 1
    """Gradient steps per update, in passes of the new data: ``epochs * num_envs *
    horizon / minibatch_size`` steps, each on a minibatch drawn from the whole buffer."""
    minibatch_size: int = 512
    """Policy, critic and Q samples per Adam step (App. G.4: 512)."""
    lr: float = 5e-4
    """Adam learning rate of the policy, critic and Q head (App. G.4: 5e-4)."""
    gamma: float = 0.99
    """Discount of the hindsight returns (App. G.4: 0.99)."""
    achieved_goals: float = 0.0
    """Share of the policy tuples relabelled with the goal a later state achieves,
    ``(s_t, g = s_{t+h}, a_t)`` (Alg. 2, step 4, writes every tuple so: 1.0), instead of a
    proposition that holds later; needs an achieved-goal space (``env.goal_space =
    "achieved"``, e.g. the Ant's torso position). Every state is a goal, so every step
    teaches the policy, where the propositions (16 room centres) are rarely reached by an
    early, nearly random behaviour. Critic, Q and 𝒱 stay on the propositions unless
    ``achieved_values`` is set."""
    achieved_values: float = 0.0
    """Weight of a second critic and Q regression on achieved goals (0: off; needs an
    achieved-goal space): each critic row ``s_t`` also takes the goal of a later state
    ``s_{t+h}`` of its episode, ``h`` uniform over every stored later state, with the
    hindsight return ``gamma^(h - 1)``. The propositions' goal vectors are places of the
    same space (the Ant's room centres), so ``V(s, g)`` of a room is learned from every
    walk that passes near its centre, not only from the rare episodes whose labels hit the
    room, and the values that 𝒱 regresses (Eq. 5) and the planner weighs (Eq. 6) leave
    their floor (on the CPU Ant they still misrank rooms: the README's Ant section)."""
    max_hindsight: int = 0
    """Policy tuples ``(s_t, g, a_t, h)`` only for ``h <= max_hindsight`` (0: every ``h``, as
    Alg. 2): the action of a step far from the goal it is relabelled with says little about
    reaching it, and while the behaviour is nearly random those tuples dominate."""
    value_goals: int = 0
    """Goals each critic/Q row is regressed on, drawn uniformly per row (0: every goal).
    The critic and Q over all ``P`` goals are most of an update's compute (Ant, 16 rooms,
    CPU: a 512-row gradient step with 4 goals takes 0.2 of the time with all,
    ``scripts/bench_gcsl.py``); fewer goals per row is a cheaper, noisier estimate of the
    same regression."""
    censor_horizon: int = 0
    """Zero targets (goal never reached later) are used only for steps with at least this
    many observed steps after them, or whose episode terminated (0: all)."""
    goal_value_fit: str = "alg2"
    """Which 𝒱 the agent ships (`GOAL_VALUE_FITS`): ``"alg2"``, the 𝒱 regressed with the
    policy on the critic's hindsight values of the collecting behaviour (Eq. 5 inside
    Alg. 2, the ``gcsl.goal_value_*`` settings); ``"legs"``, after training, a 𝒱 fitted
    on the returns of the legs the trained agent itself drives while chasing goals by its
    own rule (the ``goal_value.*`` section, as PPO's 𝒱; episodes of ``env.value_config``).
    Where the behaviour seldom reaches most goals, Alg. 2's values rank goals by how often
    the walk passed them, not by what the policy can drive (README, Ant-16rooms)."""
    goal_value_lr: float = 1e-3
    """Adam learning rate of 𝒱 (App. G.4: 1e-3)."""
    goal_value_minibatch_size: int = 100
    """𝒱 samples per Adam step, one 𝒱 step per policy step (App. G.4: 100)."""
    j0_fraction: float = 0.5
    """Share of 𝒱 samples with ``s_j`` the episode's initial state (where 𝒱 is queried)."""
    max_grad_norm: float = 1.0
    """Global-norm clip, per network."""
    policy_hidden: tuple[int, ...] = (256, 256, 256)
    """Hidden widths of the policy (Table 4: GCSL (256, 256, 256))."""
    value_hidden: tuple[int, ...] = (256, 256, 256)
    """Hidden widths of the critic ``V(s, g)``."""
    q_hidden: tuple[int, ...] = (256, 256, 256)
    """Hidden widths of the Q head ``Q(s, g, .)``."""
    goal_value_hidden: tuple[int, ...] = (256, 256, 256)
    """Hidden widths of 𝒱 (Table 4: (256, 256, 256))."""
    activation: str = "relu"
    """Hidden activation of every network."""
    seed: int = 0
    """Seed of parameters, environments and sampling."""

    @property
    def steps_per_update(self) -> int:
        return self.num_envs * self.horizon

    @property
    def num_updates(self) -> int:
        return max(self.total_steps // self.steps_per_update, 1)

    @property
    def minibatches(self) -> int:
        return max(self.steps_per_update // self.minibatch_size, 1)

    @property
    def capacity(self) -> int:
        return max(self.buffer_size // self.horizon, self.num_envs)


class GCSLState(NamedTuple):
    """Carry of training: ``params`` = ``{"policy", "value", "q", "goal_value"}``, the
    Adam states of the agent's networks and of 𝒱, the buffer, the graph's nodes
    (bool ``[P]``: goals reached so far), PRNG key, updates done."""

    params: dict[str, Any]
    opt_state: adam.AdamState
    gv_opt_state: adam.AdamState
    buffer: ReplayBuffer
    nodes: jax.Array
    rng: jax.Array
    update: jax.Array


class GCSLLoss(NamedTuple):
    """Mean diagnostics of the Adam steps of an update."""

    policy_nll: jax.Array
    value: jax.Array
    q: jax.Array
    goal_value: jax.Array
    entropy: jax.Array
    grad_norm: jax.Array


class GCSLMetrics(NamedTuple):
    """Per-update scalars over the collected episodes (their first episode per env).

    ``success_rate``: reached the sampled goal; ``steps_to_goal``: mean steps of those;
    ``target_rate``: reached ``g'`` among episodes whose ``g'`` is not the start;
    ``graph_fraction``: share of steps spent travelling the graph; ``graph_size``: goals
    in the graph; ``buffer_steps``: env steps held in the buffer.
    """

    episodes: jax.Array
    success_rate: jax.Array
    steps_to_goal: jax.Array
    target_rate: jax.Array
    graph_fraction: jax.Array
    graph_size: jax.Array
    buffer_steps: jax.Array
    loss: GCSLLoss


class GCSLTrainer(NamedTuple):
    """``init(rng) -> GCSLState`` and jitted ``update(GCSLState) -> (GCSLState, GCSLMetrics)``
    (the state is donated: do not reuse the argument)."""

    init: Any
    update: Any
    nets: ActorCritic
    cfg: GCSLConfig


class Batch(NamedTuple):
    """One minibatch: policy samples ``pi_*`` ``[M, ...]`` (``pi_obs`` conditioned on the
    relabelled goal), critic/Q samples ``v_*`` (``v_target``/``v_mask`` ``[M, P]``, or
    ``[M, k]`` for the goals ``v_goals`` ``[M, k]`` of each row), and the
    same rows conditioned on a later state's achieved goal, ``ach_obs`` ``[M, O]`` with
    ``ach_target``/``ach_mask`` ``[M]`` (None without ``achieved_values``)."""

    pi_obs: jax.Array
    pi_action: jax.Array
    pi_valid: jax.Array
    v_base: jax.Array
    v_action: jax.Array
    v_target: jax.Array
    v_mask: jax.Array
    v_goals: jax.Array | None = None
    ach_obs: jax.Array | None = None
    ach_target: jax.Array | None = None
    ach_mask: jax.Array | None = None


def _masked_mse(pred: jax.Array, target: jax.Array, mask: jax.Array) -> jax.Array:
    return 0.5 * jnp.sum(jnp.where(mask, jnp.square(pred - target), 0.0)) / jnp.maximum(
        jnp.sum(mask), 1)


def gcsl_loss(params: dict[str, Any], batch: Batch, nets: ActorCritic, goal_vectors: jax.Array,
              activation: str = "relu", achieved_values: float = 0.0,
              ) -> tuple[jax.Array, GCSLLoss]:
    """``-mean log π(a_t|s_t, g) + 0.5 mse(V) + 0.5 mse(Q)`` on one :class:`Batch`, plus
    ``achieved_values`` times the same two mse on the achieved-goal rows.

    The three networks are separate, so the sum trains each on its own term.
    """
    dp = policy_dist(nets, params, batch.pi_obs)
    logp = nets.dist.log_prob(dp, batch.pi_action)
    valid = batch.pi_valid.astype(jnp.float32)
    nll = -jnp.sum(logp * valid) / jnp.maximum(jnp.sum(valid), 1.0)
    if batch.v_goals is not None:
        goal_vectors = goal_vectors[batch.v_goals]  # [M, k, G]: each row its own goals
    v = value_all_goals(params["value"], batch.v_base, goal_vectors, activation)  # [M, P]
    q = q_all_goals(params["q"], batch.v_base, goal_vectors, activation)  # [M, P, A]
    q_taken = jnp.take_along_axis(q, batch.v_action[:, None, None], axis=-1)[..., 0]
    v_loss = _masked_mse(v, batch.v_target, batch.v_mask)
    q_loss = _masked_mse(q_taken, batch.v_target, batch.v_mask)
    if achieved_values > 0.0:
        v_ach = critic(nets, params, batch.ach_obs)  # [M]
        q_ach = jnp.take_along_axis(nets.q.apply(params["q"], batch.ach_obs),
                                    batch.v_action[:, None], axis=-1)[:, 0]
        v_loss = v_loss + achieved_values * _masked_mse(v_ach, batch.ach_target, batch.ach_mask)
        q_loss = q_loss + achieved_values * _masked_mse(q_ach, batch.ach_target, batch.ach_mask)
    entropy = jnp.sum(nets.dist.entropy(dp) * valid) / jnp.maximum(jnp.sum(valid), 1.0)
    z = jnp.zeros(())
    return nll + v_loss + q_loss, GCSLLoss(nll, v_loss, q_loss, z, entropy, z)


class _StepCarry(NamedTuple):
    state: Any
    action: jax.Array
    last: jax.Array
    travelling: jax.Array
    first_episode: jax.Array
    fresh: jax.Array
    success: jax.Array
    success_step: jax.Array
    reached_target: jax.Array
    rng: jax.Array


class Collected(NamedTuple):
    """A collection, ``[T, N, ...]``: ``s_t`` (base part), ``a_t``, ``L(s_t)`` (False where
    unknown), ``L(s_{t+1})``, termination and truncation of step ``t``, and whether the
    step chased a hop of the goal graph, and whether its action was drawn from the policy
    (not repeated by ``persistence``)."""

    base_obs: jax.Array
    action: jax.Array
    labels: jax.Array
    next_labels: jax.Array
    termination: jax.Array
    truncation: jax.Array
    travelling: jax.Array
    decided: jax.Array


class CollectStats(NamedTuple):
    """Scalars of a collection, over each env's first episode (see :class:`GCSLMetrics`)."""

    episodes: jax.Array
    success_rate: jax.Array
    steps_to_goal: jax.Array
    target_rate: jax.Array
    graph_fraction: jax.Array


def collect(env: Any, nets: ActorCritic, params: dict[str, Any], nodes: jax.Array,
            rng: jax.Array, num_envs: int, horizon: int, budget: int,
            activation: str = "relu", persistence: float = 0.0,
            ) -> tuple[Collected, CollectStats]:
    """Alg. 2, steps 1-3: ``num_envs`` fresh episodes of ``horizon`` steps.

    Each episode's goal ``g`` is ``info["goal"]`` at reset. During the first ``budget``
    steps, until ``g'`` is reached, the policy is conditioned on the next hop of the
    shortest path from the last reached node (:func:`~gcrl_ltl.training.goal_graph.graph_step`),
    then on ``g``. An env whose episode ends early is auto-reset and chases ``g``.

    Args:
        nodes: bool ``[P]``, the goal graph.
        budget: steps allowed for travelling the graph (0: plain GCSL).
        persistence: probability of repeating the previous action
            (``GCSLConfig.action_persistence``); never across an episode's start.
    """
    base_size, goal_vectors = env.base_observation_size, jnp.asarray(env.goal_vectors)
    k_reset, k_run = jax.random.split(rng)
    state = jax.vmap(env.reset)(jax.random.split(k_reset, num_envs))
    goal = state.info[GOAL].astype(jnp.int32)
    table = goal_value_table(params["value"], params["goal_value"], state.obs[:, :base_size],
                             goal_vectors, activation)
    plan: GraphPlan = plan_episode(table, nodes, goal)
    v_graph_step = jax.vmap(graph_step, in_axes=(0, 0, 0, None))
    rows = jnp.arange(num_envs)

    def one(c: _StepCarry, t):
        rng, key = jax.random.split(c.rng)
        base = c.state.obs[:, :base_size]
        # after a mid-collection auto-reset info["labels"] is the old episode's last
        labels = c.state.info[LABELS].astype(bool) & ~c.fresh[:, None]
        last, at_target, hop_goal = v_graph_step(plan, c.last, labels, nodes)
        travelling = c.travelling & c.first_episode & ~at_target & (t < budget)
        cond = jnp.where(travelling, hop_goal, goal)
        env_action, action, _ = act(nets, params, key, env.goal_observation(base, cond))
        keep = jnp.zeros((num_envs,), bool)
        if persistence > 0.0:
            rng, k_keep = jax.random.split(rng)
            keep = (jax.random.uniform(k_keep, (num_envs,)) < persistence) & ~c.fresh & (t > 0)
            action = jnp.where(keep, c.action, action)
            env_action = to_env_action(nets, action)
        nxt = batched_step(env)(c.state, env_action)
        term, trunc = split_done(nxt)
        next_labels = nxt.info[LABELS].astype(bool)
        hit = c.first_episode & next_labels[rows, goal] & ~c.success
        ended = term + trunc > 0
        carry = _StepCarry(nxt, action, last, travelling, c.first_episode & ~ended, ended,
                           c.success | hit, jnp.where(hit, t + 1, c.success_step),
                           c.reached_target | (c.first_episode & at_target), rng)
        return carry, Collected(base, action, labels, next_labels, term, trunc, travelling,
                                ~keep)

    no = jnp.zeros((num_envs,), bool)
    c0 = _StepCarry(state, jnp.zeros((num_envs,), jnp.int32), jnp.zeros((num_envs,), jnp.int32),
                    jnp.full((num_envs,), budget > 0),
                    ~no, no, no, jnp.zeros((num_envs,), jnp.int32), no, k_run)
    c, tr = jax.lax.scan(one, c0, jnp.arange(horizon, dtype=jnp.int32))
    # g' = start is reached at once: such episodes are left out of target_rate
    graph_eps = (plan.target > 0) & (budget > 0)
    stats = CollectStats(
        jnp.float32(num_envs), jnp.mean(c.success),
        jnp.sum(c.success_step) / jnp.maximum(jnp.sum(c.success), 1),
        jnp.sum(c.reached_target & graph_eps) / jnp.maximum(jnp.sum(graph_eps), 1),
        jnp.mean(tr.travelling))
    return tr, stats


def _clip_all(grads: dict[str, Any], max_norm: float) -> tuple[dict[str, Any], jax.Array]:
    clipped = {k: adam.clip_by_global_norm(g, max_norm) for k, g in grads.items()}
    return {k: g for k, (g, _) in clipped.items()}, adam.global_norm(
        [n for _, n in clipped.values()])


def make_gcsl_trainer(env: Any, cfg: GCSLConfig) -> GCSLTrainer:
    """Build ``init`` and the jitted ``update`` for a goal env with discrete actions.

    Args:
        env: one instance of a goal-conditioned env (``GoalEnv``'s protocol): ``reset``,
            ``step``, ``action_size``, ``base_observation_size``, ``goal_size``,
            ``goal_vectors [P, G]``, ``goal_observation``, ``vector_observation`` (and
            ``achieved_goal`` for ``cfg.achieved_goals``), ``episode_length``, and
            ``info["goal"]`` / ``info["labels"]``. Use ``on_reach="resample"``: with
            ``"terminate"`` reaching ``g`` cuts the trajectory (correct, less data).
        cfg: hyper-parameters.
    """
    if cfg.horizon > getattr(env, "episode_length", cfg.horizon):
        raise ValueError("GCSLConfig.horizon must not exceed the env's episode_length")
    if not 0 <= cfg.value_goals <= len(env.goal_vectors):
        raise ValueError(f"GCSLConfig.value_goals = {cfg.value_goals}: must be in [0, "
                         f"{len(env.goal_vectors)}] (the env's goals)")
    achieved_space = getattr(env, "goal_space", "random") == "achieved"
    for name in ("achieved_goals", "achieved_values"):
        if getattr(cfg, name) > 0.0 and not achieved_space:
            raise ValueError(f"GCSLConfig.{name} > 0 relabels with the goals later states "
                             "achieve: it needs an achieved-goal space (env.goal_space="
                             "'achieved'), not random goal vectors")
    nets = make_networks(env.observation_size, env.action_size, True, PPOConfig(
        policy_hidden=cfg.policy_hidden, value_hidden=cfg.value_hidden, q_hidden=cfg.q_hidden,
        activation=cfg.activation))
    goal_vectors = jnp.asarray(env.goal_vectors, jnp.float32)
    n_props, base_size, act_name = goal_vectors.shape[0], env.base_observation_size, cfg.activation
    budget = int(cfg.graph_budget * cfg.horizon) if cfg.use_graph else 0

    def init(rng: jax.Array) -> GCSLState:
        k_net, k_gv, k_run = jax.random.split(rng, 3)
        params = init_params(nets, k_net)
        params["goal_value"] = init_goal_value(k_gv, base_size, env.goal_size,
                                               cfg.goal_value_hidden)
        agent = {k: params[k] for k in ("policy", "value", "q")}
        return GCSLState(params, adam.adam_init(agent), adam.adam_init(params["goal_value"]),
                         buffer_init(cfg.capacity, cfg.horizon, base_size, n_props),
                         jnp.zeros((n_props,), bool), k_run, jnp.zeros((), jnp.int32))

    def policy_observation(i: Indices, d: Steps) -> jax.Array:
        """``(s_t, g)`` of the policy tuples: a proposition's goal vector, or the goal
        achieved at row ``pi_future`` where ``pi_achieved``."""
        base = d.base_obs[i.pi_t, i.pi_slot]
        vec = goal_vectors[i.pi_goal]
        if cfg.achieved_goals > 0.0:
            later = env.achieved_goal(d.base_obs[i.pi_future, i.pi_slot])
            vec = jnp.where(i.pi_achieved[..., None], later, vec)
        return env.vector_observation(base, vec)

    def achieved_rows(i: Indices, d: Steps, base: jax.Array) -> tuple[jax.Array | None, ...]:
        """The critic rows ``base`` ``[M, B]`` conditioned on the goal of row ``v_future``:
        ``(obs [M, O], target gamma^(h - 1) [M], mask [M])`` (None without
        ``achieved_values``)."""
        if cfg.achieved_values <= 0.0:
            return None, None, None
        later = env.achieved_goal(d.base_obs[i.v_future, i.v_slot])
        h = (i.v_future - i.v_t).astype(jnp.float32)
        return env.vector_observation(base, later), cfg.gamma ** (h - 1.0), i.v_future > i.v_t

    def sgd_step(carry, i: Indices, d: Steps):
        params, opt, gv_opt = carry
        reach = d.reach_in[i.v_t, i.v_slot]
        if i.v_goals is not None:
            reach = jnp.take_along_axis(reach, i.v_goals, axis=-1)
        target, mask = hindsight_targets(reach, d.left[i.v_t, i.v_slot], cfg.gamma,
                                         cfg.censor_horizon)
        v_base = d.base_obs[i.v_t, i.v_slot]
        batch = Batch(policy_observation(i, d), d.action[i.pi_t, i.pi_slot], i.pi_valid, v_base,
                      d.action[i.v_t, i.v_slot], target, mask, i.v_goals,
                      *achieved_rows(i, d, v_base))
        agent = {k: params[k] for k in ("policy", "value", "q")}
        grads, info = jax.grad(gcsl_loss, has_aux=True)(agent, batch, nets, goal_vectors,
                                                        act_name, cfg.achieved_values)
        grads, norm = _clip_all(grads, cfg.max_grad_norm)
        agent, opt = adam.adam_update(grads, opt, agent, cfg.lr)
        # Eq. 5: 𝒱(s_j, g_t, g_k) -> V(s_t, g_k) of the critic before this step
        v_t = jax.lax.stop_gradient(value_all_goals(
            params["value"], d.base_obs[i.gv_t, i.gv_slot], goal_vectors, act_name))
        gv_loss, gv_grads = jax.value_and_grad(goal_value_loss)(
            params["goal_value"], d.base_obs[i.gv_j, i.gv_slot], i.gv_from, v_t, i.gv_valid,
            goal_vectors, act_name)
        gv_grads, _ = adam.clip_by_global_norm(gv_grads, cfg.max_grad_norm)
        gv_params, gv_opt = adam.adam_update(gv_grads, gv_opt, params["goal_value"],
                                             cfg.goal_value_lr)
        new = {**agent, "goal_value": gv_params}
        return (new, opt, gv_opt), info._replace(goal_value=gv_loss, grad_norm=norm)

    def update(ts: GCSLState) -> tuple[GCSLState, GCSLMetrics]:
        rng, k_col, k_sgd = jax.random.split(ts.rng, 3)
        tr, stats = collect(env, nets, ts.params, ts.nodes, k_col, cfg.num_envs, cfg.horizon,
                            budget, act_name, cfg.action_persistence)
        rel = relabel(tr.next_labels, tr.termination, tr.truncation)
        buf = buffer_insert(ts.buffer, Steps(tr.base_obs, tr.action, tr.labels, rel.reach_in,
                                             rel.left, rel.seg_start, rel.ahead, tr.decided))
        nodes = ts.nodes | tr.next_labels.any(axis=(0, 1))

        def epoch(carry, key):
            idx = sample_indices(key, buf, cfg.minibatches, cfg.minibatch_size,
                                 cfg.goal_value_minibatch_size, cfg.j0_fraction,
                                 cfg.max_hindsight, cfg.achieved_goals,
                                 cfg.achieved_values > 0.0, cfg.value_goals,
                                 cfg.decision_tuples)
            return jax.lax.scan(lambda c, i: sgd_step(c, i, buf.data), carry, idx)

        (params, opt, gv_opt), infos = jax.lax.scan(
            epoch, (ts.params, ts.opt_state, ts.gv_opt_state),
            jax.random.split(k_sgd, cfg.epochs))
        metrics = GCSLMetrics(*stats, jnp.sum(nodes), buf.size * cfg.horizon,
                              jax.tree.map(jnp.mean, infos))
        return GCSLState(params, opt, gv_opt, buf, nodes, rng, ts.update + 1), metrics

    return GCSLTrainer(jax.jit(init), jax.jit(update, donate_argnums=0), nets, cfg)
