"""Values for any goal, and the goal-value function 𝒱 of Eq. 5.

Observations of a goal-conditioned env are ``concat(base_obs, goal_vector)``
(``GoalEnv``'s layout); evaluating a network for another goal replaces the
suffix. Everything here is batched over leading axes ``[...]``.

𝒱(s_j, g_from, g_to) estimates the return of going to ``g_to`` from where the
agent will be once it has reached ``g_from``, in the layout seen at ``s_j``; the
planner queries it at the state it plans from (Eq. 6 weighs an edge by
``-log 𝒱``). Its input is chosen by a :class:`GoalValueSpec`:

* ``"concat"`` (the paper's): an MLP on ``concat(base_obs_j, vec[g_from],
  vec[g_to])`` with a sigmoid output;
* ``"letters_centred"``, ``"zones_geometry"``: an MLP on the inputs of
  :mod:`gcrl_ltl.goal_values.goal_value_inputs`, which locate the instance of ``g_from`` the
  agent reaches; these also answer ``g_from = -1`` ("from where the agent stands");
* ``"goal_places"`` (goals that are places of an achieved-goal space, the Ant's rooms):
  an MLP on the places where a leg starts and ends; also for ``g_from = -1``.

Where 𝒱's input locates the agent (``"letters_centred"``, ``"zones_geometry"``),
:func:`goal_value_places` also gives the value of every goal from every *place* (a
cell; a zone or the robot) and where the agent is
once it has reached it, so that the planner weighs each leg of a plan from where the
previous one ended (:mod:`planner.planning.places`); :func:`planner_values` turns an
episode's tables into the planner's values.

Its data and regression live in :mod:`gcrl_ltl.goal_values.goal_value_train`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from gcrl_ltl.goal_values.goal_value_inputs import (
    ZONES_FEATURES,
    letters_centre_on,
    letters_places,
    place_feature_size,
    place_features,
    zones_features,
    zones_places,
)
from gcrl_ltl.rl import nn
from planner.planning.graph import Values
from planner.planning.places import Places


def base_observation(obs: jax.Array, base_size: int) -> jax.Array:
    """The environment part of a goal-conditioned observation: ``[..., O] -> [..., base]``."""
    return obs[..., :base_size]


def apply_all_goals(
    params: nn.Params, base_obs: jax.Array, goal_vectors: jax.Array, activation: str = "relu"
) -> jax.Array:
    """An MLP on ``concat(base_obs, goal_vectors[g])`` for every goal ``g``.

    The first layer is split into its observation and goal blocks, so the observation
    part is computed once and shared by all goals.

    Args:
        params: MLP whose input is ``concat(base_obs, goal_vector)``.
        base_obs: ``[..., B]``.
        goal_vectors: ``[P, G]``.
        activation: hidden activation.

    Returns:
        ``[..., P, out]``.
    """
    w, b = params[0]["w"], params[0]["b"]
    nb = base_obs.shape[-1]
    pre = (base_obs @ w[:nb] + b)[..., None, :] + goal_vectors @ w[nb:]
    return nn.apply_hidden(params, pre, activation)


def value_all_goals(
    value_params: nn.Params, base_obs: jax.Array, goal_vectors: jax.Array,
    activation: str = "relu",
) -> jax.Array:
    """Critic ``V(s, g)`` for every goal.

    Args:
        value_params: the critic's MLP (``params["value"]``).
        base_obs: ``[..., B]``.
        goal_vectors: ``[P, G]``.
        activation: the networks' hidden activation.

    Returns:
        ``[..., P]``.
    """
    return apply_all_goals(value_params, base_obs, goal_vectors, activation)[..., 0]


def q_all_goals(
    q_params: nn.Params, base_obs: jax.Array, goal_vectors: jax.Array,
    activation: str = "relu",
) -> jax.Array:
    """Q head ``Q(s, g, .)`` for every goal: ``base_obs[..., B]`` -> ``[..., P, A]``."""
    return apply_all_goals(q_params, base_obs, goal_vectors, activation)


def policy_log_probs_all_goals(
    policy_params: nn.Params, base_obs: jax.Array, goal_vectors: jax.Array,
    activation: str = "relu",
) -> jax.Array:
    """Categorical policy ``log π(. | s, g)`` for every goal: ``[..., B]`` -> ``[..., P, A]``."""
    return jax.nn.log_softmax(apply_all_goals(policy_params, base_obs, goal_vectors, activation))


def action_scores_all_goals(params: dict, base_obs: jax.Array, goal_vectors: jax.Array,
                            activation: str = "relu", scores: str = "q") -> jax.Array:
    """``[..., P, A]`` how good each action is for each goal: the Q head (``scores="q"``)
    or ``log π(a | s, g)`` (``"policy"``), as the env's ``AgentSettings.action_scores``
    says; ``params`` holds the agent's ``"q"`` and ``"policy"`` networks."""
    if scores == "policy":
        return policy_log_probs_all_goals(params["policy"], base_obs, goal_vectors, activation)
    return q_all_goals(params["q"], base_obs, goal_vectors, activation)


