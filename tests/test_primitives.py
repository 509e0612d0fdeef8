"""Primitive skills: commands, Eq. 7 / Eq. 8 rewards, training episodes, the discrete-action
wrapper (4 primitives or 16 mixes), weights."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_mjx
from envs_mjx import ant16rooms as ant
from envs_mjx.zones import FAR, ZONE_SKILLS, ZoneEnv, zone_skill_reward
from gcrl_ltl.rl import nn
from gcrl_ltl.rl.wrappers import STEPS
from gcrl_ltl.training import checkpoint as ck
from gcrl_ltl.training import primitives as P


@pytest.fixture(scope="module")
def policy():
    return P.load_primitives()[0]


# ----------------------------------------------------------------------------- commands
def test_commands_and_axes():
    np.testing.assert_array_equal(P.single_commands(), np.eye(4))
    mixes = P.mix_commands()
    assert mixes.shape == (16, 4)
    np.testing.assert_allclose(mixes[1:].sum(1), 1.0)
    np.testing.assert_array_equal(mixes[[1, 2, 4, 8]], np.eye(4))
    assert P.command_names(mixes)[:6] == ["none", "up", "down", "up+down", "left", "up+left"]
    axes = np.asarray(P.command_axis(mixes))
    s = 1 / np.sqrt(2)
    np.testing.assert_allclose(axes[[1, 2, 4, 8]], P.AXES, atol=1e-7)
    np.testing.assert_allclose(axes[[5, 6, 9, 10]], [[s, s], [-s, s], [s, -s], [-s, -s]],
                               atol=1e-6)
    np.testing.assert_allclose(axes[[0, 3, 12, 15]], 0.0)
    np.testing.assert_allclose(axes[7], [0, 1], atol=1e-7)  # up + down + left = left


# ----------------------------------------------------------------------------- rewards
def test_zone_reward_eq7_signs_and_units():
    v = jnp.asarray([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, -2.0], [0.5, 0.5]])
    axis = jnp.asarray(P.AXES)[jnp.asarray([0, 1, 2, 3, 2])]
    np.testing.assert_allclose(np.asarray(zone_skill_reward(None, None, None, v, axis)),
                               [1.0, -1.0, -0.05, 2.0, 0.5 - 0.025], rtol=1e-6)


def test_ant_reward_eq8_terms():
    env = ant.Ant16Rooms(maze=False)
    s = env.reset_to(None, jnp.zeros(2))
    v = jnp.asarray([1.0, 0.0])
    for k, expected in enumerate((1.0, -1.0, 0.0, 0.0)):  # moving +x at 1 m/s
        r = ant.ant_skill_reward(s, s, jnp.zeros(8), v, jnp.asarray(P.AXES[k]))
        assert float(r) == pytest.approx(expected + ant.HEALTHY_REWARD)
    up = jnp.asarray(P.AXES[0])
    assert float(ant.ant_skill_reward(s, s, jnp.full(8, 2.0), v, up)) == pytest.approx(
        2.0 - 8 * ant.CTRL_COST)                        # actions clipped to ±1
    forces = ant.external_forces(s.pipeline_state)
    pushed = s.replace(pipeline_state=s.pipeline_state.tree_replace(
        {"_impl.cfrc_ext": jnp.full_like(forces, -3.0)}))
    n = forces.size
    assert float(ant.ant_skill_reward(s, pushed, jnp.zeros(8), v, up)) == pytest.approx(
        2.0 - n * ant.CONTACT_COST)                     # forces clipped to ±1
    fallen = s.replace(done=jnp.ones(()))
    assert float(ant.ant_skill_reward(s, fallen, jnp.zeros(8), v, up)) == pytest.approx(1.0)


def test_ant_training_env_rewards_the_commanded_direction():
    """Through the training env's transition (no physics): the torso moved +x at 1 m/s."""
    base = ant.Ant16Rooms(**ant.ANT_SKILLS.train_overrides)
    env = P.PrimitiveTrainingEnv(base, ant.ANT_SKILLS, commands=P.mix_commands())
    assert env.observation_size == 31 and env.episode_length == 1000
    s0 = base.reset_to(None, jnp.zeros(2))
    s1 = base.reset_to(None, jnp.asarray([base.dt, 0.0]))
    s = 1 / np.sqrt(2)
    for row, v_dir in ((1, 1.0), (2, -1.0), (4, 0.0), (8, 0.0), (5, s), (10, -s), (3, 0.0)):
        state = s0.replace(info={P.DIRECTION: jnp.int32(row)})
        nxt, reward, term = env.transition(state, s1, jnp.zeros(8), jax.random.PRNGKey(0))
        assert float(reward) == pytest.approx(v_dir + 1.0, abs=1e-5), row
        assert not bool(term)
        np.testing.assert_array_equal(np.asarray(nxt.obs[27:]), P.mix_commands()[row])
        np.testing.assert_allclose(np.asarray(nxt.obs[:27]),
                                   np.asarray(ant.ant_skill_sensors(s1.obs)))


