"""Vectorised rollouts: one ``lax.scan`` over a vmapped Brax-style environment.

The environment is written for one instance (``reset(rng) -> State``,
``step(state, action) -> State``) with an episode wrapper underneath that
auto-resets and reports ``info["truncation"]`` (1.0 on a timeout that did not
terminate) and ``info["final_obs"]`` (the observation the step reached, before
any auto-reset). ``state.done`` is termination OR truncation.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

PolicyFn = Callable[[jax.Array, jax.Array], tuple[jax.Array, jax.Array, jax.Array]]
"""``(rng, obs[B, O]) -> (env_action[B, ...], stored_action[B, ...], log_prob[B])``."""


class Transition(NamedTuple):
    """One step of a batch of environments (stacked to ``[T, B, ...]`` by the scan).

    Attributes:
        obs: observation the action was taken in, ``[B, O]``.
        action: action as sampled (before clipping to the env's range), ``[B]`` or ``[B, A]``.
        log_prob: ``log pi(action | obs)`` at collection time, ``[B]``.
        reward: ``[B]``.
        termination: 1.0 where the episode ended by reaching a terminal state, ``[B]``.
        truncation: 1.0 where the episode was cut by the timeout, ``[B]``.
        final_obs: observation the step reached, before any auto-reset, ``[B, O]``.
        extras: whatever ``rollout``'s ``extras_fn`` computed from the state the action was
            taken in (None without one).
    """

    obs: jax.Array
    action: jax.Array
    log_prob: jax.Array
    reward: jax.Array
    termination: jax.Array
    truncation: jax.Array
    final_obs: jax.Array
    extras: Any = None


class EpisodeStats(NamedTuple):
    """Running return and length of the episode each environment is in, ``[B]`` each."""

    ret: jax.Array
    length: jax.Array


class EpisodeSummary(NamedTuple):
    """Sums over the episodes that finished during a rollout (scalars).

    Attributes:
        episodes: number of finished episodes.
        returns: sum of their (undiscounted) returns.
        successes: number that terminated with a positive reward (goal reached).
        success_steps: sum of the lengths of the successful ones.
    """

    episodes: jax.Array
    returns: jax.Array
    successes: jax.Array
    success_steps: jax.Array


class RolloutCarry(NamedTuple):
    env_state: Any
    episode: EpisodeStats
    rng: jax.Array


def episode_stats_init(num_envs: int) -> EpisodeStats:
    """Zero running statistics for ``num_envs`` environments."""
    zeros = jnp.zeros((num_envs,), jnp.float32)
    return EpisodeStats(ret=zeros, length=zeros)


def split_done(state: Any) -> tuple[jax.Array, jax.Array]:
    """``(termination, truncation)`` as float32 from a state's ``done`` and ``info``."""
    truncation = state.info["truncation"].astype(jnp.float32)
    done = state.done.astype(jnp.float32)
    return done * (1.0 - truncation), truncation


def rollout(
    step_fn: Callable[[Any, jax.Array], Any],
    policy_fn: PolicyFn,
    carry: RolloutCarry,
    length: int,
    extras_fn: Callable[[Any], Any] | None = None,
) -> tuple[RolloutCarry, Transition, EpisodeSummary]:
    """Run ``length`` steps of a batch of environments.

    Args:
        step_fn: batched step ``(State[B], action[B, ...]) -> State[B]`` (a vmapped env step).
        policy_fn: see :data:`PolicyFn`.
        carry: environment state, running episode statistics, PRNG key.
        length: number of steps ``T``.
        extras_fn: optional ``State[B] -> pytree`` evaluated on the state each action is
            taken in, stored in ``Transition.extras``.

    Returns:
        ``(carry, transitions[T, B, ...], summary)`` where ``summary`` covers the
        episodes that finished during these ``T`` steps.
    """

    def one_step(c: RolloutCarry, _):
        rng, key = jax.random.split(c.rng)
        obs = c.env_state.obs
        env_action, action, log_prob = policy_fn(key, obs)
        state = step_fn(c.env_state, env_action)
        termination, truncation = split_done(state)
        reward = state.reward.astype(jnp.float32)
        done = jnp.maximum(termination, truncation)
        ret = c.episode.ret + reward
        length_ = c.episode.length + 1.0
        success = termination * (reward > 0)
        summary = EpisodeSummary(
            episodes=jnp.sum(done),
            returns=jnp.sum(done * ret),
            successes=jnp.sum(success),
            success_steps=jnp.sum(success * length_),
        )
        episode = EpisodeStats(ret=ret * (1.0 - done), length=length_ * (1.0 - done))
        transition = Transition(
            obs=obs,
            action=action,
            log_prob=log_prob,
            reward=reward,
            termination=termination,
            truncation=truncation,
            final_obs=state.info["final_obs"],
            extras=None if extras_fn is None else extras_fn(c.env_state),
        )
        return RolloutCarry(state, episode, rng), (transition, summary)

    carry, (transitions, summaries) = jax.lax.scan(one_step, carry, None, length=length)
    summary = jax.tree.map(lambda x: jnp.sum(x, axis=0), summaries)
    return carry, transitions, summary
