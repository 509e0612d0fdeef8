"""Long runs keep no per-batch buffers; reset keys are cut per batch, the same as one split."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from gcrl_ltl.acting.agent import LTLAgent, RunResult, episode_keys


@pytest.fixture(scope="module")
def agent():
    return LTLAgent.load("letters")


@pytest.mark.parametrize("seed", [0, 7, 2**32 - 1])
def test_episode_keys_are_the_rows_of_one_split(seed):
    n = 1000
    whole = np.asarray(jax.random.split(jax.random.PRNGKey(seed), n))
    for lo, hi in ((0, n), (0, 1), (333, 700), (999, 1000)):
        np.testing.assert_array_equal(np.asarray(episode_keys(seed, lo, hi, n)), whole[lo:hi])


def test_episode_keys_without_partitionable_threefry_are_cut_from_the_whole_split():
    before = jax.config.jax_threefry_partitionable
    jax.config.update("jax_threefry_partitionable", False)
    try:
        whole = np.asarray(jax.random.split(jax.random.PRNGKey(5), 10))
        np.testing.assert_array_equal(np.asarray(episode_keys(5, 4, 7, 10)), whole[4:7])
        assert not (np.asarray(jax.random.split(jax.random.PRNGKey(5), 7))[4:7]
                    == whole[4:7]).all()  # the rows depend on n here
    finally:
        jax.config.update("jax_threefry_partitionable", before)


def test_batches_after_the_first_keep_only_fresh_empty_arrays(agent, monkeypatch):
    kept = []
    combine = RunResult.combine

    def spy(parts, formulas):
        kept.extend(parts)
        return combine(parts, formulas)

    monkeypatch.setattr(RunResult, "combine", staticmethod(spy))
    result = agent.run("F(a & F b)", episodes=7, seed=1, timeout=12, batch_size=3,
                       progress=False)
    assert len(kept) == 3 and result.traces.shape == (3, 13, 12) and len(result.plans) == 3
    for part in kept[1:]:
        assert part.traces.size == 0 and part.positions.size == 0 and not part.plans
        # a view ([:0] of the batch's traces) would keep the whole batch alive
        assert part.traces.base is None and part.positions.base is None
    assert result.success.shape == (7,) and result.steps.dtype == np.int64


def test_reset_is_compiled_once_per_batch_shape(agent):
    fresh = LTLAgent(agent.setup, agent.params, agent.goal_vectors, agent.activation,
                     agent.goal_value_spec)
    fresh.run("F a", episodes=7, seed=0, timeout=3, batch_size=3, progress=False)
    assert fresh._reset._cache_size() == 2  # batches of 3, 3 and 1 episodes


def test_padded_tracking_tables_change_no_episode(agent, monkeypatch):
    from gcrl_ltl.acting import execution

    formulas = ["F(a & F(b & F(c & F d)))", "!a U (b & (!c U d))", "F a & G !b"] * 3
    padded = agent.run_tasks(formulas, seed=4, timeout=30)
    shapes = []
    tables = execution.tables

    def exact(trackers, n_columns):  # the tables unpadded, as before
        t = tables(trackers, n_columns)
        d = max([k.next.shape[0] for k in trackers if k is not None] + [1])
        s = max([k.states.shape[1] for k in trackers if k is not None] + [1])
        shapes.append((t.next.shape[1], t.states.shape[2], d, s))
        return execution.Tables(t.next[:, :d], t.states[:, :d, :s], t.dead)

    monkeypatch.setattr(execution, "tables", exact)
    plain = agent.run_tasks(formulas, seed=4, timeout=30)
    (pd, ps, d, s), = shapes
    assert (pd, ps) != (d, s) and pd & (pd - 1) == 0 and ps & (ps - 1) == 0
    for name in ("verdicts", "success", "steps", "accepting_visits", "traces", "positions"):
        np.testing.assert_array_equal(getattr(padded, name), getattr(plain, name), err_msg=name)
