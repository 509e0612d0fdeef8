"""``python -m planner.verify``: the release sweep of the translator (see
:mod:`planner.verify.sweep`); exit status 1 if any stage disagrees."""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

from planner.verify.sweep import SweepResult, run, sweep_formulas
from planner.verify.words import count_words


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, run the sweep, print a summary; the exit status."""
    parser = argparse.ArgumentParser(prog="python -m planner.verify", description=__doc__)
    parser.add_argument("--count", type=int, default=20_000, help="formulas (default 20000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the formula set")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="processes (default: all cores)")
    args = parser.parse_args(argv)
    formulas = sweep_formulas(args.count, args.seed)
    print(f"# {len(formulas)} formulas, seed {args.seed}, {args.jobs} processes, "
          f"{platform.python_implementation()} {platform.python_version()} on "
          f"{platform.machine()}", flush=True)
    start = time.perf_counter()

    def progress(so_far: SweepResult) -> None:
        print(f"  ... {so_far.formulas} formulas, {len(so_far.failures)} failing, "
              f"{time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)

    result = run(formulas, args.jobs, progress)
    seconds = time.perf_counter() - start
    for n, bound in sorted(result.bounds.items()):
        print(f"  {n} propositions: |prefix| + |cycle| <= {bound} "
              f"({count_words(n, bound)} words per formula)")
    print(f"{result.formulas} formulas, {result.words} words, "
          f"{len(result.failures)} with a disagreement, {seconds:.0f} s")
    for family, report in result.failures:
        print(f"FAIL [{family}] {report.formula}")
        for d in report.disagreements:
            print(f"    {d}")
    return 1 if result.failures else 0


if __name__ == "__main__":
    sys.exit(main())
