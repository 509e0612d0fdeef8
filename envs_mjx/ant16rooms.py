"""Ant-16rooms: the MuJoCo Ant in a maze of 4 × 4 rooms, on MuJoCo-MJX.

The environment of the paper's App. F and G.1 (numbers in `reference/SPEC.md`,
"Ant-16rooms"): 4 × 4 rooms of 8 × 8 interior separated by walls 1 thick
(wall centre lines at −4, 5, 14, 23, 32 on each axis), a door 4 wide in every
wall between two neighbouring rooms, and two physical 2 × 2 obstacles at the
centres of rooms (1, 0) and (2, 3). Room (r, c) is row r (y) and column c (x);
its centre is (9c, 9r) and room (0, 0) is the bottom-left one; the ant starts
at its centre. The robot is Brax's `ant.xml`, whose physics is copied below
(`_ANT`; `tests/test_ant16rooms.py` compares the two models).

Geometry choices: SPEC's wall lines put room c's interior at [9c − 3.5, 9c + 4.5],
so the room centres (9c, 9r) that the labels use sit 0.5 off the interiors'
middles; the doors are centred on the room centres' lines (9k ± 2), so that a
straight line joins the centres of two neighbouring rooms through their door.
The obstacles cover the whole 1.0 disc of their room's label, so `room_1_0` and
`room_2_3` can never hold (the torso, radius 0.25, stays 1.25 from the centre).

The maze is static world geometry, the same for every episode; `maze=False`
gives the open floor that the primitives are trained on.

MJX settings (chosen by measurement)
------------------------------------
Bare physics (jitted `lax.scan` of `jax.vmap`ped 5 × `mjx.step`) of the model
variants, ants at random free points of the maze under fixed random actions,
2-core CPU shared with other jobs (load 3 at batch 256, 8 at batch 1024: compare
within a column), best of 2 interleaved rounds (`python scripts/bench_envs.py
--env ant16rooms --batch 256 --steps 5 --repeats 2 --variants`, and `--batch 1024
--steps 10`):

| model variant | batch 256 | batch 1024 |
|---|---|---|
| open floor (`maze=False`) | 8.7k | 5.8k |
| maze, torso collides, 4 nearest pairs, Newton 1 iteration (chosen) | 6.4k | 2.9k |
| same, frictionless walls (condim 1) | 6.6k | 2.6k |
| torso collides, all 68 torso–box pairs (no broad phase) | 2.0k | 0.58k |
| torso and feet collide, 8 nearest pairs | 4.5k | 1.7k |
| torso and feet collide, all 340 pairs | 0.43k | 0.06k |
| every ant geom collides, 8 nearest pairs per geom type | 2.1k | 0.77k |
| torso, Newton 4 iterations | 3.3k | 1.4k |
| torso, CG 4 iterations | 4.1k | 2.3k |
| torso, 10 substeps of 0.005 s | – | 1.2k |

Throughput of the chosen model (`python scripts/bench_envs.py --env ant16rooms
--batch 1024 --steps 10 --repeats 3`, env steps/s; `env` = `Ant16Rooms.step` +
`labels`, `env+reset` = the same under `gcrl_ltl.rl.wrappers.EpisodeWrapper`, which
computes a reset every step): bare physics 6.6k, env 6.7k (1.02×), env+reset
6.8k (1.03×): the env adds nothing measurable to the physics.

* **Contacts.** The feet touch the floor (Brax's ant: only the 4 foot spheres,
  `contype` 1, meet the floor's `conaffinity` 1). The maze's boxes have
  `conaffinity` 2 and, by default, only the torso sphere (radius 0.25) has
  `contype` 2: walls and obstacles stop the torso, physically (soft contacts,
  friction 1), and the legs pass through them. A leg reaches ~0.9 from the torso
  centre, so a leg can enter a wall (1 thick) by up to ~0.65 while the torso is
  pressed against it, but never cross it; a torso can only pass through a door.
  Letting the feet or every geom collide too (`colliders`) costs 0.6–0.7× /
  0.3× of the chosen model.
* **Broad phase.** MJX computes every candidate pair each physics step; its
  `max_geom_pairs` custom numeric keeps, per collision function, only the pairs
  whose bounding spheres are nearest (here 4 of 68 torso–box pairs): 3–5× faster
  than all pairs. It is exact while at most 4 boxes' bounding spheres reach the
  torso's, so the walls are cut into pieces at most 5 long (the outer walls too);
  at most 3 reach it anywhere in the maze (`tests/test_ant16rooms.py` checks the
  compiled model on a 0.1 grid).
* **Solver: Newton, 1 iteration, 4 line-search steps** (Brax's MJX ant); 4
  iterations cost 2×. Pushed against a wall with a force of the ant's weight,
  the torso penetrates it by < 0.03 on impact and < 0.001 at rest (tested).
* **Time: 5 substeps of 0.01 s** (Brax's and Gym's ant, env step 0.05 s); 10
  substeps of 0.005 s cost 2.4×.
* **eulerdamp disabled** (`NOTES.md`: `jax.vmap(mjx.step)` of the Ant deadlocks
  on XLA:CPU at batch ≥ 512 with it on).
* **Reset** writes `qpos`/`qvel` into a template `mjx.Data`, without any
  `mjx.step`/`mjx.forward`; derived fields are filled by the first step.
* **Contact forces** for the primitives' reward (Eq. 8) are not computed by
  `mjx.step`; `contact_forces=True` fills `cfrc_ext` once per env step.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

from envs_mjx.spec import AgentSettings, EnvSpec, SkillSpec, TaskFamily, frozen

ROOMS = 4
"""Rooms per row and per column."""
ROOM_PITCH = 9.0
"""Distance between the centres of neighbouring rooms (interior 8 + wall 1)."""
WALL_LINES = (-4.0, 5.0, 14.0, 23.0, 32.0)
"""Centre lines of the walls, the same on both axes (SPEC)."""
WALL_THICKNESS = 1.0
"""Thickness of every wall."""
DOOR_WIDTH = 4.0
"""Width of the doors, centred on the lines x = 9c (or y = 9r) of the room centres."""
WALL_HEIGHT = 1.0
"""Height of walls and obstacles (a healthy torso is below z = 1.0)."""
OBSTACLE_ROOMS = ((1, 0), (2, 3))
"""Rooms (row, column) with a square obstacle at their centre."""
OBSTACLE_HALF = 1.0
"""Half side of the square obstacles (2 × 2)."""
START_ROOM = (0, 0)
"""Room (row, column) at whose centre the ant starts."""
LABEL_RADIUS = 1.0
"""`room_R_C` holds when the torso's (x, y) is within this distance of (9C, 9R)."""
PROPOSITIONS = tuple(f"room_{r}_{c}" for r in range(ROOMS) for c in range(ROOMS))
"""Proposition names, row-major: index 4R + C is room (R, C)."""
POSITION_SCALE = 1.0 / ROOM_PITCH
"""The observed torso position is (x, y) · scale: (column, row) in room units."""
SENSOR_SIZE = 27
"""The ant's proprioception, `obs[2:]`: qpos[2:] (13) and qvel (14), Brax's ant observation."""


