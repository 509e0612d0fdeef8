"""The goal graph of Alg. 2 (App. B.2): shortest paths between reached goals by 𝒱.

Nodes are ``0`` = "where the episode starts" and ``1 + i`` = goal proposition
``i``; a goal is a node once training has reached it (a bool mask ``nodes[P]``
that grows). At an episode's initial state ``s_0`` the edge ``u -> v`` costs
``-log`` of the planner's table (:func:`gcrl_ltl.goal_values.values.goal_value_table`): row
0 is the critic ``V(s_0, g_v)``, row ``1 + i`` is 𝒱(s_0, g_i, g_v). No edge
enters the start node. Floyd–Warshall gives every shortest path once per
episode (𝒱 is queried at ``s_0`` only, as the paper says); along the episode
only the last reached node changes.

Everything is batched over leading axes ``[...]`` (one plan per episode).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


def floyd_warshall(cost: jax.Array) -> tuple[jax.Array, jax.Array]:
    """All-pairs shortest paths with first hops.

    Args:
        cost: ``[..., N, N]`` non-negative edge costs, ``inf`` for no edge (the diagonal
            is ignored: staying costs 0).

    Returns:
        ``(dist [..., N, N], hop int32 [..., N, N])``: ``hop[i, j]`` is the node after ``i``
        on a shortest path ``i -> j`` (``j`` for a direct edge, ``i`` when ``i == j``,
        -1 when ``j`` is unreachable).
    """
    n = cost.shape[-1]
    eye = jnp.eye(n, dtype=bool)
    dist = jnp.where(eye, 0.0, cost)
    ids = jnp.arange(n, dtype=jnp.int32)
    hop = jnp.where(jnp.isfinite(dist), ids[None, :], -1)
    hop = jnp.where(eye, ids[:, None], hop)

    def relax(k, carry):
        dist, hop = carry
        via = dist[..., :, k, None] + dist[..., k, None, :]
        better = via < dist
        return jnp.where(better, via, dist), jnp.where(better, hop[..., :, k, None], hop)

    return jax.lax.fori_loop(0, n, relax, (dist, hop))


def graph_costs(table: jax.Array, nodes: jax.Array) -> jax.Array:
    """Edge costs of the goal graph.

    Args:
        table: ``[..., P + 1, P]`` values in ``(0, 1]`` (``goal_value_table``).
        nodes: bool ``[P]``, the goals in the graph.

    Returns:
        ``[..., P + 1, P + 1]``: ``-log table`` between graph nodes, ``inf`` into the start
        node and to or from goals outside the graph.
    """
    w = -jnp.log(table)
    w = jnp.concatenate([jnp.full((*w.shape[:-1], 1), jnp.inf, w.dtype), w], axis=-1)
    alive = jnp.concatenate([jnp.ones((1,), bool), nodes])
    return jnp.where(alive[:, None] & alive[None, :], w, jnp.inf)


class GraphPlan(NamedTuple):
    """How one episode travels the graph towards the node ``g'`` closest to its goal.

    Attributes:
        target: int32 ``[...]``, the node ``g'`` (0: the start itself is closest).
        hop: int32 ``[..., P + 1]``, first node after each node on its shortest path to
            ``target`` (-1: unreachable).
        dist: ``[..., P + 1]``, shortest-path cost from each node to ``target``.
    """

    target: jax.Array
    hop: jax.Array
    dist: jax.Array


def plan_episode(table: jax.Array, nodes: jax.Array, goal: jax.Array) -> GraphPlan:
    """Pick ``g'`` and its shortest paths for each episode (Alg. 2, step 2).

    ``g'`` is the start or graph node with the cheapest direct edge to ``goal``,
    ``-log`` 𝒱(s_0, g', g) (``goal`` itself when it is in the graph: cost 0).

    Args:
        table: ``[..., P + 1, P]`` at the episodes' initial states.
        nodes: bool ``[P]``.
        goal: int ``[...]``, each episode's sampled goal.
    """
    dist, hop = floyd_warshall(graph_costs(table, nodes))
    alive = jnp.concatenate([jnp.ones((1,), bool), nodes])
    to_goal = -jnp.log(jnp.take_along_axis(table, goal[..., None, None], axis=-1)[..., 0])
    target = jnp.argmin(jnp.where(alive, to_goal, jnp.inf), axis=-1).astype(jnp.int32)
    column = target[..., None, None]
    return GraphPlan(target, jnp.take_along_axis(hop, column, -1)[..., 0],
                     jnp.take_along_axis(dist, column, -1)[..., 0])


def graph_step(plan: GraphPlan, last: jax.Array, labels: jax.Array,
               nodes: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Update the last reached node and pick the goal to chase next (one episode).

    Args:
        plan: the episode's :class:`GraphPlan` (unbatched).
        last: int32 ``[]``, last reached node.
        labels: bool ``[P]``, ``L(s_t)``.
        nodes: bool ``[P]``.

    Returns:
        ``(last, at_target, hop_goal)``: the new last node (the labelled graph node nearest
        ``g'`` if any holds), whether it is ``g'``, and the goal index of the next hop on
        the shortest path from it (``g'`` itself if no path is known).
    """
    candidates = labels & nodes
    nearest = 1 + jnp.argmin(jnp.where(candidates, plan.dist[1:], jnp.inf)).astype(jnp.int32)
    last = jnp.where(candidates.any(), nearest, last)
    nxt = plan.hop[last]
    hop_goal = jnp.where(nxt >= 1, nxt, plan.target) - 1
    return last, last == plan.target, jnp.maximum(hop_goal, 0)
