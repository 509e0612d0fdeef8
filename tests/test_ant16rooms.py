"""Ant16Rooms: maze geometry, the Brax ant model, reset noise, labels, walls that block, done.

All physics runs through one compiled, vmapped scan (`physics` fixture): MJX's
Ant step takes ~20 s to compile on a CPU.
"""

from __future__ import annotations

import copy
import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from envs_mjx import ant16rooms as A
from envs_mjx.ant16rooms import Ant16Rooms, Ant16RoomsConfig

STEPS = 120


@pytest.fixture(scope="module")
def env() -> Ant16Rooms:
    return Ant16Rooms()


# ----------------------------------------------------------------------------- geometry
def test_geometry():
    walls, obstacles = A.wall_boxes(), A.obstacle_boxes()
    assert walls.shape == (66, 4) and obstacles.shape == (2, 4)
    np.testing.assert_allclose(obstacles, [[0, 9, 1, 1], [27, 18, 1, 1]])
    centres = A.room_centres()
    assert centres.shape == (16, 2) and A.PROPOSITIONS[4 * 2 + 3] == "room_2_3"
    np.testing.assert_allclose(centres[4 * 2 + 3], [27, 18])
    # walls 1 thick on the lines -4, 5, 14, 23, 32; doors 4 wide at 9k ± 2 in inner walls
    for line in A.WALL_LINES:
        on_line = walls[(walls[:, 0] == line) & (walls[:, 2] == 0.5)]
        assert len(on_line) in (5, 9)  # inner walls: 5 pieces around 4 doors; outer: 9
    inner = np.array([5.0, 14.0, 23.0])
    door_centres = np.stack(np.meshgrid(inner, 9.0 * np.arange(4)), -1).reshape(-1, 2)
    for xy in (door_centres, door_centres[:, ::-1]):
        assert not A.inside_boxes(xy, margin=1.9).any()       # 2 to each door post
        assert A.inside_boxes(xy, margin=2.01).all()
    solid = np.stack([np.full(4, 5.0), 9.0 * np.arange(4) + 3.0], -1)  # beside each door
    assert A.inside_boxes(solid).all() and A.inside_boxes(solid[:, ::-1]).all()
    outer = np.asarray([[-4.0, 0.0], [32.0, 9.0], [0.0, -4.0], [18.0, 32.0]])
    assert A.inside_boxes(outer).all()
    free = centres[[i for i in range(16) if i not in (4, 11)]]
    assert not A.inside_boxes(free, margin=3.4).any()
    assert A.inside_boxes(centres[[4, 11]]).all()
    assert set(A.maze_layout()) == {"walls", "obstacles", "rooms"}


def test_model_is_brax_ant(env):
    ours, brax = env.mj_model, A.brax_ant_model()
    assert (ours.nq, ours.nv, ours.nu) == (brax.nq, brax.nv, brax.nu) == (15, 14, 8)
    for field in ("body_mass", "body_inertia", "body_pos"):
        np.testing.assert_allclose(getattr(ours, field)[1:], getattr(brax, field)[1:], rtol=1e-6)
    for field in ("jnt_range", "dof_damping", "dof_armature"):
        np.testing.assert_allclose(getattr(ours, field), getattr(brax, field), rtol=1e-6)
    np.testing.assert_allclose(ours.actuator_gear, brax.actuator_gear)
    np.testing.assert_array_equal(ours.actuator_trnid, brax.actuator_trnid)
    np.testing.assert_allclose(A.INIT_QPOS, brax.numeric("init_qpos").data, atol=1e-7)
    assert ours.opt.timestep == brax.opt.timestep == 0.01
    assert ours.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP


def test_config_and_api(env):
    assert A.default_config() == Ant16RoomsConfig()
    assert env.propositions == A.PROPOSITIONS and len(env.propositions) == 16
    assert env.observation_size == 29 and env.action_size == 8 and env.backend == "mjx"
    assert env.dt == pytest.approx(0.05) and env.goal_dim == 24
    assert jax.eval_shape(env.reset, jax.random.PRNGKey(0)).obs.shape == (29,)
    with pytest.raises(ValueError):
        Ant16RoomsConfig(colliders="legs")
    with pytest.raises(dataclasses.FrozenInstanceError):
        env.config.maze = False  # type: ignore[misc]
    boxes = mujoco.mjtGeom.mjGEOM_BOX
    assert (env.mj_model.geom_type == boxes).sum() == 68
    assert (Ant16Rooms(maze=False).mj_model.geom_type == boxes).sum() == 0


def test_achieved_goals_are_torso_places_and_rooms_their_centres(env):
    from gcrl_ltl.goal_values.goals import GoalEnv

    genv = GoalEnv(env, 10, goal_space="achieved")
    np.testing.assert_allclose(genv.goal_vectors, A.room_centres() / A.ROOM_PITCH)
    obs = jax.jit(env.reset)(jax.random.PRNGKey(3)).obs
    start = genv.goal_vectors[A.PROPOSITIONS.index("room_0_0")]
    assert np.abs(np.asarray(genv.achieved_goal(obs)) - start).max() <= 0.1 / A.ROOM_PITCH
    # a state at a room's centre achieves that room's goal, wherever the room is
    xy = jnp.asarray(A.room_centres()[A.PROPOSITIONS.index("room_2_1")])
    at = jax.jit(env.reset_to)(jax.random.PRNGKey(0), xy)
    np.testing.assert_allclose(genv.achieved_goal(at.obs),
                               genv.goal_vectors[A.PROPOSITIONS.index("room_2_1")], atol=0.012)


def test_broad_phase_keeps_every_touching_box(env):
    """MJX checks only the `max_geom_pairs` torso-box pairs whose bounding spheres are
    nearest: exact while no more boxes' bounding spheres reach the torso's anywhere."""
    m = env.mj_model
    box = m.geom_type == mujoco.mjtGeom.mjGEOM_BOX
    torso = m.geom("torso_geom").id
    xs = np.arange(-4.5, 32.5, 0.1)
    xy = np.stack(np.meshgrid(xs, xs), -1).reshape(-1, 2)
    xy = xy[~A.inside_boxes(xy, margin=0.25)]
    gap = (np.linalg.norm(xy[:, None] - m.geom_pos[box][:, :2], axis=-1)
           - m.geom_rbound[box] - m.geom_rbound[torso])
    assert (gap <= 0).sum(axis=1).max() <= env.config.max_geom_pairs


# ----------------------------------------------------------------------------- resets, labels
def test_reset_noise_within_bounds(env):
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 512))
    qpos, qvel = np.asarray(states.pipeline_state.qpos), np.asarray(states.pipeline_state.qvel)
    assert np.abs(qpos[:, :2]).max() <= 0.1 and np.abs(qpos[:, :2]).max() > 0.09
    assert np.abs(qpos[:, 7:15] - A.INIT_QPOS[7:15]).max() <= 0.1
    lift = qpos[:, 2] - A.INIT_QPOS[2]  # never into the floor
    assert lift.min() >= 0.0 and lift.max() <= 0.1 and 0.04 < lift.mean() < 0.06
    np.testing.assert_allclose(np.linalg.norm(qpos[:, 3:7], axis=1), 1.0, rtol=1e-5)
    assert 0.09 < qvel.std() < 0.11 and abs(qvel.mean()) < 0.01
    obs = np.asarray(states.obs)
    np.testing.assert_allclose(obs[:, :2], qpos[:, :2] / 9.0, rtol=1e-6)
    np.testing.assert_allclose(obs[:, 2:], np.concatenate([qpos[:, 2:], qvel], 1), rtol=1e-6)
    assert states.done.sum() == 0 and states.reward.sum() == 0


def test_the_ant_stands_after_a_noisy_reset(env):
    # torques 0 for 60 steps (3 s): the ant settles on its legs; with the height's noise
    # drawn into the floor too, 14.8 % of 512 starts fell (48 % of those below 0.5)
    n = 256
    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(1), n))
    step = jax.jit(jax.vmap(env.step))
    fell = np.zeros(n, bool)
    for _ in range(60):
        states = step(states, jnp.zeros((n, 8)))
        fell |= np.asarray(states.done) > 0
    assert fell.mean() < 0.04