# ----------------------------------------------------------------------------- geometry
def room_centres() -> np.ndarray:
    """float32[16, 2]: the (x, y) centre of each room, in `PROPOSITIONS` order."""
    r, c = np.divmod(np.arange(ROOMS * ROOMS), ROOMS)
    return np.stack([c, r], axis=1).astype(np.float32) * ROOM_PITCH


def _wall_pieces(outer: bool) -> list[tuple[float, float]]:
    """Intervals [a, b] along a wall line: solid pieces between the doors (inner walls)
    or the whole wall cut at the same points (outer walls, no doors)."""
    lo, hi = WALL_LINES[0] - WALL_THICKNESS / 2, WALL_LINES[-1] + WALL_THICKNESS / 2
    cuts = [lo]
    for k in range(ROOMS):
        cuts += [ROOM_PITCH * k - DOOR_WIDTH / 2, ROOM_PITCH * k + DOOR_WIDTH / 2]
    cuts.append(hi)
    pieces = list(zip(cuts[:-1], cuts[1:], strict=True))
    return pieces if outer else pieces[::2]


def wall_boxes() -> np.ndarray:
    """float32[W, 4]: the walls as axis-aligned rectangles (cx, cy, hx, hy) in the plane.

    Each wall line is cut into pieces no longer than 5 (the outer walls at the
    same points as the inner ones), so that every piece's bounding sphere is
    small; MJX's broad phase ranks pairs by it (module notes). W = 66.
    """
    half = WALL_THICKNESS / 2
    boxes = []
    for line in WALL_LINES:
        outer = line in (WALL_LINES[0], WALL_LINES[-1])
        for a, b in _wall_pieces(outer):
            boxes.append((line, (a + b) / 2, half, (b - a) / 2))   # x = line, along y
            boxes.append(((a + b) / 2, line, (b - a) / 2, half))   # y = line, along x
    return np.asarray(boxes, np.float32)


def obstacle_boxes() -> np.ndarray:
    """float32[2, 4]: the obstacles (cx, cy, hx, hy) at the centres of `OBSTACLE_ROOMS`."""
    return np.asarray([(ROOM_PITCH * c, ROOM_PITCH * r, OBSTACLE_HALF, OBSTACLE_HALF)
                       for r, c in OBSTACLE_ROOMS], np.float32)


def maze_layout() -> dict[str, np.ndarray]:
    """The maze for pictures: ``{"walls": [W, 4], "obstacles": [2, 4], "rooms": [16, 2]}``
    (rectangles as (cx, cy, hx, hy); rooms as centres)."""
    return {"walls": wall_boxes(), "obstacles": obstacle_boxes(), "rooms": room_centres()}


