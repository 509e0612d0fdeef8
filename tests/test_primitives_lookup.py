"""A primitives *name* is looked up next to the checkpoint that names it, then among the
shipped ones: ``gcrl-ltl train ENV --skills`` writes the skills into ``--out``, and
``gcrl-ltl train ENV`` and the trained agent then find them there."""

import shutil
from pathlib import Path

import pytest

import envs_mjx
from gcrl_ltl.acting import agent_envs
from gcrl_ltl.training import checkpoint as ck
from gcrl_ltl.training import config as C
from gcrl_ltl.training.train import check_primitives
from gcrl_ltl.training.validation import ConfigError

SHIPPED = Path(__file__).resolve().parents[1] / "checkpoints"


def _copy(name: str, to: Path, as_name: str) -> None:
    for suffix in (".npz", ".json"):
        shutil.copy(SHIPPED / f"{name}{suffix}", to / f"{as_name}{suffix}")


def test_a_name_is_found_next_to_the_checkpoint_first(tmp_path):
    _copy("zone_primitives", tmp_path, "zone_primitives")
    assert agent_envs.resolve("zone_primitives", tmp_path) == tmp_path / "zone_primitives.npz"
    assert agent_envs.resolve("zone_primitives") == SHIPPED / "zone_primitives.npz"
    assert agent_envs.resolve("zone_primitives", tmp_path / "empty") == (
        SHIPPED / "zone_primitives.npz")  # not there: the shipped one
    path = str(SHIPPED / "zone_primitives.npz")
    assert agent_envs.resolve(path, tmp_path) == Path(path)  # a path is a path
    with pytest.raises(FileNotFoundError, match=f"no checkpoint 'mine' in {tmp_path}; shipped: "):
        agent_envs.resolve("mine", tmp_path)


def test_training_finds_skills_in_its_out_folder_and_says_where_to_train_them(tmp_path):
    cfg = C.apply_overrides(C.get_preset("zones_cpu", "zones"), ["env.primitives=mine"])
    with pytest.raises(ConfigError, match=f"'gcrl-ltl train zones --skills --out {tmp_path}'"):
        check_primitives(cfg.env, tmp_path)
    _copy("zone_primitives", tmp_path, "mine")
    check_primitives(cfg.env, tmp_path)
    with pytest.raises(ConfigError, match="no checkpoint 'mine'"):
        check_primitives(cfg.env)


def test_an_agent_acts_through_the_primitives_next_to_it(tmp_path):
    agent = ck.load_checkpoint(SHIPPED / "zones.npz")
    meta = dict(agent.metadata)
    meta["config"] = {**meta["config"], "env": {**meta["config"]["env"], "primitives": "mine"}}
    ck.save_checkpoint(tmp_path / "agent", agent.params, meta, goal_vectors=agent.goal_vectors)
    with pytest.raises(FileNotFoundError, match="no checkpoint 'mine'"):
        agent_envs.load(str(tmp_path / "agent.npz"))
    _copy("zone_primitives", tmp_path, "mine")
    _, setup = agent_envs.load(str(tmp_path / "agent.npz"))
    assert setup.env.primitive_params is not None


def test_an_agent_acts_its_primitives_at_the_temperature_asked_for():
    default = envs_mjx.spec("ant16rooms").shipped_agent
    trained = ck.read_metadata(SHIPPED / f"{default}.npz")["config"]["env"][
        "primitive_temperature"]
    _, own = agent_envs.load("ant16rooms")
    _, colder = agent_envs.load("ant16rooms", primitive_temperature=0.5)
    assert own.env.temperature == trained != 0.5
    assert colder.env.temperature == 0.5
    with pytest.raises(ValueError, match="must be > 0"):
        agent_envs.load("ant16rooms", primitive_temperature=0.0)
    with pytest.raises(ValueError, match="acts without primitive skills"):
        agent_envs.load("letters", primitive_temperature=0.5)


def test_an_env_name_without_a_checkpoint_stands_for_its_shipped_agent(tmp_path):
    default = envs_mjx.spec("ant16rooms").shipped_agent
    assert default.startswith("ant16rooms_") and default != "ant16rooms_cpu"
    assert agent_envs.resolve("ant16rooms") == SHIPPED / f"{default}.npz"
    assert agent_envs.resolve("zones") == SHIPPED / "zones.npz"  # its own name first
    _copy("ant16rooms_cpu", tmp_path, "ant16rooms")
    assert agent_envs.resolve("ant16rooms", tmp_path) == tmp_path / "ant16rooms.npz"
    with pytest.raises(FileNotFoundError, match="no checkpoint 'ant16room'"):
        agent_envs.resolve("ant16room")
    with pytest.raises(FileNotFoundError, match="no checkpoint ''; shipped: "):
        agent_envs.resolve("")


def test_every_shipped_agent_named_by_a_spec_is_an_agent_of_that_env():
    import envs_mjx
    for spec in envs_mjx.specs():
        if spec.shipped_agent is not None:
            meta = ck.read_metadata(SHIPPED / spec.shipped_agent)
            assert meta["kind"] == "agent" and meta["env_name"] == spec.name
