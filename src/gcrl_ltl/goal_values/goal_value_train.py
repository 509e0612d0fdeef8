"""Regression of the goal-value function 𝒱 on goal-chasing trajectories of the trained agent.

Data: a ``GoalEnv(on_reach="resample")`` keeps each episode going with a new
random goal whenever one is reached, so the agent chases random goal
sequences: *legs*, each from the state where the last goal was reached to the
next reach. One collection is one episode per environment from a fresh reset,
``length`` steps, jitted and vmapped; it stores for every step ``t`` the base
observation ``s_t``, the labels ``L(s_t)``, the critic ``V(s_t, g_k)`` for every
goal ``g_k``, the goal chased and the reward.

Two ways of turning it into regression samples (``GoalValueConfig``):

* **Eq. 5 as in the paper** (``query="any"``, ``target="critic"``): a step
  ``(n, t)`` where some proposition holds, ``g_t`` among them, ``j`` = 0 with
  probability ``j0_fraction`` else uniform in ``[0, t]``; 𝒱(s_j, g_t, g_k) is
  regressed on ``clip(V(s_t, g_k), 0, 1)`` for every ``g_k != g_t``. Between
  ``s_j`` and ``s_t`` the agent chased other random goals, so *which* instance of
  ``g_t`` it stands on at ``s_t`` is not a function of ``s_j``: the target mixes
  both instances' values, and ``s_j`` says little about it.
* **Per leg** (``query="leg"``): the query states of a pair ``(g_i, g_j)`` are
  the states of the leg that reaches ``g_i`` (its start, the states on the way
  and the arrival; from any of them the agent reaches the same instance), the
  target is the return of the next leg, chasing ``g_j``: the critic at the
  arrival for every ``g_j`` (``target="critic"``) or the measured return
  ``γ^(steps − 1)`` of the leg actually driven (``target="return"``), or
  𝒱's own "from here" value at the arrival, 𝒱(s', −1, g_j) for every ``g_j``
  (``target="bootstrap"``, a TD-like target: E[return | s] = E[E[return | s'] | s],
  without the noise of the one next leg actually driven, and with every
  destination, not only the goal drawn next). With ``from_here`` the states of a
  leg also teach "from where the agent stands" (``g_from = -1``) the return of
  that leg (``bootstrap`` needs them: they train the values it bootstraps from).
  The collecting agent acts by ``rule``: the PPO policy's samples (Alg. 1), or
  the rule the LTL agent executes (``q_argmax`` on LetterWorld, ``policy_mode`` on
  ZoneEnv), whose returns the planner is after.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gcrl_ltl.acting.execution import stalled
from gcrl_ltl.goal_values.goal_value_inputs import check_goal_places
from gcrl_ltl.goal_values.values import (
    CONCAT,
    GoalValueSpec,
    base_observation,
    goal_value_to_all,
    goal_value_to_goals,
    init_goal_value,
)
from gcrl_ltl.rl import adam, nn
from gcrl_ltl.rl.wrappers import TRUNCATION, batched_step


@dataclass(frozen=True)
class GoalValueConfig:
    """Hyper-parameters of the 𝒱 regression."""

    hidden: tuple[int, ...] = (128, 128)
    """Hidden widths of the 𝒱 MLP."""
    lr: float = 1e-3
    """Adam learning rate (App. G.4)."""
    rounds: int = 8
    """Collect-then-fit rounds (fresh trajectories each round)."""
    num_envs: int = 128
    """Episodes collected per round."""
    length: int = 75
    """Steps per collected episode; at most the env's episode length."""
    samples_per_round: int = 16384
    """Regression samples drawn from each round's trajectories."""
    epochs: int = 4
    """Passes over each round's samples."""
    minibatch_size: int = 256
    """Samples per Adam step."""
    j0_fraction: float = 0.5
    """Share of samples with ``j = 0`` (the initial state)."""
    max_grad_norm: float = 1.0
    """Global-norm gradient clip."""
    seed: int = 1
    """Seed of initialisation, collection and sampling."""
    input: str = "concat"
    """𝒱's input: ``concat`` (the paper's), ``letters_centred``, ``zones_geometry``,
    ``goal_places`` (:mod:`gcrl_ltl.goal_values.goal_value_inputs`)."""
    head: str = "sigmoid"
    """𝒱's output: ``sigmoid``, or ``linear`` (a value like the critic's)."""
    query: str = "any"
    """Query states of a pair: ``any`` (Eq. 5's ``j`` in ``[0, t]``) or ``leg`` (the
    states of the leg that reaches ``g_i``); see the module docstring."""
    target: str = "critic"
    """``critic`` (V at the state reaching ``g_i``, every ``g_j``), ``return`` (the
    measured return of the next leg) or ``bootstrap`` (𝒱(s', -1, g_j) of the current
    𝒱 at the arrival ``s'``, every ``g_j``); ``return`` and ``bootstrap`` need
    ``query="leg"``, ``bootstrap`` also ``from_here`` and an input other than
    ``concat``."""
    rule: str = "sample"
    """How the collecting agent acts: ``sample`` (PPO policy), ``q_argmax`` or
    ``policy_mode`` (the LTL agent's rule)."""
    gamma: float = 0.94
    """Discount of the measured returns (``target="return"``): the agent's γ."""
    states_per_leg: int = 0
    """Query states per leg for ``query="leg"``: its start, its arrival, and
    random states between; 0 takes every state."""
    from_here: bool = True
    """With ``query="leg"``, also samples of ``g_from = -1`` (not for ``concat``)."""
    init_from_critic: bool = False
    """Start 𝒱 from the critic's weights (``letters_centred``, linear head: same
    input layout and widths)."""
    first_step: str = "critic"
    """Where the planner's first-step values come from: ``critic`` or ``goal_value``
    (𝒱(s, -1, g), learnt with ``from_here``)."""
    loss: str = "mse"
    """``mse``: squared error (Eq. 5); ``bce``: cross-entropy of the sigmoid head with the
    target as a soft label. Both are minimised by the mean target, but the cross-entropy
    weighs errors relative to the value, so values of 1e-3 and 1e-6 (−log 6.9 and 13.8
    to the planner) stay apart where the squared error sees both as 0."""
    reach_within: int = 0
    """Per-leg returns count a goal reached within this many steps of the query state,
    else 0 (0: at any time, and legs that never reach their goal are dropped, which is
    right where the agent reaches nearly every goal within the collection). Above 0 a
    leg the env ends before its goal (the Ant falls) is a failure, and so is a leg still
    unfinished at the collection's end after this many steps; states of an unfinished leg
    with fewer steps left are not samples. An agent that often fails would otherwise be
    measured on its successes alone; the planner's per-sub-goal budget is a natural
    value."""
    unstick_window: int = 0
    """The executing agent's stall rule while collecting (``AgentSettings.unstick``):
    where the agent's position has moved less than ``unstick_distance`` over the last
    this many steps, its action is drawn from the policy instead of by ``rule``, as the
    LTL agent does (``gcrl_ltl.acting.execution.stalled_in_place``); 0: off."""
    unstick_distance: float = 1.0
    """See ``unstick_window``."""

    @property
    def spec(self) -> GoalValueSpec:
        """The :class:`~gcrl_ltl.goal_values.values.GoalValueSpec` of 𝒱."""
        return GoalValueSpec(self.input, self.head, self.first_step)

    @property
    def per_leg(self) -> bool:
        """Whether samples are built per leg (module docstring)."""
        return self.query == "leg"


