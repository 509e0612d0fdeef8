"""LetterWorld: jit/vmap smoke tests, layouts, moves, labels, observation layout."""

import dataclasses
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_mjx
from envs_mjx.letters import LetterWorld, LetterWorldConfig

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
LAYOUT = [
    "a.b....",
    ".......",
    "..c....",
    ".......",
    ".......",
    ".......",
    "......a",
]


@pytest.fixture(scope="module")
def env():
    return LetterWorld()


@pytest.fixture(scope="module")
def batch(env):
    keys = jax.random.split(jax.random.PRNGKey(0), 64)
    return jax.jit(jax.vmap(env.reset))(keys)


def clean_paths(letter_map: np.ndarray, start: tuple[int, int]) -> bool:
    """LTL2Action's check: every cell reached from start without crossing letters."""
    n = letter_map.shape[0]
    seen, todo = {start}, [start]
    while todo:
        r, c = todo.pop()
        if letter_map[r, c] >= 0 and (r, c) != start:
            continue
        for dr, dc in [(-1, 0), (1, 0), (0, -1), (0, 1)]:
            nxt = ((r + dr) % n, (c + dc) % n)
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return len(seen) == n * n


def test_sizes_and_names(env):
    assert env.propositions == tuple("abcdefghijkl")
    assert env.observation_size == 637
    assert env.action_size == 4
    state = env.reset(jax.random.PRNGKey(0))
    assert state.obs.shape == (637,) and state.obs.dtype == jnp.float32
    assert state.pipeline_state is None
    assert state.info["letter_map"].shape == (7, 7) and state.info["agent"].shape == (2,)


def test_jit_reset_step(env):
    state = jax.jit(env.reset)(jax.random.PRNGKey(1))
    nxt = jax.jit(env.step)(state, jnp.int32(RIGHT))
    assert float(nxt.reward) == 0.0 and float(nxt.done) == 0.0
    assert nxt.obs.shape == (637,)
    np.testing.assert_array_equal(nxt.info["letter_map"], state.info["letter_map"])


def test_vmap_64_layouts(batch):
    maps = np.asarray(batch.info["letter_map"])
    agents = np.asarray(batch.info["agent"])
    assert maps.shape == (64, 7, 7)
    for m, a in zip(maps, agents, strict=True):
        np.testing.assert_array_equal(np.bincount(m[m >= 0], minlength=12), np.full(12, 2))
        assert (m < 0).sum() == 25
        assert m[a[0], a[1]] == -1  # starts on an empty cell
        assert clean_paths(m, (int(a[0]), int(a[1])))
    assert len({m.tobytes() for m in maps}) == 64
    assert len({tuple(a) for a in agents}) > 10


def test_vmap_step(env, batch):
    actions = jnp.arange(64, dtype=jnp.int32) % 4
    nxt = jax.jit(jax.vmap(env.step))(batch, actions)
    delta = (np.asarray(nxt.info["agent"]) - np.asarray(batch.info["agent"])) % 7
    expect = np.array([(6, 0), (1, 0), (0, 6), (0, 1)])[np.arange(64) % 4]
    np.testing.assert_array_equal(delta, expect)


def test_observation_layout_and_labels(env):
    lm = env.parse_layout(LAYOUT)
    state = env.make_state(lm, jnp.array([0, 1]))
    obs = np.asarray(state.obs).reshape(13, 7, 7)
    assert obs[0, 0, 0] == 1 and obs[0, 6, 6] == 1 and obs[0].sum() == 2
    assert obs[1, 0, 2] == 1 and obs[2, 2, 2] == 1 and obs[3:12].sum() == 0
    assert obs[12, 0, 1] == 1 and obs[12].sum() == 1
    assert not env.labels(state).any()
    on_a = env.step(state, jnp.int32(LEFT))
    np.testing.assert_array_equal(env.labels(on_a), np.arange(12) == 0)
    on_b = env.step(state, jnp.int32(RIGHT))
    np.testing.assert_array_equal(env.labels(on_b), np.arange(12) == 1)


def test_wrap_edges(env):
    lm = env.parse_layout(LAYOUT)
    corner = env.make_state(lm, jnp.array([0, 0]))
    assert env.step(corner, jnp.int32(UP)).info["agent"].tolist() == [6, 0]
    assert env.step(corner, jnp.int32(LEFT)).info["agent"].tolist() == [0, 6]
    far = env.make_state(lm, jnp.array([6, 6]))
    assert env.step(far, jnp.int32(DOWN)).info["agent"].tolist() == [0, 6]
    assert env.step(far, jnp.int32(RIGHT)).info["agent"].tolist() == [6, 0]


def test_no_wrap_edges():
    env = LetterWorld(wrap=False, clean_paths=False)
    lm = env.parse_layout(LAYOUT)
    corner = env.make_state(lm, jnp.array([0, 0]))
    assert env.step(corner, jnp.int32(UP)).info["agent"].tolist() == [0, 0]
    assert env.step(corner, jnp.int32(LEFT)).info["agent"].tolist() == [0, 0]
    assert env.step(corner, jnp.int32(DOWN)).info["agent"].tolist() == [1, 0]
    far = env.make_state(lm, jnp.array([6, 6]))
    assert env.step(far, jnp.int32(DOWN)).info["agent"].tolist() == [6, 6]
    assert env.step(far, jnp.int32(RIGHT)).info["agent"].tolist() == [6, 6]
    m = np.asarray(env.reset(jax.random.PRNGKey(3)).info["letter_map"])
    np.testing.assert_array_equal(np.bincount(m[m >= 0], minlength=12), np.full(12, 2))


def test_config_overrides_and_validation():
    env = LetterWorld(LetterWorldConfig(num_letters=4), grid_size=5, pool_size=64)
    assert env.propositions == tuple("abcd") and env.observation_size == 5 * 25
    m = np.asarray(env.reset(jax.random.PRNGKey(0)).info["letter_map"])
    assert m.shape == (5, 5) and (m >= 0).sum() == 8
    with pytest.raises(ValueError, match="clean_paths"):
        LetterWorld(wrap=False)
    with pytest.raises(ValueError):
        LetterWorldConfig(num_letters=30)
    with pytest.raises(dataclasses.FrozenInstanceError):
        LetterWorldConfig().wrap = False  # type: ignore[misc]


def test_registry_is_lazy_and_registers_with_brax():
    assert "letters" in envs_mjx.names()
    env = envs_mjx.make("letters", start_on_empty=False)
    assert isinstance(env, LetterWorld) and not env.config.start_on_empty
    import brax.envs

    assert isinstance(brax.envs.get_environment("letters"), LetterWorld)
    with pytest.raises(ValueError, match="letters"):
        envs_mjx.make("nope")


def test_importing_envs_mjx_does_not_import_mujoco():
    code = "import sys, envs_mjx; assert 'mujoco' not in sys.modules and 'brax' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_plot_letters_writes_png(env, tmp_path):
    from gcrl_ltl.rendering.plotting import plot_letters

    lm = env.parse_layout(LAYOUT)
    traj = np.array([(0, 1), (0, 0), (0, 6), (6, 6)])  # two wrap-around moves
    out = plot_letters(lm, traj, tmp_path / "sub" / "letters.png", title="F(a & F(b))")
    with open(out, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
