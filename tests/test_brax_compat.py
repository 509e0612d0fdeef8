"""Every registered environment is a plain Brax `Env`: Brax's own training wrappers run on it."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.wrappers import training

import envs_mjx


@pytest.mark.parametrize("name", envs_mjx.names())
def test_brax_training_wrappers_run_on_every_env(name):
    env = training.wrap(envs_mjx.make(name), episode_length=3)
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(0), 2))
    base = envs_mjx.make(name)
    action = (jnp.zeros((2,), jnp.int32) if base.discrete_actions
              else jnp.zeros((2, base.action_size)))
    step = jax.jit(env.step)
    truncated = []
    for _ in range(4):
        state = step(state, action)
        truncated.append(np.asarray(state.info["truncation"]))
    assert state.obs.shape == (2, base.observation_size)
    assert np.isfinite(np.asarray(state.obs)).all()
    # Brax's EpisodeWrapper truncates after 3 steps and AutoResetWrapper restarts the episode
    assert truncated[2].all() and not truncated[3].any()