# ----------------------------------------------------------------------------- 𝒱

INPUTS = ("concat", "letters_centred", "zones_geometry", "goal_places")
"""The kinds of 𝒱 input (module docstring)."""


@dataclass(frozen=True)
class GoalValueSpec:
    """What 𝒱's MLP reads and how its output is read (stored in checkpoint metadata).

    Attributes:
        input: one of :data:`INPUTS`.
        head: ``"sigmoid"`` (output in (0, 1)) or ``"linear"`` (a value like the
            critic's, clipped to [0, 1] where used; lets 𝒱 start from the critic).
        first_step: where the planner's values "from where the agent stands" (row 0
            of :func:`goal_value_table`) come from: ``"critic"`` ``V(s, g)``, or
            ``"goal_value"`` 𝒱(s, -1, g) (not for ``"concat"``).
        places: plan with legs from where the previous one ended where 𝒱's input
            locates places (:func:`has_places`); False: pairwise values only.
    """

    input: str = "concat"
    head: str = "sigmoid"
    first_step: str = "critic"
    places: bool = True

    def __post_init__(self):
        if self.input not in INPUTS:
            raise ValueError(f"unknown 𝒱 input {self.input!r}; known: {', '.join(INPUTS)}")
        if self.head not in ("sigmoid", "linear"):
            raise ValueError(f"unknown 𝒱 head {self.head!r}; known: sigmoid, linear")
        if self.first_step not in ("critic", "goal_value") or (
                self.first_step == "goal_value" and self.input == "concat"):
            raise ValueError(f"first_step {self.first_step!r} is not available for input "
                             f"{self.input!r} (critic, or goal_value for the other inputs)")

    def to_dict(self) -> dict[str, str]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> GoalValueSpec:
        """From checkpoint metadata; None (checkpoints before issue 8) is the paper's."""
        return cls(**dict(d)) if d else cls()


CONCAT = GoalValueSpec()


def goal_value_input_size(spec: GoalValueSpec, base_size: int, goal_size: int) -> int:
    """Input width of 𝒱's MLP."""
    return {"concat": base_size + 2 * goal_size, "letters_centred": base_size + goal_size,
            "zones_geometry": ZONES_FEATURES,
            "goal_places": place_feature_size(goal_size)}[spec.input]


def goal_value_network(
    base_size: int, goal_size: int, hidden: Sequence[int], activation: str = "relu",
    spec: GoalValueSpec = CONCAT,
) -> nn.Network:
    """𝒱's MLP ``features -> [1]`` (apply gives the logit, or the value for a linear head)."""
    return nn.mlp(goal_value_input_size(spec, base_size, goal_size), hidden, 1, activation,
                  final_scale=1.0)


def _head(spec: GoalValueSpec, out: jax.Array) -> jax.Array:
    return jax.nn.sigmoid(out) if spec.head == "sigmoid" else out


def goal_value_logit(
    gv_params: nn.Params, base_obs: jax.Array, g_from: jax.Array, g_to: jax.Array,
    activation: str = "relu",
) -> jax.Array:
    """Pre-sigmoid 𝒱 (``"concat"``): ``base_obs[..., B]``, vectors ``[..., G]`` -> ``[...]``."""
    x = jnp.concatenate([base_obs, g_from.astype(base_obs.dtype), g_to.astype(base_obs.dtype)], -1)
    return nn.apply(gv_params, x, activation)[..., 0]