TARGETS = ("critic", "return", "bootstrap")
"""Regression targets of 𝒱 (``GoalValueConfig.target``, module docstring)."""


class GoalValueData(NamedTuple):
    """One collection, time-major ``[T, N, ...]``.

    Attributes:
        base_obs: ``s_t`` without the goal suffix, ``[T, N, B]``.
        labels: ``L(s_t)``, bool ``[T, N, P]``.
        values: critic ``V(s_t, g_k)`` for every goal, ``[T, N, P]``.
        goal: goal being chased at ``s_t``, int32 ``[T, N]``.
        reward: reward of the step taken at ``s_t``, ``[T, N]``.
        ended: bool ``[T, N]``, the env terminated the episode at the step taken at
            ``s_t`` (not a timeout; ``s_{t+1}`` starts a fresh one).
    """

    base_obs: jax.Array
    labels: jax.Array
    values: jax.Array
    goal: jax.Array
    reward: jax.Array
    ended: jax.Array


class GoalValueIndex(NamedTuple):
    """Sampled indices, int32 ``[M]`` each, and ``valid`` (bool ``[M]``: a proposition
    holds at ``(t, n)``; False only when no step of the collection has one)."""

    n: jax.Array
    t: jax.Array
    j: jax.Array
    g_from: jax.Array
    valid: jax.Array


