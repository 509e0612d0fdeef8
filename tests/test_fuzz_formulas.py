"""scripts/fuzz_formulas.py: random formulas through the shipped LetterWorld agent."""

import random
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import fuzz_formulas  # noqa: E402

from planner.formulas import parse  # noqa: E402
from planner.planning.spec import checked_props  # noqa: E402


def test_random_formulas_parse_and_use_the_given_propositions():
    rng = random.Random(0)
    for _ in range(200):
        text = fuzz_formulas.random_formula(rng, ("a", "b"), 4)
        checked_props(parse(text), ("a", "b"))  # raises on any other proposition


def test_a_few_formulas_run_and_the_summary_counts_them(capsys):
    assert fuzz_formulas.main(["--formulas", "4", "--episodes", "2", "--depth", "2"]) == 0
    out = capsys.readouterr().out
    tail = out.strip().splitlines()
    summary = next(line for line in tail if "ran (mean success" in line)
    ran, refused = int(summary.split()[0]), int(summary.split(", ")[1].split()[0])
    assert ran + refused == 4 and "0 crashed" in summary
