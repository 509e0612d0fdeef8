"""Benchmark the LTL to Büchi translator on the shared formula set.

For every formula of ``formulas.tsv`` it translates the formula in process
and compares states and edges (distinct (source, destination) pairs) with the
LTL2BA and Spot columns of ``sizes.tsv``. Times are the best of ``--repeat``
runs (``time.perf_counter``), each with the rewriting caches emptied first, so
that every run pays the whole translation. The translation is deterministic;
no seed is involved.

Usage:
    python scripts/bench_planner.py [--data DIR] [--repeat N] [--verbose]
"""

from __future__ import annotations

import argparse
import csv
import platform
import time
from collections import defaultdict
from functools import _lru_cache_wrapper
from pathlib import Path

import numpy as np

from planner.automata import translate
from planner.automata import translation as translate_module
from planner.formulas import ast as ltl_ast
from planner.formulas import implication as ltl_implication
from planner.formulas import simplifier as ltl_simplify

DEFAULT_DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "planner"


def clear_caches() -> None:
    """Empty the memo tables of the formula rewriting modules and the translation cache."""
    for module in (ltl_ast, ltl_implication, ltl_simplify, translate_module):
        for value in vars(module).values():
            if isinstance(value, _lru_cache_wrapper):
                value.cache_clear()


def measure(formula: str, repeat: int) -> tuple[int, int, float]:
    """States, edges (distinct pairs) and best time in milliseconds."""
    best = float("inf")
    for _ in range(repeat):
        clear_caches()
        start = time.perf_counter()
        b = translate(formula)
        best = min(best, time.perf_counter() - start)
    return b.n_states, len({(e.src, e.dst) for e in b.edges}), best * 1e3


def read_rows(data: Path) -> list[dict[str, str]]:
    with (data / "formulas.tsv").open() as fh:
        formulas = list(csv.DictReader(fh, delimiter="\t"))
    with (data / "sizes.tsv").open() as fh:
        sizes = {row["id"]: row for row in csv.DictReader(fh, delimiter="\t")}
    return [{**row, **sizes[row["id"]]} for row in formulas]


def summary(name: str, rows: list[dict]) -> str:
    states = sum(r["states"] for r in rows)
    edges = sum(r["edges"] for r in rows)
    l2b_s = sum(int(r["ltl2ba_states"]) for r in rows)
    l2b_e = sum(int(r["ltl2ba_edges"]) for r in rows)
    spot_s = sum(int(r["spot_ba_states"]) for r in rows)
    spot_e = sum(int(r["spot_ba_edges"]) for r in rows)
    le_l2b = np.mean([r["states"] <= int(r["ltl2ba_states"]) for r in rows])
    le_spot = np.mean([r["states"] <= int(r["spot_ba_states"]) + 1 for r in rows])
    times = [r["ms"] for r in rows]
    return (
        f"{name:12s} {len(rows):4d} {states:6d} {l2b_s:6d} {spot_s:6d}  {edges:6d} {l2b_e:6d} "
        f"{spot_e:6d}  {le_l2b:7.0%} {le_spot:7.0%}  {np.percentile(times, 95):8.2f} "
        f"{max(times):8.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="folder of the TSV files")
    parser.add_argument("--repeat", type=int, default=5, help="runs per formula (best is kept)")
    parser.add_argument("--verbose", action="store_true", help="one line per formula")
    args = parser.parse_args()

    rows = read_rows(args.data)
    print(f"# {platform.python_implementation()} {platform.python_version()} on "
          f"{platform.machine()} {platform.processor() or platform.system()}; "
          f"best of {args.repeat} runs; deterministic (no seed)")
    if args.verbose:
        print(f"{'id':16s} {'ours':>9s} {'ltl2ba':>9s} {'spot':>9s} {'ms':>8s}")
    for row in rows:
        row["states"], row["edges"], row["ms"] = measure(row["formula"], args.repeat)
        if args.verbose:
            print(
                f"{row['id']:16s} {row['states']:4d}/{row['edges']:<4d} "
                f"{row['ltl2ba_states']:>4s}/{row['ltl2ba_edges']:<4s} "
                f"{row['spot_ba_states']:>4s}/{row['spot_ba_edges']:<4s} {row['ms']:8.2f}"
            )
    families: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        families[row["family"]].append(row)
    print(
        f"{'family':12s} {'n':>4s} {'states':>6s} {'ltl2ba':>6s} {'spot':>6s}  {'edges':>6s} "
        f"{'ltl2ba':>6s} {'spot':>6s}  {'<=l2ba':>7s} {'<=spot+1':>7s}  {'p95 ms':>8s} "
        f"{'max ms':>8s}"
    )
    for name, members in families.items():
        print(summary(name, members))
    print(summary("total", rows))


if __name__ == "__main__":
    main()
