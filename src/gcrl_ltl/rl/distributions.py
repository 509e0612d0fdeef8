"""Action distributions as pure functions of their parameters.

Two families:

- categorical, parameterised by ``logits[..., A]``; actions are int32 ``[...]``;
- diagonal Gaussian, parameterised by ``GaussianParams(mean[..., A], log_std[..., A])``
  (``log_std`` broadcasts against ``mean``); actions are float ``[..., A]``.

:data:`CATEGORICAL` and :data:`DIAG_GAUSSIAN` bundle each family's functions in a
:class:`Distribution` so that PPO can be written once for both.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

_LOG_2PI = float(jnp.log(2.0 * jnp.pi))


# ----------------------------------------------------------------------------- categorical


def categorical_sample(rng: jax.Array, logits: jax.Array) -> jax.Array:
    """Sample ``int32[...]`` from ``logits[..., A]``."""
    return jax.random.categorical(rng, logits, axis=-1).astype(jnp.int32)


def categorical_log_prob(logits: jax.Array, action: jax.Array) -> jax.Array:
    """``log p(action)``: logits ``[..., A]``, action ``int[...]`` -> ``[...]``."""
    logp = jax.nn.log_softmax(logits, axis=-1)
    return jnp.take_along_axis(logp, action[..., None].astype(jnp.int32), axis=-1)[..., 0]


def categorical_entropy(logits: jax.Array) -> jax.Array:
    """Entropy in nats: logits ``[..., A]`` -> ``[...]``."""
    logp = jax.nn.log_softmax(logits, axis=-1)
    return -jnp.sum(jnp.exp(logp) * logp, axis=-1)


def categorical_mode(logits: jax.Array) -> jax.Array:
    """Most likely action ``int32[...]``."""
    return jnp.argmax(logits, axis=-1).astype(jnp.int32)


# ----------------------------------------------------------------------------- Gaussian


class GaussianParams(NamedTuple):
    """Parameters of a diagonal Gaussian: ``mean[..., A]``, ``log_std`` broadcastable to it."""

    mean: jax.Array
    log_std: jax.Array


def gaussian_sample(rng: jax.Array, params: GaussianParams) -> jax.Array:
    """Sample ``[..., A]``."""
    noise = jax.random.normal(rng, params.mean.shape, params.mean.dtype)
    return params.mean + jnp.exp(params.log_std) * noise


def gaussian_log_prob(params: GaussianParams, action: jax.Array) -> jax.Array:
    """``log p(action)`` summed over the action dimensions: ``[..., A]`` -> ``[...]``."""
    log_std = jnp.broadcast_to(params.log_std, params.mean.shape)
    z = (action - params.mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * jnp.square(z) - log_std - 0.5 * _LOG_2PI, axis=-1)


def gaussian_entropy(params: GaussianParams) -> jax.Array:
    """Entropy in nats ``[...]``: ``sum_i log_std_i + 0.5 (1 + log 2 pi)``."""
    log_std = jnp.broadcast_to(params.log_std, params.mean.shape)
    return jnp.sum(log_std + 0.5 * (1.0 + _LOG_2PI), axis=-1)


def gaussian_mode(params: GaussianParams) -> jax.Array:
    """The mean ``[..., A]``."""
    return params.mean


# ----------------------------------------------------------------------------- bundles


class Distribution(NamedTuple):
    """The functions of one distribution family.

    Attributes:
        sample: ``(rng, dist_params) -> action``.
        log_prob: ``(dist_params, action) -> [...]``.
        entropy: ``dist_params -> [...]``.
        mode: ``dist_params -> action``.
    """

    sample: Callable[[jax.Array, Any], jax.Array]
    log_prob: Callable[[Any, jax.Array], jax.Array]
    entropy: Callable[[Any], jax.Array]
    mode: Callable[[Any], jax.Array]


CATEGORICAL = Distribution(
    categorical_sample, categorical_log_prob, categorical_entropy, categorical_mode
)
DIAG_GAUSSIAN = Distribution(gaussian_sample, gaussian_log_prob, gaussian_entropy, gaussian_mode)
