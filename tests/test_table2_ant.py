"""scripts/table2_ant.py --merge: the table of several --save files."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

_SPEC = importlib.util.spec_from_file_location(
    "table2_ant", Path(__file__).resolve().parents[1] / "scripts" / "table2_ant.py")
table2_ant = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(table2_ant)


def _save(path: Path, agents: list[str], rows: dict[str, tuple[list, list]],
          **fields) -> str:
    path.write_text(json.dumps({
        "agents": agents, "episodes": 10, "seed": 0, "device": "cpu", **fields,
        "rows": {f: {"ours": o, "ablation": a, "seconds": 1.0} for f, (o, a) in rows.items()}}))
    return str(path)


def _rows(out: str) -> dict[str, list[str]]:
    return {line.split()[0]: line.split() for line in out.splitlines()
            if line.startswith("ant16_")}


def test_merge_pools_seeds_and_joins_specs_run_apart(tmp_path, capsys):
    seeds = _save(tmp_path / "a.json", ["s0", "s1"], {"ant16_phi1": ([1.0, 0.5], [0.5, 0.5])})
    other_seed = _save(tmp_path / "b.json", ["s2"], {"ant16_phi1": ([0.0], [0.2])})
    apart = _save(tmp_path / "c.json", ["s0", "s1"], {"ant16_phi2": ([0.8, 0.6], [0.1, 0.3])})
    table2_ant.merge([seeds, other_seed, apart])
    out = capsys.readouterr().out
    rows = _rows(out)
    assert rows["ant16_phi1"][2:6] == ["0.500", "±", "0.500", "0.400"]  # three seeds pooled
    assert rows["ant16_phi2"][2:6] == ["0.700", "±", "0.141", "0.200"]  # two seeds
    assert "agents s0, s1, s2," in out  # each agent once


def test_merge_refuses_one_agent_twice_in_a_row(tmp_path):
    a = _save(tmp_path / "a.json", ["s0"], {"ant16_phi1": ([1.0], [0.5])})
    b = _save(tmp_path / "b.json", ["s0"], {"ant16_phi1": ([0.0], [0.5])})
    with pytest.raises(SystemExit, match="ant16_phi1 has agent"):
        table2_ant.merge([a, b])


def test_merge_keeps_apart_runs_at_other_primitive_temperatures(tmp_path, capsys):
    own = _save(tmp_path / "a.json", ["s0"], {"ant16_phi1": ([1.0], [0.5])})  # older file
    also_own = _save(tmp_path / "b.json", ["s1"], {"ant16_phi1": ([0.5], [0.5])},
                     primitive_temperature=None)
    colder = _save(tmp_path / "c.json", ["s2"], {"ant16_phi1": ([0.0], [0.5])},
                   primitive_temperature=0.6)
    table2_ant.merge([own, also_own])
    assert "temperature" not in capsys.readouterr().out
    with pytest.raises(SystemExit, match="differ in .episodes, seed, primitive temperature"):
        table2_ant.merge([own, colder])
    table2_ant.merge([colder])
    assert "primitives acted at temperature 0.6" in capsys.readouterr().out


def test_jobs_run_each_phi_in_its_own_process_with_the_same_numbers(tmp_path, monkeypatch,
                                                                     capsys):
    save = tmp_path / "t2.json"
    monkeypatch.setattr("sys.argv", ["table2_ant.py", "--agents", "ant16rooms_cpu",
                                     "--episodes", "2", "--specs", "ant16_phi1", "ant16_phi2",
                                     "--jobs", "2", "--save", str(save),
                                     "--brace=-1,100"])  # a brace that never fires
    table2_ant.main()
    saved = json.loads(save.read_text())
    assert list(saved["rows"]) == ["ant16_phi1", "ant16_phi2"]
    assert saved["agents"] == ["ant16rooms_cpu"] and saved["episodes"] == 2
    assert saved["brace"] == "-1,100"  # the children got it, negative number and all
    from gcrl_ltl.acting.agent import LTLAgent

    agent = LTLAgent.load("ant16rooms_cpu", brace=False)
    assert saved["rows"]["ant16_phi1"]["ablation"] == [
        table2_ant.success_rate(agent, "ant16_phi1", 2, 0, True)]
    assert "processes at once" in capsys.readouterr().out


def test_bad_agents_are_refused_in_one_line(monkeypatch, capsys):
    monkeypatch.setattr("sys.argv", ["table2_ant.py", "--agents", "letters", "--jobs", "2"])
    with pytest.raises(SystemExit):
        table2_ant.main()
    assert "letters is an agent of 'letters', not of ant16rooms" in capsys.readouterr().err
    monkeypatch.setattr("sys.argv", ["table2_ant.py", "--primitive-temperature", "-0.5"])
    with pytest.raises(SystemExit):
        table2_ant.main()
    assert "--primitive-temperature must be > 0, got -0.5" in capsys.readouterr().err


def test_merge_keeps_apart_runs_with_and_without_each_acting_rule(tmp_path, capsys):
    older = _save(tmp_path / "a.json", ["s0"], {"ant16_phi1": ([1.0], [0.5])})  # before it
    off = _save(tmp_path / "b.json", ["s1"], {"ant16_phi1": ([0.5], [0.5])}, unstick="off")
    on = _save(tmp_path / "c.json", ["s2"], {"ant16_phi1": ([0.0], [0.5])}, unstick="100,1")
    table2_ant.merge([older, off])
    assert "stall rule (--unstick) off" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="stall rule"):
        table2_ant.merge([off, on])
    braced = _save(tmp_path / "d.json", ["s3"], {"ant16_phi1": ([0.0], [0.5])}, unstick="off",
                   brace="0.9,0.75")
    with pytest.raises(SystemExit, match="brace rule"):
        table2_ant.merge([older, braced])


def test_a_bad_stall_rule_is_refused_in_one_line(monkeypatch, capsys):
    monkeypatch.setattr("sys.argv", ["table2_ant.py", "--unstick", "100"])
    with pytest.raises(SystemExit):
        table2_ant.main()
    assert "--unstick: expected WINDOW,DISTANCE" in capsys.readouterr().err