def goal_value(
    gv_params: nn.Params, base_obs: jax.Array, g_from: jax.Array, g_to: jax.Array,
    activation: str = "relu",
) -> jax.Array:
    """𝒱(s, g_from, g_to) in ``(0, 1)`` for the ``"concat"`` input.

    Args:
        gv_params: the 𝒱 MLP (``params["goal_value"]``).
        base_obs: ``[..., B]``.
        g_from: goal vectors ``[..., G]`` (``goal_vectors[i]``).
        g_to: goal vectors ``[..., G]``.
        activation: hidden activation.

    Returns:
        ``[...]``.
    """
    return jax.nn.sigmoid(goal_value_logit(gv_params, base_obs, g_from, g_to, activation))


def goal_value_to_all(
    gv_params: nn.Params, base_obs: jax.Array, g_from: jax.Array, goal_vectors: jax.Array,
    activation: str = "relu",
) -> jax.Array:
    """𝒱(s, g_from, g) for every destination goal ``g`` (``"concat"``; first layer split).

    Args:
        gv_params: the 𝒱 MLP.
        base_obs: ``[..., B]``.
        g_from: goal vectors ``[..., G]`` (broadcast against ``base_obs``).
        goal_vectors: ``[P, G]``, the destinations.
        activation: hidden activation.

    Returns:
        ``[..., P]`` in ``(0, 1)``.
    """
    w, b = gv_params[0]["w"], gv_params[0]["b"]
    nb, ng = base_obs.shape[-1], g_from.shape[-1]
    pre = base_obs @ w[:nb] + g_from @ w[nb:nb + ng] + b
    pre = pre[..., None, :] + goal_vectors @ w[nb + ng:]
    return jax.nn.sigmoid(nn.apply_hidden(gv_params, pre, activation)[..., 0])


def goal_value_to_goals(
    gv_params: nn.Params, base_obs: jax.Array, g_from: jax.Array, goal_vectors: jax.Array,
    activation: str = "relu", spec: GoalValueSpec = CONCAT,
) -> jax.Array:
    """𝒱(s, g_from, g) for every destination ``g``, any input kind.

    Args:
        gv_params: the 𝒱 MLP.
        base_obs: ``[..., B]``.
        g_from: int ``[...]`` goal indices (``-1``: from where the agent stands; not
            for ``"concat"``).
        goal_vectors: ``[P, G]``.
        activation: hidden activation.
        spec: 𝒱's input and head.

    Returns:
        ``[..., P]`` (in (0, 1) for a sigmoid head; unclipped for a linear one).
    """
    g_from = jnp.asarray(g_from, jnp.int32)
    if spec.input == "concat":
        vec = goal_vectors[jnp.clip(g_from, 0)]
        return goal_value_to_all(gv_params, base_obs, vec, goal_vectors, activation)
    if spec.input == "letters_centred":
        views, weight = letters_centre_on(base_obs, g_from, goal_vectors.shape[0])  # [..., 2, B]
        w, b = gv_params[0]["w"], gv_params[0]["b"]
        nb = views.shape[-1]
        pre = (views @ w[:nb] + b)[..., None, :] + goal_vectors @ w[nb:]          # [..., 2, P, H]
        out = _head(spec, nn.apply_hidden(gv_params, pre, activation)[..., 0])    # [..., 2, P]
        return jnp.sum(out * weight[..., None], -2) / jnp.sum(weight, -1)[..., None]
    p = goal_vectors.shape[0]
    shape = (*jnp.broadcast_shapes(base_obs.shape[:-1], g_from.shape), p)
    if spec.input == "goal_places":
        feats = place_features(base_obs[..., None, :], g_from[..., None],
                               jnp.broadcast_to(jnp.arange(p), shape), goal_vectors)
        return _head(spec, nn.apply(gv_params, feats, activation)[..., 0])
    feats = zones_features(jnp.broadcast_to(base_obs[..., None, :], (*shape, base_obs.shape[-1])),
                           jnp.broadcast_to(g_from[..., None], shape),
                           jnp.broadcast_to(jnp.arange(p), shape))
    return _head(spec, nn.apply(gv_params, feats, activation)[..., 0])


