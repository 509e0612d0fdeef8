"""scripts/bench_envs.py: the reset breakdown's stand-in resets build states that the
episode wrapper can select between, and the draws' timer runs."""

import sys
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import bench_envs as bench  # noqa: E402

from envs_mjx.zones import ZoneEnv  # noqa: E402
from gcrl_ltl.rl.wrappers import EpisodeWrapper  # noqa: E402


def _shapes(tree):
    return jax.tree.map(lambda x: (np.shape(x), np.asarray(x).dtype), tree)


def test_the_stand_in_resets_have_the_real_resets_structure():
    env = ZoneEnv()
    key = jax.random.PRNGKey(0)
    real = EpisodeWrapper(env, 5).reset(key)
    for cls in (bench._FixedLayoutReset, bench._ConstantReset):
        state = cls(env, 5).reset(key)
        assert jax.tree.structure(state) == jax.tree.structure(real)
        assert _shapes(state) == _shapes(real)
    # the fixed layout's observation is built, not zeros
    assert np.abs(np.asarray(bench._FixedLayoutReset(env, 5).reset(key).obs)).sum() > 0


def test_the_draws_are_timed_per_env():
    ns = bench.time_draws(batch=4, steps=2, seed=0, repeats=1)
    assert set(ns) >= {"env.reset", "env.sample_layout"}
    assert all(np.isfinite(v) and v > 0 for v in ns.values())
