"""Adam, global-norm clipping and learning-rate schedules on plain pytrees.

Adam follows Kingma & Ba (2015) with bias correction, ``eps`` outside the
square root (the convention of optax and PyTorch)::

    mu  <- b1 mu + (1 - b1) g
    nu  <- b2 nu + (1 - b2) g^2
    p   <- p - lr * mu_hat / (sqrt(nu_hat) + eps),
    mu_hat = mu / (1 - b1^t),  nu_hat = nu / (1 - b2^t)
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

PyTree = Any


class AdamState(NamedTuple):
    """Adam optimiser state.

    Attributes:
        count: int32 scalar, number of updates applied so far.
        mu: first-moment estimate, same pytree as the parameters.
        nu: second-moment estimate, same pytree as the parameters.
    """

    count: jax.Array
    mu: PyTree
    nu: PyTree


def adam_init(params: PyTree) -> AdamState:
    """Zero moments for ``params``."""
    zeros = jax.tree.map(jnp.zeros_like, params)
    return AdamState(count=jnp.zeros((), jnp.int32), mu=zeros, nu=jax.tree.map(jnp.copy, zeros))


def adam_update(
    grads: PyTree,
    state: AdamState,
    params: PyTree,
    lr: float | jax.Array,
    b1: float = 0.9,
    b2: float = 0.999,
    eps: float = 1e-8,
) -> tuple[PyTree, AdamState]:
    """One Adam step.

    Args:
        grads: gradients, same pytree as ``params``.
        state: current :class:`AdamState`.
        params: current parameters.
        lr: learning rate (scalar, may be traced, e.g. from a schedule).
        b1, b2: moment decay rates.
        eps: denominator constant.

    Returns:
        ``(new_params, new_state)``.
    """
    count = state.count + 1
    mu = jax.tree.map(lambda m, g: b1 * m + (1.0 - b1) * g, state.mu, grads)
    nu = jax.tree.map(lambda v, g: b2 * v + (1.0 - b2) * jnp.square(g), state.nu, grads)
    t = count.astype(jnp.float32)
    c1 = 1.0 - b1**t
    c2 = 1.0 - b2**t
    new_params = jax.tree.map(
        lambda p, m, v: p - lr * (m / c1) / (jnp.sqrt(v / c2) + eps), params, mu, nu
    )
    return new_params, AdamState(count=count, mu=mu, nu=nu)


def global_norm(tree: PyTree) -> jax.Array:
    """Euclidean norm of all leaves of ``tree`` taken together (scalar)."""
    return jnp.sqrt(sum(jnp.sum(jnp.square(x)) for x in jax.tree.leaves(tree)))


def clip_by_global_norm(grads: PyTree, max_norm: float) -> tuple[PyTree, jax.Array]:
    """Scale ``grads`` so that their global norm is at most ``max_norm``.

    Returns:
        ``(clipped_grads, norm_before_clipping)``.
    """
    norm = global_norm(grads)
    scale = jnp.minimum(1.0, max_norm / jnp.maximum(norm, 1e-12))
    return jax.tree.map(lambda g: g * scale, grads), norm


def linear_schedule(init_value: float, end_value: float, steps: int):
    """``count -> lr`` going linearly from ``init_value`` to ``end_value`` over ``steps``."""

    def schedule(count: jax.Array) -> jax.Array:
        frac = jnp.clip(count / max(steps, 1), 0.0, 1.0)
        return init_value + frac * (end_value - init_value)

    return schedule


def cosine_schedule(init_value: float, end_value: float, steps: int):
    """``count -> lr`` following half a cosine from ``init_value`` to ``end_value``."""

    def schedule(count: jax.Array) -> jax.Array:
        frac = jnp.clip(count / max(steps, 1), 0.0, 1.0)
        return end_value + 0.5 * (init_value - end_value) * (1.0 + jnp.cos(jnp.pi * frac))

    return schedule


def constant_schedule(value: float):
    """``count -> value``."""
    return lambda count: jnp.asarray(value, jnp.float32)