def sample_goal_value_indices(
    rng: jax.Array, labels: jax.Array, num_samples: int, j0_fraction: float = 0.5
) -> GoalValueIndex:
    """Draw ``(n, t, j, g_t)`` as in the module docstring.

    Args:
        rng: PRNG key.
        labels: bool ``[T, N, P]``.
        num_samples: ``M``.
        j0_fraction: probability of ``j = 0``.
    """
    t_len, n_env, _ = labels.shape
    k_step, k_goal, k_zero, k_j = jax.random.split(rng, 4)
    holds = labels.any(-1).reshape(-1)
    # Uniform over the steps where a proposition holds, by inverting the cumulative
    # count: O(T·N + M) memory (a categorical draw would build an [M, T·N] array).
    cdf = jnp.cumsum(holds.astype(jnp.int32))
    u = jax.random.randint(k_step, (num_samples,), 0, jnp.maximum(cdf[-1], 1))
    flat = jnp.minimum(jnp.searchsorted(cdf, u, side="right"), holds.shape[0] - 1)
    t, n = flat // n_env, flat % n_env
    step_labels = labels[t, n]
    g_from = jax.random.categorical(k_goal, jnp.where(step_labels, 0.0, -1e9), axis=-1)
    j_any = jax.random.randint(k_j, (num_samples,), 0, t + 1)
    j = jnp.where(jax.random.bernoulli(k_zero, j0_fraction, (num_samples,)), 0, j_any)
    return GoalValueIndex(n.astype(jnp.int32), t.astype(jnp.int32), j.astype(jnp.int32),
                          g_from.astype(jnp.int32), holds[flat])


def goal_value_loss(
    gv_params: Any, base_obs_j: jax.Array, g_from: jax.Array, targets: jax.Array,
    valid: jax.Array, goal_vectors: jax.Array, activation: str = "relu",
    spec: GoalValueSpec = CONCAT,
) -> jax.Array:
    """Eq. 5 on a minibatch: mean over samples and ``g_k != g_from`` of squared errors.

    Args:
        gv_params: 𝒱 MLP.
        base_obs_j: ``s_j``, ``[M, B]``.
        g_from: ``g_t`` indices, int ``[M]``.
        targets: ``V(s_t, g_k)`` for every ``k``, ``[M, P]``.
        valid: bool ``[M]``.
        goal_vectors: ``[P, G]``.
        activation: hidden activation.
        spec: 𝒱's input and head.
    """
    p = targets.shape[-1]
    mask = (jnp.arange(p)[None, :] != g_from[:, None]) & valid[:, None]
    return masked_goal_value_loss(gv_params, base_obs_j, g_from, targets, mask, goal_vectors,
                                  activation, spec)


LOSSES = ("mse", "bce")
"""𝒱's regression losses (``GoalValueConfig.loss``)."""


def masked_goal_value_loss(
    gv_params: Any, base_obs: jax.Array, g_from: jax.Array, targets: jax.Array,
    mask: jax.Array, goal_vectors: jax.Array, activation: str = "relu",
    spec: GoalValueSpec = CONCAT, loss: str = "mse",
) -> jax.Array:
    """Mean error of 𝒱(s, g_from, g) against ``clip(targets, 0, 1)`` where ``mask``:
    squared (``loss="mse"``) or the cross-entropy of soft labels (``"bce"``, sigmoid head).

    Args:
        gv_params: 𝒱 MLP.
        base_obs: ``[M, B]``.
        g_from: int ``[M]`` (``-1``: from where the agent stands).
        targets: ``[M, P]``.
        mask: bool ``[M, P]``: which destinations count.
        goal_vectors: ``[P, G]``.
        activation: hidden activation.
        spec: 𝒱's input and head.
        loss: one of :data:`LOSSES`.
    """
    if spec.input == "concat" and targets.shape[-1] > 1:
        pred = goal_value_to_all(gv_params, base_obs, goal_vectors[jnp.clip(g_from, 0)],
                                 goal_vectors, activation)
    else:
        pred = goal_value_to_goals(gv_params, base_obs, g_from, goal_vectors, activation, spec)
    y = jnp.clip(targets, 0.0, 1.0)
    if loss == "bce":
        p = jnp.clip(pred, 1e-12, 1.0 - 1e-7)
        err = -(y * jnp.log(p) + (1.0 - y) * jnp.log1p(-p))
    else:
        err = jnp.square(pred - y)
    return jnp.sum(jnp.where(mask, err, 0.0)) / jnp.maximum(jnp.sum(mask), 1)