def test_ant_skill_sensors_are_proprioception():
    obs = jnp.arange(29, dtype=jnp.float32)
    sensors = np.asarray(ant.ant_skill_sensors(obs))
    assert sensors.shape == (27,) and ant.ANT_SKILLS.sensor_size == 27
    np.testing.assert_array_equal(sensors[:16], np.arange(2, 18))      # no x, y
    np.testing.assert_allclose(sensors[16:], 0.1 * np.arange(18, 29), rtol=1e-6)


@pytest.mark.parametrize("spec", [s for s in envs_mjx.specs() if s.skills is not None],
                         ids=lambda s: s.name)
def test_skill_sensors_ignore_features_appended_to_the_env_obs(spec):
    """The goal-conditioned env hands the primitives ``obs ⊕ goal``: the sensors read the
    same values as from the env's own observation."""
    size = envs_mjx.make(spec.name).observation_size
    obs = jax.random.normal(jax.random.PRNGKey(1), (2, size))
    extended = jnp.concatenate([obs, jnp.full((2, 24), 7.0)], axis=-1)
    sensors = np.asarray(spec.skills.sensors(obs))
    assert sensors.shape == (2, spec.skills.sensor_size)
    np.testing.assert_array_equal(np.asarray(spec.skills.sensors(extended)), sensors)


# ----------------------------------------------------------------------------- ZoneEnv skills
def test_zone_obs_and_actions_broadcast(policy):
    obs = jax.random.normal(jax.random.PRNGKey(0), (3, 76))
    inp = P.skill_obs(ZONE_SKILLS, obs, jnp.eye(4)[jnp.asarray([0, 2, 3])])
    assert inp.shape == (3, 16)
    np.testing.assert_array_equal(np.asarray(inp[:, 12:]), np.eye(4)[[0, 2, 3]])
    np.testing.assert_array_equal(np.asarray(inp[:, :12]), np.asarray(obs[:, :12]))
    all4 = P.command_actions(policy, ZONE_SKILLS, obs, P.single_commands(), temperature=1.5)
    assert all4.shape == (3, 4, 2) and float(jnp.abs(all4).max()) <= 1.0
    for k in range(4):
        one = P.skill_action(policy, ZONE_SKILLS, obs, jnp.eye(4)[k], 1.5)
        np.testing.assert_allclose(np.asarray(one), np.asarray(all4[:, k]), atol=1e-6)


def test_committed_zone_primitives_act_as_before(policy):
    """The ZoneEnv actions are the old code's: clip(T · clip(MLP(sensors ⊕ one-hot), ±1), ±1)."""
    obs = 2.0 * jax.random.normal(jax.random.PRNGKey(3), (64, 76))
    inp = jnp.concatenate([jnp.repeat(obs[:, None, :12], 4, 1),
                           jnp.broadcast_to(jnp.eye(4), (64, 4, 4))], -1)
    ref = jnp.clip(1.5 * jnp.clip(nn.apply(policy, inp, "tanh"), -1, 1), -1, 1)
    env = P.PrimitiveActionEnv(ZoneEnv(), policy, temperature=1.5)
    assert env.skills is ZONE_SKILLS
    np.testing.assert_array_equal(np.asarray(env.primitive_actions(obs)), np.asarray(ref))
    unit = jnp.clip(nn.apply(policy, inp, "tanh"), -1, 1)
    expected = np.clip(1.5 * np.asarray(unit[:, 0] + unit[:, 3]), -1, 1)
    got = jax.jit(env.combined_action)(obs, jnp.int32(0), jnp.int32(3))
    np.testing.assert_allclose(np.asarray(got), expected, atol=1e-6)


