"""PPO loss terms as pure functions. Shapes: any batch shape, written ``[T, B]``."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def normalize(x: jax.Array, eps: float = 1e-8) -> jax.Array:
    """Zero-mean, unit-variance copy of ``x`` (over all elements)."""
    return (x - jnp.mean(x)) / (jnp.std(x) + eps)


def clipped_policy_loss(
    log_prob: jax.Array, old_log_prob: jax.Array, advantages: jax.Array, clip_eps: float
) -> tuple[jax.Array, jax.Array]:
    """PPO's clipped surrogate, to be minimised.

    ``-mean(min(rho A, clip(rho, 1 - eps, 1 + eps) A))`` with ``rho = exp(logp - logp_old)``.

    Args:
        log_prob: ``log pi_theta(a_t | s_t)``, ``[T, B]``.
        old_log_prob: ``log pi_old(a_t | s_t)`` at collection time, ``[T, B]``.
        advantages: ``[T, B]`` (normalised by the caller if wanted).
        clip_eps: clip range epsilon.

    Returns:
        ``(loss, clip_fraction)``: scalars; ``clip_fraction`` = share of samples whose ratio
        left ``[1 - eps, 1 + eps]``.
    """
    ratio = jnp.exp(log_prob - old_log_prob)
    unclipped = ratio * advantages
    clipped = jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps) * advantages
    loss = -jnp.mean(jnp.minimum(unclipped, clipped))
    clip_fraction = jnp.mean((jnp.abs(ratio - 1.0) > clip_eps).astype(jnp.float32))
    return loss, clip_fraction


def value_loss(values: jax.Array, targets: jax.Array) -> jax.Array:
    """``0.5 * mean((V(s_t) - R_t)^2)``; values and targets ``[T, B]``."""
    return 0.5 * jnp.mean(jnp.square(values - targets))


def q_targets(
    rewards: jax.Array, next_values: jax.Array, terminations: jax.Array, gamma: float
) -> jax.Array:
    """One-step targets of the Q head (Alg. 1): ``r_t + gamma (1 - term_t) V(s'_t, g)``.

    Args:
        rewards: ``[T, B]``.
        next_values: critic at the reached state (final observation on truncation),
            ``[T, B]``; the caller passes it without gradient.
        terminations: ``[T, B]``.
        gamma: discount.

    Returns:
        ``[T, B]``.
    """
    return rewards + gamma * (1.0 - terminations) * jax.lax.stop_gradient(next_values)


def q_loss(q_values: jax.Array, actions: jax.Array, targets: jax.Array) -> jax.Array:
    """Squared error of the Q head.

    Args:
        q_values: ``Q(s_t, g, .)``, ``[T, B, A]``.
        actions: int ``[T, B]``.
        targets: ``[T, B]`` (the action taken, from :func:`q_targets`):
            ``0.5 * mean((Q(s_t, g, a_t) - y_t)^2)``; or ``[T, B, A]`` (every action, from
            branching the env): ``0.5 * mean_a((Q(s_t, g, a) - y_t^a)^2)``.
    """
    if targets.ndim == q_values.ndim:
        return 0.5 * jnp.mean(jnp.square(q_values - targets))
    q_taken = jnp.take_along_axis(q_values, actions[..., None].astype(jnp.int32), axis=-1)[..., 0]
    return 0.5 * jnp.mean(jnp.square(q_taken - targets))