def test_training_starts_are_drawn_among_the_given_rooms():
    # the default keeps the paper's single start and its key stream; more rooms are drawn
    # uniformly per entry, so a repeated room weighs more
    rooms = ((0, 1), (0, 1), (0, 1), (3, 3))
    env = Ant16Rooms(start_rooms=rooms)
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 400))
    xy = np.asarray(states.pipeline_state.qpos[:, :2])
    near = np.linalg.norm(xy[:, None] - np.array([[9.0, 0.0], [27.0, 27.0]]), axis=-1) <= 0.15
    assert near.any(axis=1).all()
    assert 0.65 < near[:, 0].mean() < 0.85  # (0, 1) is 3 of the 4 entries
    assert Ant16Rooms(start_rooms=[[1, 1]]).config.start_rooms == ((1, 1),)  # as JSON gives
    assert Ant16RoomsConfig(start_rooms=(1, 2)).start_rooms == ((1, 2),)  # one bare pair


@pytest.mark.parametrize("rooms, message", [
    (((1, 0),), "not a room without an obstacle"),
    (((0, 4),), "not a room without an obstacle"),
    ((), "give at least one"),
    ((0, 1, 2), "must be \\(row, column\\) pairs"),
    ("ab", "must be \\(row, column\\) pairs"),
])
def test_bad_start_rooms_are_refused(rooms, message):
    with pytest.raises(ValueError, match=message):
        Ant16RoomsConfig(start_rooms=rooms)


def test_labels_at_room_centres_only(env):
    centres = A.room_centres()

    @jax.jit
    def labels(xy):
        return jax.vmap(lambda p: env.labels(env.reset_to(None, p)))(xy)

    np.testing.assert_array_equal(np.asarray(labels(jnp.asarray(centres))), np.eye(16, dtype=bool))
    angle = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = np.stack([np.cos(angle), np.sin(angle)], 1)
    np.testing.assert_array_equal(np.asarray(labels(jnp.asarray(centres + 0.95 * ring))),
                                  np.eye(16, dtype=bool))
    assert not np.asarray(labels(jnp.asarray(centres + 1.05 * ring))).any()
    assert not np.asarray(labels(jnp.asarray([[4.5, 4.5], [20.0, 3.0], [-3.0, 30.0]]))).any()


# ----------------------------------------------------------------------------- physics
# (start x, y), constant force (x, y, z) on the torso in units of the ant's weight (the
# lift makes the feet slide instead of tipping the ant over), what it tests
CASES = (
    ((2.0, 3.0), (1.0, 0.0, 0.8)),    # 0: into the wall x = 5 beside the door (face at 4.5)
    ((2.0, 0.0), (1.0, 0.0, 0.8)),    # 1: through the door at y = 0 into room (0, 1)
    ((0.0, 6.0), (0.0, 1.0, 0.8)),    # 2: into the obstacle of room (1, 0) from below (face 8)
    ((2.0, 9.0), (-1.0, 0.0, 0.8)),   # 3: into the same obstacle from the right (face x = 1)
    ((-1.0, 0.0), (-1.0, 0.0, 0.8)),  # 4: into the outer wall x = -4 (face at -3.5)
    ((0.0, 0.0), (0.0, 0.0, 0.0)),    # 5: idle
    ((0.0, 0.0), (0.0, 0.0, 0.0)),    # 6: starts at z = 1.5: unhealthy
    ((0.0, 0.0), (0.0, 0.0, 0.0)),    # 7: starts with NaN velocities
)


