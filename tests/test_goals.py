"""EpisodeWrapper and GoalEnv on LetterWorld: termination vs truncation, auto-reset."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_mjx.letters import LetterWorld
from gcrl_ltl.goal_values.goals import GoalEnv
from gcrl_ltl.rl.wrappers import FINAL_OBS, GOAL, LABELS, RNG, STEPS, TRUNCATION, EpisodeWrapper

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
# 'a' two cells right of the start (0, 0); 'b' far away.
LAYOUT = [
    "..a....",
    ".......",
    ".......",
    "...b...",
    ".......",
    ".......",
    "....a.b",
]


@pytest.fixture(scope="module")
def env():
    return LetterWorld()


def start_on_layout(genv: GoalEnv, env: LetterWorld, goal: int, agent=(0, 0), seed=0):
    base = env.make_state(env.parse_layout(LAYOUT), jnp.array(agent))
    return genv.start(genv.with_goal(base, goal), jax.random.PRNGKey(seed))


def test_sizes_and_goal_vectors(env):
    genv = GoalEnv(env, 75)
    assert genv.base_observation_size == 637 and genv.goal_size == 49
    assert genv.observation_size == 686 and genv.action_size == 4
    assert genv.propositions == env.propositions
    assert genv.goal_vectors.shape == (12, 49) and genv.goal_vectors.dtype == jnp.float32
    np.testing.assert_array_equal(GoalEnv(env, 75).goal_vectors, genv.goal_vectors)
    assert not np.allclose(GoalEnv(env, 75, goal_seed=1).goal_vectors, genv.goal_vectors)
    assert GoalEnv(env, 75, goal_dim=24).goal_size == 24
    state = jax.jit(genv.reset)(jax.random.PRNGKey(0))
    assert state.obs.shape == (686,)
    np.testing.assert_array_equal(state.obs[637:], genv.goal_vectors[state.info[GOAL]])
    base = state.obs[:637]
    both = genv.goal_observation(jnp.stack([base, base]), jnp.array([3, 5]))
    assert both.shape == (2, 686)
    np.testing.assert_array_equal(both[1, 637:], genv.goal_vectors[5])
    np.testing.assert_array_equal(genv.goal_observation(base, jnp.arange(12))[:, :637],
                                  jnp.broadcast_to(base, (12, 637)))


def test_reaching_goal_terminates_with_reward(env):
    genv = GoalEnv(env, 75)
    step = jax.jit(genv.step)
    state = start_on_layout(genv, env, goal=0)
    state = step(state, jnp.int32(RIGHT))
    assert float(state.done) == 0 and float(state.reward) == 0 and int(state.info[STEPS]) == 1
    np.testing.assert_array_equal(state.info[FINAL_OBS], state.obs)
    before = state
    state = step(state, jnp.int32(RIGHT))
    assert float(state.done) == 1 and float(state.reward) == 1
    assert float(state.info[TRUNCATION]) == 0 and int(state.info[STEPS]) == 0
    assert bool(state.info[LABELS][0]) and state.info[LABELS].sum() == 1
    # final_obs: the goal-reaching state (agent on 'a' at (0, 2)), before the reset.
    final = np.asarray(state.info[FINAL_OBS])
    assert final[12 * 49 + 2] == 1 and final[:637].reshape(13, 7, 7)[0, 0, 2] == 1
    np.testing.assert_array_equal(final[637:], genv.goal_vectors[0])
    np.testing.assert_array_equal(final[:637], env.step(before, jnp.int32(RIGHT)).obs)
    # ... and a fresh episode: new layout, unsolved goal.
    assert not np.array_equal(state.info["letter_map"], env.parse_layout(LAYOUT))
    assert not bool(env.labels(state)[state.info[GOAL]])
    np.testing.assert_array_equal(state.obs[637:], genv.goal_vectors[state.info[GOAL]])


def test_timeout_truncates_without_reward(env):
    genv = GoalEnv(env, 4)
    step = jax.jit(genv.step)
    state = start_on_layout(genv, env, goal=1)  # 'b' is far
    for action in [DOWN, UP, DOWN]:
        state = step(state, jnp.int32(action))
        assert float(state.done) == 0
    state = step(state, jnp.int32(UP))
    assert float(state.done) == 1 and float(state.info[TRUNCATION]) == 1
    assert float(state.reward) == 0 and int(state.info[STEPS]) == 0
    assert float(state.info[FINAL_OBS][12 * 49 + 0]) == 1  # back at (0, 0) before reset


def test_reaching_on_last_step_is_termination(env):
    genv = GoalEnv(env, 2)
    state = start_on_layout(genv, env, goal=0)
    step = jax.jit(genv.step)
    state = step(step(state, jnp.int32(RIGHT)), jnp.int32(RIGHT))
    assert float(state.done) == 1 and float(state.reward) == 1
    assert float(state.info[TRUNCATION]) == 0


def test_auto_reset_draws_fresh_layouts_and_goals(env):
    genv = GoalEnv(env, 3)
    b = 32
    state = jax.jit(jax.vmap(genv.reset))(jax.random.split(jax.random.PRNGKey(0), b))
    labels = jax.jit(jax.vmap(env.labels))
    assert not np.asarray(labels(state))[np.arange(b), state.info[GOAL]].any()
    step = jax.jit(jax.vmap(genv.step))
    layouts = {m.tobytes() for m in np.asarray(state.info["letter_map"])}
    goals = [np.asarray(state.info[GOAL])]
    for t in range(9):
        prev = state
        state = step(state, jnp.full((b,), t % 4, jnp.int32))
        done = np.asarray(state.done) > 0
        kept = ~done
        np.testing.assert_array_equal(np.asarray(state.info["letter_map"])[kept],
                                      np.asarray(prev.info["letter_map"])[kept])
        for m in np.asarray(state.info["letter_map"])[done]:
            layouts.add(m.tobytes())
        goals.append(np.asarray(state.info[GOAL])[done])
        unsolved = ~np.asarray(labels(state))[np.arange(b), state.info[GOAL]]
        assert unsolved[done].all()
        np.testing.assert_array_equal(np.asarray(state.info[FINAL_OBS])[kept],
                                      np.asarray(state.obs)[kept])
    assert len(layouts) > 3 * b  # every timeout brought a new layout
    assert len(np.unique(np.concatenate(goals))) == 12


def test_resample_mode_keeps_going_with_new_goal(env):
    genv = GoalEnv(env, 75, on_reach="resample")
    state = start_on_layout(genv, env, goal=0)
    step = jax.jit(genv.step)
    state = step(step(state, jnp.int32(RIGHT)), jnp.int32(RIGHT))
    assert float(state.reward) == 1 and float(state.done) == 0
    assert int(state.info[STEPS]) == 2 and int(state.info[GOAL]) != 0
    np.testing.assert_array_equal(state.info["agent"], [0, 2])  # no reset
    np.testing.assert_array_equal(state.obs[637:], genv.goal_vectors[state.info[GOAL]])
    # the episode ends only on timeout
    short = GoalEnv(env, 2, on_reach="resample")
    state = start_on_layout(short, env, goal=0)
    step = jax.jit(short.step)
    state = step(step(state, jnp.int32(RIGHT)), jnp.int32(RIGHT))
    assert float(state.reward) == 1 and float(state.done) == 1
    assert float(state.info[TRUNCATION]) == 1


def test_goal_props_restricts_goals(env):
    genv = GoalEnv(env, 5, goal_props=["c", 4])
    goals = jax.jit(jax.vmap(genv.reset))(jax.random.split(jax.random.PRNGKey(2), 64)).info[GOAL]
    assert set(np.asarray(goals).tolist()) == {2, 4}
    np.testing.assert_array_equal(genv.goal_props, [2, 4])


def test_single_goal_that_holds_at_reset_redraws_layout():
    env = LetterWorld(start_on_empty=False, clean_paths=False)
    genv = GoalEnv(env, 5, goal_props=[0])
    states = jax.jit(jax.vmap(genv.reset))(jax.random.split(jax.random.PRNGKey(0), 64))
    assert not np.asarray(jax.jit(jax.vmap(env.labels))(states))[:, 0].any()


def test_episode_wrapper_generic_hooks(env):
    wenv = EpisodeWrapper(env, 3)
    state = jax.jit(wenv.reset)(jax.random.PRNGKey(0))
    assert set(state.info) >= {STEPS, TRUNCATION, FINAL_OBS, RNG}
    maps = [np.asarray(state.info["letter_map"])]
    step = jax.jit(wenv.step)
    for _ in range(3):
        state = step(state, jnp.int32(UP))
    assert float(state.done) == 1 and float(state.info[TRUNCATION]) == 1
    assert not np.array_equal(np.asarray(state.info["letter_map"]), maps[0])
    with pytest.raises(ValueError):
        EpisodeWrapper(env, 0)
    with pytest.raises(ValueError):
        GoalEnv(env, 5, on_reach="stop")
