"""EpisodeWrapper.batch_step: resets only for the episodes that end, the states of vmap(step)."""

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Wrapper

from envs_mjx.letters import LetterWorld
from envs_mjx.zones import ZoneEnv
from gcrl_ltl.goal_values.goals import GoalEnv
from gcrl_ltl.rl.wrappers import STEPS, EpisodeWrapper, batched_step


def _run(step, states, actions):
    def body(s, a):
        s = step(s, a)
        return s, s
    return jax.jit(lambda s: jax.lax.scan(body, s, actions)[1])(states)


def _assert_same_states(a, b):
    assert jax.tree.structure(a) == jax.tree.structure(b)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def _desync(states, length, seed):
    steps = jax.random.randint(jax.random.PRNGKey(seed), states.done.shape, 0, length)
    return states.replace(info={**states.info, STEPS: steps.astype(jnp.int32)})


def test_zone_env_batch_step_equals_vmapped_step_when_few_and_many_episodes_end():
    env, num, length = EpisodeWrapper(ZoneEnv(), 6), 32, 6
    states = _desync(jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), num)),
                     length, 1)
    actions = jax.random.uniform(jax.random.PRNGKey(2), (14, num, 2), jnp.float32, -1.0, 1.0)
    each = _run(jax.vmap(env.step), states, actions)
    _assert_same_states(_run(env.batch_step, states, actions), each)
    ended = np.asarray(each.done).sum(1)
    slots = env.reset_slots(num)
    assert slots == 4 and (ended > slots).any() and ((ended > 0) & (ended <= slots)).any()


def test_goal_env_batch_step_equals_vmapped_step_with_goals_resampled_on_reach():
    env, num = GoalEnv(LetterWorld(), 9, on_reach="resample"), 24
    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(3), num))
    actions = jax.random.randint(jax.random.PRNGKey(4), (20, num), 0, env.action_size)
    _assert_same_states(_run(env.batch_step, states, actions),
                        _run(jax.vmap(env.step), states, actions))


def test_batched_step_uses_batch_step_only_for_the_episode_wrapper_itself():
    inner = EpisodeWrapper(LetterWorld(), 5)
    assert batched_step(inner) == inner.batch_step
    outer = Wrapper(inner)  # Brax's Wrapper forwards attributes: outer.batch_step is inner's
    assert batched_step(outer) != inner.batch_step
    num = 4
    states = jax.vmap(outer.reset)(jax.random.split(jax.random.PRNGKey(5), num))
    actions = jnp.zeros((3, num), jnp.int32)
    _assert_same_states(_run(batched_step(outer), states, actions),
                        _run(jax.vmap(outer.step), states, actions))
