"""Holding still inside a region, for agents that act through primitive skills.

App. G.3's "stay within" rule steers back into the region ``g`` with
``argmax_a Q(s, g, a)`` once ``V(s, g)`` drops. For the shipped ZoneEnv agent that
is what it did before, and it leaves a zone of ``FG g`` about five times per 1000
steps: the goal-reaching policy was never trained *inside* its goal (a training
episode ends there), so inside ``g`` it keeps driving at full speed through the
zone (1.5 m/s against a 0.25 m radius) and out of it.

Holding needs zero velocity. An agent over primitive skills (world-frame
direction skills, :class:`gcrl_ltl.primitives.PrimitiveActionEnv`) can brake
with its own skills: while it moves faster than :data:`STOP_SPEED` it takes the
primitive whose axis points most against its velocity (measured from two
successive planar positions), and once nearly still it applies the zero action
and stays. Entering at full speed, that stops the robot within ~0.14 m, inside
the zone. Envs without primitives step towards ``g`` (the reach-avoid decision).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from gcrl_ltl.reach_avoid import Decision

STOP_SPEED = 0.002
"""Planar distance per env step below which the agent counts as still (0.1 m/s at
ZoneEnv's 0.02 s steps)."""


def acting(setup: Any) -> Callable[[Any, Decision, jax.Array, jax.Array], Any]:
    """``(state, decision, hold, previous_xy[2]) -> state``: one env step for one episode.

    ``hold`` (bool) replaces the decision by braking/idling where the env acts through
    primitive skills; otherwise the decision is stepped as :attr:`AgentEnv.act` does.
    """
    env = setup.env
    if not (hasattr(env, "primitive_actions") and hasattr(env, "step_continuous")):
        return lambda state, d, hold, prev: setup.act(state, d)
    import envs_mjx
    from gcrl_ltl.primitives import command_axis

    combine = bool(envs_mjx.spec(setup.name).agent.combine_when_avoiding)
    axes = command_axis(jnp.asarray(env.commands))  # [A, 2]

    def step(state, d: Decision, hold, prev):
        acts = env.primitive_actions(state.obs)  # [A, action_size]
        single = acts[d.goal_action]
        normal = single
        if combine:
            normal = jnp.where(d.avoiding,
                               env.combined_action(state.obs, d.safe_action, d.goal_action),
                               single)
        velocity = setup.position(state) - prev
        brake = acts[jnp.argmin(axes @ velocity)]
        moving = jnp.linalg.norm(velocity) > STOP_SPEED
        still = jnp.where(moving, brake, jnp.zeros_like(brake))
        return env.step_continuous(state, jnp.where(hold, still, normal))

    return step
