"""Generalised advantage estimation that keeps truncation apart from termination.

For step ``t`` with reward ``r_t``, value ``V(s_t)`` and the value of the state
the step reached, ``V(s'_t)`` (for a truncated step ``s'_t`` is the final
observation *before* the auto-reset, not the fresh episode's first one)::

    delta_t = r_t + gamma * (1 - term_t) * V(s'_t) - V(s_t)
    A_t     = delta_t + gamma * lambda * (1 - done_t) * A_{t+1},   done = term OR trunc
    R_t     = A_t + V(s_t)

So a timeout still bootstraps (``gamma V(s_T)`` stays in the target), a
termination does not, and neither lets advantages leak across episodes.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class _GAEStep(NamedTuple):
    delta: jax.Array
    discount: jax.Array  # gamma * lambda * (1 - done)


def compute_gae(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    terminations: jax.Array,
    truncations: jax.Array,
    gamma: float,
    gae_lambda: float,
) -> tuple[jax.Array, jax.Array]:
    """GAE(lambda) over a rollout, by a reverse ``lax.scan`` over time.

    Args:
        rewards: ``[T, B]``.
        values: ``V(s_t)``, ``[T, B]``.
        next_values: ``V(s'_t)`` of the state step ``t`` reached (final observation
            on truncation), ``[T, B]``.
        terminations: 1.0 where the episode terminated at step ``t``, ``[T, B]``.
        truncations: 1.0 where the episode was cut by a timeout at step ``t`` (and did
            not terminate), ``[T, B]``.
        gamma: discount.
        gae_lambda: GAE lambda.

    Returns:
        ``(advantages[T, B], returns[T, B])`` with ``returns = advantages + values``.
    """
    done = jnp.maximum(terminations, truncations)
    steps = _GAEStep(
        delta=rewards + gamma * (1.0 - terminations) * next_values - values,
        discount=gamma * gae_lambda * (1.0 - done),
    )

    def backward(carry: jax.Array, step: _GAEStep) -> tuple[jax.Array, jax.Array]:
        adv = step.delta + step.discount * carry
        return adv, adv

    _, advantages = jax.lax.scan(backward, jnp.zeros_like(rewards[0]), steps, reverse=True)
    return advantages, advantages + values
