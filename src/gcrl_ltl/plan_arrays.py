"""Plans laid out as padded arrays, and their execution rule, for the jitted agent.

A plan from :mod:`planner` is a lasso: ``prefix`` once, then ``cycle`` forever.
For execution the steps are concatenated into one sequence ``steps[0..n)``
with a loop start: after the last step the pointer goes back to
``loop_start`` (= ``len(prefix)``). An empty cycle (the plan stays at its
accepting node forever) becomes one *hold* step whose target is the hold's
stay region (``true`` when there is none) and which loops onto itself.

Step semantics (one automaton transition per letter): at time t the agent
reads the label of the current state; if it satisfies the current step's
target cube, the pointer advances by one. Then it acts for the (new) step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from planner.planning.search import Plan, PlanStep


class PlanArrays(NamedTuple):
    """``N`` plans padded to ``L`` steps (int32 bit masks over the env's propositions).

    Attributes:
        pos, neg: ``[N, L]`` target cube of each step (must hold / must not hold).
        avoid, stay: ``[N, L]`` self-loop constraint kept while travelling.
        length: ``[N]`` number of steps ``n``.
        loop_start: ``[N]`` where the pointer goes after step ``n - 1``.
        node: ``[N, L]`` the planner's G_B node reached by each step.
    """

    pos: jax.Array
    neg: jax.Array
    avoid: jax.Array
    stay: jax.Array
    length: jax.Array
    loop_start: jax.Array
    node: jax.Array


def _steps(plan: Plan) -> tuple[list[PlanStep], int]:
    steps = list(plan.prefix) + list(plan.cycle)
    if not plan.cycle:
        node = plan.prefix[-1].node if plan.prefix else -1
        steps.append(PlanStep(plan.hold_stay, 0, plan.hold_avoid, plan.hold_stay, "hold", node))
    return steps, len(plan.prefix)


def stack(plans: Sequence[Plan]) -> PlanArrays:
    """Lay out N plans (made over the environment's propositions) as :class:`PlanArrays`."""
    laid = [_steps(p) for p in plans]
    width = max(len(s) for s, _ in laid)
    fields = {k: np.zeros((len(plans), width), np.int32)
              for k in ("pos", "neg", "avoid", "stay", "node")}
    for i, (steps, _) in enumerate(laid):
        for j, s in enumerate(steps):
            fields["pos"][i, j] = s.target_pos
            fields["neg"][i, j] = s.target_neg
            fields["avoid"][i, j] = s.avoid
            fields["stay"][i, j] = s.stay
            fields["node"][i, j] = s.node
    return PlanArrays(
        **{k: jnp.asarray(v) for k, v in fields.items()},
        length=jnp.asarray([len(s) for s, _ in laid], jnp.int32),
        loop_start=jnp.asarray([start for _, start in laid], jnp.int32),
    )


def letter_mask(labels: jax.Array) -> jax.Array:
    """bool ``[..., P]`` labels -> int32 ``[...]`` letter mask."""
    weights = (1 << jnp.arange(labels.shape[-1], dtype=jnp.int32))
    return jnp.sum(jnp.where(labels, weights, 0), axis=-1).astype(jnp.int32)


def cube_holds(letter: jax.Array, pos: jax.Array, neg: jax.Array) -> jax.Array:
    """Whether the letter mask satisfies the cube ``pos ∧ ¬neg`` (elementwise)."""
    return ((letter & pos) == pos) & ((letter & neg) == 0)


def advance(plans: PlanArrays, ptr: jax.Array, letter: jax.Array) -> jax.Array:
    """Move each pointer one step if its target holds on ``letter``.

    Args:
        plans: the plans, ``[N, L]``.
        ptr: ``[N]`` current step of each episode.
        letter: ``[N]`` letter masks of the current states.

    Returns:
        ``[N]`` the updated pointers.
    """
    rows = jnp.arange(ptr.shape[0])
    done = cube_holds(letter, plans.pos[rows, ptr], plans.neg[rows, ptr])
    nxt = jnp.where(ptr + 1 >= plans.length, plans.loop_start, ptr + 1)
    return jnp.where(done, nxt, ptr)


def current(plans: PlanArrays, ptr: jax.Array) -> tuple[jax.Array, ...]:
    """``(pos, neg, avoid, stay)`` masks ``[N]`` of each episode's current step."""
    rows = jnp.arange(ptr.shape[0])
    return (plans.pos[rows, ptr], plans.neg[rows, ptr], plans.avoid[rows, ptr],
            plans.stay[rows, ptr])
