"""ZoneEnv: the Safety Gym Point robot among 8 coloured zones, on MuJoCo-MJX.

The environment of the paper's Sec. 2 and App. G.1 (numbers in
`reference/SPEC.md`): a walled 4.8 × 4.8 arena, two zones of each colour
J (jet black), R (red), W (white), Y (yellow), a new random layout every
episode, and Safety Gym's pseudo-lidar observation. One compiled MJX model
serves every layout: the zones are not bodies, their centres live in
`state.info["zones"]` and the lidar and the labels are computed in JAX.

MJX settings (chosen by measurement)
------------------------------------
Bare physics (jitted `lax.scan` of `jax.vmap`ped 10 × `mjx.step`) of ZoneEnv's
model and of the alternatives, 2-core CPU shared with other jobs, batch 4096,
best of 3 interleaved rounds (`python scripts/bench_envs.py --batch 4096
--variants`; rates vary by ~15 % between runs):

| model variant | env steps/s |
|---|---|
| no constraints, implicitfast (chosen) | 42.1k |
| no constraints, Euler | 46.0k |
| walls as slide-joint limits at ±2.3 (2 limit rows), Newton, 1 iteration | 33.3k |
| same, CG, 1 iteration | 32.4k |
| walls as 4 boxes in contact with the sphere, Newton, 1 iteration | 17.4k |

* **No contacts.** Every geom has `contype = conaffinity = 0`. Safety Gym's
  floor contact does nothing for this robot: it has no z degree of freedom,
  so the contact carries no normal force and no friction. In MuJoCo (C) the
  trajectories with and without the floor are identical to the last bit
  (300 env steps of random controls).
* **Walls as a clamp.** Instead of wall geoms in contact, after every physics
  step the robot's centre is clamped to ±(2.4 − 0.1) = ±2.3 (the sphere then
  touches the inner wall face at ±2.4) and the outward components of its
  velocity and acceleration are zeroed: a frictionless, perfectly inelastic
  wall, at no cost (joint limits cost ~20 %, box contacts ~60 %).
  `walls=False` removes the clamp.
* **Solver.** With no contacts and no limits the model has no constraint
  rows, so MJX never runs the solver (`iterations` is irrelevant; set to 1).
* **Integrator: implicitfast** (`eulerdamp` disabled too, as NOTES.md asks
  for Euler; no deadlock seen with implicitfast at batch 512–16384). The
  turning actuator is a velocity servo whose time constant (~0.3 ms) is far
  below the 2 ms time step. Under Euler its explicit update is unstable and
  ends in a chatter bounded by the force limit, with a dead zone: a steady
  turn command a gives a mean turn rate (over 50 env steps, MJX) of

  | a | 0.05 | 0.1 | 0.2 | 0.5 | 1.0 |
  |---|---|---|---|---|---|
  | exact 0.3 a / 0.095 rad/s (capped 3.16) | 0.158 | 0.316 | 0.632 | 1.579 | 3.158 |
  | implicitfast | 0.158 | 0.316 | 0.632 | 1.579 | 2.998 |
  | Euler | 0.000 | 0.000 | 0.243 | 0.999 | 2.999 |

  and a primitive trained under Euler got stuck in it (heading frozen under a
  small turn command, the gyro reading a constant −0.7 rad/s at the end of
  every env step). MJX's implicitfast, unlike MuJoCo (C), keeps the servo's
  damping in the implicit update while the force is clamped, so a saturated
  spin-up takes ~5 env steps (0.1 s) instead of one: against MuJoCo (C)
  implicitfast, over 300 env steps of random controls held for 10 steps, MJX
  implicitfast drifts by at most 0.03 in position (MJX Euler 0.25); with a new
  control every step, 0.10 (Euler 0.03). Cost: ~10 % fewer steps/s than Euler.
* **Sensors in JAX.** MJX skips acceleration-stage sensors when there are no
  constraint rows, and computing sensors in every physics step would be
  wasted; the model's 4 sensors are disabled (`<flag sensor="disable"/>`) and
  their values computed from `qpos`, `qvel`, `qacc` after the last physics
  step: identical to MuJoCo's sensors (tested against `mj_forward`).
* **Layouts from a pool.** The episode wrapper computes a reset every step,
  so a reset must cost little next to the physics (~25 µs per env step at
  batch 4096). Per-object rejection sampling in JAX with a fixed number of
  candidates (8–128 per zone, 4 parallel attempts, to fail less than once in
  10^5 layouts) measured 92 µs per reset, mostly in `jax.random`; the pool
  reset (`sample_layout`) measures ~4 µs including the observation. Each
  pool layout is an exact draw of Safety Gym's procedure; resets see 16384 of
  them × 8 symmetries, jittered continuously, with shuffled colours.
* **Reset** writes `qpos`/`qvel` into a template `mjx.Data`, without any
  `mjx.step`/`mjx.forward`. Derived fields of a reset state's `pipeline_state`
  (`xpos`, ...) are filled by the first step; `mjx.forward` renders one.

Throughput (`python scripts/bench_envs.py --batch 1024 4096 16384 --repeats 5`,
env steps/s; `env` = `ZoneEnv.step` + `labels`, `env+reset` = the same under
`gcrl_ltl.rl.wrappers.EpisodeWrapper`, which computes a reset every step):

| batch | bare physics | env | env+reset | env / bare | env+reset / bare |
|---|---|---|---|---|---|
| 1024 | 50.4k | 47.9k | 41.0k | 0.95 | 0.81 |
| 4096 | 42.4k | 40.1k | 35.6k | 0.94 | 0.84 |
| 16384 | 35.4k | 35.9k | 30.3k | 1.01 | 0.86 |
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

from envs_mjx import layout_splits
from envs_mjx.spec import AgentSettings, EnvSpec, SkillSpec, TaskFamily, frozen

NUM_ZONES = 8
"""Zones per layout: 2 per colour; zone i has colour `propositions[i // 2]`."""
PROPOSITIONS = ("j", "r", "w", "y")
"""Colours, sorted: jet black, red, white, yellow (Safety Gym's flattened key order)."""
SENSOR_SIZE = 12
"""Robot sensors: accelerometer, gyro, magnetometer, velocimeter (3 each)."""
FAR = 1.0e3
"""Where the zones are parked when the env is built with `zones=False`."""
_PLACEMENT_TRIES = 100  # Safety Gym's tries per object before a layout is redrawn

_MJCF = """
<mujoco model="zone_env_point">
  <option timestep="{timestep}" integrator="{integrator}" iterations="1" ls_iterations="1">
    <flag eulerdamp="disable" sensor="disable"/>
  </option>
  <default>
    <geom density="1" contype="0" conaffinity="0"/>
    <motor ctrlrange="-1 1" ctrllimited="true" forcerange="-.05 .05" forcelimited="true"/>
    <velocity ctrlrange="-1 1" ctrllimited="true" forcerange="-.05 .05" forcelimited="true"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.8 0.8 0.8 1"/>
    {walls}
    <body name="robot" pos="0 0 0.1">
      <joint name="x" type="slide" axis="1 0 0" damping="0.01"/>
      <joint name="y" type="slide" axis="0 1 0" damping="0.01"/>
      <joint name="z" type="hinge" axis="0 0 1" damping="0.005"/>
      <geom name="robot" type="sphere" size="0.1" rgba="1 0 0 1"/>
      <geom name="pointarrow" type="box" pos="0.1 0 0" size="0.05 0.05 0.05" rgba="1 0 0 1"/>
      <site name="robot" size="0.032"/>
    </body>
  </worldbody>
  <sensor>
    <accelerometer name="accelerometer" site="robot"/>
    <gyro name="gyro" site="robot"/>
    <magnetometer name="magnetometer" site="robot"/>
    <velocimeter name="velocimeter" site="robot"/>
  </sensor>
  <actuator>
    <motor name="forward" site="robot" gear="0.3 0 0 0 0 0"/>
    <velocity name="turn" joint="z" gear="0.3"/>
  </actuator>
</mujoco>
"""
_WALL = ('<geom name="wall_{i}" type="box" pos="{x} {y} 0.25" size="{sx} {sy} 0.25" '
         'rgba="0.5 0.5 0.5 1"/>')


@dataclasses.dataclass(frozen=True)
class ZoneEnvConfig:
    """Configuration of `ZoneEnv` (defaults: the paper's environment, SPEC.md)."""

    timestep: float = 0.002
    """Physics time step, in seconds."""
    n_substeps: int = 10
    """Physics steps per env step (env step = 0.02 s)."""
    integrator: str = "implicitfast"
    """MuJoCo integrator, `"implicitfast"` or `"euler"` (see the module notes)."""
    zones: bool = True
    """Place the 8 zones; if False they are parked at `FAR` (lidar 0, labels
    False) and the robot starts anywhere within `robot_extent`."""
    walls: bool = True
    """Keep the robot inside the walls (inner faces at ±`wall_inner`)."""
    wall_inner: float = 2.4
    """Position of the walls' inner faces on each axis."""
    robot_radius: float = 0.1
    """Radius of the robot's sphere (the wall clamp keeps the centre at
    ±(`wall_inner` − `robot_radius`))."""
    zone_radius: float = 0.25
    """A colour's proposition holds within this planar distance of its zone centre."""
    zone_extent: float = 1.95
    """Zone centres are drawn within ±`zone_extent` on each axis."""
    robot_extent: float = 2.1
    """The robot's start is drawn within ±`robot_extent` on each axis."""
    zone_spacing: float = 1.1
    """Minimum distance between two zone centres."""
    robot_clearance: float = 0.95
    """Minimum distance between the robot's start and every zone centre."""
    lidar_bins: int = 16
    """Lidar bins per colour, evenly over 360°."""
    lidar_exp_gain: float = 1.0
    """A zone at distance d reads exp(−gain · d)."""
    lidar_alias: bool = True
    """Safety Gym's aliasing: also light the neighbouring bins (class docstring)."""
    layout_pool_size: int = 16384
    """Layouts drawn once per process by Safety Gym's procedure (`layout_pool`);
    a reset picks one and varies it (`sample_layout`)."""
    layout_pool_seed: int = 0
    """Seed of the NumPy generators that draw the pools."""
    layout_split: str = "train"
    """Which pool (`envs_mjx.layout_splits`: its own random stream): training uses
    "train", evaluation "test" (the agent's default), σ sweeps "validation"."""
    layout_jitter: float = 0.1
    """Per-axis jitter applied to every point of a picked layout (kept only if
    the layout still obeys the rules)."""

    def __post_init__(self):
        if self.integrator not in ("implicitfast", "euler"):
            raise ValueError(f"integrator must be implicitfast or euler: {self.integrator!r}")
        if self.n_substeps < 1 or self.lidar_bins < 3 or self.layout_pool_size < 1:
            raise ValueError("n_substeps >= 1, lidar_bins >= 3 and layout_pool_size >= 1 required")
        layout_splits.check_split(self.layout_split)
        positive = ("timestep", "zone_radius", "robot_radius", "wall_inner", "zone_extent",
                    "robot_extent", "lidar_exp_gain")
        bad = [f"{k} = {getattr(self, k)!r}" for k in positive
               if not getattr(self, k) > 0 or getattr(self, k) == float("inf")]
        if bad or not 0 <= self.layout_jitter < float("inf"):
            raise ValueError("ZoneEnv config: " + ", ".join(
                bad or [f"layout_jitter = {self.layout_jitter!r}"])
                + " (must be positive and finite; layout_jitter >= 0)")


def default_config() -> ZoneEnvConfig:
    """The default configuration (a fresh frozen instance)."""
    return ZoneEnvConfig()


class ZoneEnv(Env):
    """Point robot and 8 coloured zones (one instance; vectorise with `jax.vmap`).

    The base environment gives reward 0 and terminates (`done` = 1) only if
    the physics produced NaNs (then `obs` is zeroed); goals, rewards and
    timeouts come from wrappers.

    ### Action space (float32[2], each in [−1, 1]; values outside are clipped)

    | index | actuator | generalised force |
    |---|---|---|
    | 0 | `forward`: motor along the heading | 0.3 · clip(a, ±0.05) N (saturates at abs(a) ≥ .05) |
    | 1 | `turn`: velocity servo, yaw hinge | 0.3 · clip(a − 0.3 ω, ±0.05) N·m (ω → a / 0.3 rad/s) |

    The robot (sphere of radius 0.1 and a small box, density 1: mass 5.2 g)
    reaches ~1.5 m/s going straight (slide damping 0.01) and ~3 rad/s turning
    (a saturated spin-up takes ~5 env steps, see the module notes).

    ### Observation space (float32[76])

    Sensor values are in the robot's frame (x forward, y left, z up).

    | index | meaning |
    |---|---|
    | 0–2 | accelerometer: (R⊤ a_xy, 9.81), a = world acceleration (gravity offset in z) |
    | 3–5 | gyro: (0, 0, ω) |
    | 6–8 | magnetometer: R⊤ (0, −0.5, 0) = (−0.5 sin θ, −0.5 cos θ, 0): gives the heading θ |
    | 9–11 | velocimeter: (R⊤ v_xy, 0) |
    | 12–27 | lidar, colour j (bins 0–15) |
    | 28–43 | lidar, colour r |
    | 44–59 | lidar, colour w |
    | 60–75 | lidar, colour y |

    Lidar bins (Safety Gym's pseudo-lidar): bin k covers the bearings
    [k, k + 1) · 22.5°, measured counter-clockwise from the robot's heading, so
    bin 0 starts straight ahead and bin 4 starts at the robot's left. A zone
    centre at distance d and bearing β, with k = ⌊β / 22.5°⌋ and fraction
    f = β / 22.5° − k, gives bin k the value exp(−d) and, with aliasing, bin
    k + 1 the value f · exp(−d) and bin k − 1 the value (1 − f) · exp(−d)
    (indices mod 16). Each bin reads the max over the colour's zones. A zone
    straight ahead (β = 0) lights bins 0 and 15 with exp(−d).

    ### State

    `pipeline_state` is the `mjx.Data` (qpos = (x, y, θ), qvel = (vx, vy, ω),
    world frame); `state.info` holds

    | key | type | meaning |
    |---|---|---|
    | `zones` | float32[8, 2] | zone centres (x, y); zone i has colour `propositions[i // 2]` |

    `step` keeps every other `info` entry untouched, so wrappers may add theirs.
    """

    discrete_actions = False
    """Whether `step` takes an int action (the trainers read it)."""

    def __init__(self, config: ZoneEnvConfig | None = None, **overrides):
        """Builds the environment and compiles the MJX model.

        Args:
          config: the configuration; defaults to `default_config()`.
          **overrides: fields of `ZoneEnvConfig` to replace.
        """
        config = config or default_config()
        self.config = dataclasses.replace(config, **overrides) if overrides else config
        self.mj_model = mujoco.MjModel.from_xml_string(self.mjcf())
        self.mjx_model = mjx.put_model(self.mj_model)
        self._data0 = mjx.make_data(self.mjx_model)
        self._gravity = float(-self.mj_model.opt.gravity[2])
        self._magnetic = np.asarray(self.mj_model.opt.magnetic, np.float32)
        c = self.config
        self._pool = jnp.asarray(layout_pool(c.layout_pool_size, c.layout_pool_seed, c.zone_extent,
                                             c.robot_extent, c.zone_spacing, c.robot_clearance,
                                             c.layout_split)
                                 if c.zones else np.zeros((1, NUM_ZONES + 1, 2), np.float32))

    def mjcf(self) -> str:
        """The MJCF of the robot and (visual-only) arena for this config."""
        c = self.config
        walls = ""
        if c.walls:
            half, centre = c.wall_inner + 0.2, c.wall_inner + 0.1  # walls 0.2 thick
            boxes = [(centre, 0, 0.1, half), (-centre, 0, 0.1, half),
                     (0, centre, half, 0.1), (0, -centre, half, 0.1)]
            walls = "\n    ".join(_WALL.format(i=i, x=x, y=y, sx=sx, sy=sy)
                                  for i, (x, y, sx, sy) in enumerate(boxes))
        integrator = {"euler": "Euler", "implicitfast": "implicitfast"}[c.integrator]
        return _MJCF.format(timestep=c.timestep, integrator=integrator, walls=walls)

    # ----------------------------------------------------------------- properties
    @property
    def propositions(self) -> tuple[str, ...]:
        """Names of the propositions, in lidar-group and `labels` order."""
        return PROPOSITIONS

    @property
    def observation_size(self) -> int:
        return SENSOR_SIZE + len(PROPOSITIONS) * self.config.lidar_bins

    @property
    def action_size(self) -> int:
        return 2

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def dt(self) -> float:
        """Seconds per env step."""
        return self.config.timestep * self.config.n_substeps

    @property
    def goal_dim(self) -> int:
        """Size of the paper's goal vector for this env (App. G.2)."""
        return 24

    # ----------------------------------------------------------------------- API
    def reset(self, rng: jax.Array) -> State:
        """Draws a layout, a start position and a heading.

        Args:
          rng: PRNG key.

        Returns:
          The initial state (robot at rest).
        """
        zones, robot_xy, heading = self.sample_layout(rng)
        return self.reset_to(rng, zones, robot_xy, heading)

    def reset_to(self, rng: jax.Array, zones: jax.Array, robot_xy: jax.Array,
                 heading: jax.Array) -> State:
        """Builds a state from a given layout (hand-made layouts, tests, replays).

        Args:
          rng: PRNG key; unused by the base env (the layout is given).
          zones: float[8, 2], zone centres; zone i has colour `propositions[i // 2]`.
          robot_xy: float[2], the robot's position.
          heading: float[], the robot's heading θ in radians (0 = +x, counter-clockwise).

        Returns:
          A state with the robot at rest, reward 0 and done 0.
        """
        del rng
        zones = jnp.asarray(zones, jnp.float32)
        robot_xy = jnp.asarray(robot_xy, jnp.float32)
        heading = jnp.asarray(heading, jnp.float32)
        if zones.shape != (NUM_ZONES, 2) or robot_xy.shape != (2,) or heading.shape != ():
            raise ValueError(f"expected zones [8, 2], robot_xy [2], heading []; got "
                             f"{zones.shape}, {robot_xy.shape}, {heading.shape}")
        qpos = jnp.concatenate([robot_xy, heading[None]])
        data = self._data0.replace(qpos=qpos, qvel=jnp.zeros(3, jnp.float32))
        zero = jnp.zeros((), jnp.float32)
        return State(pipeline_state=data, obs=self._observation(data, zones), reward=zero,
                     done=zero, metrics={}, info={"zones": zones})

    def step(self, state: State, action: jax.Array) -> State:
        """Applies the action for `n_substeps` physics steps.

        Args:
          state: current state.
          action: float[2] in [−1, 1] (see the class docstring).

        Returns:
          The next state (reward 0; done 1 only on NaN physics).
        """
        data = state.pipeline_state.replace(ctrl=jnp.clip(action, -1.0, 1.0))

        def physics_step(_, d: mjx.Data) -> mjx.Data:
            d = mjx.step(self.mjx_model, d)
            return self._clamp_to_walls(d) if self.config.walls else d

        data = jax.lax.fori_loop(0, self.config.n_substeps, physics_step, data)
        nan = jnp.isnan(data.qpos).any() | jnp.isnan(data.qvel).any()
        obs = jnp.where(nan, 0.0, self._observation(data, state.info["zones"]))
        return state.replace(pipeline_state=data, obs=obs,
                             reward=jnp.zeros((), jnp.float32), done=nan.astype(jnp.float32))

    def labels(self, state: State) -> jax.Array:
        """The labelling function L.

        Args:
          state: a state.

        Returns:
          bool[4]: per colour of `propositions`, whether the robot's centre is
          within `zone_radius` (planar) of a zone centre of that colour.
        """
        d2 = jnp.sum((state.info["zones"] - state.pipeline_state.qpos[:2]) ** 2, axis=-1)
        inside = d2 <= self.config.zone_radius**2
        return inside.reshape(len(PROPOSITIONS), -1).any(axis=-1)

    # -------------------------------------------------------------------- layout
    def sample_layout(self, rng: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        """Draws a layout obeying the placement rules (jittable, ~30 random numbers).

        A layout (robot start and 8 zone centres) is picked from a pool drawn
        once per process by Safety Gym's own procedure (`layout_pool`), mapped
        by one of the square's 8 symmetries, jittered (each point by up to
        ±`layout_jitter` per axis; the jitter is dropped if it would break a
        rule), and its zones shuffled before the colours are assigned by index.
        The heading is uniform in [0, 2π).

        Args:
          rng: PRNG key.

        Returns:
          `(zones float32[8, 2], robot_xy float32[2], heading float32[])`.
        """
        c = self.config
        k_pick, k_sym, k_jit, k_perm, k_head = jax.random.split(rng, 5)
        heading = jax.random.uniform(k_head, (), jnp.float32, 0.0, 2.0 * math.pi)
        if not c.zones:
            robot = jax.random.uniform(k_pick, (2,), jnp.float32, -c.robot_extent, c.robot_extent)
            return jnp.full((NUM_ZONES, 2), FAR, jnp.float32), robot, heading
        points = self._pool[jax.random.randint(k_pick, (), 0, self._pool.shape[0])]  # [9, 2]
        sym = jax.random.randint(k_sym, (), 0, 8)
        points = jnp.where(sym >= 4, points[:, ::-1], points)
        points = points * jnp.stack([jnp.where(sym & 1, -1.0, 1.0), jnp.where(sym & 2, -1.0, 1.0)])
        jittered = points + jax.random.uniform(k_jit, points.shape, jnp.float32,
                                               -c.layout_jitter, c.layout_jitter)
        points = jnp.where(self.layout_ok(jittered[1:], jittered[0]), jittered, points)
        zones = points[1:][permutation(k_perm, NUM_ZONES)]
        return zones, points[0], heading

    def layout_ok(self, zones: jax.Array, robot_xy: jax.Array) -> jax.Array:
        """Whether a layout obeys the placement rules (the config's distances and extents).

        Args:
          zones: float[..., 8, 2] zone centres.
          robot_xy: float[..., 2] robot start.

        Returns:
          bool[...].
        """
        c = self.config
        d2 = jnp.sum((zones[..., :, None, :] - zones[..., None, :, :]) ** 2, -1)
        d2 = jnp.where(jnp.eye(NUM_ZONES, dtype=bool), jnp.inf, d2)
        ok = jnp.all(d2 >= c.zone_spacing**2, axis=(-2, -1))
        ok &= jnp.all(jnp.sum((zones - robot_xy[..., None, :]) ** 2, -1) >= c.robot_clearance**2,
                      axis=-1)
        ok &= jnp.all(jnp.abs(zones) <= c.zone_extent, axis=(-2, -1))
        return ok & jnp.all(jnp.abs(robot_xy) <= c.robot_extent, axis=-1)

    # ------------------------------------------------------------------- physics
    def _clamp_to_walls(self, d: mjx.Data) -> mjx.Data:
        """Frictionless inelastic walls: clamp the centre, drop outward motion."""
        lim = self.config.wall_inner - self.config.robot_radius
        xy = jnp.clip(d.qpos[:2], -lim, lim)
        hi, lo = xy >= lim, xy <= -lim

        def inward(v):
            return jnp.where(hi, jnp.minimum(v, 0.0), jnp.where(lo, jnp.maximum(v, 0.0), v))

        return d.replace(qpos=d.qpos.at[:2].set(xy), qvel=d.qvel.at[:2].set(inward(d.qvel[:2])),
                         qacc=d.qacc.at[:2].set(inward(d.qacc[:2])))

    # --------------------------------------------------------------- observation
    def _observation(self, data: mjx.Data, zones: jax.Array) -> jax.Array:
        """float32[76]: the 12 robot sensors, then the lidar (class docstring)."""
        theta = data.qpos[2]
        cos, sin = jnp.cos(theta), jnp.sin(theta)

        def to_robot(v):  # world (x, y) -> robot frame, R(θ)ᵀ v
            return jnp.stack([cos * v[0] + sin * v[1], -sin * v[0] + cos * v[1]])

        zero = jnp.zeros(1, jnp.float32)
        sensors = jnp.concatenate([
            to_robot(data.qacc[:2]), jnp.full(1, self._gravity, jnp.float32),  # accelerometer
            zero, zero, data.qvel[2:3],                                          # gyro
            to_robot(self._magnetic[:2]), self._magnetic[2:],                     # magnetometer
            to_robot(data.qvel[:2]), zero,                                        # velocimeter
        ])
        return jnp.concatenate([sensors, self._lidar(data.qpos[:2], cos, sin, zones)])

    def _lidar(self, xy: jax.Array, cos: jax.Array, sin: jax.Array,
               zones: jax.Array) -> jax.Array:
        """float32[4 · bins]: pseudo-lidar per colour, colour-major."""
        c = self.config
        n = c.lidar_bins
        rel = zones - xy
        ego_x = cos * rel[:, 0] + sin * rel[:, 1]
        ego_y = -sin * rel[:, 0] + cos * rel[:, 1]
        sensor = jnp.exp(-c.lidar_exp_gain * jnp.hypot(ego_x, ego_y))          # [8]
        pos = (jnp.arctan2(ego_y, ego_x) % (2.0 * math.pi)) * (n / (2.0 * math.pi))
        k = jnp.floor(pos)
        alias = (pos - k)[:, None]
        k = k.astype(jnp.int32)[:, None] % n                                    # [8, 1]
        bins = jnp.arange(n)[None]                                             # [1, n]
        val = jnp.where(bins == k, 1.0, 0.0)
        if c.lidar_alias:
            val = jnp.maximum(val, jnp.where(bins == (k + 1) % n, alias, 0.0))
            val = jnp.maximum(val, jnp.where(bins == (k - 1) % n, 1.0 - alias, 0.0))
        val = val * sensor[:, None]                                             # [8, n]
        return val.reshape(len(PROPOSITIONS), -1, n).max(axis=1).reshape(-1)


def permutation(key: jax.Array, n: int) -> jax.Array:
    """``jax.random.permutation(key, n)``, the same integers, without a sort.

    JAX draws one uint32 per element (from the second key of ``split(key)``) and
    stable-sorts ``arange(n)`` by them (one round for ``n`` < 1600); here each element's
    place is its stable rank among the ``n`` draws, from ``n²`` comparisons: a batched
    sort of 8 elements costs ~3 µs per env step on the CPU, most of a reset.

    Returns:
      int32[n].
    """
    if np.ceil(3 * np.log(max(1, n)) / np.log(np.iinfo(np.uint32).max)) != 1:
        raise ValueError(f"permutation is for 2 <= n < 1600, got {n}")
    draws = jax.random.bits(jax.random.split(key)[1], (n,), jnp.uint32)
    i = jnp.arange(n)
    before = (draws[None, :] < draws[:, None]) | (
        (draws[None, :] == draws[:, None]) & (i[None, :] < i[:, None]))
    rank = jnp.sum(before, axis=1)
    return jnp.zeros(n, jnp.int32).at[rank].set(i.astype(jnp.int32), unique_indices=True)


@functools.lru_cache(maxsize=4)
def layout_pool(size: int, seed: int, zone_extent: float, robot_extent: float,
                zone_spacing: float, robot_clearance: float,
                split: str = "train") -> np.ndarray:
    """Layouts drawn by Safety Gym's placement procedure (NumPy, vectorised).

    As in Safety Gym's `Engine.sample_layout`: the robot first, uniform within
    ±`robot_extent`; then each zone in turn, uniform within ±`zone_extent`,
    tried up to 100 times until it is `zone_spacing` from every placed zone
    and `robot_clearance` from the robot; a layout in which some zone found no
    place is drawn again from scratch.

    Each `split` (`envs_mjx.layout_splits`) has its own random stream, so training
    and test layouts are disjoint (continuous draws from independent streams).

    Returns:
      float32[size, 9, 2]: row 0 the robot start, rows 1-8 the zone centres.
    """
    rng = layout_splits.split_rng(seed, split)
    chunks, total, batch = [], 0, 2048
    rows = np.arange(batch)

    def far(cand: np.ndarray, point: np.ndarray, dist: float) -> np.ndarray:
        d = cand - point[:, None]
        return d[..., 0] ** 2 + d[..., 1] ** 2 >= dist**2

    while total < size:
        robot = rng.uniform(-robot_extent, robot_extent, (batch, 2)).astype(np.float32)
        zones = np.zeros((batch, NUM_ZONES, 2), np.float32)
        ok = np.ones(batch, bool)
        for i in range(NUM_ZONES):
            cand = rng.uniform(-zone_extent, zone_extent, (batch, _PLACEMENT_TRIES, 2))
            cand = cand.astype(np.float32)
            valid = far(cand, robot, robot_clearance)
            for j in range(i):
                valid &= far(cand, zones[:, j], zone_spacing)
            first = np.argmax(valid, axis=1)
            ok &= valid[rows, first]
            zones[:, i] = cand[rows, first]
        chunks.append(np.concatenate([robot[ok, None], zones[ok]], axis=1))
        total += int(ok.sum())
    return np.concatenate(chunks)[:size]


# ----------------------------------------------------------------------------- skills
SKILL_PERP_COEF = 0.05
"""c_per of Eq. 7 (c_v = 1)."""


def zone_skill_sensors(obs: jax.Array) -> jax.Array:
    """What a skill sees, ``float32[..., 12]`` of ``obs[..., 76]``: the robot sensors."""
    return obs[..., :SENSOR_SIZE]


def zone_proposition_sensors(obs: jax.Array) -> jax.Array:
    """What belongs to each colour, ``float32[..., 4, 12 + bins]`` of ``obs[..., 12 + 4 ·
    bins]`` (the base observation, any lidar resolution): the robot sensors and that
    colour's lidar."""
    lidar = obs[..., SENSOR_SIZE:]
    lidar = lidar.reshape(*lidar.shape[:-1], len(PROPOSITIONS), -1)
    robot = jnp.broadcast_to(obs[..., None, :SENSOR_SIZE],
                             (*lidar.shape[:-1], SENSOR_SIZE))
    return jnp.concatenate([robot, lidar], axis=-1)


def zone_skill_position(state: State) -> jax.Array:
    """``float[2]``: the robot's (x, y), whose velocity the skills are rewarded for."""
    return state.pipeline_state.qpos[:2]


def zone_skill_reward(state: State, next_state: State, action: jax.Array, velocity: jax.Array,
                      axis: jax.Array) -> jax.Array:
    """Eq. 7: ``v·axis − 0.05 |v_perp|``, v_perp the component across the unit ``axis``.

    Args:
        state, next_state, action: the step (unused: the reward is the velocity's).
        velocity: ``float[..., 2]``, world-frame velocity over the step (units per second).
        axis: ``float[..., 2]``, the world-frame unit vector to move along.

    Returns:
        ``float32[...]``.
    """
    del state, next_state, action
    v_dir = jnp.sum(velocity * axis, axis=-1)
    v_perp = velocity[..., 0] * axis[..., 1] - velocity[..., 1] * axis[..., 0]
    return (v_dir - SKILL_PERP_COEF * jnp.abs(v_perp)).astype(jnp.float32)


ZONE_SKILLS = SkillSpec(
    checkpoint="zone_primitives",
    train_overrides=frozen(zones=False, walls=False),
    sensors=zone_skill_sensors,
    sensor_size=SENSOR_SIZE,
    planar_position=zone_skill_position,
    reward=zone_skill_reward,
    episode_length=300,
    # App. G.4 (γ 0.998, lr 1e-3, (64, 64), minibatch 256), λ 0.97, 10 epochs; the
    # batch shape chosen for a 2-core CPU.
    ppo=frozen(num_envs=128, rollout_len=64, total_steps=4_000_000, epochs=10,
               minibatches=32, gamma=0.998, gae_lambda=0.97, clip_eps=0.2, ent_coef=0.0,
               vf_coef=0.5, lr=1e-3, lr_schedule="linear", max_grad_norm=0.5,
               policy_hidden=(64, 64), value_hidden=(64, 64), activation="tanh",
               init_log_std=-0.5),
)
"""ZoneEnv's primitive skills (App. G.2, Eq. 7), trained without zones or walls."""


# ----------------------------------------------------------------------------- spec
def _zones_preset(hidden: tuple[int, ...]) -> dict:
    """ZoneEnv, the paper's settings (SPEC.md, App. G.2/G.4): PPO over the primitives,
    γ 0.998, λ 0.97, clip 0.2, 10 epochs, lr 3e-4, minibatch ~1000, entropy 0.003,
    1e7 env steps, 24-d goal vectors, timeout 1000, with MLPs of widths `hidden`."""
    return {
        "env.episode_length": 1000, "env.goal_dim": 24, "env.discrete": True,
        "env.primitives": "zone_primitives",
        "ppo.num_envs": 1024, "ppo.rollout_len": 64, "ppo.total_steps": 10_000_000,
        "ppo.epochs": 10, "ppo.minibatches": 64, "ppo.gamma": 0.998, "ppo.gae_lambda": 0.97,
        "ppo.clip_eps": 0.2, "ppo.ent_coef": 0.003, "ppo.vf_coef": 0.5, "ppo.q_coef": 0.5,
        "ppo.lr": 3e-4, "ppo.lr_schedule": "linear", "ppo.max_grad_norm": 0.5,
        "ppo.policy_hidden": hidden, "ppo.value_hidden": hidden, "ppo.q_hidden": hidden,
        "ppo.seed": 0,
        # 𝒱 (Eq. 5) as shipped: zone-geometry input, sigmoid head, regressed per leg on
        # the discounted returns that the policy's mode obtains; the first step is scored
        # by 𝒱(s, -1, g) too (it chooses routes better than the critic: README, plan quality).
        "goal_value.input": "zones_geometry", "goal_value.head": "sigmoid",
        "goal_value.query": "leg", "goal_value.target": "return",
        "goal_value.rule": "policy_mode", "goal_value.gamma": 0.998,
        "goal_value.first_step": "goal_value",
        "goal_value.hidden": (128, 128), "goal_value.lr": 1e-3, "goal_value.rounds": 96,
        "goal_value.num_envs": 256, "goal_value.length": 1000,
        "goal_value.samples_per_round": 32768, "goal_value.epochs": 4,
        "goal_value.minibatch_size": 512, "goal_value.states_per_leg": 4,
        "goal_value.j0_fraction": 0.5, "goal_value.seed": 1,
        # the danger rule's label model: what each primitive enters within 1-16 steps
        # (the robot's momentum), from walks that keep their primitive (p 0.92) and chase
        # goals with the agent's policy on up to all of their steps; one network for every
        # colour, on the robot's sensors and that colour's lidar
        "next_labels.horizons": (1, 2, 4, 8, 16), "next_labels.every": 10,
        "next_labels.num_envs": 2048, "next_labels.length": 300,
        "next_labels.keep_action": 0.92, "next_labels.toward_goals": 1.0,
        "next_labels.hidden": (256, 256), "next_labels.updates": 6000,
        "next_labels.minibatch_size": 2048, "next_labels.per_proposition": True,
        "checkpoint_every": 20,
    }


def _layout(state: State) -> dict:
    return {"zones": state.info["zones"]}


def _position(state: State) -> jax.Array:
    return state.pipeline_state.qpos[:2]


SPEC = EnvSpec(
    name="zones",
    layout_splits=True,
    description="ZoneEnv: Safety Gym's Point robot among 8 coloured zones (MuJoCo-MJX)",
    # The paper's σ is 0.85. With the shipped agent's critic, σ = 0.85 fires the danger
    # rule ~80 steps from a zone to avoid and the robot often times out detouring;
    # avoidance over 1000 episodes is 0.917 / 0.967 / 0.970 / 0.942 at σ = 0.85 / 0.90 /
    # 0.92 / 0.95 (`python scripts/table3_sigma.py --env zones`). With 1000-step episodes
    # and actions sampled during training, Q(s, g, a) is only regressed for the taken
    # actions: its argmax reaches a single goal in 68 % of episodes where the policy's
    # mode reaches it in 100 % (checkpoints/zones.json), so actions are scored by log π.
    # Discrete action k is one env step of primitive k (evaluation temperature 1.5, the
    # reference's); when avoiding, the robot takes the combined action "s + t" of Fig. 5.
    # Replanning every 10 steps from the current state (Sec. 3.2) leaves the Table 1 rows
    # as they are planning once and saves ≥ 15 % of the steps against a random path on
    # every choice family of `scripts/bench_plans.py --env zones` (planning once: `conj`
    # 11.5 %, `danger` 12.7 %), at 1.2-2.3x a family's wall time there.
    agent=AgentSettings(sigma=0.92, exclusive=True, action_scores="policy",
                        combine_when_avoiding=True, primitive_temperature=1.5,
                        replan_every=10),
    presets=frozen(
        # The paper's (512, 1024, 256) networks, for a GPU (1024 envs).
        zones=frozen(_zones_preset((512, 1024, 256))),
        # The shipped `checkpoints/zones.npz` settings: within an hour on a 2-core CPU.
        # A run of 3e6 env steps with 256 envs reached only ~0.3 on Table 1.
        zones_cpu=frozen(_zones_preset((256, 256))),
    ),
    families=frozen(
        zones_avoidance=TaskFamily("pattern", 1000, "!a U (b & (!c U d))",
                                   frozen(pattern="!{a} U ({b} & (!{c} U {d}))")),
        zones_avoid_more=TaskFamily("pattern", 1000, "F(a & X(!b U c)) & G!d",
                                    frozen(pattern="F({a} & X(!{b} U {c})) & G(!{d})")),
        zones_chaining=TaskFamily("pattern", 2000, "F(a & F(b & F(c & F d)))",
                                  frozen(pattern="F({a} & F({b} & F({c} & F({d}))))")),
        zones_omega_loop=TaskFamily("pattern", 1500, "GF(a & XF b) & G!c",
                                    frozen(pattern="G(F({a} & X(F({b})))) & G(!{c})")),
        zones_omega_stability=TaskFamily("pattern", 1500, "FG a", frozen(pattern="F(G({a}))")),
    ),
    suites=frozen(
        paper=("zones_avoidance", "zones_avoid_more", "zones_chaining"),
        omega=("zones_omega_loop", "zones_omega_stability"),
        avoidance=("zones_avoidance",),
    ),
    position=_position,
    layout=_layout,
    draw="gcrl_ltl.rendering.plotting:draw_zones",
    skills=ZONE_SKILLS,
    proposition_sensors=zone_proposition_sensors,
)
"""ZoneEnv for the rest of the project (`envs_mjx.spec`)."""
