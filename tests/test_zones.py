"""ZoneEnv: jit/vmap smoke test, sensors vs MuJoCo, lidar bins, labels, layout rules."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from envs_mjx.zones import FAR, PROPOSITIONS, ZoneEnv, ZoneEnvConfig, default_config

BATCH = 32


@pytest.fixture(scope="module")
def env() -> ZoneEnv:
    return ZoneEnv()


@pytest.fixture(scope="module")
def step(env):
    return jax.jit(env.step)


def _far_zones() -> np.ndarray:
    return np.full((8, 2), FAR, np.float32)


_RUNNERS: dict = {}


def _run(env, state, actions):
    """Scans `env.step` over actions [T, ...] (vmapped if the state is batched).

    Returns the final state and qpos [T, ...]. Compiled once per env and batching.
    """
    batched = state.obs.ndim == 2
    if (env, batched) not in _RUNNERS:
        step = jax.vmap(env.step) if batched else env.step

        def body(s, a):
            s = step(s, a)
            return s, s.pipeline_state.qpos
        _RUNNERS[env, batched] = jax.jit(lambda s, a: jax.lax.scan(body, s, a))
    return _RUNNERS[env, batched](state, actions)


def test_config_defaults_and_overrides():
    assert default_config() == ZoneEnvConfig()
    env = ZoneEnv(zones=False, walls=False)
    assert not env.config.zones and not env.config.walls
    assert ZoneEnv(default_config(), n_substeps=4).dt == pytest.approx(0.008)
    with pytest.raises(ValueError):
        ZoneEnvConfig(integrator="rk4")
    with pytest.raises(dataclasses.FrozenInstanceError):
        default_config().zones = False  # type: ignore[misc]


def test_api(env):
    assert env.propositions == PROPOSITIONS == ("j", "r", "w", "y")
    assert env.observation_size == 76 and env.action_size == 2 and env.backend == "mjx"
    assert env.dt == pytest.approx(0.02)
    assert jax.eval_shape(env.reset, jax.random.PRNGKey(0)).obs.shape == (76,)


def test_vmapped_random_steps_no_nans(env):
    keys = jax.random.split(jax.random.PRNGKey(0), BATCH)
    state = jax.jit(jax.vmap(env.reset))(keys)
    assert state.obs.shape == (BATCH, 76)
    actions = jax.random.uniform(jax.random.PRNGKey(1), (300, BATCH, 2), minval=-1.5, maxval=1.5)
    final, qpos = _run(env, state, actions)
    assert bool(jnp.isfinite(final.obs).all()) and bool(jnp.isfinite(qpos).all())
    assert float(final.done.sum()) == 0.0 and float(jnp.abs(final.reward).sum()) == 0.0
    assert float(jnp.abs(qpos[..., :2]).max()) <= 2.3 + 1e-6           # walls
    assert float(jnp.abs(qpos[-1, :, :2] - qpos[0, :, :2]).max()) > 0.1  # it moves
    assert final.info["zones"].shape == (BATCH, 8, 2)
    assert jax.vmap(env.labels)(final).shape == (BATCH, 4)


def test_sensors_match_mujoco(env):
    actions = np.random.default_rng(0).uniform(-1, 1, (100, 2)).astype(np.float32)
    state, _ = _run(env, env.reset(jax.random.PRNGKey(3)), jnp.asarray(actions))
    d = state.pipeline_state
    model = mujoco.MjModel.from_xml_string(env.mjcf())
    model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.ctrl[:] = np.asarray(d.qpos), np.asarray(d.qvel), d.ctrl
    mujoco.mj_forward(model, data)
    mine = env._observation(d.replace(qacc=jnp.asarray(data.qacc, jnp.float32)),
                            state.info["zones"])[:12]
    np.testing.assert_allclose(np.asarray(mine), data.sensordata, rtol=1e-4, atol=1e-4)
    # The magnetometer carries the heading: (-0.5 sin θ, -0.5 cos θ, 0).
    theta = float(d.qpos[2])
    np.testing.assert_allclose(np.asarray(state.obs[6:9]),
                               [-0.5 * math.sin(theta), -0.5 * math.cos(theta), 0], atol=1e-5)


def test_physics_matches_mujoco(env):
    """MJX tracks MuJoCo (C) on the same model (C's implicitfast also handles the
    servo's force clamp, hence a tolerance; see the module notes)."""
    actions = np.random.default_rng(1).uniform(-1, 1, (10, 2)).astype(np.float32)
    actions = np.repeat(actions, 10, axis=0)  # held for 10 env steps
    state = env.reset_to(None, _far_zones(), jnp.zeros(2), jnp.float32(0.3))
    _, qpos = _run(env, state, jnp.asarray(actions))
    model, data = env.mj_model, mujoco.MjData(env.mj_model)
    data.qpos[2] = 0.3
    ref = []
    for a in actions:
        data.ctrl[:] = a
        mujoco.mj_step(model, data, nstep=env.config.n_substeps)
        ref.append(data.qpos.copy())
    err = np.abs(np.asarray(qpos) - np.array(ref))
    assert err[:, :2].max() < 0.05 and err[:, 2].max() < 0.15


def test_turn_rate_and_speed(env):
    """Steady turn rate 0.3 a / 0.095 rad/s (no dead zone), top speed 0.015 / 0.01 m/s."""
    turns = jnp.asarray([0.02, 0.1, 0.5])

    def run(a):
        state = env.reset_to(None, _far_zones(), jnp.zeros(2), jnp.float32(0))
        return _run(env, state, jnp.tile(a, (100, 1)))[1]

    qpos = np.asarray(jax.vmap(run)(jnp.stack([jnp.zeros(3), turns], -1)))
    rate = (qpos[:, -1, 2] - qpos[:, 49, 2]) / (50 * env.dt)
    np.testing.assert_allclose(rate, 0.3 * np.asarray(turns) / 0.095, rtol=0.02)
    qpos = np.asarray(run(jnp.asarray([1.0, 0.0])))
    speed = (qpos[-1, 0] - qpos[-11, 0]) / (10 * env.dt)
    assert speed == pytest.approx(1.5 * (1 - math.exp(-2.0 * 0.01 / 0.00519)), rel=0.02)


def _obs_with_zone(env, index: int, rel: tuple[float, float], heading: float = 0.0):
    zones = _far_zones()
    robot = np.array([0.3, -0.2], np.float32)
    zones[index] = robot + np.asarray(rel, np.float32)
    return np.asarray(env.reset_to(None, zones, robot, jnp.float32(heading)).obs)


def test_lidar_straight_ahead_lights_bin_0(env):
    obs = _obs_with_zone(env, 0, (1.0, 0.0))  # colour j, 1.0 ahead
    lidar = obs[12:].reshape(4, 16)
    expected = np.zeros((4, 16))
    expected[0, 0] = expected[0, 15] = math.exp(-1.0)  # alias: bearing at bin 0's start
    np.testing.assert_allclose(lidar, expected, atol=1e-6)


def test_lidar_bearing_colour_and_heading(env):
    # Colour r (zones 2, 3), bearing 90° + 11.25° (middle of bin 4), distance 2, robot
    # heading π/2: the zone is at world angle π + 11.25°.
    heading, bearing, dist = math.pi / 2, math.radians(90 + 11.25), 2.0
    world = heading + bearing
    obs = _obs_with_zone(env, 3, (dist * math.cos(world), dist * math.sin(world)), heading)
    lidar = obs[12:].reshape(4, 16)
    s = math.exp(-dist)
    expected = np.zeros((4, 16))
    expected[1, 4], expected[1, 3], expected[1, 5] = s, 0.5 * s, 0.5 * s
    np.testing.assert_allclose(lidar, expected, atol=1e-5)
    # A zone to the right (bearing -90° = 270°) lights bin 12, and the nearer of
    # two zones of a colour wins.
    zones = _far_zones()
    zones[6], zones[7] = (0.0, -0.5), (0.0, -1.5)  # colour y
    lidar = np.asarray(env.reset_to(None, zones, jnp.zeros(2), jnp.float32(0)).obs)[12:]
    assert lidar.reshape(4, 16)[3, 12] == pytest.approx(math.exp(-0.5), abs=1e-5)
    assert lidar.reshape(4, 16)[3, 11] == pytest.approx(math.exp(-0.5), abs=1e-5)


def test_labels_on_hand_placed_layout(env):
    zones = np.array([[-1.5, -1.5], [1.5, -1.5], [-1.5, 0.0], [1.5, 0.0],
                      [-1.5, 1.5], [1.5, 1.5], [0.0, -1.5], [0.0, 1.5]], np.float32)
    cases = {(1.5, 1.3): (False, False, True, False),     # 0.2 from w (zone 5)
             (0.0, -1.25): (False, False, False, True),   # 0.25 from y: on the edge
             (-1.5, 0.26): (False, False, False, False),  # 0.26 from r
             (0.0, 0.0): (False, False, False, False)}
    for robot, expected in cases.items():
        state = env.reset_to(None, zones, jnp.asarray(robot), jnp.float32(1.0))
        assert tuple(np.asarray(env.labels(state))) == expected, robot


def test_layout_rules_over_many_resets(env):
    n = 2048
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(7), n))
    zones = np.asarray(states.info["zones"], np.float64)
    qpos = np.asarray(states.pipeline_state.qpos, np.float64)
    robot, heading = qpos[:, :2], qpos[:, 2]
    pair = np.linalg.norm(zones[:, :, None] - zones[:, None], axis=-1) + np.eye(8) * 10
    assert pair.min() >= 1.1 - 1e-6
    assert np.linalg.norm(zones - robot[:, None], axis=-1).min() >= 0.95 - 1e-6
    assert np.abs(zones).max() <= 1.95 + 1e-6 and np.abs(robot).max() <= 2.1 + 1e-6
    assert heading.min() >= 0 and heading.max() < 2 * math.pi
    assert bool(np.asarray(env.layout_ok(states.info["zones"], states.pipeline_state.qpos[:, :2]))
                .all())
    # Layouts vary: distinct, spread over the arena, colours not tied to places.
    assert len(np.unique(np.round(zones[:, 0], 4), axis=0)) > 0.95 * n
    assert np.abs(zones.reshape(n, 4, 2, 2).mean(axis=(0, 2))).max() < 0.1
    assert np.abs(robot.mean(0)).max() < 0.1
    assert np.all(np.asarray(states.obs[:, :12])[:, [0, 1, 3, 4, 5, 9, 10, 11]] == 0)


