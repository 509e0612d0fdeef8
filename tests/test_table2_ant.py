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


def _save(path: Path, agents: list[str], rows: dict[str, tuple[list, list]]) -> str:
    path.write_text(json.dumps({
        "agents": agents, "episodes": 10, "seed": 0, "device": "cpu",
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