ActFn = Callable[[Any, jax.Array, jax.Array], jax.Array]
"""``(agent_params, rng, obs[N, O]) -> env_action[N, ...]``."""
ValueAllFn = Callable[[Any, jax.Array], jax.Array]
"""``(agent_params, base_obs[..., B]) -> V[..., P]``."""


def collect_goal_value_data(
    env: Any, act_fn: ActFn, value_all: ValueAllFn, agent_params: Any, rng: jax.Array,
    num_envs: int, length: int, unstuck: Unstuck | None = None,
) -> GoalValueData:
    """Run ``num_envs`` fresh episodes of ``length`` steps (resample-mode env), see module
    doc; with ``unstuck``, an env whose position has stalled acts by ``unstuck.act_fn``."""
    k_reset, k_run = jax.random.split(rng)
    state = jax.vmap(env.reset)(jax.random.split(k_reset, num_envs))
    v_step = batched_step(env)
    base_size = env.base_observation_size
    # the last positions, slot t % window (only with the stall rule)
    ring = None if unstuck is None else jnp.zeros((unstuck.window, num_envs, 2), jnp.float32)

    def one_step(carry, inputs):
        s, ring = carry
        t, key = inputs
        base = base_observation(s.obs, base_size)
        action = act_fn(agent_params, key, s.obs)
        if unstuck is not None:
            xy = jax.vmap(unstuck.position)(s)
            slot = t % unstuck.window
            drawn = unstuck.act_fn(agent_params, jax.random.fold_in(key, 1), s.obs)
            action = jnp.where(stalled(xy, ring[slot], t, unstuck.window, unstuck.distance),
                               drawn, action)
            ring = ring.at[slot].set(xy)
        nxt = v_step(s, action)
        out = GoalValueData(base, s.info["labels"].astype(bool), value_all(agent_params, base),
                            s.info["goal"].astype(jnp.int32), nxt.reward.astype(jnp.float32),
                            (nxt.done > 0) & (nxt.info[TRUNCATION] == 0))
        return (nxt, ring), out

    _, data = jax.lax.scan(one_step, (state, ring),
                           (jnp.arange(length), jax.random.split(k_run, length)))
    return data


class Unstuck(NamedTuple):
    """The stall rule of a collection (``GoalValueConfig.unstick_window``).

    Attributes:
        window, distance: stalled where the position moved less than ``distance`` over
            the last ``window`` steps.
        position: ``state -> float[2]`` (one env; the env spec's ``position``).
        act_fn: how a stalled env acts (the policy's samples).
    """

    window: int
    distance: float
    position: Callable[[Any], jax.Array]
    act_fn: ActFn


def rule_act_fn(rule: str, act_fn: ActFn | None, activation: str = "relu") -> ActFn:
    """The collecting agent's action rule (``GoalValueConfig.rule``).

    ``sample``: ``act_fn`` (the PPO policy's samples); ``q_argmax``:
    ``argmax_a Q(s, g, a)`` (``params["q"]``); ``policy_mode``: the policy's most
    likely action (``params["policy"]``, categorical).
    """
    if rule == "sample":
        if act_fn is None:
            raise ValueError("rule='sample' needs the policy's act_fn")
        return act_fn
    if rule not in ("q_argmax", "policy_mode"):
        raise ValueError(f"unknown rule {rule!r}; known: sample, q_argmax, policy_mode")
    head = "q" if rule == "q_argmax" else "policy"

    def greedy(params, rng, obs):
        del rng
        return jnp.argmax(nn.apply(params[head], obs, activation), -1).astype(jnp.int32)

    return greedy


class Legs(NamedTuple):
    """The legs of a collection (NumPy, one row per leg, sorted by env then time).

    Attributes:
        n: env of the leg, int ``[K]``.
        start: index of its first state (0, the state where the last goal was reached,
            or the first state of a fresh episode).
        end: index of the step that reaches its goal (state ``end + 1`` is the arrival);
            for a failed leg its last state.
        goal: the goal chased.
        has_next: whether the leg reached its goal and the env's next leg, which starts
            at the arrival, is a row too (row ``k + 1``, reached or failed).
        reached: whether the leg reached its goal (False: a failure,
            ``GoalValueConfig.reach_within``).
        cut: a failure only because the collection ended (not the env).
    """

    n: np.ndarray
    start: np.ndarray
    end: np.ndarray
    goal: np.ndarray
    has_next: np.ndarray
    reached: np.ndarray
    cut: np.ndarray