def goal_value_query(
    gv_params: nn.Params, base_obs: jax.Array, g_from: jax.Array, g_to: jax.Array,
    goal_vectors: jax.Array, activation: str = "relu", spec: GoalValueSpec = CONCAT,
) -> jax.Array:
    """𝒱(s, g_from, g_to) for one destination per sample.

    Args:
        gv_params: the 𝒱 MLP.
        base_obs: ``[..., B]``.
        g_from: int ``[...]`` (``-1``: from where the agent stands; not for ``"concat"``).
        g_to: int ``[...]``.
        goal_vectors: ``[P, G]``.
        activation: hidden activation.
        spec: 𝒱's input and head.

    Returns:
        ``[...]``.
    """
    g_from, g_to = jnp.asarray(g_from, jnp.int32), jnp.asarray(g_to, jnp.int32)
    if spec.input == "concat":
        return goal_value(gv_params, base_obs, goal_vectors[jnp.clip(g_from, 0)],
                          goal_vectors[g_to], activation)
    if spec.input == "letters_centred":
        views, weight = letters_centre_on(base_obs, g_from, goal_vectors.shape[0])  # [..., 2, B]
        to = jnp.broadcast_to(goal_vectors[g_to][..., None, :], (*views.shape[:-1],
                                                                 goal_vectors.shape[-1]))
        out = _head(spec, nn.apply(gv_params, jnp.concatenate([views, to], -1), activation)[..., 0])
        return jnp.sum(out * weight, -1) / jnp.sum(weight, -1)
    feats = (place_features(base_obs, g_from, g_to, goal_vectors)
             if spec.input == "goal_places" else zones_features(base_obs, g_from, g_to))
    return _head(spec, nn.apply(gv_params, feats, activation)[..., 0])


def goal_value_pairs(
    gv_params: nn.Params, base_obs: jax.Array, goal_vectors: jax.Array,
    activation: str = "relu", spec: GoalValueSpec = CONCAT,
) -> jax.Array:
    """𝒱(s, g_i, g_j) for every ordered pair: ``base_obs[..., B]`` -> ``[..., P, P]``."""
    p = goal_vectors.shape[0]
    if spec.input == "concat":
        return goal_value_to_all(gv_params, base_obs[..., None, :], goal_vectors, goal_vectors,
                                 activation)
    g = jnp.broadcast_to(jnp.arange(p, dtype=jnp.int32), (*base_obs.shape[:-1], p))
    return goal_value_to_goals(gv_params, base_obs[..., None, :], g, goal_vectors, activation,
                               spec)


def goal_value_table(
    value_params: nn.Params, gv_params: nn.Params, base_obs: jax.Array, goal_vectors: jax.Array,
    activation: str = "relu", floor: float = 1e-6, spec: GoalValueSpec = CONCAT,
) -> jax.Array:
    """The planner's table of transition values at state ``s``.

    Row 0 is "from where the agent stands": ``V(s, g_to)`` (the critic), or
    𝒱(s, -1, g_to) when ``spec.first_step == "goal_value"``; row ``1 + i`` is
    𝒱(s, g_i, g_to). Values are clipped to ``[floor, 1]``; the diagonal
    ``g_from = g_to`` is 1 (already there).

    Args:
        value_params: the critic's MLP.
        gv_params: the 𝒱 MLP.
        base_obs: ``[..., B]`` (batched over episodes).
        goal_vectors: ``[P, G]``.
        activation: hidden activation of both networks.
        floor: lower clip of the values, so ``-log`` stays finite.
        spec: 𝒱's input and head.

    Returns:
        ``[..., P + 1, P]`` with values in ``[floor, 1]``.
    """
    p = goal_vectors.shape[0]
    if spec.first_step == "goal_value":
        here = jnp.full(base_obs.shape[:-1], -1, jnp.int32)
        v = goal_value_to_goals(gv_params, base_obs, here, goal_vectors, activation, spec)
    else:
        v = value_all_goals(value_params, base_obs, goal_vectors, activation)
    v = jnp.clip(v, floor, 1.0)
    pairs = goal_value_pairs(gv_params, base_obs, goal_vectors, activation, spec)
    pairs = jnp.where(jnp.eye(p, dtype=bool), 1.0, jnp.clip(pairs, floor, 1.0))
    return jnp.concatenate([v[..., None, :], pairs], axis=-2)


def has_places(spec: GoalValueSpec) -> bool:
    """Whether 𝒱 of this kind gives values per place (:func:`goal_value_places`)."""
    return spec.places and spec.input in ("letters_centred", "zones_geometry")


def start_place(spec: GoalValueSpec, num_places: int) -> int:
    """The place the agent plans from in :func:`goal_value_places`' tables: the centre
    cell of the agent-centric LetterWorld view, the last place (the robot) on ZoneEnv."""
    return num_places // 2 if spec.input == "letters_centred" else num_places - 1


