"""Every committed checkpoint says how it was made, and its sidecar tells the truth."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest

from gcrl_ltl.training import checkpoint as ck

ROOT = Path(__file__).resolve().parents[1]
SIDECARS = sorted((ROOT / "checkpoints").glob("*.json"))


def _in_history(commit: str) -> bool | None:
    """Whether ``commit`` is in this checkout's history (None: no git here)."""
    try:
        r = subprocess.run(["git", "cat-file", "-e", f"{commit}^{{commit}}"], cwd=ROOT,
                           capture_output=True, check=False)
    except OSError:
        return None
    if not (ROOT / ".git").exists():
        return None
    return r.returncode == 0


def test_there_are_committed_checkpoints():
    assert {p.stem for p in SIDECARS} >= {"letters", "zones", "zone_primitives"}


@pytest.mark.parametrize("sidecar", SIDECARS, ids=lambda p: p.stem)
def test_sidecar_records_every_provenance_field(sidecar):
    meta = json.loads(sidecar.read_text())
    prov = ck.provenance(meta)
    missing = [k for k in ck.PROVENANCE_FIELDS if prov[k] in (None, "", {})]
    assert not missing, f"{sidecar.name} lacks {missing}"
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", prov["created"])
    assert prov["env_steps"] > 0 and prov["wall_time_s"] > 0
    assert prov["command"].startswith(("gcrl-ltl ", "python -m gcrl_ltl"))
    commit = prov["git_commit"]
    if commit == "unknown":  # allowed only with the reason written down
        assert len(meta.get("provenance_note", "")) > 40, sidecar.name
    else:
        assert re.fullmatch(r"[0-9a-f]{40}", commit), commit
        assert _in_history(commit) in (True, None), f"{commit} is not in the history"
    assert prov["source_state"] == "clean" or prov["source_state"].startswith(
        ("uncommitted changes", "not recorded")) or "(recorded by the launcher)" in prov[
        "source_state"]


@pytest.mark.parametrize("sidecar", SIDECARS, ids=lambda p: p.stem)
def test_sidecar_is_the_metadata_inside_the_npz(sidecar):
    assert json.loads(sidecar.read_text()) == ck.read_metadata(sidecar.with_suffix(".npz"))


def test_a_training_run_records_provenance(tmp_path, monkeypatch):
    from gcrl_ltl.training import train as T
    from gcrl_ltl.training.train import train_goal_conditioned

    # the checkout moves on while the run trains: the sidecar names the code it started with
    head = {"git_commit": "a" * 40, "source_state": "clean"}
    monkeypatch.setattr(T, "source_revision", lambda: dict(head))

    def commit_meanwhile(step, metrics):
        head["git_commit"] = "b" * 40

    overrides = ["ppo.num_envs=8", "ppo.rollout_len=8", "ppo.total_steps=64",
                 "ppo.minibatches=2", "ppo.epochs=1", "ppo.policy_hidden=16",
                 "ppo.value_hidden=16", "ppo.q_hidden=16", "goal_value.hidden=16",
                 "goal_value.rounds=1", "goal_value.num_envs=8",
                 "goal_value.samples_per_round=256", "goal_value.minibatch_size=128",
                 "goal_value.init_from_critic=false", "goal_value.input=concat",
                 "goal_value.head=sigmoid", "goal_value.first_step=critic",
                 "eval.num_envs=8"]
    path = train_goal_conditioned("letters", overrides=overrides, out_dir=tmp_path,
                                  progress=False, progress_fn=commit_meanwhile)
    prov = ck.provenance(ck.read_metadata(path))
    assert all(prov[k] not in (None, "") for k in ck.PROVENANCE_FIELDS)
    assert prov["command"].startswith("gcrl-ltl train letters")
    assert prov["git_commit"] == "a" * 40


def test_a_copy_without_git_reports_the_launchers_revision(monkeypatch, tmp_path):
    from gcrl_ltl.training import train

    monkeypatch.setenv("GCRL_LTL_GIT_COMMIT", "a" * 40)
    monkeypatch.setenv("GCRL_LTL_SOURCE_STATE", "clean")
    monkeypatch.setattr(train, "__file__", str(tmp_path / "src" / "gcrl_ltl" / "train.py"))
    rev = train.source_revision()
    assert rev == {"git_commit": "a" * 40, "source_state": "clean (recorded by the launcher)"}
