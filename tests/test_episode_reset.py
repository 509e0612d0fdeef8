"""EpisodeWrapper.step_batch (resets only the ended episodes) against the vmapped step."""

import jax
import jax.numpy as jnp
import numpy as np

from envs_mjx.letters import LetterWorld
from envs_mjx.zones import ZoneEnv
from gcrl_ltl.goal_values.goals import GoalEnv
from gcrl_ltl.rl.wrappers import (
    FINAL_OBS,
    STEPS,
    TRUNCATION,
    EpisodeWrapper,
    batched_step,
    lookahead_step,
)

BATCH, STEPS_RUN = 32, 12


def staggered(env: EpisodeWrapper, seed: int = 0):
    """A batch of first states whose step counters are spread over the episode, so
    that a few episodes end at every step."""
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(seed), BATCH))
    steps = jax.random.randint(jax.random.PRNGKey(seed + 1), (BATCH,), 0, env.episode_length)
    return states.replace(info={**states.info, STEPS: steps.astype(jnp.int32)})


def run_both(env: EpisodeWrapper, actions: jax.Array, max_resets: int):
    """The scans of ``jax.vmap(env.step)`` and of ``env.step_batch``; the episodes ended."""
    def scan(step):
        body = lambda s, a: (step(s, a), step(s, a).done.sum())  # noqa: E731
        return jax.jit(lambda s: jax.lax.scan(body, s, actions))(staggered(env))

    (dense, ended), (sparse, _) = scan(jax.vmap(env.step)), scan(
        lambda s, a: env.step_batch(s, a, max_resets))
    return dense, sparse, np.asarray(ended)


def assert_same_states(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        x, y = np.asarray(x), np.asarray(y)
        if np.issubdtype(x.dtype, np.floating):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-6)
        else:
            np.testing.assert_array_equal(x, y)


def test_step_batch_equals_the_vmapped_step_on_letterworld_goals():
    """GoalEnv on LetterWorld (fresh letter maps and goals, step info keys): the same
    states in steps where the ended episodes exceed `max_resets` (the fallback) and in
    steps where they do not."""
    env = GoalEnv(LetterWorld(), 6)
    actions = jax.random.randint(jax.random.PRNGKey(2), (STEPS_RUN, BATCH), 0, 4)
    dense, sparse, ended = run_both(env, actions, 4)
    assert (ended > 4).any() and ((ended > 0) & (ended <= 4)).any()
    assert_same_states(dense, sparse)


def test_step_batch_equals_the_vmapped_step_on_zoneenv():
    """ZoneEnv's fresh layouts (MJX data, lidar) through the gather-reset-scatter."""
    env = EpisodeWrapper(ZoneEnv(), 10)
    actions = jax.random.uniform(jax.random.PRNGKey(3), (STEPS_RUN, BATCH, 2), minval=-1.0,
                                 maxval=1.0)
    dense, sparse, ended = run_both(env, actions, 3)
    assert ((ended > 0) & (ended <= 3)).any() and (ended > 3).any()
    assert_same_states(dense, sparse)


def test_step_without_reset_is_the_steps_outcome():
    env = GoalEnv(LetterWorld(), 3)
    state = staggered(env)
    actions = jnp.zeros((BATCH,), jnp.int32)
    stepped = jax.jit(jax.vmap(env.step))(state, actions)
    ahead = jax.jit(lookahead_step(env))(state, actions)
    assert float(stepped.done.sum()) > 0
    for key in (FINAL_OBS, TRUNCATION):
        np.testing.assert_array_equal(ahead.info[key], stepped.info[key])
    np.testing.assert_array_equal(ahead.reward, stepped.reward)
    np.testing.assert_array_equal(ahead.done, stepped.done)
    np.testing.assert_array_equal(ahead.obs, stepped.info[FINAL_OBS])   # not reset
    assert jax.tree.structure(ahead) == jax.tree.structure(stepped)


def test_batched_step_of_a_bare_env_is_its_vmapped_step():
    env = LetterWorld()
    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), 4))
    actions = jnp.arange(4, dtype=jnp.int32)
    assert_same_states(batched_step(env)(states, actions), jax.vmap(env.step)(states, actions))