def goal_value_places(
    gv_params: nn.Params, base_obs: jax.Array, goal_vectors: jax.Array, first: jax.Array,
    activation: str = "relu", floor: float = 1e-6, spec: GoalValueSpec = CONCAT,
    chunk: int = 16,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Values and arrivals per place, for a place-aware plan (:mod:`planner.planning.places`).

    A place is where 𝒱's input can put the agent (:func:`has_places`):

    * ``"letters_centred"``: a cell of the grid; the value of reaching ``g`` from
      cell ``k`` is 𝒱 on the view rolled onto ``k`` (the input 𝒱(s, g_i, g) reads
      when ``k`` is g_i's instance; :func:`~gcrl_ltl.goal_values.goal_value_inputs.letters_places`);
    * ``"zones_geometry"``: a zone, or the robot; the value of reaching ``g`` from a
      zone is 𝒱(s, −1, g) with the robot moved to it, at rest
      (:func:`~gcrl_ltl.goal_values.goal_value_inputs.zones_places`).

    The value is 1 for ``g``'s own places, and the agent's own place
    (:func:`start_place`) takes the first step's values ``first`` (row 0 of
    :func:`goal_value_table`).

    Args:
        gv_params: the 𝒱 MLP.
        base_obs: ``[N, B]``.
        goal_vectors: ``[P, G]``.
        first: ``[N, P]`` the values from where the agent stands.
        activation: hidden activation.
        floor: lower clip of the values.
        spec: 𝒱's input and head.
        chunk: episodes evaluated at once (memory: ``chunk × M × P`` hidden rows).

    Returns:
        ``(value [N, M, P] in [floor, 1], arrive int32 [N, M, P], tie int32 [N, M, P])``
        over ``M`` places.
    """
    p = goal_vectors.shape[0]

    def letters(obs):
        views, arrive, tie = letters_places(obs, p)                       # [C, B], [C, P] x 2
        w, b = gv_params[0]["w"], gv_params[0]["b"]
        nb = views.shape[-1]
        pre = (views @ w[:nb] + b)[:, None, :] + goal_vectors @ w[nb:]            # [C, P, H]
        return nn.apply_hidden(gv_params, pre, activation)[..., 0], arrive, tie

    def zones(obs):
        feats, arrive, tie = zones_places(obs, p)                         # [M, P, F], [M, P] x 2
        return nn.apply(gv_params, feats, activation)[..., 0], arrive, tie

    def one(obs):
        out, arrive, tie = (letters if spec.input == "letters_centred" else zones)(obs)
        here = arrive == jnp.arange(arrive.shape[0])[:, None]
        return jnp.where(here, 1.0, jnp.clip(_head(spec, out), floor, 1.0)), arrive, tie

    value, arrive, tie = jax.lax.map(one, base_obs, batch_size=chunk)
    start = start_place(spec, value.shape[-2])
    return value.at[:, start].set(jnp.clip(first, floor, 1.0)), arrive, tie


def planner_values(table: np.ndarray, value: np.ndarray | None = None,
                   arrive: np.ndarray | None = None,
                   tie: np.ndarray | None = None, detour: float = 0.0,
                   start: int | None = None) -> Values | Places:
    """One episode's values for the planner.

    Args:
        table: ``[P + 1, P]`` its row of :func:`goal_value_table`.
        value, arrive, tie: ``[M, P]`` its rows of :func:`goal_value_places`, or None.
        detour: the cost of going around a letter to avoid on the way
            (:attr:`planner.planning.places.Places.detour`).
        start: the agent's place (:func:`start_place`); None: the middle one.

    Returns:
        ``values(g_from, g_to)`` over ``table``, or :class:`~planner.planning.places.Places`
        over the places with those pairwise values.
    """
    def pairs(g_from, g_to):
        return table[np.asarray(g_from) + 1, np.asarray(g_to)]

    if value is None:
        return pairs
    return Places(np.asarray(value, np.float64), np.asarray(arrive, np.int64),
                  value.shape[0] // 2 if start is None else start, pairs,
                  None if tie is None else np.asarray(tie, np.int64), detour)


def init_goal_value(rng: jax.Array, base_size: int, goal_size: int,
                    hidden: Sequence[int], spec: GoalValueSpec = CONCAT) -> Any:
    """Fresh 𝒱 parameters."""
    return goal_value_network(base_size, goal_size, hidden, spec=spec).init(rng)
