"""Inputs of the goal-value function 𝒱(s, g_i, g_j) that make its relation learnable.

𝒱(s, g_i, g_j) is the return of going to g_j *from where the agent will be once it
has reached g_i*, seen from the state s. With two instances of every letter (two
zones of every colour) that place is the instance of g_i the agent reaches from s;
a plain MLP on ``concat(s, vec[g_i], vec[g_j])`` has to find that instance in s and
then relate it to the instances of g_j, a relational function that 131k samples
did not teach it (checkpoints before issue 8: correlation 0.28 with measured
returns on LetterWorld). The inputs here do that part by construction:

* ``"letters_centred"`` (LetterWorld, agent-centric view): the observation is
  rolled on the torus so that the instance of g_i nearest to the agent sits at the
  centre, where the agent would stand on arrival. 𝒱 is then an MLP on
  ``concat(centred_obs, vec[g_j])``, the critic's own input format (so it can start
  from the critic's weights). When both instances are equally near, 𝒱 averages
  over the two.
* ``"zones_geometry"`` (ZoneEnv): the zone centres are decoded from the pseudo-lidar
  (a zone at distance d and bearing β lights its bin with exp(−d) and its two
  neighbours with the fractional part of β), turned into the world frame with
  the magnetometer's heading (the primitives move along world axes), and 𝒱 is an
  MLP on geometric features of the two instances of g_i and of g_j: the vectors
  from the robot to each g_i zone, from the point where the robot enters it to
  each g_j zone (with Euclidean and L1 lengths), the robot's world velocity and
  heading.

``g_from = -1`` means "from where the agent stands" (no g_i leg): the letters view is
not rolled, the zones features place g_i at the robot. Everything is batched over
leading axes ``[...]`` and jittable.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

# ----------------------------------------------------------------------------- LetterWorld


def _letters_tables(grid: int) -> tuple[np.ndarray, np.ndarray]:
    """``(dist[C], roll[C, C])`` for a ``grid × grid`` torus, ``C = grid²`` cells.

    ``dist[k]`` is the torus Manhattan distance of cell k from the centre cell;
    ``roll[k]`` is the gather index that moves cell k to the centre:
    ``rolled[..., c] = obs[..., roll[k, c]]``.
    """
    c = grid // 2
    r, q = np.divmod(np.arange(grid * grid), grid)
    dr = np.minimum(np.abs(r - c), grid - np.abs(r - c))
    dq = np.minimum(np.abs(q - c), grid - np.abs(q - c))
    dist = (dr + dq).astype(np.int32)
    src_r = (r[None, :] + r[:, None] - c) % grid
    src_q = (q[None, :] + q[:, None] - c) % grid
    return dist, (src_r * grid + src_q).astype(np.int32)


def letters_centre_on(base_obs: jax.Array, g_from: jax.Array, num_letters: int,
                      grid: int = 7) -> tuple[jax.Array, jax.Array]:
    """The agent-centric view rolled onto the nearest instances of ``g_from``.

    Args:
        base_obs: ``[..., (L + 1)·C]`` LetterWorld agent-centric observations
            (channel-major: L letter channels, then the agent channel).
        g_from: int ``[...]`` letter indices, ``-1`` for "where the agent stands".
        num_letters: L.
        grid: side of the grid (C = grid²).

    Returns:
        ``(views [..., 2, (L + 1)·C], weight [..., 2])``: the view rolled onto the
        nearest and the second-nearest instance of ``g_from``, and their weights
        (1 for the nearest; 1 for the second only when it is as near, else 0). For
        ``g_from = -1`` both views are the unrolled observation, weights ``(1, 0)``.
    """
    cells = grid * grid
    if base_obs.size == 0:  # no queries (gathers over an empty batch do not lower)
        batch = base_obs.shape[:-1]
        return (jnp.zeros((*batch, 2, base_obs.shape[-1]), base_obs.dtype),
                jnp.zeros((*batch, 2), jnp.float32))
    dist, roll = (jnp.asarray(t) for t in _letters_tables(grid))
    chans = base_obs.reshape(*base_obs.shape[:-1], num_letters + 1, cells)
    g = jnp.clip(g_from, 0, num_letters - 1)
    here = jnp.take_along_axis(chans, g[..., None, None], axis=-2)[..., 0, :]   # [..., C]
    d = jnp.where(here > 0.5, dist, 10 * cells)
    order = jnp.argsort(d, axis=-1)[..., :2]                                     # [..., 2]
    d2 = jnp.take_along_axis(d, order, axis=-1)
    centre = jnp.full_like(order, cells // 2)
    k = jnp.where((g_from >= 0)[..., None], order, centre)
    idx = roll[k]                                                                # [..., 2, C]
    letters = jnp.take_along_axis(chans[..., None, :num_letters, :], idx[..., None, :], axis=-1)
    agent = jnp.broadcast_to(chans[..., None, num_letters:, :], (*idx.shape[:-1], 1, cells))
    views = jnp.concatenate([letters, agent], axis=-2).reshape(*idx.shape[:-1], -1)
    second = (g_from >= 0) & (d2[..., 1] == d2[..., 0])
    weight = jnp.stack([jnp.ones_like(second, jnp.float32), second.astype(jnp.float32)], -1)
    return views, weight


def letters_places(base_obs: jax.Array, num_letters: int,
                   grid: int = 7) -> tuple[jax.Array, jax.Array]:
    """Every cell as a place the agent may stand on: its view and where each letter is.

    Args:
        base_obs: ``[..., (L + 1)·C]`` LetterWorld agent-centric observations.
        num_letters: L.
        grid: side of the grid (C = grid²; the agent stands on the centre cell C // 2).

    Returns:
        ``(views [..., C, (L + 1)·C], arrive int32 [..., C, L], tie int32 [..., C, L])``:
        the view rolled so that cell k sits at the centre (as :func:`letters_centre_on`
        rolls onto an instance); the cell of the instance of each letter nearest to
        cell k on the torus (the lowest cell index among equally near ones; k itself
        for a letter without instance); and another instance as near (the next lowest
        index), else ``arrive``'s cell.
    """
    cells = grid * grid
    dist, roll = _letters_tables(grid)
    torus = np.empty((cells, cells), np.int32)                      # torus[k, c]: |k - c|
    torus[np.arange(cells)[:, None], roll] = dist[None, :]
    chans = base_obs.reshape(*base_obs.shape[:-1], num_letters + 1, cells)
    letters = jnp.moveaxis(chans[..., :num_letters, :][..., jnp.asarray(roll)], -3, -2)
    agent = jnp.broadcast_to(chans[..., None, num_letters:, :], (*letters.shape[:-2], 1, cells))
    views = jnp.concatenate([letters, agent], axis=-2).reshape(*letters.shape[:-2], -1)
    occupied = chans[..., :num_letters, :] > 0.5                                 # [..., L, C]
    far = jnp.where(occupied[..., None, :, :], jnp.asarray(torus)[:, None, :], 10 * cells)
    nearest = jnp.argmin(far, axis=-1).astype(jnp.int32)                        # [..., C, L]
    low = jnp.min(far, axis=-1, keepdims=True)
    rest = jnp.where(jnp.arange(cells) == nearest[..., None], 10 * cells, far)
    tie = jnp.where(jnp.min(rest, axis=-1) == low[..., 0],
                    jnp.argmin(rest, axis=-1).astype(jnp.int32), nearest)
    found = occupied.any(-1)[..., None, :]
    own = jnp.arange(cells, dtype=jnp.int32)[:, None]
    return views, jnp.where(found, nearest, own), jnp.where(found, tie, own)


# ----------------------------------------------------------------------------- ZoneEnv

ZONES_SENSORS = 12
"""Robot sensor entries before the lidar (accelerometer, gyro, magnetometer, velocimeter)."""
ZONE_RADIUS = 0.25
"""A colour's proposition holds within this distance of its zone centre."""
ZONES_FEATURES = 28
"""Size of :func:`zones_features`."""
_MISSING = 8.0  # distance given to an instance the lidar hides (farther than the arena)


def zones_decode(base_obs: jax.Array, num_colours: int = 4,
                 bins: int = 16) -> tuple[jax.Array, jax.Array]:
    """Zone centres relative to the robot, in the world frame, from the pseudo-lidar.

    Per colour, the brightest bin is the nearest zone (value exp(−d), bearing from
    its neighbours' alias fractions); the brightest bin outside its three bins is
    the other one. An instance hidden behind the first (within one bin) is missing.

    Args:
        base_obs: ``[..., 12 + num_colours·bins]`` ZoneEnv observations.
        num_colours: colours (2 zones each).
        bins: lidar bins per colour.

    Returns:
        ``(xy [..., num_colours, 2, 2], found [..., num_colours, 2])``: world-frame
        offsets (metres) of the nearest and the other zone of each colour, and
        whether each was seen (a missing one is put ``8`` m away along the first).
    """
    sin, cos = -2.0 * base_obs[..., 6], -2.0 * base_obs[..., 7]   # magnetometer (−sin θ, −cos θ)/2
    lidar = base_obs[..., ZONES_SENSORS:ZONES_SENSORS + num_colours * bins]
    lidar = lidar.reshape(*lidar.shape[:-1], num_colours, bins)
    ks = jnp.arange(bins)

    def one(v, known, first):
        """Brightest bin of ``v`` -> (bearing, distance, found, bin, value, fraction), each [...].

        ``known`` [..., bins]: bins whose value is this zone's own (not another's light);
        ``first``: the brightest zone, whose neighbours' contamination is guessed from
        which side has more light two bins away.
        """
        k = jnp.argmax(v, axis=-1)

        def at(x, offset):
            return jnp.take_along_axis(x, ((k + offset) % bins)[..., None], -1)[..., 0]

        val = at(v, 0)
        safe = jnp.maximum(val, 1e-12)
        f_hi = jnp.clip(at(lidar_c, 1) / safe, 0.0, 1.0)         # f·val, or more if another zone
        f_lo = jnp.clip(1.0 - at(lidar_c, -1) / safe, 0.0, 1.0)  # (1 − f)·val, or more
        right_ok = at(known, 1) & ((at(lidar_c, 2) <= at(lidar_c, -2)) | (not first))
        left_ok = at(known, -1)
        f = jnp.where(right_ok, f_hi, jnp.where(left_ok, f_lo, 0.5 * (f_hi + f_lo)))
        bearing = (k + f) * (2.0 * math.pi / bins)
        return bearing, -jnp.log(safe), val > 1e-9, k, val, f

    lidar_c = lidar
    b1, d1, ok1, k1, val1, f1 = one(lidar, jnp.ones(lidar.shape, bool), True)
    # the first zone's own light: val1 on k1, f·val1 on k1 + 1, (1 − f)·val1 on k1 − 1
    rel = (ks - k1[..., None]) % bins
    own = jnp.where(rel == 0, val1[..., None], 0.0)
    own = jnp.where(rel == 1, (f1 * val1)[..., None], own)
    own = jnp.where(rel == bins - 1, ((1.0 - f1) * val1)[..., None], own)
    other = lidar > own * 1.001 + 1e-7          # lit by the second zone
    b2, d2, ok2, _, _, _ = one(jnp.where(other, lidar, 0.0), other, False)
    d2 = jnp.where(ok2, d2, _MISSING)
    b2 = jnp.where(ok2, b2, b1)
    bearing = jnp.stack([b1, b2], -1)
    dist = jnp.stack([d1, d2], -1)
    ex, ey = dist * jnp.cos(bearing), dist * jnp.sin(bearing)    # robot frame
    c, s = cos[..., None, None], sin[..., None, None]
    xy = jnp.stack([c * ex - s * ey, s * ex + c * ey], -1)
    return xy, jnp.stack([ok1, ok2], -1)


def _norm(v: jax.Array) -> jax.Array:
    return jnp.sqrt(jnp.sum(v * v, -1) + 1e-12)


def _world_velocity(base_obs: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(velocity [..., 2], heading (cos, sin) [..., 2])`` of the robot in the world frame."""
    sin, cos = -2.0 * base_obs[..., 6], -2.0 * base_obs[..., 7]
    vx, vy = base_obs[..., 9], base_obs[..., 10]
    vel = jnp.stack([cos * vx - sin * vy, sin * vx + cos * vy], -1)
    return vel, jnp.stack([cos, sin], -1)


def _leg_features(p: jax.Array, p_ok: jax.Array, here: jax.Array, q: jax.Array,
                  q_ok: jax.Array, vel: jax.Array, heading: jax.Array) -> jax.Array:
    """:func:`zones_features` from decoded geometry: the two g_i zones ``p [..., 2, 2]``
    (``p_ok [..., 2]``; ``here [...]``: no g_i leg), the two g_j zones ``q [..., 2, 2]``
    (``q_ok``), offsets from the robot in the world frame; ``vel``, ``heading [..., 2]``."""
    here1 = here[..., None]
    p = jnp.where(here1[..., None], 0.0, p)
    p_len = _norm(p)
    entry = jnp.where(here1[..., None], 0.0, p - ZONE_RADIUS * p / p_len[..., None])
    w = q[..., None, :, :] - entry[..., :, None, :]                          # [..., 2, 2, 2]
    pair = jnp.concatenate([w, _norm(w)[..., None], jnp.abs(w).sum(-1, keepdims=True)], -1)
    return jnp.concatenate([
        p.reshape(*p.shape[:-2], 4), p_len, jnp.where(here1, 1.0, p_ok[..., 1:].astype(p.dtype)),
        pair.reshape(*pair.shape[:-3], 16), q_ok[..., 1:].astype(p.dtype), vel, heading,
    ], -1)


def zones_features(base_obs: jax.Array, g_from: jax.Array, g_to: jax.Array) -> jax.Array:
    """Geometric features of the legs "to g_from, then to g_to" (module docstring).

    Args:
        base_obs: ``[..., 76]`` ZoneEnv observations.
        g_from: int ``[...]`` colour index, ``-1`` for "where the robot stands".
        g_to: int ``[...]`` colour index.

    Returns:
        ``[..., ZONES_FEATURES]``: for the two g_i zones their offsets (2 + 2), lengths
        (2) and a seen flag; for each (g_i zone, g_j zone) pair the offset from the
        g_i zone's entry point to the g_j zone, its Euclidean and L1 lengths (4 × 4);
        the g_j second-zone flag; world velocity (2); heading (cos, sin).
    """
    xy, found = zones_decode(base_obs)
    gi = jnp.clip(g_from, 0, xy.shape[-3] - 1)
    p = jnp.take_along_axis(xy, gi[..., None, None, None], axis=-3)[..., 0, :, :]   # [..., 2, 2]
    p_ok = jnp.take_along_axis(found, gi[..., None, None], axis=-2)[..., 0, :]
    q = jnp.take_along_axis(xy, g_to[..., None, None, None], axis=-3)[..., 0, :, :]
    q_ok = jnp.take_along_axis(found, g_to[..., None, None], axis=-2)[..., 0, :]
    vel, heading = _world_velocity(base_obs)
    return _leg_features(p, p_ok, g_from < 0, q, q_ok, vel, heading)


def zones_places(base_obs: jax.Array, num_colours: int = 4,
                 tie_margin: float = ZONE_RADIUS) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Every zone as a place the robot may stand at: 𝒱's input from there, and where
    each colour is reached.

    Place ``2c + k`` is zone ``k`` of colour ``c`` as :func:`zones_decode` orders them
    (``k = 0`` the nearer to the robot); place ``2·num_colours`` is the robot itself.
    From a zone the robot is taken to stand at its centre at rest, heading as now: the
    input is that of 𝒱(s, −1, g) (what the robot sees where it stands) with the zones'
    offsets moved there, so the value of a leg is seen from the zone the previous leg
    ends in rather than from the robot's current position.

    Args:
        base_obs: ``[..., 76]`` ZoneEnv observations.
        num_colours: colours (2 zones each).
        tie_margin: the other zone of a colour is as near (``tie``) when the two
            centres' distances from the place differ by less than this (metres).

    Returns:
        ``(feats [..., M, C, ZONES_FEATURES], arrive int32 [..., M, C],
        tie int32 [..., M, C])`` with ``M = 2C + 1`` places and ``C = num_colours``:
        𝒱's input for reaching colour ``c`` from place ``m``; the place of the zone
        of ``c`` nearest to ``m`` (``m`` itself when ``m`` is a zone of ``c``); the
        other zone of ``c`` where it is about as near and both are seen, else
        ``arrive``'s place.
    """
    xy, found = zones_decode(base_obs, num_colours)                 # [..., C, 2, 2], [..., C, 2]
    batch = xy.shape[:-3]
    here = jnp.concatenate([xy.reshape(*batch, 2 * num_colours, 2),
                            jnp.zeros((*batch, 1, 2), xy.dtype)], -2)          # [..., M, 2]
    m = here.shape[-2]
    q = xy[..., None, :, :, :] - here[..., :, None, None, :]                  # [..., M, C, 2, 2]
    q_ok = jnp.broadcast_to(found[..., None, :, :], (*batch, m, num_colours, 2))
    _, heading = _world_velocity(base_obs)
    heading = jnp.broadcast_to(heading[..., None, None, :], (*batch, m, num_colours, 2))
    zeros = jnp.zeros((*batch, m, num_colours, 2, 2), xy.dtype)
    feats = _leg_features(zeros, jnp.ones_like(q_ok), jnp.ones(q_ok.shape[:-1], bool), q, q_ok,
                          jnp.zeros_like(heading), heading)
    dist = jnp.where(q_ok, _norm(q), 10.0 * _MISSING)                          # [..., M, C, 2]
    near = jnp.argmin(dist, -1).astype(jnp.int32)
    colour = jnp.arange(num_colours, dtype=jnp.int32)
    arrive = 2 * colour + near
    tie = jnp.where(q_ok.all(-1) & (jnp.abs(dist[..., 0] - dist[..., 1]) < tie_margin),
                    2 * colour + 1 - near, arrive)
    place = jnp.arange(m, dtype=jnp.int32)[:, None]
    own = (place // 2 == colour) & (place < 2 * num_colours)                   # [M, C]
    return feats, jnp.where(own, place, arrive), jnp.where(own, place, tie)


# ----------------------------------------------------------------------------- goal places


def place_features(base_obs: jax.Array, g_from: jax.Array, g_to: jax.Array,
                   places: jax.Array) -> jax.Array:
    """𝒱's input where every goal is a place (``"goal_places"``: an achieved-goal space).

    A goal's place is its goal vector (``GoalEnv(goal_space="achieved")``: the Ant's room
    centres); the agent's own place is the goal its state achieves, which such envs put
    first in the observation (``obs[..., :G]``; :func:`check_goal_places`). 𝒱 then reads
    where a leg starts and where it ends (the maze is the same in every episode), and a
    leg from ``g_i`` is valued as one from where the agent stands at ``g_i``'s place: every
    state the agent passes teaches the values from its place.

    Args:
        base_obs: ``[..., B]`` base observations.
        g_from: int ``[...]`` goal indices, ``-1`` for "from where the agent stands".
        g_to: int ``[...]`` goal indices.
        places: ``[P, G]`` the goals' places.

    Returns:
        ``float32[..., 3 G]``: the leg's start, its end, and end − start.
    """
    g = places.shape[-1]
    lead = jnp.broadcast_shapes(base_obs.shape[:-1], g_from.shape, g_to.shape)
    start = jnp.where((g_from < 0)[..., None], base_obs[..., :g], places[jnp.clip(g_from, 0)])
    start = jnp.broadcast_to(start, (*lead, g))
    end = jnp.broadcast_to(places[g_to], (*lead, g))
    return jnp.concatenate([start, end, end - start], -1).astype(jnp.float32)


def place_feature_size(goal_size: int) -> int:
    """Width of :func:`place_features`."""
    return 3 * goal_size


def check_goal_places(env) -> None:
    """``"goal_places"`` needs goals that are places and the agent's place first in its
    observation: a ``GoalEnv(goal_space="achieved")`` whose ``achieved_goal(obs)`` is
    ``obs[..., :G]``.

    Raises:
        ValueError: otherwise (one line that says what to set).
    """
    if getattr(env, "goal_space", None) != "achieved":
        raise ValueError("goal_value.input = 'goal_places' needs goals that are places: "
                         "env.goal_space=achieved (an env with an achieved-goal space)")
    base = jnp.zeros(env.base_observation_size, jnp.float32)
    base = base.at[:env.goal_size].set(jnp.arange(1.0, env.goal_size + 1.0))
    if not bool(jnp.all(env.achieved_goal(base) == base[:env.goal_size])):
        raise ValueError("goal_value.input = 'goal_places': this env's achieved goal is not "
                         "the first entries of its observation")
