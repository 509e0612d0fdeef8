"""Holding still inside a region, for agents that act through primitive skills.

App. G.3's "stay within" rule steers back into the region ``g`` with
``argmax_a Q(s, g, a)`` once ``V(s, g)`` drops. Inside ``g`` neither signal can
be read as it is: the goal-reaching policy was never trained *inside* its goal
(a training episode ends there), so it keeps driving at full speed (1.5 m/s on
ZoneEnv against a 0.25 m radius) through the region and out of it; and
``V(s, g)`` barely moves there (0.95 at a ZoneEnv zone's edge, 0.98 at its
centre, ±0.03 with the heading), too flat for a threshold. What the goal action
still knows is the *direction* of ``g``: inside a zone its lidar points at the
zone's centre and the policy's preferred primitive points that way (≥ 0.9 of
its probability mass at 0.05–0.25 m from the centre).

Holding needs zero velocity, and the region's interior rather than its edge. An
agent over primitive skills (world-frame direction skills,
:class:`gcrl_ltl.primitives.PrimitiveActionEnv`) does, per step (velocity ``v``
from two successive planar positions, ``u`` the unit axis of the primitive the
reach-avoid rule chose towards the stay region — G.3's ``argmax_a Q(s, g, a)``):

* ``|v| > BRAKE_SPEED``: brake with the primitive whose axis points most against
  ``v`` (entering at full speed, this stops the robot within ~0.14 m);
* else, moving towards ``g`` (``v · u > 0``, or the chosen primitive has no
  direction): idle (the zero action; the robot coasts on inwards, ~0.5 s time
  constant on ZoneEnv);
* else (still, or drifting sideways or away from ``g``'s interior): one step of the
  primitive towards ``g`` — the G.3 rule, taken only at low speed, so that it
  re-centres the robot instead of driving it through.

On ZoneEnv's ``FG a`` (``scripts/eval_execution.py --families fg``, 50 episodes) this
leaves the zone 0.54 times per episode after entering it, against 1.22 with braking to
a standstill; requiring the velocity within 45° of ``u`` before coasting (more
pushes) gave 1.14, braking also whenever drifting outwards 0.66, ``BRAKE_SPEED``
0.004 gave 0.74 and 0.009 0.54.

Braking down to a standstill (the rule before) chased its own velocity: below
~0.3 m/s the opposite primitive first turns the robot, which then drives off
sideways at that speed; and a robot stopped at the edge drifted across it.
Nothing here names an env or a proposition: the rule needs primitives with
world-frame axes (``env.commands``), ``setup.position`` and the decision of the
reach-avoid rule. Envs without primitives step towards ``g`` (the reach-avoid
decision).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from gcrl_ltl.reach_avoid import Decision

BRAKE_SPEED = 0.006
"""Planar distance per env step above which a holding agent brakes (0.3 m/s at
ZoneEnv's steps: coasting from there covers ~0.15 m, inside a 0.25 m zone when
heading inwards; braking below it chases the robot's own velocity)."""


def hold_action(acts: jax.Array, axes: jax.Array, towards: jax.Array,
                velocity: jax.Array) -> jax.Array:
    """The env action that keeps a robot inside its stay region (module docstring).

    Args:
        acts: ``[A, action_size]`` the env action of every primitive.
        axes: ``[A, 2]`` their world-frame unit axes.
        towards: int32 the primitive the reach-avoid rule chose towards the region.
        velocity: ``[2]`` planar displacement of the last step.

    Returns:
        ``[action_size]``: brake, idle (zeros) or the primitive ``towards``.
    """
    speed = jnp.linalg.norm(velocity)
    brake = acts[jnp.argmin(axes @ velocity)]
    inwards = (axes[towards] @ velocity) > 0
    idle = inwards | (jnp.linalg.norm(axes[towards]) == 0)
    slow = jnp.where(idle, jnp.zeros_like(brake), acts[towards])
    return jnp.where(speed > BRAKE_SPEED, brake, slow)


def acting(setup: Any) -> Callable[[Any, Decision, jax.Array, jax.Array], Any]:
    """``(state, decision, hold, previous_xy[2]) -> state``: one env step for one episode.

    ``hold`` (bool) replaces the decision by :func:`hold_action` where the env acts
    through primitive skills; otherwise the decision is stepped as
    :attr:`AgentEnv.act` does.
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
        still = hold_action(acts, axes, d.goal_action, velocity)
        return env.step_continuous(state, jnp.where(hold, still, normal))

    return step