def test_torque_mix_is_the_weighted_sum_of_singles(policy):
    obs = jax.random.normal(jax.random.PRNGKey(1), (5, 76))
    mixes = P.mix_commands()
    got = P.command_actions(policy, ZONE_SKILLS, obs, mixes, 1.0, mix="torque")
    singles = P.command_actions(policy, ZONE_SKILLS, obs, P.single_commands(), 1.0)
    np.testing.assert_allclose(np.asarray(got),
                               np.clip(np.einsum("ck,nka->nca", mixes, singles), -1, 1),
                               atol=1e-6)
    with pytest.raises(ValueError):
        P.command_actions(policy, ZONE_SKILLS, obs, mixes, mix="sum")


def test_zone_training_env_reward_and_obs():
    env = P.PrimitiveTrainingEnv(ZoneEnv(**ZONE_SKILLS.train_overrides), ZONE_SKILLS)
    assert env.observation_size == 16 and not env.discrete_actions
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    assert state.obs.shape == (16,) and 0 <= int(state.info[STEPS]) < 300
    assert int(np.argmax(np.asarray(state.obs[12:]))) == int(state.info[P.DIRECTION])
    base = env.env
    step = jax.jit(env.step)
    for k, sign in ((0, 1.0), (1, -1.0), (2, -0.05), (3, -0.05)):  # moving +x at 1 m/s
        s0 = base.reset_to(None, np.full((8, 2), FAR, np.float32), jnp.zeros(2), jnp.float32(0))
        s0 = s0.replace(pipeline_state=s0.pipeline_state.replace(qvel=jnp.asarray([1.0, 0, 0])),
                        obs=P.skill_obs(ZONE_SKILLS, s0.obs, jnp.eye(4)[k]),
                        info={**s0.info, P.DIRECTION: jnp.int32(k)})
        s1 = step(env.start(s0, jax.random.PRNGKey(1)), jnp.zeros(2))
        v = float(s1.pipeline_state.qpos[0]) / base.dt
        assert 0.9 < v < 1.0  # damped a little over one step
        assert float(s1.reward) == pytest.approx(sign * v, rel=1e-4)


def test_training_env_switches_command():
    env = P.PrimitiveTrainingEnv(ZoneEnv(**ZONE_SKILLS.train_overrides), ZONE_SKILLS,
                                 switch_prob=1.0)
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 16))
    after = jax.jit(jax.vmap(env.step))(states, jnp.zeros((16, 2)))
    changed = np.asarray(after.info[P.DIRECTION]) != np.asarray(states.info[P.DIRECTION])
    assert changed.any() and np.all(np.argmax(np.asarray(after.obs[:, 12:]), -1)
                                    == np.asarray(after.info[P.DIRECTION]))


def test_discrete_wrapper_moves_along_axes(policy):
    env = P.PrimitiveActionEnv(ZoneEnv(), policy, temperature=1.5)
    assert env.action_size == 4 and env.discrete_actions
    assert env.propositions == ("j", "r", "w", "y") and env.observation_size == 76
    zones = np.full((8, 2), FAR, np.float32)

    def run(heading, k):
        state = env.reset_to(None, zones, jnp.zeros(2), heading)

        def body(s, _):
            return env.step(s, k), None
        return jax.lax.scan(body, state, None, length=50)[0].pipeline_state.qpos[:2]

    headings = jnp.linspace(0, 2 * np.pi, 8, endpoint=False)
    ks = jnp.arange(4)
    xy = np.asarray(jax.jit(jax.vmap(jax.vmap(run, (0, None)), (None, 0)))(headings, ks))
    progress = np.einsum("khd,kd->kh", xy, P.AXES)     # [4 directions, 8 headings]
    drift = np.abs(np.einsum("khd,kd->kh", xy, P.AXES[:, ::-1]))
    # 50 steps (1 s) from rest, including the turn: 0.2-0.8 along the axis.
    assert progress.min() > 0.15 and progress.mean() > 0.5, progress
    assert drift.mean() < 0.5 * progress.mean(), drift
    # A continuous step with the combined action also runs jitted.
    s = env.reset_to(None, zones, jnp.zeros(2), jnp.float32(0))
    a = env.combined_action(s.obs, jnp.int32(0), jnp.int32(2))
    assert env.step_continuous(s, a).obs.shape == (76,)