@pytest.fixture(scope="module")
def physics(env):
    """Trajectories of `CASES` under a constant force on the torso and zero actions:
    ``(qpos [8, T, 15], done [8, T], final obs [8, 29])``, one jit of the vmapped step."""
    weight = float(env.mj_model.body_subtreemass[1] * 9.81)
    xy = jnp.asarray([c[0] for c in CASES], jnp.float32)
    force = jnp.asarray([c[1] for c in CASES], jnp.float32) * weight
    states = jax.vmap(env.reset_to, (None, 0))(None, xy)
    data = states.pipeline_state
    qpos = data.qpos.at[6, 2].set(1.5)
    qvel = data.qvel.at[7].set(jnp.nan)
    xfrc = data.xfrc_applied.at[:, 1, :3].set(force)
    states = states.replace(pipeline_state=data.replace(qpos=qpos, qvel=qvel, xfrc_applied=xfrc))

    @jax.jit
    def run(s):
        def body(s, _):
            s = jax.vmap(env.step)(s, jnp.zeros((len(CASES), 8)))
            return s, (s.pipeline_state.qpos, s.done)
        final, (q, d) = jax.lax.scan(body, s, None, length=STEPS)
        return q.swapaxes(0, 1), d.swapaxes(0, 1), final.obs

    return jax.device_get(run(states))


def _until_done(qpos, done):
    """qpos of the steps before the first done (the episode's part)."""
    end = int(np.argmax(done)) if done.any() else len(done)
    return qpos[:end]


def test_walls_and_obstacles_block_the_torso(physics):
    qpos, done, _ = physics
    r = 0.25 - 0.03  # torso radius less the soft contact's transient penetration
    for case, axis, face, sign in ((0, 0, 4.5, 1), (2, 1, 8.0, 1), (3, 0, 1.0, -1),
                                   (4, 0, -3.5, -1)):
        q = _until_done(qpos[case], done[case])
        assert len(q) == STEPS, f"case {case} fell over"
        reach = sign * q[:, axis]
        assert reach.max() <= sign * face - r, (case, reach.max())
        assert reach[-1] >= sign * face - 0.25 - 0.05, (case, reach[-1])  # pressed against it


def test_door_lets_the_torso_through(physics):
    qpos, done, _ = physics
    q = _until_done(qpos[1], done[1])
    assert q[:, 0].max() > 6.0 and np.abs(q[:, 1]).max() < 1.0


def test_idle_unhealthy_and_nan(physics):
    qpos, done, obs = physics
    assert not done[5].any() and np.isfinite(qpos[5]).all()
    assert np.abs(qpos[5, -1, :2]).max() < 0.2 and 0.2 < qpos[5, -1, 2] < 1.0
    assert done[6, 0] == 1.0                        # z = 1.5 after the first step
    assert done[7].all() and np.all(obs[7] == 0.0)  # NaN physics: done, obs zeroed


def test_min_up_ends_episodes_of_a_tilted_torso(env):
    # up_axis_z of a torso turned about x by 0, 45, 90 and 180 degrees: 1, cos 45°, 0, -1
    angles = np.radians([0.0, 45.0, 90.0, 180.0])
    quats = np.stack([np.cos(angles / 2), np.sin(angles / 2), 0 * angles, 0 * angles], 1)
    np.testing.assert_allclose(A.up_axis_z(jnp.asarray(quats)), [1, np.sqrt(0.5), 0, -1],
                               atol=1e-6)
    strict = copy.copy(env)
    strict.config = dataclasses.replace(env.config, min_up=0.9)
    data = env.reset_to(None, jnp.zeros(2)).pipeline_state
    tilted = data.replace(qpos=data.qpos.at[3:7].set(jnp.asarray(quats[1], jnp.float32)))
    assert bool(env.healthy(tilted)) and bool(env.healthy(data))  # default: no limit
    assert not bool(strict.healthy(tilted)) and bool(strict.healthy(data))


def test_plot_ant16rooms(tmp_path):
    from gcrl_ltl.rendering.plotting import plot_ant16rooms

    xy = np.stack([np.linspace(0, 18, 50), np.zeros(50)], 1)
    path = plot_ant16rooms(A.maze_layout(), xy, tmp_path / "maze.png", "F room_0_2")
    assert (tmp_path / "maze.png").stat().st_size > 1000 and path.endswith("maze.png")
    plot_ant16rooms({}, xy, tmp_path / "default.png")