def inside_boxes(xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """bool[...]: whether points ``xy[..., 2]`` are within `margin` of a wall or obstacle."""
    boxes = np.concatenate([wall_boxes(), obstacle_boxes()])
    d = np.abs(np.asarray(xy)[..., None, :] - boxes[:, :2]) - boxes[:, 2:]
    return (np.linalg.norm(np.maximum(d, 0.0), axis=-1) <= margin).any(axis=-1)


# ----------------------------------------------------------------------------- model
# Brax's ant.xml (brax/envs/assets/ant.xml): the same bodies, joints, geoms and
# actuators; the floor and collision bits are set by `Ant16Rooms.mjcf`.
_ANT = """
    <body name="torso" pos="0 0 0.75">
      <geom name="torso_geom" pos="0 0 0" size="0.25" type="sphere" contype="{torso}"/>
      <joint armature="0" damping="0" limited="false" margin="0.01" name="root" pos="0 0 0"
             type="free"/>
      <body name="front_left_leg" pos="0 0 0">
        <geom fromto="0.0 0.0 0.0 0.2 0.2 0.0" name="aux_1_geom" size="0.08" type="capsule"
              contype="{legs}"/>
        <body name="aux_1" pos="0.2 0.2 0">
          <joint axis="0 0 1" name="hip_1" pos="0.0 0.0 0.0" range="-30 30" type="hinge"/>
          <geom fromto="0.0 0.0 0.0 0.2 0.2 0.0" name="left_leg_geom" size="0.08"
                type="capsule" contype="{legs}"/>
          <body pos="0.2 0.2 0">
            <joint axis="-1 1 0" name="ankle_1" pos="0.0 0.0 0.0" range="30 70" type="hinge"/>
            <geom fromto="0.0 0.0 0.0 0.4 0.4 0.0" name="left_ankle_geom" size="0.08"
                  type="capsule" contype="{legs}"/>
            <geom name="left_foot_geom" contype="{feet}" pos="0.4 0.4 0" size="0.08"
                  type="sphere" mass="0"/>
          </body>
        </body>
      </body>
      <body name="front_right_leg" pos="0 0 0">
        <geom fromto="0.0 0.0 0.0 -0.2 0.2 0.0" name="aux_2_geom" size="0.08" type="capsule"
              contype="{legs}"/>
        <body name="aux_2" pos="-0.2 0.2 0">
          <joint axis="0 0 1" name="hip_2" pos="0.0 0.0 0.0" range="-30 30" type="hinge"/>
          <geom fromto="0.0 0.0 0.0 -0.2 0.2 0.0" name="right_leg_geom" size="0.08"
                type="capsule" contype="{legs}"/>
          <body pos="-0.2 0.2 0">
            <joint axis="1 1 0" name="ankle_2" pos="0.0 0.0 0.0" range="-70 -30" type="hinge"/>
            <geom fromto="0.0 0.0 0.0 -0.4 0.4 0.0" name="right_ankle_geom" size="0.08"
                  type="capsule" contype="{legs}"/>
            <geom name="right_foot_geom" contype="{feet}" pos="-0.4 0.4 0" size="0.08"
                  type="sphere" mass="0"/>
          </body>
        </body>
      </body>
      <body name="back_leg" pos="0 0 0">
        <geom fromto="0.0 0.0 0.0 -0.2 -0.2 0.0" name="aux_3_geom" size="0.08" type="capsule"
              contype="{legs}"/>
        <body name="aux_3" pos="-0.2 -0.2 0">
          <joint axis="0 0 1" name="hip_3" pos="0.0 0.0 0.0" range="-30 30" type="hinge"/>
          <geom fromto="0.0 0.0 0.0 -0.2 -0.2 0.0" name="back_leg_geom" size="0.08"
                type="capsule" contype="{legs}"/>
          <body pos="-0.2 -0.2 0">
            <joint axis="-1 1 0" name="ankle_3" pos="0.0 0.0 0.0" range="-70 -30" type="hinge"/>
            <geom fromto="0.0 0.0 0.0 -0.4 -0.4 0.0" name="third_ankle_geom" size="0.08"
                  type="capsule" contype="{legs}"/>
            <geom name="third_foot_geom" contype="{feet}" pos="-0.4 -0.4 0" size="0.08"
                  type="sphere" mass="0"/>
          </body>
        </body>
      </body>
      <body name="right_back_leg" pos="0 0 0">
        <geom fromto="0.0 0.0 0.0 0.2 -0.2 0.0" name="aux_4_geom" size="0.08" type="capsule"
              contype="{legs}"/>
        <body name="aux_4" pos="0.2 -0.2 0">
          <joint axis="0 0 1" name="hip_4" pos="0.0 0.0 0.0" range="-30 30" type="hinge"/>
          <geom fromto="0.0 0.0 0.0 0.2 -0.2 0.0" name="rightback_leg_geom" size="0.08"
                type="capsule" contype="{legs}"/>
          <body pos="0.2 -0.2 0">
            <joint axis="1 1 0" name="ankle_4" pos="0.0 0.0 0.0" range="30 70" type="hinge"/>
            <geom fromto="0.0 0.0 0.0 0.4 -0.4 0.0" name="fourth_ankle_geom" size="0.08"
                  type="capsule" contype="{legs}"/>
            <geom name="fourth_foot_geom" contype="{feet}" pos="0.4 -0.4 0" size="0.08"
                  type="sphere" mass="0"/>
          </body>
        </body>
      </body>
    </body>"""

_MJCF = """
<mujoco model="ant16rooms">
  <compiler angle="degree" coordinate="local" inertiafromgeom="true"/>
  <option timestep="{timestep}" solver="{solver}" iterations="{iterations}"
          ls_iterations="{ls_iterations}">
    <flag eulerdamp="disable"/>
  </option>
  <custom>
    <numeric data="{max_geom_pairs}" name="max_geom_pairs"/>
  </custom>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom contype="0" conaffinity="0" condim="3" density="5.0" friction="1 0.5 0.5"
          rgba="0.4 0.33 0.26 1.0"/>
  </default>
  <worldbody>
    <geom conaffinity="1" condim="3" name="floor" pos="14 14 0" size="20 20 0.1" type="plane"
          rgba="0.5 0.5 0.5 1.0"/>
    {maze}
    {ant}
  </worldbody>
  <actuator>
    <motor ctrllimited="true" ctrlrange="-1.0 1.0" joint="hip_4" gear="150"/>
    <motor ctrllimited="true" ctrlrange="-1.0 1.0" joint="ankle_4" gear="150"/>
    <motor ctrllimited="true" ctrlrange="-1.0 1.0" joint="hip_1" gear="150"/>
    <motor ctrllimited="true" ctrlrange="-1.0 1.0" joint="ankle_1" gear="150"/>
    <motor ctrllimited="true" ctrlrange="-1.0 1.0" joint="hip_2" gear="150"/>
    <motor ctrllimited="true" ctrlrange="-1.0 1.0" joint="ankle_2" gear="150"/>
    <motor ctrllimited="true" ctrlrange="-1.0 1.0" joint="hip_3" gear="150"/>
    <motor ctrllimited="true" ctrlrange="-1.0 1.0" joint="ankle_3" gear="150"/>
  </actuator>
</mujoco>
"""
_BOX = ('<geom name="{name}" type="box" pos="{x} {y} {z}" size="{hx} {hy} {z}" '
        'contype="0" conaffinity="2" condim="{condim}" rgba="{rgba}"/>')
_MAZE_BIT = 2
"""Collision bit of the maze: an ant geom collides with it iff its contype has this bit."""

INIT_QPOS = np.asarray([0.0, 0.0, 0.55, 1.0, 0.0, 0.0, 0.0,
                        0.0, 1.0, 0.0, -1.0, 0.0, -1.0, 0.0, 1.0], np.float32)
"""Brax's `init_qpos` of the ant (torso at z 0.55, ankles at ±1 rad), at the origin."""
COLLIDERS = ("torso", "torso_feet", "all")
"""Which ant geoms collide with the maze: the torso sphere; also the 4 foot spheres;
every geom (torso, leg capsules and feet)."""


@dataclasses.dataclass(frozen=True)
class Ant16RoomsConfig:
    """Configuration of `Ant16Rooms` (defaults: the paper's environment and the measured
    MJX settings of the module notes)."""

    timestep: float = 0.01
    """Physics time step, in seconds (Brax's ant)."""
    n_substeps: int = 5
    """Physics steps per env step (env step = 0.05 s, Brax's and Gym's ant)."""
    solver: str = "Newton"
    """MuJoCo constraint solver, `"Newton"` or `"CG"`."""
    iterations: int = 1
    """Solver iterations (Brax's MJX ant: 1)."""
    ls_iterations: int = 4
    """Line-search iterations (Brax's MJX ant: 4)."""
    maze: bool = True
    """Walls and obstacles; False is the open floor (for training the primitives)."""
    colliders: str = "torso"
    """Which ant geoms collide with the maze (`COLLIDERS`); the feet always touch the floor."""
    wall_condim: int = 3
    """Contact dimensionality of ant–maze contacts: 1 frictionless, 3 with friction."""
    max_geom_pairs: int = 4
    """MJX broad phase: per collision function, only the pairs whose bounding spheres are
    nearest are checked (module notes; −1 checks all pairs)."""
    reset_noise: float = 0.1
    """Reset: qpos + U(±noise) (quaternion renormalised; the torso's height + U(0, noise)
    only: lower, the feet start inside the floor), qvel + noise · N(0, 1)."""
    start_rooms: tuple[tuple[int, int], ...] = (START_ROOM,)
    """Rooms (row, column) at whose centres `reset` starts the ant, one entry drawn
    uniformly per episode (repeat a room to weigh it); the paper's start is `START_ROOM`
    only. Training may start from more rooms so that the data leave every room (Alg. 2
    samples ``s0 ~ S``) while the agent is evaluated from the paper's start
    (`gcrl_ltl.training.config.EnvConfig.train_config`). Obstacle rooms cannot be starts."""
    reset_yaw: float = 0.0
    """`reset` turns the ant by a yaw drawn uniformly in ±reset_yaw radians (0: facing +x,
    the paper's start; π: any heading, for training the primitives)."""
    healthy_z: tuple[float, float] = (0.2, 1.0)
    """The episode ends when the torso's z leaves this range (Brax's ant)."""
    min_up: float = -1.0
    """The episode also ends when the z of the torso's up axis drops below this (−1: never,
    Brax's ant; a torso on its side reads 0, on its back −1)."""
    contact_forces: bool = False
    """Fill MuJoCo's `cfrc_ext` (external forces on the bodies, contacts included; read it
    with `external_forces`) after every env step with `mjx.rne_postconstraint`, for the
    contact cost of Eq. 8."""

    def __post_init__(self):
        given = self.start_rooms
        if isinstance(given, (tuple, list)) and len(given) == 2 and all(
                isinstance(x, int) for x in given):
            given = (given,)  # one room written as a bare pair, `(1, 2)`
        try:  # JSON metadata and `--set` give lists: store tuples of two ints
            rooms = tuple((int(r), int(c)) for r, c in given)
        except (TypeError, ValueError):
            raise ValueError("start_rooms must be (row, column) pairs, e.g. ((0, 0), (1, 1)): "
                             f"{self.start_rooms!r}") from None
        if not rooms:
            raise ValueError("start_rooms: give at least one (row, column) room")
        bad = [rc for rc in rooms if not (0 <= rc[0] < ROOMS and 0 <= rc[1] < ROOMS)
               or rc in OBSTACLE_ROOMS]
        if bad:
            raise ValueError(f"start_rooms: {bad[0]} is not a room without an obstacle (rows "
                             f"and columns 0-{ROOMS - 1}; obstacles in {OBSTACLE_ROOMS})")
        object.__setattr__(self, "start_rooms", rooms)
        if self.solver not in ("Newton", "CG"):
            raise ValueError(f"solver must be Newton or CG: {self.solver!r}")
        if self.colliders not in COLLIDERS:
            raise ValueError(f"colliders must be one of {COLLIDERS}: {self.colliders!r}")
        if self.wall_condim not in (1, 3) or self.n_substeps < 1 or self.iterations < 1:
            raise ValueError("wall_condim in (1, 3), n_substeps >= 1, iterations >= 1 required")


def default_config() -> Ant16RoomsConfig:
    """The default configuration (a fresh frozen instance)."""
    return Ant16RoomsConfig()


class Ant16Rooms(Env):
    """The MuJoCo Ant in the 16-room maze (one instance; vectorise with `jax.vmap`).

    The base environment gives reward 0 and terminates (`done` = 1) when the
    torso's z leaves `healthy_z` (Brax's ant: fallen or flipped) or the physics
    produced NaNs (then `obs` is zeroed); goals, rewards and timeouts come from
    wrappers. `labels` are the 16 room propositions.

    ### Action space (float32[8], each in [−1, 1]; values outside are clipped)

    Brax's ant: torques 150 · a on the hinges, in the order
    hip_4, ankle_4, hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3.

    ### Observation space (float32[29])

    | index | meaning |
    |---|---|
    | 0–1 | torso (x, y) · 1/9: (column, row) in room units; room (r, c)'s centre reads (c, r) |
    | 2 | torso z |
    | 3–6 | torso orientation, quaternion (w, x, y, z) |
    | 7–14 | hinge angles hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3, hip_4, ankle_4 |
    | 15–17 | torso linear velocity (world frame) |
    | 18–20 | torso angular velocity (local frame) |
    | 21–28 | hinge velocities, same order as 7–14 |

    Indices 2–28 are Brax's ant observation (`qpos[2:]`, `qvel`; no contact
    forces) and are what the primitives see (`SENSOR_SIZE`).

    ### State

    `pipeline_state` is the `mjx.Data` (qpos[0:3] = torso position, qpos[3:7] its
    quaternion); `state.info` is empty, and `step` keeps any entries wrappers add.
    """

    discrete_actions = False
    """Whether `step` takes an int action (the trainers read it)."""

    def __init__(self, config: Ant16RoomsConfig | None = None, **overrides):
        """Builds the environment and compiles the MJX model.

        Args:
          config: the configuration; defaults to `default_config()`.
          **overrides: fields of `Ant16RoomsConfig` to replace.
        """
        config = config or default_config()
        self.config = dataclasses.replace(config, **overrides) if overrides else config
        self.mj_model = mujoco.MjModel.from_xml_string(self.mjcf())
        self.mjx_model = mjx.put_model(self.mj_model)
        self._data0 = mjx.make_data(self.mjx_model)
        self._centres = jnp.asarray(room_centres())

    def mjcf(self) -> str:
        """The MJCF of the ant and (with `maze`) the walls and obstacles for this config."""
        c = self.config
        maze = ""
        if c.maze:
            half_z = WALL_HEIGHT / 2
            boxes = [("wall", b, "0.6 0.6 0.6 1") for b in wall_boxes()]
            boxes += [("obstacle", b, "0.1 0.1 0.1 1") for b in obstacle_boxes()]
            maze = "\n    ".join(
                _BOX.format(name=f"{kind}_{i}", x=x, y=y, z=half_z, hx=hx, hy=hy,
                            condim=c.wall_condim, rgba=rgba)
                for i, (kind, (x, y, hx, hy), rgba) in enumerate(boxes))
        torso = _MAZE_BIT if c.maze else 0
        feet = 1 | (_MAZE_BIT if c.maze and c.colliders != "torso" else 0)
        legs = _MAZE_BIT if c.maze and c.colliders == "all" else 0
        ant = _ANT.format(torso=torso, feet=feet, legs=legs)
        return _MJCF.format(timestep=c.timestep, solver=c.solver, iterations=c.iterations,
                            ls_iterations=c.ls_iterations, max_geom_pairs=c.max_geom_pairs,
                            maze=maze, ant=ant)

    # ----------------------------------------------------------------- properties
    @property
    def propositions(self) -> tuple[str, ...]:
        """`room_R_C` for every room, row-major (the order of `labels`)."""
        return PROPOSITIONS

    @property
    def observation_size(self) -> int:
        return 2 + SENSOR_SIZE

    @property
    def action_size(self) -> int:
        return 8

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def dt(self) -> float:
        """Seconds per env step."""
        return self.config.timestep * self.config.n_substeps

    @property
    def goal_dim(self) -> int:
        """Size of the random goal vectors for this env (24, as ZoneEnv's)."""
        return 24

    # ------------------------------------------------------------- achieved goals
    def achieved_goal(self, obs: jax.Array) -> jax.Array:
        """The goal a state achieves, read from its observation: the scaled torso (x, y).

        The goal space of ``GoalEnv(goal_space="achieved")``: a goal is a place, and
        GCSL may relabel a step with the place of any later state (Alg. 2, step 4).

        Args:
          obs: float[..., 29 + K], observations (features after the env's 29 are not read).

        Returns:
          float32[..., 2].
        """
        return jnp.asarray(obs[..., :2], jnp.float32)

    def proposition_goals(self) -> jax.Array:
        """float32[16, 2]: each room's goal in the `achieved_goal` space, its centre
        (x, y) · `POSITION_SCALE`, in `propositions` order."""
        return jnp.asarray(room_centres() * POSITION_SCALE, jnp.float32)

    # ----------------------------------------------------------------------- API
    def reset(self, rng: jax.Array) -> State:
        """The ant at the centre of a start room (`Ant16RoomsConfig.start_rooms`, drawn
        uniformly; by default `START_ROOM`), with the reset noise (and `reset_yaw`).

        Args:
          rng: PRNG key.
        """
        rooms = self.config.start_rooms
        if len(rooms) == 1:  # the paper's start draws no room (and keeps its key stream)
            k_yaw, k_noise = jax.random.split(rng)
            row_col = jnp.asarray(rooms[0], jnp.float32)
        else:
            k_yaw, k_noise, k_room = jax.random.split(rng, 3)
            row_col = jnp.asarray(rooms, jnp.float32)[jax.random.randint(k_room, (), 0,
                                                                         len(rooms))]
        yaw = self.config.reset_yaw * jax.random.uniform(k_yaw, (), jnp.float32, -1.0, 1.0)
        return self.reset_to(k_noise, row_col[::-1] * ROOM_PITCH, yaw)

    def reset_to(self, rng: jax.Array | None, xy: jax.Array, yaw: jax.Array | float = 0.0
                 ) -> State:
        """Builds a state with the torso at a given (x, y) (hand-made starts, tests).

        Args:
          rng: PRNG key of the reset noise (`Ant16RoomsConfig.reset_noise`), or None
            for none (Brax's `init_qpos` exactly, at rest).
          xy: float[2], the torso's planar position.
          yaw: float[], the torso's heading in radians about +z (0: legs 1 and 4 ahead, +x).

        Returns:
          A state with reward 0 and done 0.
        """
        xy = jnp.asarray(xy, jnp.float32)
        if xy.shape != (2,):
            raise ValueError(f"expected xy [2], got {xy.shape}")
        half = 0.5 * jnp.asarray(yaw, jnp.float32)
        qpos = jnp.asarray(INIT_QPOS).at[:2].set(xy)
        qpos = qpos.at[3:7].set(jnp.stack([jnp.cos(half), 0.0 * half, 0.0 * half, jnp.sin(half)]))
        qvel = jnp.zeros(self.mj_model.nv, jnp.float32)
        if rng is not None:
            k_pos, k_vel = jax.random.split(rng)
            noise = self.config.reset_noise
            draw = jax.random.uniform(k_pos, qpos.shape, jnp.float32, -noise, noise)
            # the height's noise lifts and never sinks the ant: at rest it stands at Brax's
            # 0.55, and from below it (its feet in the floor) 48 % of starts fell at once
            qpos = (qpos + draw).at[2].add(jnp.abs(draw[2]) - draw[2])
            qpos = qpos.at[3:7].set(qpos[3:7] / jnp.linalg.norm(qpos[3:7]))
            qvel = noise * jax.random.normal(k_vel, qvel.shape, jnp.float32)
        data = self._data0.replace(qpos=qpos, qvel=qvel)
        zero = jnp.zeros((), jnp.float32)
        return State(pipeline_state=data, obs=self._observation(data), reward=zero, done=zero,
                     metrics={}, info={})

    def step(self, state: State, action: jax.Array) -> State:
        """Applies the action for `n_substeps` physics steps.

        Args:
          state: current state.
          action: float[8] in [−1, 1] (see the class docstring).

        Returns:
          The next state (reward 0; done 1 when unhealthy or on NaN physics).
        """
        data = state.pipeline_state.replace(ctrl=jnp.clip(action, -1.0, 1.0))
        data = jax.lax.fori_loop(0, self.config.n_substeps,
                                 lambda _, d: mjx.step(self.mjx_model, d), data)
        if self.config.contact_forces:
            data = mjx.rne_postconstraint(self.mjx_model, data)
        nan = jnp.isnan(data.qpos).any() | jnp.isnan(data.qvel).any()
        obs = jnp.where(nan, 0.0, self._observation(data))
        done = nan | ~self.healthy(data)
        return state.replace(pipeline_state=data, obs=obs, reward=jnp.zeros((), jnp.float32),
                             done=done.astype(jnp.float32))

    def healthy(self, data: mjx.Data) -> jax.Array:
        """bool[]: the torso's z is within `healthy_z` and its up axis' z is at least
        `min_up` (False for NaN)."""
        lo, hi = self.config.healthy_z
        z = data.qpos[2]
        ok = (z >= lo) & (z <= hi)
        if self.config.min_up > -1.0:
            ok = ok & (up_axis_z(data.qpos[3:7]) >= self.config.min_up)
        return ok

    def labels(self, state: State) -> jax.Array:
        """The labelling function L.

        Args:
          state: a state.

        Returns:
          bool[16]: per room of `propositions`, whether the torso's (x, y) is within
          `LABEL_RADIUS` of the room's centre.
        """
        d2 = jnp.sum((self._centres - state.pipeline_state.qpos[:2]) ** 2, axis=-1)
        return d2 <= LABEL_RADIUS**2

    # --------------------------------------------------------------- observation
    def _observation(self, data: mjx.Data) -> jax.Array:
        """float32[29]: scaled torso (x, y), then qpos[2:] and qvel (class docstring)."""
        return jnp.concatenate([data.qpos[:2] * POSITION_SCALE, data.qpos[2:], data.qvel])


@functools.lru_cache(maxsize=1)
def brax_ant_model() -> mujoco.MjModel:
    """Brax's own `ant.xml`, for comparisons (tests)."""
    from etils import epath

    return mujoco.MjModel.from_xml_path(str(epath.resource_path("brax") / "envs/assets/ant.xml"))


# ----------------------------------------------------------------------------- skills
CTRL_COST = 0.5
"""c_a of Eq. 8: the cost c_a · Σ a² of the 8 actions (Brax's ant `ctrl_cost_weight`)."""
CONTACT_COST = 5e-4
"""c_f of Eq. 8: the cost c_f · Σ clip(cfrc_ext, ±1)² (Brax's and Gym's ant contact cost)."""
HEALTHY_REWARD = 1.0
"""c_h of Eq. 8: the reward while the torso is within `healthy_z`."""
SKILL_VELOCITY_SCALE = 0.1
"""The skills see the torso's angular velocity and the hinge velocities times this
(a fixed normalisation: they reach ~10 rad/s; the project's PPO does not normalise)."""


def external_forces(data: mjx.Data) -> jax.Array:
    """``float[nbody, 6]``: MuJoCo's ``cfrc_ext`` (contact and applied forces on each body),
    filled by `Ant16Rooms.step` when ``contact_forces`` is set (0 otherwise)."""
    return data._impl.cfrc_ext  # MJX 4 keeps it in the JAX implementation's data


def ant_skill_sensors(obs: jax.Array) -> jax.Array:
    """What a skill sees, ``float32[..., 27]`` of ``obs[..., 29 + K]``: torso z, quaternion
    and hinge angles, the torso's linear velocity, then its angular velocity and the hinge
    velocities times `SKILL_VELOCITY_SCALE` (no x, y). Features a wrapper appends after
    the env's 29 (the goal vector) are not read."""
    end = 2 + SENSOR_SIZE
    return jnp.concatenate([obs[..., 2:18], SKILL_VELOCITY_SCALE * obs[..., 18:end]], axis=-1)


def ant_skill_position(state: State) -> jax.Array:
    """``float[2]``: the torso's (x, y), whose velocity the skills are rewarded for."""
    return state.pipeline_state.qpos[:2]


def ant_skill_reward(state: State, next_state: State, action: jax.Array, velocity: jax.Array,
                     axis: jax.Array) -> jax.Array:
    """Eq. 8: ``v·axis + c_h · I(healthy) − c_a Σ a² − c_f Σ clip(f_contact, ±1)²``.

    Brax's ant reward with the forward velocity replaced by the velocity along
    ``axis``. ``f_contact`` is `external_forces` (env built with ``contact_forces=True``;
    otherwise it reads 0). A step that ends the episode (unhealthy or NaN) gets no
    healthy reward.

    Args:
        state, next_state: the states before and after the step.
        action: float[8], the action taken (clipped to ±1 as the env applies it).
        velocity: float[2], planar torso velocity over the step (m/s).
        axis: float[2], the world-frame unit vector to move along (or 0).

    Returns:
        float32[].
    """
    del state
    a = jnp.clip(action, -1.0, 1.0)
    force = jnp.clip(external_forces(next_state.pipeline_state), -1.0, 1.0)
    reward = (jnp.sum(velocity * axis) + HEALTHY_REWARD * (1.0 - next_state.done)
              - CTRL_COST * jnp.sum(a**2) - CONTACT_COST * jnp.sum(force**2))
    return jnp.where(jnp.isfinite(reward), reward, 0.0).astype(jnp.float32)


ANT_SKILLS = SkillSpec(
    checkpoint="ant_primitives_upright",
    train_overrides=frozen(maze=False, contact_forces=True, reset_yaw=float(np.pi)),
    # a training episode ends where a fall begins (the brace rule's thresholds): at the
    # agent's 0.7, 1.1 % of 1000-step runs fall against 14.1 % without (docs/ant16rooms.md,
    # *Upright primitives*)
    train_only_overrides=frozen(healthy_z=(0.2, 0.75), min_up=0.9),
    sensors=ant_skill_sensors,
    sensor_size=SENSOR_SIZE,
    planar_position=ant_skill_position,
    reward=ant_skill_reward,
    episode_length=1000,
    ppo=frozen(num_envs=4096, rollout_len=16, total_steps=50_000_000, epochs=4,
               minibatches=16, gamma=0.97, gae_lambda=0.95, clip_eps=0.2, ent_coef=0.01,
               vf_coef=0.5, lr=3e-4, lr_schedule="linear", max_grad_norm=1.0,
               policy_hidden=(256, 256), value_hidden=(256, 256), activation="silu",
               init_log_std=-0.5),
    commands="mixes",
)
"""The Ant's primitive skills (App. G.2, Eq. 8), trained on the open floor."""


# ----------------------------------------------------------------------------- spec
_PHI = {  # App. E.1 / F: φ1–φ5 from DiRL, φ6 and φ7 new, φ8 an ω-loop
    1: "F(room_0_2 | room_2_0)",
    2: "F((room_0_2 | room_2_0) & F room_2_2)",
    3: "F((room_0_2 | room_2_0) & F(room_2_2 & F((room_2_1 | room_3_2) & F room_3_1)))",
    4: "F((room_0_2 | room_2_0) & F(room_2_2 & F((room_2_1 | room_3_2) & F(room_3_1 & "
       "F((room_1_1 | room_3_3) & F room_1_3)))))",
    5: "F((room_0_2 | room_2_0) & F(room_2_2 & F((room_2_1 | room_3_2) & F(room_3_1 & "
       "F((room_1_1 | room_3_3) & F(room_1_3 & F((room_1_1 | room_0_3) & F room_0_1)))))))",
    6: "F((room_2_0 | room_0_1) & F(room_2_1 & F((room_2_2 | room_1_1) & F(room_1_2 & "
       "F((room_3_2 | room_1_3) & F room_3_3)))))",
    7: "F((room_2_0 | room_0_2) & F(room_2_2 & F((room_2_1 | room_1_2) & F(room_1_1 & "
       "F((room_0_1 | room_1_3) & F room_0_3)))))",
    8: "F((room_2_0 | room_0_2) & GF(room_2_2 & XF(room_2_1 & XF room_1_1)))",
}
_SUBGOALS = {1: 1, 2: 2, 3: 4, 4: 6, 5: 8, 6: 6, 7: 6, 8: 7}
"""Sub-goals of each φ: the per-sub-goal budget of 1000 env steps sets the timeout
(φ8: the first room and two completed loops of three rooms)."""
SUBGOAL_BUDGET = 1000
"""Env steps per sub-goal in the paper's evaluation (App. E.1)."""
_FREE_ROOMS = tuple((r, c) for r in range(ROOMS) for c in range(ROOMS)
                    if (r, c) not in OBSTACLE_ROOMS)
"""The 14 rooms whose centre the ant can reach."""
_VALUE_START_ROOMS = (START_ROOM,) * (len(_FREE_ROOMS) - 1) + tuple(
    rc for rc in _FREE_ROOMS if rc != START_ROOM)
"""Where 𝒱's fit starts its episodes: half of them in `START_ROOM`, whose legs are every
task's first step, the other half alike in the 13 other free rooms, so that legs leave
every room (docs/ant16rooms.md, *A 𝒱 fitted on more legs*)."""
_REACHABLE = tuple(f"room_{r}_{c}" for r, c in _FREE_ROOMS)
"""Their propositions, in the order of `PROPOSITIONS`: the goals GCSL draws."""
_DRAWN_ACTIONS = {
    # goals are places that later states reach (Alg. 2's g = s_{t+h}), critic and Q on rooms
    "env.goal_space": "achieved", "env.goal_dim": None, "gcsl.achieved_goals": 1.0,
    "gcsl.value_goals": 4,
    # the behaviour repeats its action with probability 0.75; only drawn actions are imitated
    "gcsl.action_persistence": 0.75, "gcsl.decision_tuples": True,
    "gcsl.total_steps": 6_912_000,
    # 𝒱 fitted after training on the returns of 6144 episodes of legs the agent drives,
    # half of them from the start room
    "gcsl.goal_value_fit": "legs", "goal_value.input": "goal_places",
    "goal_value.head": "sigmoid", "goal_value.query": "leg", "goal_value.target": "return",
    "goal_value.rule": "policy_mode", "goal_value.gamma": 0.99,
    "goal_value.first_step": "goal_value", "goal_value.reach_within": 500,
    "goal_value.loss": "bce", "goal_value.num_envs": 1024, "goal_value.rounds": 6,
    "goal_value.states_per_leg": 4, "env.value_config.start_rooms": _VALUE_START_ROOMS,
}
"""The GPU preset's recipe (docs/ant16rooms.md, *Drawn actions* and *A 𝒱 fitted on more
legs*): on an H200, three training seeds reached a random room from the start by the
policy's mode in 0.35 / 0.33 / 0.40 of 512 episodes, against 0.11 without persistence and
decision tuples, and with this 𝒱 the planned route beats the random one on each of φ1–φ8
(mean of the three seeds)."""


def _ant_preset(num_envs: int, buffer_size: int, eval_envs: int, primitives: str,
                primitive_temperature: float, recipe: dict | None = None) -> dict:
    """GCSL with the goal graph (Alg. 2, App. G.4) over the 16 mixes of the primitives:
    3e6 env steps (Table 2's budget), 1000-step episodes from the start room, (256, 256, 256)
    networks, policy lr 5e-4 / minibatch 512, 𝒱 lr 1e-3 / minibatch 100, γ 0.99.
    Goals are drawn among the rooms that can hold (the obstacles cover two centres;
    their values are learned from hindsight, as 0). Policy tuples use hindsight up to
    200 steps (`gcsl.max_hindsight`): with Alg. 2's every-h relabelling of long random
    walks the maximum-likelihood policy hardly learns (LetterWorld: policy mode 0.19,
    with a bound 0.58). Episodes start in the start room only: starting half of them in
    the 13 other free rooms (`env.train_config.start_rooms`) with hindsight up to 400
    made the CPU agent worse (README). ``primitives``: the skills' checkpoint (both
    presets' are shipped, so either trains right after install) and the temperature they
    are trained and acted at: 0.7 for both (the GPU preset's upright skills fall in 1.1 % of
    1000-step runs at 0.7, the CPU-trained ones in 9–19 % of 300-step runs;
    docs/ant16rooms.md). ``recipe``: settings on top (the GPU preset's
    :data:`_DRAWN_ACTIONS`, which also trains for 6.9e6 env steps, 27 updates)."""
    return {
        "algorithm": "gcsl",
        "env.episode_length": SUBGOAL_BUDGET, "env.goal_dim": 24, "env.discrete": True,
        "env.primitives": primitives, "env.primitive_temperature": primitive_temperature,
        "env.goal_props": _REACHABLE,
        "gcsl.num_envs": num_envs, "gcsl.horizon": SUBGOAL_BUDGET,
        "gcsl.total_steps": 3_000_000, "gcsl.buffer_size": buffer_size, "gcsl.epochs": 4,
        "gcsl.max_hindsight": 200, "gcsl.seed": 0,
        "goal_value.length": SUBGOAL_BUDGET, "eval.num_envs": eval_envs,
        "checkpoint_every": 5, **(recipe or {}),
    }


def _position(state: State) -> jax.Array:
    return state.pipeline_state.qpos[:2]


def up_axis_z(quaternion: jax.Array) -> jax.Array:
    """``float[...]``: the world z of the torso's up axis, from its unit quaternion
    ``float[..., 4]`` (w, x, y, z): 1 upright, 0 on its side, −1 on its back."""
    return 1.0 - 2.0 * (quaternion[..., 1] ** 2 + quaternion[..., 2] ** 2)


def _posture(state: State) -> jax.Array:
    """float[2]: the z of the torso's up axis and its height."""
    q = state.pipeline_state.qpos
    return jnp.stack([up_axis_z(q[3:7]), q[2]])


def _layout(state: State) -> dict:
    del state  # one maze for every episode (`maze_layout` draws it)
    return {}


SPEC = EnvSpec(
    name="ant16rooms",
    description="Ant-16rooms: the MuJoCo Ant in a 4x4-room maze with two obstacles (MJX)",
    # One high-level action = one env step of a mix of the primitives (16 actions); when
    # avoiding, the blocked goal action is taken (a sum of two gaits' torques is no gait).
    # A GCSL policy parks beside a room's centre, or pushes against a wall by a door, at
    # a fixed point of its own mode: drawn nearly uniformly after 100 steps (5 s) within
    # 1 m, it moves on (docs/ant16rooms.md, *Unstuck*, *Upright primitives*). A fall turns
    # the torso over in ~20 steps after it tips below up-z 0.9 or rises above 0.75 m:
    # zero torques there cut Table 2's falls from 10.2 % to 6.5 % (*Braced*).
    agent=AgentSettings(sigma=0.9, exclusive=True, action_scores="policy",
                        combine_when_avoiding=False, primitive_temperature=None,
                        unstick=(100, 1.0), brace=(0.9, 0.75)),
    presets=frozen(
        ant16rooms=frozen(_ant_preset(num_envs=256, buffer_size=3_000_000, eval_envs=512,
                                      primitives="ant_primitives_upright",
                                      primitive_temperature=0.7, recipe=_DRAWN_ACTIONS)),
        ant16rooms_cpu=frozen(_ant_preset(num_envs=64, buffer_size=1_000_000, eval_envs=64,
                                          primitives="ant_primitives_cpu",
                                          primitive_temperature=0.7)),
    ),
    families=frozen({
        f"ant16_phi{k}": TaskFamily(
            "fixed", SUBGOAL_BUDGET * _SUBGOALS[k], f"φ{k} (App. E.1)",
            frozen(formula=formula), rounds=3 if k == 8 else 0)
        for k, formula in _PHI.items()},
        # other tasks than φ1–φ8: random sequences of 2-3 reachable rooms (a term is a
        # choice of two with probability 0.5), one sub-goal budget each (at 100 episodes
        # it ranked the four GPU runs otherwise than Table 2, docs/ant16rooms.md)
        ant16_validation=TaskFamily(
            "eventually", SUBGOAL_BUDGET * 3, "2-3 random reachable rooms in sequence",
            frozen(among=_REACHABLE, min_depth=2, max_depth=3, min_conjunctions=1,
                   max_conjunctions=1, p_disjunction=0.5))),
    suites=frozen(
        paper=tuple(f"ant16_phi{k}" for k in _PHI),
        choices=("ant16_phi1", "ant16_phi2", "ant16_phi3"),
        validation=("ant16_validation",),
    ),
    position=_position,
    layout=_layout,
    posture=_posture,
    draw="gcrl_ltl.rendering.plotting:plot_ant16rooms",
    skills=ANT_SKILLS,
    # the GPU preset's seed 0 over the upright primitives (one H200): Table 2's planned
    # mean level with the H100 run's, its random path far below it (docs/ant16rooms.md,
    # *Upright primitives*)
    shipped_agent="ant16rooms_upright",
)
"""Ant-16rooms for the rest of the project (`envs_mjx.spec`). φ8 counts as a success
after two completed loops: three accepting visits (the first arrival at (2,0) or (0,2)
enters the accepting state, and so does each loop)."""