def test_walls_clamp(env):
    for walls in (True, False):
        env = env if walls else ZoneEnv(walls=False)
        state = env.reset_to(None, _far_zones(), jnp.asarray([2.0, 0.0]), jnp.float32(0.0))
        final, qpos = _run(env, state, jnp.tile(jnp.asarray([1.0, 0.0]), (100, 1)))
        x = float(qpos[-1, 0])
        if walls:
            assert x == pytest.approx(2.3, abs=1e-6)
            assert float(final.pipeline_state.qvel[0]) == 0.0
            assert float(final.obs[0]) == 0.0 and float(final.obs[9]) == 0.0  # acc, vel
        else:
            assert x > 2.5


def test_nan_guard(env, step):
    state = env.reset(jax.random.PRNGKey(0))
    bad = state.replace(pipeline_state=state.pipeline_state.replace(
        qvel=jnp.asarray([jnp.nan, 0.0, 0.0])))
    out = step(bad, jnp.zeros(2))
    assert float(out.done) == 1.0 and bool(jnp.all(out.obs == 0))
    assert float(step(state, jnp.zeros(2)).done) == 0.0


def test_no_zones():
    env = ZoneEnv(zones=False, walls=False)
    state = env.reset(jax.random.PRNGKey(0))
    assert np.all(np.asarray(state.obs[12:]) == 0)
    assert not bool(env.labels(state).any())


def test_under_episode_wrapper(env):
    from gcrl_ltl.rl.wrappers import STEPS, EpisodeWrapper

    wrapped = EpisodeWrapper(env, episode_length=3)
    state = jax.jit(jax.vmap(wrapped.reset))(jax.random.split(jax.random.PRNGKey(0), 4))
    zones0 = state.info["zones"]
    step = jax.jit(jax.vmap(wrapped.step))
    for _ in range(3):
        state = step(state, jnp.ones((4, 2)))
    assert np.all(np.asarray(state.info[STEPS]) == 0) and np.all(np.asarray(state.done) == 1)
    assert not np.allclose(np.asarray(zones0), np.asarray(state.info["zones"]))  # fresh layout
