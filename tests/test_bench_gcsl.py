"""scripts/bench_gcsl.py: its minibatches regress the goals asked for, and it runs."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import bench_gcsl as bench  # noqa: E402


def test_random_batches_regress_k_distinct_goals_per_row():
    b = bench.random_batch(np.random.default_rng(0), 6, 3, 5, 4, 2, 3)
    goals = np.asarray(b.v_goals)
    assert goals.shape == (6, 3) and b.v_target.shape == (6, 3)
    assert all(len(set(row)) == 3 for row in goals) and goals.max() < 4
    every = bench.random_batch(np.random.default_rng(0), 6, 3, 5, 4, 2, 0)
    assert every.v_goals is None and every.v_target.shape == (6, 4)


def test_the_script_prints_a_row_per_setting(capsys):
    small = ["env.primitives=ant_primitives_cpu", "gcsl.minibatch_size=16",
             "gcsl.policy_hidden=8", "gcsl.value_hidden=8", "gcsl.q_hidden=8"]
    assert bench.main(["--set", *small, "--goals", "0", "2", "--steps", "1",
                       "--rounds", "1"]) == 0
    rows = capsys.readouterr().out.splitlines()[-2:]
    assert rows[0].split()[0] == "all" and rows[0].split()[-1] == "1.000"
    assert rows[1].split()[0] == "2"


def test_bad_arguments_are_refused():
    with pytest.raises(SystemExit):
        bench.main(["--rounds", "0"])
