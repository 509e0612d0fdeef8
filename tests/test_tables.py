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


def test_accepting_visits_are_shown_for_repeating_tasks_only(monkeypatch):
    # a finite task's accepting visits count the steps after it was done: the table
    # prints '-' there, and the rounds where the plan cycles
    import math
    from types import MappingProxyType

    from gcrl_ltl import LTLAgent
    from gcrl_ltl.evaluation import suites, tasks

    loop = tasks.Family(tasks.fixed_sampler, MappingProxyType({"formula": "GF a & GF b"}),
                        75, "letters", "a loop")
    families = MappingProxyType({**tasks.FAMILIES, "loop": loop})
    monkeypatch.setattr(tasks, "FAMILIES", families)
    monkeypatch.setattr(suites, "FAMILIES", families)
    agent = LTLAgent.load("letters")
    finite = suites.evaluate_family(agent, "partially_ordered", episodes=8, seed=0)
    assert math.isnan(finite.accepting_visits)
    assert suites.format_row(finite).split()[5] == "-"
    rounds = suites.evaluate_family(agent, "loop", episodes=8, seed=0)
    assert rounds.accepting_visits >= 1
    assert float(suites.format_row(rounds).split()[5]) == round(rounds.accepting_visits, 2)
