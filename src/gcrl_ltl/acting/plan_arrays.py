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
        hold: bool ``[N, L]`` the step is the hold of an empty cycle (stay forever).
        state: ``[N, L]`` the automaton state each step's node stands for, and
        start_state: ``[N]`` that of the node the plan starts from (-1: not tracked);
            what a tracking agent expects the automaton to be in.
    """

    pos: jax.Array
    neg: jax.Array
    avoid: jax.Array
    stay: jax.Array
    length: jax.Array
    loop_start: jax.Array
    node: jax.Array
    hold: jax.Array
    state: jax.Array
    start_state: jax.Array


def _steps(plan: Plan) -> tuple[list[PlanStep], int]:
    steps = list(plan.prefix) + list(plan.cycle)
    if not plan.cycle:
        node = plan.prefix[-1].node if plan.prefix else plan.start
        steps.append(PlanStep(plan.hold_stay, 0, plan.hold_avoid, plan.hold_stay, "hold", node))
    return steps, len(plan.prefix)


def stack(plans: Sequence[Plan], width: int | None = None,
          node_states: Sequence[np.ndarray | None] | None = None) -> PlanArrays:
    """Lay out N plans (made over the environment's propositions) as :class:`PlanArrays`.

    Args:
        plans: the plans.
        width: pad to at least this many steps (the longest plan otherwise), so that a
            jitted rollout sees the same shapes after replanning.
        node_states: per plan, int ``[nodes]`` the automaton state of each G_B node of
            its planner (None: the plan is not tracked, states -1).
    """
    width = max([len(_steps(p)[0]) for p in plans] + [width or 0])
    host = {k: np.zeros((len(plans), width), np.int32)
            for k in ("pos", "neg", "avoid", "stay", "node")}
    host.update(hold=np.zeros((len(plans), width), bool),
                state=np.full((len(plans), width), -1, np.int32),
                start_state=np.full(len(plans), -1, np.int32),
                length=np.zeros(len(plans), np.int32), loop_start=np.zeros(len(plans), np.int32))
    for i, p in enumerate(plans):
        _fill(host, i, p, None if node_states is None else node_states[i])
    return PlanArrays(**{k: jnp.asarray(v) for k, v in host.items()})


def replace_rows(arrays: PlanArrays, rows: Sequence[int], plans: Sequence[Plan],
                 node_states: Sequence[np.ndarray | None]) -> PlanArrays:
    """``arrays`` with rows ``rows`` laid out from ``plans`` (each fits the width)."""
    host = {k: np.array(v) for k, v in arrays._asdict().items()}
    for i, p, ns in zip(rows, plans, node_states, strict=True):
        _fill(host, i, p, ns)
    return PlanArrays(**{k: jnp.asarray(v) for k, v in host.items()})


def width_of(plan: Plan) -> int:
    """Steps the plan takes in :class:`PlanArrays` (the hold of an empty cycle is one)."""
    return len(plan.prefix) + max(len(plan.cycle), 1)


def _fill(host: dict[str, np.ndarray], i: int, plan: Plan, ns: np.ndarray | None) -> None:
    """Write row ``i`` of the host arrays ``host`` from ``plan``."""
    steps, loop_start = _steps(plan)
    for k in ("pos", "neg", "avoid", "stay", "node", "hold"):
        host[k][i] = 0
    host["state"][i] = -1
    host["start_state"][i] = -1 if ns is None else ns[plan.start]
    host["length"][i], host["loop_start"][i] = len(steps), loop_start
    for j, s in enumerate(steps):
        host["pos"][i, j], host["neg"][i, j] = s.target_pos, s.target_neg
        host["avoid"][i, j], host["stay"][i, j] = s.avoid, s.stay
        host["node"][i, j], host["hold"][i, j] = s.node, s.kind == "hold"
        if ns is not None:
            host["state"][i, j] = ns[s.node]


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


def expected_state(plans: PlanArrays, ptr: jax.Array) -> jax.Array:
    """``[N]`` the automaton state each episode's plan expects at step ``ptr``: that of
    the node the previous step reached, the start node's at ``ptr == 0`` (a cycle ends
    where the prefix did, so this also holds after looping); -1: not tracked."""
    rows = jnp.arange(ptr.shape[0])
    return jnp.where(ptr == 0, plans.start_state, plans.state[rows, jnp.maximum(ptr - 1, 0)])


def current(plans: PlanArrays, ptr: jax.Array) -> tuple[jax.Array, ...]:
    """``(pos, neg, avoid, stay)`` masks ``[N]`` of each episode's current step."""
    rows = jnp.arange(ptr.shape[0])
    return (plans.pos[rows, ptr], plans.neg[rows, ptr], plans.avoid[rows, ptr],
            plans.stay[rows, ptr])


def source_nodes(arrays: PlanArrays, ptr: np.ndarray, plan_starts: np.ndarray) -> np.ndarray:
    """The planner node each episode is at: the node reached by the step before ``ptr``.

    ``plan_starts[i]`` (where episode ``i``'s plan started: 0, or the node it was
    last replanned from) when no step of the plan is done; a plan whose cycle
    starts where the plan starts (empty prefix) returns to that node, so
    ``ptr == 0`` always means the plan's start.
    """
    node = np.asarray(arrays.node)
    rows = np.arange(len(ptr))
    return np.where(ptr == 0, plan_starts, node[rows, np.maximum(ptr - 1, 0)])
