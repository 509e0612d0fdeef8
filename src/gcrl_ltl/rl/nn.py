"""Multi-layer perceptrons as plain pytrees: ``(init, apply)`` pairs.

Parameters of an MLP are a list of layers, each a dict ``{"w": [in, out],
"b": [out]}``. Nothing here holds state; every function is pure and can be
jitted, vmapped and differentiated.

Initialisation (PureJaxRL / CleanRL convention for PPO): weights are
orthogonal with gain ``sqrt(2)`` on hidden layers (ReLU/tanh), the last layer
uses ``final_scale`` (0.01 for policy heads, so the initial policy is nearly
uniform; 1.0 for value heads); biases are zero.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

Params = list[dict[str, jax.Array]]

ACTIVATIONS: dict[str, Callable[[jax.Array], jax.Array]] = {
    "relu": jax.nn.relu,
    "tanh": jnp.tanh,
    "elu": jax.nn.elu,
    "silu": jax.nn.silu,
}


class Network(NamedTuple):
    """An ``(init, apply)`` pair.

    Attributes:
        init: ``init(rng) -> params``.
        apply: ``apply(params, x[..., in]) -> y[..., out]``.
    """

    init: Callable[[jax.Array], Any]
    apply: Callable[[Any, jax.Array], jax.Array]


def init(rng: jax.Array, sizes: Sequence[int], final_scale: float = 1.0) -> Params:
    """Initialise an MLP.

    Args:
        rng: PRNG key.
        sizes: layer widths including input and output, e.g. ``(686, 128, 128, 4)``.
        final_scale: orthogonal gain of the last layer.

    Returns:
        ``len(sizes) - 1`` layers ``{"w": float32[in, out], "b": float32[out]}``.
    """
    keys = jax.random.split(rng, len(sizes) - 1)
    n_layers = len(sizes) - 1
    params = []
    for i, (key, n_in, n_out) in enumerate(zip(keys, sizes[:-1], sizes[1:], strict=True)):
        gain = final_scale if i == n_layers - 1 else jnp.sqrt(2.0)
        w = jax.nn.initializers.orthogonal(gain)(key, (n_in, n_out), jnp.float32)
        params.append({"w": w, "b": jnp.zeros((n_out,), jnp.float32)})
    return params


def apply(params: Params, x: jax.Array, activation: str = "relu") -> jax.Array:
    """Apply an MLP: activation after every layer except the last.

    Args:
        params: layers from :func:`init`.
        x: inputs ``[..., in]``.
        activation: a key of :data:`ACTIVATIONS`.

    Returns:
        Outputs ``[..., out]`` (linear last layer).
    """
    act = ACTIVATIONS[activation]
    for layer in params[:-1]:
        x = act(x @ layer["w"] + layer["b"])
    last = params[-1]
    return x @ last["w"] + last["b"]


def apply_hidden(params: Params, pre_activation: jax.Array, activation: str = "relu") -> jax.Array:
    """Finish :func:`apply` from the first layer's pre-activation ``x @ w0 + b0``.

    Lets callers build the first layer's input from parts (``x = concat(a, b)`` gives
    ``a @ w0[:n] + b @ w0[n:] + b0``) and share the parts across a batch.
    """
    if len(params) == 1:
        return pre_activation
    return apply(params[1:], ACTIVATIONS[activation](pre_activation), activation)


def mlp(
    in_size: int,
    hidden: Sequence[int],
    out_size: int,
    activation: str = "relu",
    final_scale: float = 1.0,
) -> Network:
    """An MLP ``in_size -> hidden... -> out_size`` as an ``(init, apply)`` pair."""
    sizes = (in_size, *hidden, out_size)
    return Network(
        init=lambda rng: init(rng, sizes, final_scale),
        apply=lambda params, x: apply(params, x, activation),
    )


def num_params(params: Any) -> int:
    """Total number of scalars in a pytree."""
    return sum(int(x.size) for x in jax.tree.leaves(params))
