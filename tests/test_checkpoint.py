"""Checkpoint round trips, compatibility errors, atomic writes, exact resumption."""

import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from toy_envs import ChainGoalEnv

from gcrl_ltl.rl.adam import adam_init
from gcrl_ltl.rl.ppo import PPOConfig, make_trainer
from gcrl_ltl.training import checkpoint as ck


def _params():
    k = jax.random.split(jax.random.key(0), 3)
    return {
        "policy": [{"w": jax.random.normal(k[0], (8, 4)), "b": jnp.zeros(4)},
                   {"w": jax.random.normal(k[1], (4, 2)), "b": jnp.ones(2)}],
        "value": [{"w": jax.random.normal(k[2], (8, 1)), "b": jnp.zeros(1)}],
    }


def test_round_trip_with_optimizer_state(tmp_path):
    env = ChainGoalEnv()
    params = _params()
    opt = adam_init(params)._replace(count=jnp.array(7, jnp.int32))
    meta = {"env_name": "chain", **ck.env_metadata(env), "config": {"lr": 1e-3}}
    path = ck.save_checkpoint(tmp_path / "agent", params, meta, goal_vectors=env.goal_vectors,
                              opt_state=opt, rng=jax.random.key(3), step=123)
    assert path == tmp_path / "agent.npz" and (tmp_path / "agent.json").exists()
    with np.load(path) as z:
        assert "policy/0/w" in z.files and "opt_state/mu/value/0/b" in z.files
    sidecar = json.loads((tmp_path / "agent.json").read_text())
    assert sidecar["propositions"] == ["l", "r"] and sidecar["format_version"] == 1

    loaded = ck.load_checkpoint(tmp_path / "agent.json", env=env)
    assert jax.tree.structure(loaded.params) == jax.tree.structure(params)
    for a, b in zip(jax.tree.leaves(loaded.params), jax.tree.leaves(params), strict=True):
        np.testing.assert_array_equal(a, b)
        assert a.dtype == jnp.float32
    assert int(loaded.opt_state.count) == 7 and loaded.step == 123
    assert jax.tree.structure(loaded.opt_state.mu) == jax.tree.structure(params)
    np.testing.assert_array_equal(loaded.goal_vectors, env.goal_vectors)
    assert loaded.metadata["config"] == {"lr": 1e-3}


def test_mismatch_error_names_the_fields(tmp_path):
    small = ChainGoalEnv(n=6)
    ck.save_checkpoint(tmp_path / "a", _params(), {"env_name": "chain", **ck.env_metadata(small)},
                       goal_vectors=small.goal_vectors)
    big = ChainGoalEnv(n=9)
    with pytest.raises(ck.CheckpointMismatchError, match="observation_size.*8.*11"):
        ck.load_checkpoint(tmp_path / "a", env=big)
    other_goals = ChainGoalEnv(n=6)
    other_goals.goal_vectors = other_goals.goal_vectors[::-1]
    with pytest.raises(ck.CheckpointMismatchError, match="goal_vectors"):
        ck.load_checkpoint(tmp_path / "a", env=other_goals)
    renamed = ChainGoalEnv(n=6)
    renamed.propositions = ("x", "y")
    with pytest.raises(ck.CheckpointMismatchError, match="propositions"):
        ck.load_checkpoint(tmp_path / "a", env=renamed)
    with pytest.raises(FileNotFoundError):
        ck.load_checkpoint(tmp_path / "missing")


def test_atomic_write_leaves_no_partial_file(tmp_path, monkeypatch):
    ck.save_checkpoint(tmp_path / "a", _params(), {"v": 1})
    before = (tmp_path / "a.npz").read_bytes()

    def crash(file, **arrays):  # writes part of the archive, then dies
        file.write(b"PK\x03\x04 partial")
        raise KeyboardInterrupt("simulated crash")

    monkeypatch.setattr(np, "savez", crash)
    with pytest.raises(KeyboardInterrupt):
        ck.save_checkpoint(tmp_path / "a", _params(), {"v": 2})
    with pytest.raises(KeyboardInterrupt):
        ck.save_checkpoint(tmp_path / "b", _params(), {"v": 2})
    assert (tmp_path / "a.npz").read_bytes() == before  # old checkpoint intact
    assert not (tmp_path / "b.npz").exists()
    assert sorted(os.listdir(tmp_path)) == ["a.json", "a.npz"]  # no temp files left
    monkeypatch.undo()
    assert ck.load_checkpoint(tmp_path / "a").metadata["v"] == 1


def test_reserved_names_are_refused(tmp_path):
    with pytest.raises(ValueError, match="reserved"):
        ck.save_checkpoint(tmp_path / "a", {"step": jnp.zeros(1)}, {})


def test_train_state_pytree_round_trip(tmp_path):
    env = ChainGoalEnv()
    cfg = PPOConfig(num_envs=4, rollout_len=4, total_steps=64, minibatches=2, epochs=1)
    trainer = make_trainer(env, cfg)
    ts, _ = trainer.update(trainer.init(jax.random.key(0)))
    ck.save_pytree(tmp_path / "state", ts, {"updates": 1})
    template = trainer.init(jax.random.key(1))
    loaded, meta = ck.load_pytree(tmp_path / "state", template)
    assert meta["updates"] == 1
    assert jax.tree.structure(loaded) == jax.tree.structure(ts)
    for a, b in zip(jax.tree.leaves(loaded), jax.tree.leaves(ts), strict=True):
        np.testing.assert_array_equal(jax.random.key_data(a) if a.dtype == ts.rng.dtype else a,
                                      jax.random.key_data(b) if b.dtype == ts.rng.dtype else b)
    with pytest.raises(ck.CheckpointMismatchError, match="structure"):
        ck.load_pytree(tmp_path / "state", {"other": jnp.zeros(1)})