def find_legs(reward: np.ndarray, goal: np.ndarray, ended: np.ndarray | None = None,
              reach_within: int = 0) -> Legs:
    """The legs of a resample-mode collection: those that reach their goal and, with
    ``reach_within > 0``, the failures (``GoalValueConfig.reach_within``).

    Args:
        reward: ``[T, N]``, > 0 on the steps that reach the goal being chased.
        goal: int ``[T, N]``, goal chased at each state.
        ended: bool ``[T, N]``, the step ended the episode (None: never).
        reach_within: see ``GoalValueConfig.reach_within`` (0: failures are not rows).
    """
    reward = np.asarray(reward)
    length = reward.shape[0]
    ended = np.zeros(reward.shape, bool) if ended is None else np.asarray(ended, bool)
    reach, stop = reward.T > 0, ended.T                                    # [N, T]
    # Legs end at a reach or where the env ends the episode, and at the collection's end.
    last = np.zeros_like(reach)
    last[:, -1] = True
    n_idx, t_idx = np.nonzero(reach | stop | last)                        # sorted by env, time
    first = np.ones(len(n_idx), bool)
    first[1:] = n_idx[1:] != n_idx[:-1]
    start = np.where(first, 0, np.concatenate([[0], t_idx[:-1] + 1]))
    reached = reach[n_idx, t_idx]
    fell = stop[n_idx, t_idx] & ~reached
    cut = ~reached & ~fell                          # unfinished when the collection ended
    keep = reached | (reach_within > 0) & (fell | cut & (length - start >= reach_within))
    keep &= start <= t_idx                          # (a reach on the last step leaves none)
    nxt_same = np.zeros(len(n_idx), bool)
    nxt_same[:-1] = n_idx[1:] == n_idx[:-1]
    nxt_kept = np.zeros(len(n_idx), bool)
    nxt_kept[:-1] = keep[1:]
    has_next = reached & ~stop[n_idx, t_idx] & nxt_same & nxt_kept
    rows = np.flatnonzero(keep)
    return Legs(n_idx[rows].astype(np.int64), start[rows].astype(np.int64),
                t_idx[rows].astype(np.int64),
                np.asarray(goal)[start[rows], n_idx[rows]].astype(np.int64), has_next[rows],
                reached[rows], cut[rows])


def leg_return(reached: np.ndarray, steps: np.ndarray, gamma: float,
               reach_within: int = 0) -> np.ndarray:
    """The measured return of a leg: ``gamma^(steps - 1)`` where it reached its goal after
    ``steps`` steps (within ``reach_within`` when > 0), else 0 (NumPy, broadcast)."""
    in_time = np.asarray(reached) & ((steps <= reach_within) if reach_within > 0 else True)
    return np.where(in_time, gamma ** (np.asarray(steps, np.float64) - 1.0), 0.0)


class LegSamples(NamedTuple):
    """Regression samples from legs (NumPy ``[M]`` each).

    Attributes:
        t, n: the query state ``s_t`` of env ``n``.
        g_from: goal reached first (``-1``: from where the agent stands).
        g_to: goal of the leg after it (the destination).
        ret: measured return ``γ^(steps − 1)`` of the leg to ``g_to``.
        arrival: index of the state where ``g_from`` is reached (``t`` itself for
            ``g_from = -1``).
    """

    t: np.ndarray
    n: np.ndarray
    g_from: np.ndarray
    g_to: np.ndarray
    ret: np.ndarray
    arrival: np.ndarray


def _leg_states(lo: np.ndarray, hi: np.ndarray, k: int, rng: np.random.Generator):
    """``(row, t)``: for each interval ``[lo, hi]`` (int ``[K]`` each) its start, its end
    and ``k - 2`` random states (``k = 1``: the start only; ``k = 0``: every state)."""
    if k == 0:
        size = hi - lo + 1
        row = np.repeat(np.arange(len(lo)), size)
        return row, lo[row] + np.arange(size.sum()) - np.repeat(np.cumsum(size) - size, size)
    picks = [lo, hi] + [rng.integers(lo, hi + 1) for _ in range(max(k - 2, 0))]
    t = np.stack(picks[:max(k, 1)], 1)
    row = np.repeat(np.arange(len(lo)), t.shape[1])
    t = t.reshape(-1)
    keep = np.ones(len(t), bool)
    keep[1:] = (t[1:] != t[:-1]) | (row[1:] != row[:-1])  # a one-state interval once
    return row[keep], t[keep]


