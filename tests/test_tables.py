"""The evaluation protocol of the table scripts (gcrl_ltl.evaluation.tables)."""

from __future__ import annotations

import re

import pytest

from gcrl_ltl.evaluation import tables


def test_mean_sd_uses_the_sample_sd_and_prints_the_mean_alone_for_one_seed():
    assert tables.mean_sd([0.9, 1.0]) == "0.950 ± 0.071"
    assert tables.mean_sd([0.9]) == "0.900"


def test_sigma_is_chosen_on_validation_episodes_and_the_test_run_uses_it(capsys):
    out = tables.run_protocol(["letters"], ("avoidance",), 20, seed=0, sigmas=[0.5, 0.95],
                              val_episodes=20, val_seed=1)
    text = capsys.readouterr().out
    scores = {float(s): (float(a), float(b)) for s, a, b in re.findall(
        r"validation σ = ([\d.]+): success ([\d.]+), disc.ret ([\d.]+)", text)}
    best = max(scores, key=lambda s: scores[s])
    assert f"# agent letters: σ = {best:g}" in text
    assert "layouts 'test', seed 0" in text and "layouts 'validation', seed 1" in text
    assert len(out["letters"]) == 1 and out["letters"][0].episodes == 20


def test_the_validation_seed_must_differ_from_the_test_seed():
    with pytest.raises(SystemExit) as e:
        tables.table_main("letters", "paper", "", ["--sigmas", "0.9", "--val-seed", "0"])
    assert e.value.code == 2