def test_the_cpu_trained_agent_takes_the_route_without_the_obstacle():
    # φ1 = F(room_0_2 | room_2_0) from room (0, 0): the way to (2, 0) passes the obstacle of
    # room (1, 0), and the learned 𝒱 makes the planner choose (0, 2). Success is the
    # monitor's verdict on the 4 trajectories (the 200-episode rate is 0.73, the sidecar's).
    from gcrl_ltl import LTLAgent

    agent = LTLAgent.load("ant16rooms_cpu")
    result = agent.run("F(room_0_2 | room_2_0)", episodes=4, seed=0)
    first = {p.prefix[0].describe(p.props).split()[1] for p in result.plans if p.prefix}
    assert first == {"room_0_2"}, first
    assert result.success.sum() >= 1, result.success


PHI1 = "F(room_0_2 | room_2_0)"
PHI2 = "F((room_0_2 | room_2_0) & F room_2_2)"


@pytest.mark.parametrize("agent_name, formula", [
    ("ant16rooms_gpu", PHI1), ("ant16rooms_gpu_s1", PHI1), ("ant16rooms_gpu_s2", PHI1),
    ("ant16rooms_gpu", PHI2), ("ant16rooms_gpu_s1", PHI2),
    ("ant16rooms_gpu_h100", PHI1), ("ant16rooms_gpu_h100", PHI2),
    ("ant16rooms_upright", PHI1), ("ant16rooms_upright", PHI2)])
def test_the_gpu_trained_values_route_past_no_obstacle(agent_name, formula):
    # The shipped training seeds (seed 0 retrained alone on an H100, and over the upright
    # primitives): from noisy starts in room (0, 0) their learned 𝒱 sends the plans by
    # room (0, 2), not by
    # (2, 0), whose way passes the obstacle of room (1, 0). Seed 2 sends φ2 by (2, 0)
    # (its −log 𝒱 of the two routes: 8.84 against 8.87), the one miss
    # (docs/ant16rooms.md, *A 𝒱 fitted on more legs*). Plans only.
    import jax

    from gcrl_ltl import LTLAgent

    agent = LTLAgent.load(agent_name)
    starts = jax.vmap(agent.env.reset)(jax.random.split(jax.random.key(0), 8))
    plans = agent.make_plans([formula] * 8, starts.obs)
    first = {p.prefix[0].describe(p.props).split()[1] for p in plans}
    assert first == {"room_0_2"}, first


def test_the_gpu_trained_agent_reaches_a_second_room():
    # φ2 = F((room_0_2 | room_2_0) & F room_2_2): two rooms away, then two more, within
    # 2000 steps (the CPU agent never gets there). Success is the monitor's verdict on the
    # 4 trajectories (the 200-episode rates are in docs/ant16rooms.md).
    from gcrl_ltl import LTLAgent

    agent = LTLAgent.load("ant16rooms")  # the env's name stands for its shipped agent
    assert agent.setup.env.config.start_rooms == (A.START_ROOM,)  # the paper's start
    result = agent.run(PHI2, episodes=4, seed=0, timeout=2000)
    assert result.success.sum() >= 2, result.success


def test_the_brace_rule_sends_zero_torques_while_the_body_tips():
    # The brace is the env's default; set to fire at every step (any height above 1 cm
    # counts as rising) the ant gets zero torques and stays where it starts, set never to
    # fire it walks as without the rule.
    from gcrl_ltl import LTLAgent

    default = LTLAgent.load("ant16rooms")
    assert default.setup.brace == A.SPEC.agent.brace is not None
    runs = {brace: LTLAgent.load("ant16rooms", brace=brace).run(PHI2, episodes=2, seed=0,
                                                                timeout=150)
            for brace in [False, (-1.0, 100.0), (-1.0, 0.01)]}
    np.testing.assert_array_equal(runs[False].positions, runs[(-1.0, 100.0)].positions)
    travelled = {b: np.linalg.norm(r.positions[:, -1] - r.positions[:, 0], axis=-1)
                 for b, r in runs.items()}
    assert (travelled[False] > 1.5).all() and (travelled[(-1.0, 0.01)] < 0.5).all(), travelled