def leg_samples(legs: Legs, length: int, gamma: float, rng: np.random.Generator,
                states_per_leg: int = 0, from_here: bool = True,
                need_next: bool = True, reach_within: int = 0) -> LegSamples:
    """Samples of the per-leg regression (module docstring).

    Pairs ``(g_k, g_{k+1})`` are queried at the states of leg ``k`` and its arrival
    (``start_k .. end_k + 1``); with ``from_here``, ``(-1, g_k)`` at ``start_k .. end_k``.
    A failed leg (``legs.reached`` False), or one that takes more than ``reach_within``
    steps (when > 0), has return 0; the "from here" states of a leg cut by the
    collection's end are those with at least ``reach_within`` steps left.

    Args:
        legs: from :func:`find_legs`.
        length: ``T``, states in the collection (an arrival at ``T`` is not stored).
        gamma: discount of the returns.
        rng: NumPy generator (state subsampling).
        states_per_leg: see ``GoalValueConfig.states_per_leg``.
        from_here: add the ``g_from = -1`` samples.
        need_next: pairs only where the next leg's outcome is known (a row); False
            keeps every reached leg whose arrival is stored (critic targets).
        reach_within: see ``GoalValueConfig.reach_within`` (the failures' rows are
            :func:`find_legs`').
    """
    ok = legs.reached & (legs.end + 1 < length) & (legs.has_next if need_next else True)
    k = np.flatnonzero(ok)
    nxt = np.minimum(k + 1, len(legs.n) - 1)
    steps_next = legs.end[nxt] - legs.start[nxt] + 1
    ret_next = leg_return(legs.has_next[k] & legs.reached[nxt], steps_next, gamma, reach_within)
    row, t = _leg_states(legs.start[k], legs.end[k] + 1, states_per_leg, rng)
    parts = [LegSamples(t, legs.n[k][row], legs.goal[k][row], legs.goal[nxt][row],
                        ret_next[row], legs.end[k][row] + 1)]
    if from_here:
        last = np.where(legs.cut, length - max(reach_within, 1), legs.end)
        row, t = _leg_states(legs.start, last, states_per_leg, rng)
        ret = leg_return(legs.reached[row], legs.end[row] - t + 1.0, gamma, reach_within)
        parts.append(LegSamples(t, legs.n[row], np.full(len(t), -1), legs.goal[row], ret, t))
    return LegSamples(*(np.concatenate(c) for c in zip(*parts, strict=True)))