def test_mixed_action_set(policy):
    env = P.PrimitiveActionEnv(ZoneEnv(), policy, 1.0, commands=P.mix_commands(), mix="torque")
    assert env.action_size == 16
    obs = jax.random.normal(jax.random.PRNGKey(2), (76,))
    acts = env.primitive_actions(obs)
    assert acts.shape == (16, 2)
    np.testing.assert_allclose(np.asarray(acts[0]), 0.0)                # no primitive
    single = env.primitive_actions(obs)[jnp.asarray([1, 2, 4, 8])]
    np.testing.assert_allclose(np.asarray(acts[5]), np.clip(0.5 * (single[0] + single[2]),
                                                            -1, 1), atol=1e-6)


# ----------------------------------------------------------------------------- weights
def test_save_load_roundtrip(tmp_path, policy):
    path = tmp_path / "prims"
    P.save_primitives(path, policy, ZONE_SKILLS, ZoneEnv(), {"note": "test"})
    loaded, meta = P.load_primitives(path)
    assert meta["directions"] == list(P.DIRECTIONS) and meta["note"] == "test"
    assert meta["kind"] == P.KIND and meta["observation_size"] == 16
    for a, b in zip(jax.tree.leaves(loaded), jax.tree.leaves(policy), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    ck.save_checkpoint(tmp_path / "other", {"policy": policy}, {"kind": "agent"})
    with pytest.raises(ck.CheckpointMismatchError):
        P.load_primitives(tmp_path / "other")


def test_committed_weights_small_and_described():
    npz, js = ck.paths(P.DEFAULT_CHECKPOINT)
    assert npz.stat().st_size + js.stat().st_size < 1_000_000
    meta = ck.read_metadata(P.DEFAULT_CHECKPOINT)
    assert meta["observation_size"] == 16 and meta["episode_length"] == 300
    steady = meta["velocities"]["temperature_1.0_from_step_50"]
    assert all(steady[name]["v_dir"] > 1.0 for name in P.DIRECTIONS)


ANT_CHECKPOINT = P.CHECKPOINT_DIR / ant.ANT_SKILLS.checkpoint


@pytest.mark.skipif(not ck.paths(ANT_CHECKPOINT)[0].exists(), reason="Ant primitives not trained")
def test_committed_ant_primitives_move():
    meta = ck.read_metadata(ANT_CHECKPOINT)
    assert meta["observation_size"] == 31 and meta["action_size"] == 8
    acting = ant.SPEC.presets["ant16rooms"]["env.primitive_temperature"]  # as the agent acts
    steady = meta["velocities"][f"temperature_{acting}_from_step_50"]
    for name in P.DIRECTIONS:  # >= 0.5 m/s along the axis, little drift, few falls
        assert steady[name]["v_dir"] >= 0.5, (name, steady[name])
        assert steady[name]["v_perp_abs"] < 0.5 * steady[name]["v_dir"]
        assert steady[name]["done"] < 0.1
    env = P.PrimitiveActionEnv.from_checkpoint(ant.Ant16Rooms(), ANT_CHECKPOINT)
    assert env.action_size == (16 if meta["action_set"] == "mixes" else 4)


def test_velocity_summary_averages_the_directional_commands():
    per = {"none": {"v_dir": 0.0, "v_perp_abs": 0.9, "done": 1.0},           # no direction:
           "up+down": {"v_dir": 0.0, "v_perp_abs": 0.8, "done": 1.0},        # left out
           "up": {"v_dir": 1.0, "v_perp_abs": 0.2, "done": 0.0},
           "down+left": {"v_dir": 2.0, "v_perp_abs": 0.4, "done": 0.5},
           "up+down+left": {"v_dir": 3.0, "v_perp_abs": 0.6, "done": 0.25}}  # moves +y
    summary = P.summarize_velocities(per)
    assert summary == {"commands": 3, "v_dir": 2.0, "v_perp_abs": 0.4, "done": 0.25,
                       "done_max": 0.5}
    with pytest.raises(ValueError, match="no command with a direction"):
        P.summarize_velocities({"none": per["none"], "left+right": per["up+down"]})
    with pytest.raises(ValueError, match="unknown direction"):
        P.summarize_velocities({"up+sideways": per["up"]})


def test_skill_ppo_config():
    cfg = P.skill_ppo_config(ZONE_SKILLS, seed=3)
    assert cfg.total_steps == 4_000_000 and cfg.policy_hidden == (64, 64) and cfg.seed == 3
    assert P.skill_ppo_config(ant.ANT_SKILLS, 1000).total_steps == 1000
    assert P.skills_of(ZoneEnv) is ZONE_SKILLS and P.skills_of(ant.Ant16Rooms) is ant.ANT_SKILLS
    # the training-only overrides are env config fields; the Ant's end an episode where
    # a fall begins (the brace rule's thresholds), and its skills are evaluated without them
    strict = dataclasses.replace(ant.default_config(), **ant.ANT_SKILLS.train_overrides,
                                 **ant.ANT_SKILLS.train_only_overrides)
    assert strict.min_up == 0.9 and strict.healthy_z == (0.2, 0.75)
    assert ant.SPEC.agent.brace == (strict.min_up, strict.healthy_z[1])
    assert "min_up" not in ant.ANT_SKILLS.train_overrides and not ZONE_SKILLS.train_only_overrides


@pytest.mark.slow
def test_training_smoke():
    cfg = P.skill_ppo_config(ZONE_SKILLS, total_steps=2 * 8 * 16)
    cfg = dataclasses.replace(cfg, num_envs=8, rollout_len=16, minibatches=2, epochs=1)
    env = ZoneEnv(**ZONE_SKILLS.train_overrides)
    policy, log = P.train_primitives(env, ZONE_SKILLS, cfg, log_every=1)
    assert log["env_steps"] == 256 and policy[0]["w"].shape == (16, 64)


ANT_CPU_CHECKPOINT = P.CHECKPOINT_DIR / "ant_primitives_cpu"


@pytest.mark.skipif(not ck.paths(ANT_CPU_CHECKPOINT)[0].exists(),
                    reason="no CPU-trained Ant primitives")
def test_the_cpu_trained_ant_primitives_walk_each_way():
    # Re-run, not read off the sidecar: 4 starts of 120 steps per direction.
    policy, meta = P.load_primitives(ANT_CPU_CHECKPOINT)
    skills = P.skills_of(ant.Ant16Rooms)
    env = ant.Ant16Rooms(**dict(skills.train_overrides))
    steady = P.evaluate_primitives(policy, skills, env, steps=120, warmups=(50,), num_envs=4,
                                   commands=P.single_commands())[50]
    recorded = meta["velocities"]["temperature_1.0_from_step_50"]
    for name in P.DIRECTIONS:
        assert steady[name]["v_dir"] >= 0.5, (name, steady[name])
        assert recorded[name]["v_dir"] >= 0.5, (name, recorded[name])


def test_env_and_ppo_overrides_of_the_skills_cli_are_refused_in_one_line():
    config = ant.default_config()
    assert P._parse_fields(config, ["min_up=0.9", "healthy_z=[0.2,0.75]"]) == {
        "min_up": 0.9, "healthy_z": (0.2, 0.75)}
    for bad, message in (("bogus=1", "a field of Ant16RoomsConfig"), ("min_up", "FIELD=VALUE"),
                         ("min_up=high", "min_up takes a float"),
                         ("healthy_z=0.2", "healthy_z takes a tuple in JSON")):
        with pytest.raises(SystemExit, match=message):
            P._parse_fields(config, [bad])
    with pytest.raises(SystemExit, match="num_envs takes a int"):
        P._parse_overrides(P.skill_ppo_config(ant.ANT_SKILLS), ["num_envs=many"])
