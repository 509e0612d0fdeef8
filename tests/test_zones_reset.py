"""ZoneEnv's reset draws exactly what it drew with ``jax.random.permutation``."""

import jax
import numpy as np
import pytest

from envs_mjx.zones import NUM_ZONES, ZoneEnv, permutation


@pytest.mark.parametrize("make_key", [jax.random.PRNGKey, jax.random.key])
def test_permutation_is_jax_random_permutation(make_key):
    keys = jax.vmap(make_key)(np.arange(2000))
    for n in (2, NUM_ZONES, 13):
        ours = jax.jit(jax.vmap(lambda k, n=n: permutation(k, n)))(keys)
        ref = jax.jit(jax.vmap(lambda k, n=n: jax.random.permutation(k, n)))(keys)
        np.testing.assert_array_equal(ours, ref)


def test_permutation_keeps_the_stable_order_of_equal_draws(monkeypatch):
    monkeypatch.setattr(jax.random, "bits", lambda key, shape, dtype: np.array(
        [5, 3, 5, 3, 1], np.uint32))
    np.testing.assert_array_equal(permutation(jax.random.PRNGKey(0), 5), [4, 1, 3, 0, 2])


def reference_sample_layout(env, rng):
    """``ZoneEnv.sample_layout`` as committed before, with ``jax.random.permutation``."""
    import math

    import jax.numpy as jnp

    c = env.config
    k_pick, k_sym, k_jit, k_perm, k_head = jax.random.split(rng, 5)
    heading = jax.random.uniform(k_head, (), jnp.float32, 0.0, 2.0 * math.pi)
    points = env._pool[jax.random.randint(k_pick, (), 0, env._pool.shape[0])]
    sym = jax.random.randint(k_sym, (), 0, 8)
    points = jnp.where(sym >= 4, points[:, ::-1], points)
    points = points * jnp.stack([jnp.where(sym & 1, -1.0, 1.0), jnp.where(sym & 2, -1.0, 1.0)])
    jittered = points + jax.random.uniform(k_jit, points.shape, jnp.float32,
                                           -c.layout_jitter, c.layout_jitter)
    points = jnp.where(env.layout_ok(jittered[1:], jittered[0]), jittered, points)
    zones = points[1:][jax.random.permutation(k_perm, NUM_ZONES)]
    return zones, points[0], heading


def test_sample_layout_is_unchanged():
    env = ZoneEnv()
    keys = jax.random.split(jax.random.PRNGKey(7), 512)
    got = jax.jit(jax.vmap(env.sample_layout))(keys)
    want = jax.jit(jax.vmap(lambda k: reference_sample_layout(env, k)))(keys)
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a, b)
