"""The agent's networks: policy, critic ``V(s, g)`` and (discrete) Q head, as separate MLPs.

Parameters are one pytree: ``{"policy", "value", "q"}`` for discrete actions,
``{"policy", "log_std", "value"}`` for continuous ones (diagonal Gaussian with a
learned state-independent log-std; sampled actions are clipped to the env's range
when applied).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import jax
import jax.numpy as jnp

from gcrl_ltl.rl import nn
from gcrl_ltl.rl.distributions import CATEGORICAL, DIAG_GAUSSIAN, Distribution, GaussianParams

if TYPE_CHECKING:
    from gcrl_ltl.rl.ppo import PPOConfig


class ActorCritic(NamedTuple):
    """The networks of the agent and how to read them.

    Attributes:
        policy: ``(s, g) -> logits[A]`` (discrete) or ``mean[A]`` (continuous).
        value: ``(s, g) -> [1]``.
        q: ``(s, g) -> Q[A]`` (discrete) or None.
        dist: the action distribution family.
        discrete: whether actions are categorical.
        action_size: ``A``.
        action_low, action_high: range continuous actions are clipped to.
        init_log_std: initial log-std (continuous).
    """

    policy: nn.Network
    value: nn.Network
    q: nn.Network | None
    dist: Distribution
    discrete: bool
    action_size: int
    action_low: float = -1.0
    action_high: float = 1.0
    init_log_std: float = -0.5


def make_networks(
    obs_size: int,
    action_size: int,
    discrete: bool,
    cfg: PPOConfig,
    action_range: tuple[float, float] = (-1.0, 1.0),
) -> ActorCritic:
    """Build the policy, critic and (discrete) Q-head MLPs for ``obs_size`` inputs."""
    act = cfg.activation
    return ActorCritic(
        policy=nn.mlp(obs_size, cfg.policy_hidden, action_size, act, final_scale=0.01),
        value=nn.mlp(obs_size, cfg.value_hidden, 1, act, final_scale=1.0),
        q=nn.mlp(obs_size, cfg.q_hidden, action_size, act, final_scale=1.0) if discrete else None,
        dist=CATEGORICAL if discrete else DIAG_GAUSSIAN,
        discrete=discrete,
        action_size=action_size,
        action_low=float(action_range[0]),
        action_high=float(action_range[1]),
        init_log_std=cfg.init_log_std,
    )


def init_params(nets: ActorCritic, rng: jax.Array) -> dict[str, Any]:
    """Fresh parameters ``{"policy", "value", "q"}`` or ``{"policy", "log_std", "value"}``."""
    k_pi, k_v, k_q = jax.random.split(rng, 3)
    params: dict[str, Any] = {"policy": nets.policy.init(k_pi), "value": nets.value.init(k_v)}
    if nets.discrete:
        params["q"] = nets.q.init(k_q)
    else:
        params["log_std"] = jnp.full((nets.action_size,), nets.init_log_std, jnp.float32)
    return params


def policy_dist(nets: ActorCritic, params: dict[str, Any], obs: jax.Array) -> Any:
    """Distribution parameters for ``obs[..., O]``: logits ``[..., A]`` or GaussianParams."""
    out = nets.policy.apply(params["policy"], obs)
    return out if nets.discrete else GaussianParams(out, params["log_std"])


def critic(nets: ActorCritic, params: dict[str, Any], obs: jax.Array) -> jax.Array:
    """``V(s, g)`` for ``obs[..., O]`` -> ``[...]``."""
    return nets.value.apply(params["value"], obs)[..., 0]


def to_env_action(nets: ActorCritic, action: jax.Array) -> jax.Array:
    """The action the env receives: categorical as is, Gaussian clipped to the range."""
    return action if nets.discrete else jnp.clip(action, nets.action_low, nets.action_high)


def act(nets: ActorCritic, params: dict[str, Any], rng: jax.Array, obs: jax.Array,
        greedy: bool = False) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Sample (or take the mode of) the policy: ``(env_action, action, log_prob)``."""
    dp = policy_dist(nets, params, obs)
    action = nets.dist.mode(dp) if greedy else nets.dist.sample(rng, dp)
    return to_env_action(nets, action), action, nets.dist.log_prob(dp, action)
