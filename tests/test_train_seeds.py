"""scripts/train_seeds.py: independent agents, one per seed."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from gcrl_ltl.training import checkpoint as ck

_SPEC = importlib.util.spec_from_file_location(
    "train_seeds", Path(__file__).resolve().parents[1] / "scripts" / "train_seeds.py")
train_seeds = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(train_seeds)

TINY = ["ppo.num_envs=8", "ppo.rollout_len=8", "ppo.total_steps=64", "ppo.minibatches=2",
        "ppo.epochs=1", "ppo.policy_hidden=16", "ppo.value_hidden=16", "ppo.q_hidden=16",
        "goal_value.hidden=16", "goal_value.rounds=1", "goal_value.num_envs=8",
        "goal_value.samples_per_round=256", "goal_value.minibatch_size=128",
        "eval.num_envs=8"]


def test_seed_sets_the_algorithms_and_the_goal_values_seed():
    assert train_seeds.seed_overrides("letters", None, ["ppo.lr=1e-3"], 2) == [
        "ppo.lr=1e-3", "ppo.seed=2", "goal_value.seed=2"]
    assert train_seeds.seed_overrides("letters", None, ["algorithm=gcsl"], 1)[-2] == "gcsl.seed=1"


def test_two_seeds_give_two_different_agents_and_a_rerun_skips_them(tmp_path, capsys):
    argv = ["letters", "--seeds", "2", "--out", str(tmp_path), "--no-progress", "--set", *TINY]
    paths = train_seeds.main(argv)
    assert [p.name for p in paths] == ["letters_s0.npz", "letters_s1.npz"]
    a, b = (ck.load_checkpoint(p) for p in paths)
    assert a.metadata["training"]["seed"] == 0 and b.metadata["training"]["seed"] == 1
    assert float(abs(a.params["policy"][0]["w"] - b.params["policy"][0]["w"]).max()) > 0
    assert train_seeds.main(argv) == paths
    assert "exists, skipped" in capsys.readouterr().out