def leg_targets(ls: LegSamples, target: str, num_goals: int,
                at_arrival: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Regression targets and masks of per-leg samples (``GoalValueConfig.target``).

    Args:
        ls: ``M`` samples from :func:`leg_samples`.
        target: ``"return"``: the measured return ``ls.ret`` for ``g_to`` only;
            ``"critic"``: ``at_arrival`` (the critic where ``g_from`` is reached) for
            every ``g != g_from``; ``"bootstrap"``: pairs (``g_from >= 0``) take
            ``at_arrival`` (𝒱(s', -1, g) at the arrival) for every ``g != g_from``,
            "from here" samples the measured return for ``g_to``.
        num_goals: ``P``.
        at_arrival: ``[M, P]`` values at ``ls.arrival`` (``critic``, ``bootstrap``).

    Returns:
        ``(targets [M, P] float, mask [M, P] bool)``.
    """
    dest = np.arange(num_goals)[None, :]
    ret = np.broadcast_to(ls.ret[:, None], (len(ls.ret), num_goals))
    measured = dest == ls.g_to[:, None]
    if target == "return":
        return ret, measured
    if at_arrival is None:
        raise ValueError(f"target={target!r} needs the values at the arrival")
    others = dest != ls.g_from[:, None]
    if target == "critic":
        return np.asarray(at_arrival), others
    pair = (ls.g_from >= 0)[:, None]
    return np.where(pair, at_arrival, ret), np.where(pair, others, measured)


class GoalValueState(NamedTuple):
    """Carry of the 𝒱 regression: parameters, Adam state, PRNG key."""

    params: Any
    opt_state: adam.AdamState
    rng: jax.Array


class GoalValueMetrics(NamedTuple):
    """Per-round diagnostics (scalars): the last epoch's loss; Eq. 5 rounds: the share of
    valid samples and of ``j = 0``; per-leg rounds: 1 if any leg was complete, and the
    share of "from here" (``g_from = -1``) samples."""

    loss: jax.Array
    valid_fraction: jax.Array
    j0_fraction: jax.Array


class _Minibatch(NamedTuple):
    base_obs_j: jax.Array
    g_from: jax.Array
    targets: jax.Array
    valid: jax.Array


class GoalValueSettingError(ValueError):
    """A setting of the 𝒱 regression, or a combination, that it refuses (one line)."""


def check_goal_value_config(cfg: GoalValueConfig, env: Any | None = None) -> None:
    """The combinations of settings the regression refuses, before any work; with ``env``
    also what the env must offer (its episode length, places for ``goal_places``).

    Raises:
        GoalValueSettingError: one line (the first problem found).
    """
    if cfg.target not in TARGETS or cfg.query not in ("any", "leg"):
        raise GoalValueSettingError(f"unknown target {cfg.target!r} or query {cfg.query!r}; "
                                    f"known: target {', '.join(TARGETS)}, query any, leg")
    if cfg.loss not in LOSSES:
        raise GoalValueSettingError(f"unknown loss {cfg.loss!r}; known: {', '.join(LOSSES)}")
    if cfg.loss == "bce" and cfg.head != "sigmoid":
        raise GoalValueSettingError("loss='bce' needs head='sigmoid'")
    if cfg.reach_within < 0:
        raise GoalValueSettingError(f"reach_within = {cfg.reach_within}: must be >= 0")
    if cfg.unstick_window < 0 or not cfg.unstick_distance > 0:
        raise GoalValueSettingError(f"unstick_window = {cfg.unstick_window}, unstick_distance "
                                    f"= {cfg.unstick_distance}: must be >= 0 and > 0")
    if cfg.target in ("return", "bootstrap") and not cfg.per_leg:
        raise GoalValueSettingError(f"target={cfg.target!r} needs query='leg'")
    if cfg.target == "bootstrap" and (not cfg.from_here or cfg.input == "concat"):
        raise GoalValueSettingError("target='bootstrap' needs from_here and an input other "
                                    "than 'concat'")
    try:  # the input, head and first step (GoalValueSpec), then what the env offers
        cfg.spec  # noqa: B018
        if env is None:
            return
        if cfg.length > getattr(env, "episode_length", cfg.length):
            raise ValueError("GoalValueConfig.length must not exceed the env's episode length")
        if cfg.input == "goal_places":
            check_goal_places(env)
    except ValueError as e:
        raise GoalValueSettingError(str(e)) from None


def make_goal_value_trainer(
    env: Any, act_fn: ActFn | None, value_all: ValueAllFn, cfg: GoalValueConfig,
    activation: str = "relu", position: Callable[[Any], jax.Array] | None = None,
):
    """``(init(rng) -> GoalValueState, round(state, agent_params) -> (state, metrics))``.

    Each round collects fresh trajectories (acting by ``cfg.rule``; with
    ``cfg.unstick_window``, by ``act_fn`` where the agent's ``position`` stalls), samples them
    (Eq. 5, or per leg: module docstring) and takes ``epochs × minibatches`` Adam
    steps. With ``cfg.init_from_critic`` the first round starts 𝒱 from
    ``agent_params["value"]``.
    """
    check_goal_value_config(cfg, env)
    spec = cfg.spec
    goal_vectors = jnp.asarray(env.goal_vectors, jnp.float32)
    n_mb = cfg.samples_per_round // cfg.minibatch_size
    n_samples = n_mb * cfg.minibatch_size
    act = rule_act_fn(cfg.rule, act_fn, activation)
    unstuck = None
    if cfg.unstick_window:
        if position is None or act_fn is None:
            raise GoalValueSettingError("unstick_window needs the env's position and the "
                                        "policy's act_fn")
        unstuck = Unstuck(cfg.unstick_window, cfg.unstick_distance, position, act_fn)

    def init(rng: jax.Array) -> GoalValueState:
        k_init, k_run = jax.random.split(rng)
        params = init_goal_value(k_init, env.base_observation_size, env.goal_size, cfg.hidden,
                                 spec)
        return GoalValueState(params, adam.adam_init(params), k_run)

    def sgd_step(c: GoalValueState, mb: _Minibatch):
        loss, grads = jax.value_and_grad(masked_goal_value_loss)(
            c.params, mb.base_obs_j, mb.g_from, mb.targets, mb.valid, goal_vectors, activation,
            spec, cfg.loss)
        grads, _ = adam.clip_by_global_norm(grads, cfg.max_grad_norm)
        params, opt_state = adam.adam_update(grads, c.opt_state, c.params, cfg.lr)
        return c._replace(params=params, opt_state=opt_state), loss

    def fit(gs: GoalValueState, samples: _Minibatch, key: jax.Array):
        def epoch(c, k):
            perm = jax.random.permutation(k, n_samples)
            mbs = jax.tree.map(lambda x: x[perm].reshape(n_mb, cfg.minibatch_size,
                                                         *x.shape[1:]), samples)
            return jax.lax.scan(sgd_step, c, mbs)

        gs, losses = jax.lax.scan(epoch, gs, jax.random.split(key, cfg.epochs))
        return gs, jnp.mean(losses[-1])

    def collect(agent_params, key):
        return collect_goal_value_data(env, act, value_all, agent_params, key, cfg.num_envs,
                                       cfg.length, unstuck)

    @jax.jit
    def eq5_round(gs: GoalValueState, agent_params: Any):
        rng, k_data, k_idx, k_ep = jax.random.split(gs.rng, 4)
        data = collect(agent_params, k_data)
        idx = sample_goal_value_indices(k_idx, data.labels, n_samples, cfg.j0_fraction)
        p = goal_vectors.shape[0]
        mask = (jnp.arange(p)[None, :] != idx.g_from[:, None]) & idx.valid[:, None]
        samples = _Minibatch(data.base_obs[idx.j, idx.n], idx.g_from,
                             data.values[idx.t, idx.n], mask)
        gs, loss = fit(gs._replace(rng=rng), samples, k_ep)
        return gs, GoalValueMetrics(loss, jnp.mean(idx.valid),
                                    jnp.mean((idx.j == 0).astype(jnp.float32)))

    collect_jit, fit_jit = jax.jit(collect), jax.jit(fit)

    @jax.jit
    def from_here(params, base_obs):
        """𝒱(s, -1, g) for every g: ``[M, B] -> [M, P]`` (no gradient flows here)."""
        here = jnp.full(base_obs.shape[:-1], -1, jnp.int32)
        return goal_value_to_goals(params, base_obs, here, goal_vectors, activation, spec)

    def leg_round(gs: GoalValueState, agent_params: Any):
        rng, k_data, k_np, k_ep = jax.random.split(gs.rng, 4)
        data = jax.device_get(collect_jit(agent_params, k_data))
        np_rng = np.random.default_rng(np.asarray(jax.random.key_data(k_np)).ravel())
        legs = find_legs(data.reward, data.goal, data.ended, cfg.reach_within)
        ls = leg_samples(legs, cfg.length, cfg.gamma, np_rng, cfg.states_per_leg,
                         cfg.from_here and spec.input != "concat",
                         need_next=cfg.target == "return", reach_within=cfg.reach_within)
        pick = np_rng.integers(0, max(len(ls.t), 1), n_samples)
        ls = LegSamples(*(x[pick] if len(x) else np.zeros(n_samples, np.int64) for x in ls))
        at_arrival = (data.values[ls.arrival, ls.n] if cfg.target == "critic" else
                      np.asarray(from_here(gs.params, jnp.asarray(data.base_obs[ls.arrival, ls.n])))
                      if cfg.target == "bootstrap" else None)
        targets, mask = leg_targets(ls, cfg.target, goal_vectors.shape[0], at_arrival)
        mask &= len(legs.n) > 0
        samples = _Minibatch(jnp.asarray(data.base_obs[ls.t, ls.n]), jnp.asarray(ls.g_from),
                             jnp.asarray(targets, jnp.float32), jnp.asarray(mask))
        gs, loss = fit_jit(gs._replace(rng=rng), samples, k_ep)
        return gs, GoalValueMetrics(loss, jnp.float32(min(len(legs.n), 1)),
                                    jnp.mean(jnp.asarray(ls.g_from < 0, jnp.float32)))

    def one_round(gs: GoalValueState, agent_params: Any):
        if cfg.init_from_critic and int(gs.opt_state.count) == 0:
            gs = gs._replace(params=critic_start(gs.params, agent_params["value"]))
        return (leg_round if cfg.per_leg else eq5_round)(gs, agent_params)

    return init, one_round


def critic_start(gv_params: Any, value_params: Any) -> Any:
    """The critic's weights as 𝒱's starting point (same layer shapes required).

    Raises:
        ValueError: the shapes differ (𝒱's input is not the critic's layout, or
            other hidden widths).
    """
    shapes = jax.tree.map(jnp.shape, gv_params), jax.tree.map(jnp.shape, value_params)
    if shapes[0] != shapes[1]:
        raise ValueError("init_from_critic needs 𝒱 and the critic to have the same layer "
                         f"shapes: {shapes[0]} vs {shapes[1]}")
    return jax.tree.map(jnp.array, value_params)
