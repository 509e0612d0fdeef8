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
:class:`gcrl_ltl.training.primitives.PrimitiveActionEnv`) does, per step (velocity ``v``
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

On the way in (the plan step before a hold of the target's region, or the hold step
itself once the robot has left the region), an agent close to the region
(``V(s, g) ≥`` :data:`APPROACH_VALUE`) and fast (``|v| >`` :data:`APPROACH_SPEED`)
brakes the same way, unless the danger rule fired: entering at full speed it drove
through a glancing chord of the zone, or stopped at its edge and crept out. ZoneEnv
``FG a`` (50 episodes, seed 0): exits after entering 0.54 → 0.18 per episode, final
stretch 805 → 844 steps. Tried and not kept (``scripts/eval_execution.py``-style runs,
100 episodes): V thresholds 0.85 / 0.95 / 0.97 gave 0.23 / 0.27 / 0.30 exits against
0.15 at 0.9, speed 0.012 / 0.025 per step 0.19 / 0.29 against 0.15 at 0.02; braking
the same way before every GF target whose successor lies behind the velocity left
``GF a & GF b`` at 3.80–3.99 rounds (3.93 without).

Braking down to a standstill (the rule before) chased its own velocity: below
~0.3 m/s the opposite primitive first turns the robot, which then drives off
sideways at that speed; and a robot stopped at the edge drifted across it.
Nothing here names an env or a proposition: the rule needs primitives with
world-frame axes (``env.commands``), ``setup.position`` and the decision of the
reach-avoid rule. Envs without primitives step towards ``g`` (the reach-avoid
decision).

The same step braces a body that can tip (``AgentSettings.brace``, :func:`tipping`):
where the z of its up axis drops below ``min_up`` or its height rises above
``max_height`` (``setup.posture``, from ``EnvSpec.posture``), it sends zero torques
instead of whatever was decided. The Ant's falls are jumps that turn the torso over in
about 20 steps; limp legs let it drop onto its belly instead (Table 2's falls 10.2 →
6.5 %, docs/ant16rooms.md, *Braced*).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from gcrl_ltl.acting.agent_envs import ended_stays
from gcrl_ltl.acting.reach_avoid import Decision

BRAKE_SPEED = 0.006
"""Planar distance per env step above which a holding agent brakes (0.3 m/s at
ZoneEnv's steps: coasting from there covers ~0.15 m, inside a 0.25 m zone when
heading inwards; braking below it chases the robot's own velocity)."""

APPROACH_VALUE = 0.9
"""``V(s, g)`` of the region to hold from which an agent on its way there brakes when
fast (ZoneEnv: ~50 steps out at γ 0.998, ~0.5 m before the zone's edge at full speed)."""

APPROACH_SPEED = 0.02
"""Planar distance per env step above which an agent approaching the region to hold
brakes (1.0 m/s at ZoneEnv's steps; top speed 1.5 m/s)."""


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
    brake = brake_action(acts, axes, velocity)
    inwards = (axes[towards] @ velocity) > 0
    idle = inwards | (jnp.linalg.norm(axes[towards]) == 0)
    slow = jnp.where(idle, jnp.zeros_like(brake), acts[towards])
    return jnp.where(speed > BRAKE_SPEED, brake, slow)


def brake_action(acts: jax.Array, axes: jax.Array, velocity: jax.Array) -> jax.Array:
    """``[action_size]``: the primitive whose axis points most against ``velocity[2]``
    (``acts[A, action_size]``, ``axes[A, 2]`` as :func:`hold_action`)."""
    return acts[jnp.argmin(axes @ velocity)]


def approaching(plans: Any, ptr: jax.Array) -> jax.Array:
    """bool ``[N]``: the plan step after ``ptr`` holds inside the current target's region
    (``FG a`` on its way into ``a``, or back into it after leaving it).

    Args:
        plans: :class:`gcrl_ltl.acting.plan_arrays.PlanArrays` ``[N, L]``.
        ptr: int32 ``[N]`` current plan steps.
    """
    rows = jnp.arange(ptr.shape[0])
    after = jnp.where(ptr + 1 >= plans.length, plans.loop_start, ptr + 1)
    pos = plans.pos[rows, ptr]
    return plans.hold[rows, after] & (plans.stay[rows, after] == pos) & (pos != 0)


def approach_brakes(value: jax.Array, velocity: jax.Array) -> jax.Array:
    """bool: an agent approaching its hold region brakes (``value`` = V(s, g) of the
    region, ``velocity[2]`` the last step's planar displacement): close
    (:data:`APPROACH_VALUE`) and fast (:data:`APPROACH_SPEED`), so that it enters slowly
    enough to stop inside instead of driving through or skimming the edge."""
    return (value >= APPROACH_VALUE) & (jnp.linalg.norm(velocity) > APPROACH_SPEED)


def region_value(v: jax.Array, pos: jax.Array) -> jax.Array:
    """``min_{g ∈ pos} V(s, g)`` of ``v[P]`` over the int32 mask ``pos`` (0 if empty)."""
    wanted = ((pos >> jnp.arange(v.shape[0], dtype=jnp.int32)) & 1).astype(bool)
    return jnp.where(wanted.any(), jnp.min(jnp.where(wanted, v, jnp.inf)), 0.0)


def tipping(posture: jax.Array, min_up: float, max_height: float) -> jax.Array:
    """bool[...]: the body tips (the z of its up axis below ``min_up``) or rises (its
    height above ``max_height``); ``posture float[..., 2]`` is ``EnvSpec.posture``'s
    (up axis' z, height)."""
    return (posture[..., 0] < min_up) | (posture[..., 1] > max_height)


def acting(setup: Any) -> Callable[..., Any]:
    """``(state, decision, hold, previous_xy[2], approach, value) -> state``: one env step
    for one episode.

    ``hold`` (bool) replaces the decision by :func:`hold_action` where the env acts
    through primitive skills; ``approach`` (bool, :func:`approaching`) with ``value``
    (V(s, g) of the target, :func:`region_value`) brakes on the way into a hold region
    when :func:`approach_brakes` says so (unless the danger rule fired, or
    ``setup.hold_approach`` is off); otherwise the decision is stepped as
    :attr:`AgentEnv.act` does. With ``setup.brace``, a body that is :func:`tipping`
    gets zero torques instead, whatever was decided. An ended episode stays as it
    ended (:func:`~gcrl_ltl.acting.agent_envs.ended_stays`).
    """
    env = setup.env
    if not (hasattr(env, "primitive_actions") and hasattr(env, "step_continuous")):
        return lambda state, d, hold, prev, approach, value: setup.act(state, d)
    from gcrl_ltl.training.primitives import command_axis

    combine = bool(getattr(setup, "combines", False))
    axes = command_axis(jnp.asarray(env.commands))  # [A, 2]

    pre_brake = bool(getattr(setup, "hold_approach", True))
    brace = getattr(setup, "brace", None)

    def step(state, d: Decision, hold, prev, approach, value):
        acts = env.primitive_actions(state.obs)  # [A, action_size]
        single = acts[d.goal_action]
        normal = single
        if combine:
            normal = jnp.where(d.combined,
                               env.combined_action(state.obs, d.safe_action, d.goal_action),
                               single)
        velocity = setup.position(state) - prev
        if pre_brake:
            slow_in = approach & ~d.avoiding & approach_brakes(value, velocity)
            normal = jnp.where(slow_in, brake_action(acts, axes, velocity), normal)
        still = hold_action(acts, axes, d.goal_action, velocity)
        action = jnp.where(hold, still, normal)
        if brace:
            action = jnp.where(tipping(setup.posture(state), *brace), 0.0, action)
        return ended_stays(state, env.step_continuous(state, action))

    return step
