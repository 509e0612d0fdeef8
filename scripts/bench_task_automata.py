"""Time building the planners and monitors of a task family (what evaluation does first).

    python scripts/bench_task_automata.py                      # letters, depth_15, 300 tasks
    python scripts/bench_task_automata.py --family partially_ordered --tasks 1000
    python scripts/bench_task_automata.py --no-sequences       # translation pipeline only

Draws ``--tasks`` formulas of the family as evaluation does (seed 0), then builds
``planner_for`` and ``monitor_for`` of each in a fresh process's caches and prints the
wall and CPU seconds. ``--no-sequences`` turns off the direct construction of
F-sequences (:mod:`planner.automata.sequences`), for comparison.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time

import envs_mjx
from gcrl_ltl.evaluation.tasks import sample_tasks
from planner.automata import sequences
from planner.planning import monitor_for, planner_for


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="letters", choices=envs_mjx.names())
    ap.add_argument("--family", default="depth_15")
    ap.add_argument("--tasks", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-sequences", action="store_true")
    args = ap.parse_args(argv)
    spec = envs_mjx.spec(args.env)
    if args.family not in spec.families:
        print(f"error: unknown family {args.family!r}; known: {', '.join(spec.families)}",
              file=sys.stderr)
        return 2
    if args.tasks < 1:
        print("error: --tasks must be at least 1", file=sys.stderr)
        return 2
    props = tuple(envs_mjx.make(args.env).propositions)
    formulas = sample_tasks(args.family, args.tasks, props, args.seed)  # as evaluate_family
    exclusive = spec.agent.exclusive
    t0, c0 = time.perf_counter(), time.process_time()
    with sequences.disabled() if args.no_sequences else contextlib.nullcontext():
        for f in formulas:
            planner_for(f, props, exclusive=exclusive)
            monitor_for(f, props)
    print(f"{args.env} {args.family}: {args.tasks} tasks (seed {args.seed}), F-sequences "
          f"{'off' if args.no_sequences else 'on'}: planner_for + monitor_for "
          f"{time.perf_counter() - t0:.1f} s wall, {time.process_time() - c0:.1f} s CPU")
    return 0


if __name__ == "__main__":
    sys.exit(main())
