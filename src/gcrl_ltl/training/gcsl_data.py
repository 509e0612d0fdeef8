"""Hindsight relabelling and the on-device replay buffer of GCSL (Alg. 2, step 4).

A collected step ``t`` of an episode is stored once, as a row
``(s_t, a_t, L(s_t), reach_in_t[P])`` where ``reach_in_t[g] = h`` is the number of
steps from ``s_t`` to the first later state ``s_{t+h}`` where proposition ``g``
holds (``h >= 1``; 0 if ``g`` never holds later in the stored trajectory). The
row stands for the relabelled tuples ``(s_t, g, a_t, h)``, one per proposition's
first later occurrence (``reach_in_t[g] > 0``): ``P`` times less memory than
storing the tuples, and the ``reach_in = 0`` entries are the critic's zero targets.

In an achieved-goal space (``GoalEnv(goal_space="achieved")``, e.g. the Ant's torso
position) a policy tuple may instead take the goal that a later state achieves,
``(s_t, g = s_{t+h}, a_t)`` as Alg. 2 writes it: the row stores how many later states of
its episode are stored (``ahead``), and the goal is read from row ``t + h``.

Arrays are time-major ``[T, N, ...]`` as the collection scan produces them; the
buffer keeps ``E`` whole collected trajectories, ``[T, E, ...]``, and overwrites
the oldest first (a ring over ``E``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from gcrl_ltl.goal_values.goal_value_train import sample_goal_value_indices

UNCENSORED = 1 << 30
"""``left`` of a step whose episode ended by termination: nothing after it is unobserved."""


class Relabelled(NamedTuple):
    """Hindsight labels of a collection, ``[T, N, ...]``.

    Attributes:
        reach_in: int32 ``[T, N, P]``, steps to the first later state where each
            proposition holds within the step's episode (0: never).
        left: int32 ``[T, N]``, steps observed after ``t`` in the episode (>= 1), or
            :data:`UNCENSORED` if the episode ended by termination.
        seg_start: int32 ``[T, N]``, index of the episode's first step in the collection.
        ahead: int32 ``[T, N]``, stored states after ``s_t`` in its episode: ``s_{t+h}``
            for ``1 <= h <= ahead`` is row ``t + h`` (0 on an episode's last step, whose
            next state is not stored, and on the collection's last step).
    """

    reach_in: jax.Array
    left: jax.Array
    seg_start: jax.Array
    ahead: jax.Array


def relabel(next_labels: jax.Array, termination: jax.Array,
            truncation: jax.Array) -> Relabelled:
    """First later occurrence of every proposition, without crossing episode ends.

    Args:
        next_labels: bool ``[T, N, P]``, ``L(s_{t+1})`` of the state step ``t`` reached
            (before any auto-reset).
        termination: ``[T, N]``, step ``t`` ended its episode by termination.
        truncation: ``[T, N]``, step ``t`` ended its episode by the timeout.
    """
    term, trunc = termination > 0, truncation > 0

    def back(carry, x):
        reach_next, left_next, ahead_next = carry
        labels, te, tr = x
        cont = ~(te | tr)
        reach = jnp.where(labels, 1, jnp.where(cont[:, None] & (reach_next > 0),
                                               reach_next + 1, 0))
        left = jnp.where(te, UNCENSORED, jnp.where(tr, 1, jnp.minimum(left_next, UNCENSORED) + 1))
        ahead = jnp.where(cont, ahead_next + 1, 0)
        return (reach, left, ahead), (reach, left, ahead)

    t_len, n, p = next_labels.shape
    # ahead of the collection's last step: -1 + 1 = 0 (its next state is not stored)
    init = (jnp.zeros((n, p), jnp.int32), jnp.zeros((n,), jnp.int32),
            jnp.full((n,), -1, jnp.int32))
    _, (reach_in, left, ahead) = jax.lax.scan(back, init, (next_labels, term, trunc),
                                              reverse=True)
    first = jnp.concatenate([jnp.ones((1, n), bool), (term | trunc)[:-1]], axis=0)
    steps = jnp.arange(t_len, dtype=jnp.int32)[:, None]
    seg_start = jax.lax.cummax(jnp.where(first, steps, 0), axis=0)
    return Relabelled(reach_in.astype(jnp.int32), left.astype(jnp.int32), seg_start,
                      ahead.astype(jnp.int32))


def hindsight_targets(reach_in: jax.Array, left: jax.Array, gamma: float,
                      censor_horizon: int = 0) -> tuple[jax.Array, jax.Array]:
    """Discounted hindsight returns and which of them to regress on.

    With reward 1 on arriving at ``g`` (``GoalEnv``'s), the return of ``(s_t, g)`` is
    ``gamma^(h - 1)``; it is 0 where ``g`` never holds later. A zero is only a lower
    bound where the trajectory was cut (timeout or end of the collection): it is used
    only where at least ``censor_horizon`` steps were observed after ``t``.

    Args:
        reach_in: int ``[..., P]``.
        left: int ``[...]``.
        gamma: discount.
        censor_horizon: see above (0: use every zero).

    Returns:
        ``(targets [..., P], mask bool [..., P])``.
    """
    targets = jnp.where(reach_in > 0, gamma ** (reach_in - 1.0), 0.0)
    mask = (reach_in > 0) | (left >= censor_horizon)[..., None]
    return targets, mask


class Steps(NamedTuple):
    """Stored steps, ``[T, N, ...]`` (a collection) or ``[T, E, ...]`` (the buffer).

    Attributes:
        base_obs: ``s_t`` without the goal suffix, ``[T, N, B]``.
        action: int32 ``[T, N]``.
        labels: bool ``[T, N, P]``, ``L(s_t)`` (False where unknown: the first state
            after a mid-collection auto-reset).
        reach_in, left, seg_start, ahead: from :func:`relabel`.
        decided: bool ``[T, N]``, the action was drawn from the policy (not repeated by
            the collection's action persistence).
    """

    base_obs: jax.Array
    action: jax.Array
    labels: jax.Array
    reach_in: jax.Array
    left: jax.Array
    seg_start: jax.Array
    ahead: jax.Array
    decided: jax.Array


class ReplayBuffer(NamedTuple):
    """A ring of ``E`` trajectory slots of ``T`` steps.

    Attributes:
        data: :class:`Steps` ``[T, E, ...]``.
        ptr: int32 ``[]``, the slot the next trajectory goes to.
        size: int32 ``[]``, filled slots (``<= E``).
    """

    data: Steps
    ptr: jax.Array
    size: jax.Array

    @property
    def capacity(self) -> int:
        return int(self.data.action.shape[1])


def buffer_init(capacity: int, horizon: int, base_size: int, num_props: int) -> ReplayBuffer:
    """An empty buffer of ``capacity`` trajectories of ``horizon`` steps."""
    t, e, p = horizon, capacity, num_props
    zeros = lambda *s, dtype=jnp.int32: jnp.zeros(s, dtype)  # noqa: E731
    data = Steps(zeros(t, e, base_size, dtype=jnp.float32), zeros(t, e),
                 zeros(t, e, p, dtype=bool), zeros(t, e, p), zeros(t, e), zeros(t, e),
                 zeros(t, e), zeros(t, e, dtype=bool))
    return ReplayBuffer(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def buffer_insert(buffer: ReplayBuffer, steps: Steps) -> ReplayBuffer:
    """Write ``N <= E`` trajectories ``[T, N, ...]`` over the oldest slots."""
    e, n = buffer.capacity, steps.action.shape[1]
    if n > e:
        raise ValueError(f"cannot insert {n} trajectories into a buffer of {e}")
    slots = (buffer.ptr + jnp.arange(n, dtype=jnp.int32)) % e
    data = jax.tree.map(lambda old, new: old.at[:, slots].set(new.astype(old.dtype)),
                        buffer.data, steps)
    return ReplayBuffer(data, (buffer.ptr + n) % e, jnp.minimum(buffer.size + n, e))


def sample_rows(rng: jax.Array, buffer: ReplayBuffer, num: int) -> tuple[jax.Array, jax.Array]:
    """``num`` rows ``(t, slot)`` uniformly among the filled slots, int32 ``[num]`` each."""
    k_t, k_e = jax.random.split(rng)
    t = jax.random.randint(k_t, (num,), 0, buffer.data.action.shape[0])
    slot = jax.random.randint(k_e, (num,), 0, jnp.maximum(buffer.size, 1))
    return t.astype(jnp.int32), slot.astype(jnp.int32)


class Indices(NamedTuple):
    """Buffer rows ``(t, slot)`` of one epoch, ``[minibatches, m]`` each: policy tuples
    ``pi_*`` with their relabelled goal (a proposition ``pi_goal``, or, where
    ``pi_achieved``, the goal that the later state at row ``pi_future`` achieves),
    critic/Q rows ``v_*`` (with ``v_future``, a later row of the same episode, for the
    achieved-goal values; ``v_t`` itself where none is drawn; ``v_goals``, the goals each
    row regresses, ``[minibatches, m, k]``, or None for all), and Eq. 5 samples ``gv_*``
    (``s_t`` where ``g_t`` holds, ``s_j`` of the same episode)."""

    pi_t: jax.Array
    pi_slot: jax.Array
    pi_goal: jax.Array
    pi_valid: jax.Array
    pi_achieved: jax.Array
    pi_future: jax.Array
    v_t: jax.Array
    v_slot: jax.Array
    v_future: jax.Array
    gv_t: jax.Array
    gv_slot: jax.Array
    gv_j: jax.Array
    gv_from: jax.Array
    gv_valid: jax.Array
    v_goals: jax.Array | None = None


def _later_rows(rng: jax.Array, t: jax.Array, most: jax.Array) -> jax.Array:
    """Rows ``t + h`` with ``h`` uniform in ``[1, most]`` (``t`` itself where ``most = 0``),
    int ``[num]`` for rows ``t [num]``."""
    h = 1 + jax.random.randint(rng, t.shape, 0, jnp.maximum(most, 1))
    return jnp.where(most > 0, t + h, t)


def sample_indices(rng: jax.Array, buffer: ReplayBuffer, minibatches: int, size: int,
                   gv_size: int, j0_fraction: float, max_hindsight: int = 0,
                   achieved_fraction: float = 0.0, achieved_values: bool = False,
                   value_goals: int = 0, decisions_only: bool = False) -> Indices:
    """Policy tuples uniform over rows with a relabelled goal (then over its goals), critic
    rows uniform over the filled slots, Eq. 5 samples as ``sample_goal_value_indices``
    with ``j`` mapped into the step's own episode.

    ``max_hindsight > 0`` keeps only policy tuples with ``h <= max_hindsight``. A share
    ``achieved_fraction`` of the policy tuples is ``(s_t, g = s_{t+h}, a_t)`` instead (Alg. 2,
    step 4): ``t`` uniform over the stored rows, ``h`` uniform in ``[1, min(ahead,
    max_hindsight)]``; a row with no later state stored (``ahead = 0``) keeps its
    proposition tuple. ``achieved_values`` draws, for every critic row, a later row of its
    episode (``v_future = v_t + h``, ``h`` uniform in ``[1, ahead]``; ``v_t`` where
    ``ahead = 0``). ``value_goals = k > 0`` draws, for every critic row, ``k`` distinct goals
    uniformly (the others are not regressed on that row). ``decisions_only`` draws the
    policy tuples among the rows whose action was drawn from the policy (``decided``).
    """
    k_pi, k_v, k_gv = jax.random.split(rng, 3)
    d = buffer.data
    num = minibatches * size
    relabelled = (d.reach_in > 0) & ((d.reach_in <= max_hindsight) | (max_hindsight <= 0))
    if decisions_only:
        relabelled = relabelled & d.decided[..., None]
    pi = sample_goal_value_indices(k_pi, relabelled, num)
    pi_t, pi_slot, pi_valid = pi.t, pi.n, pi.valid
    achieved = jnp.zeros((num,), bool)
    future = pi_t
    if achieved_fraction > 0.0:  # keys of their own: without them, the stream is unchanged
        k_st, k_h, k_mix = jax.random.split(jax.random.fold_in(rng, 1), 3)
        if decisions_only:  # uniform over the decided rows
            rows = sample_goal_value_indices(k_st, d.decided[..., None], num)
            st_t, st_slot = rows.t, rows.n
        else:
            st_t, st_slot = sample_rows(k_st, buffer, num)
        ahead = d.ahead[st_t, st_slot]
        cap = ahead if max_hindsight <= 0 else jnp.minimum(ahead, max_hindsight)
        later = _later_rows(k_h, st_t, cap)
        achieved = jax.random.bernoulli(k_mix, achieved_fraction, (num,)) & (ahead > 0)
        pi_t, pi_slot = jnp.where(achieved, st_t, pi_t), jnp.where(achieved, st_slot, pi_slot)
        pi_valid = pi_valid | achieved
        future = jnp.where(achieved, later, pi_t)
    v_t, v_slot = sample_rows(k_v, buffer, minibatches * size)
    v_future = v_t
    if achieved_values:  # keys of their own, as above
        v_future = _later_rows(jax.random.fold_in(rng, 2), v_t, d.ahead[v_t, v_slot])
    gv = sample_goal_value_indices(k_gv, d.labels, minibatches * gv_size, j0_fraction)
    # j in [0, t] -> the same fraction of [seg_start, t]
    seg = d.seg_start[gv.t, gv.n]
    j = seg + (gv.j * (gv.t - seg + 1)) // (gv.t + 1)
    parts = (pi_t, pi_slot, pi.g_from, pi_valid, achieved, future, v_t, v_slot, v_future, gv.t,
             gv.n, j, gv.g_from, gv.valid)
    v_goals = None
    if value_goals > 0:  # keys of their own, as above
        noise = jax.random.uniform(jax.random.fold_in(rng, 3), (num, d.reach_in.shape[-1]))
        v_goals = jnp.argsort(noise, axis=-1)[:, :value_goals].astype(jnp.int32)
        v_goals = v_goals.reshape(minibatches, size, value_goals)
    return Indices(*(x.reshape(minibatches, -1) for x in parts), v_goals)
