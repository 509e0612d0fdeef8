"""Random LTL formulas through a shipped agent: crashes, refusals and weak successes.

    python scripts/fuzz_formulas.py                                  # letters, 150 formulas
    python scripts/fuzz_formulas.py --env zones --formulas 50 --episodes 8 --seed 3

Draws ``--formulas`` random formulas over the env's propositions (every operator of
the parser: ``! X F G & | -> <-> U R W M``, ``true``/``false`` rarely, nesting up to
``--depth``), runs each with ``LTLAgent.run`` for ``--episodes`` episodes and prints one
line per formula: the success rate (the monitor's verdict on the trajectories), or the
one-line reason it was refused before running. A refusal is an error the package
raises for a formula (``planner.PlannerError``, a ``ValueError``); anything else is a
crash, printed with its traceback, and makes the exit status 1. The summary lists the
formulas whose success is below ``--weak``: formulas no agent can do in this world
(``X G h`` on LetterWorld needs h one step away) and cases worth a look.
"""

from __future__ import annotations

import argparse
import random
import sys
import time
import traceback

import envs_mjx

UNARY = ("!", "F", "G", "X")
BINARY = ("&", "|", "U", "R", "->", "W", "M", "<->")


def random_formula(rng: random.Random, props: tuple[str, ...], depth: int) -> str:
    """One formula of nesting at most ``depth`` (0: a proposition)."""
    r = rng.random()
    if depth == 0 or r < 0.25:
        return rng.choice(("true", "false")) if rng.random() < 0.03 else rng.choice(props)
    if r < 0.6:
        return f"{rng.choice(UNARY)} ({random_formula(rng, props, depth - 1)})"
    return (f"({random_formula(rng, props, depth - 1)}) {rng.choice(BINARY)} "
            f"({random_formula(rng, props, depth - 1)})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="letters", choices=envs_mjx.names())
    ap.add_argument("--agent", default=None, help="checkpoint (default: the env's shipped one)")
    ap.add_argument("--formulas", type=int, default=150)
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--depth", type=int, default=4)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--weak", type=float, default=0.9, help="list successes below this")
    args = ap.parse_args(argv)
    for name in ("formulas", "episodes", "depth"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} must be at least 1")

    import jax

    from gcrl_ltl import LTLAgent

    try:
        agent = LTLAgent.load(args.agent or args.env)
    except (FileNotFoundError, ValueError) as err:  # a bad --agent: one line, no traceback
        ap.error(str(err))
    rng = random.Random(args.seed)
    print(f"env {args.env}, {args.formulas} formulas of depth <= {args.depth}, "
          f"{args.episodes} episodes each, seed {args.seed}, device {jax.devices()[0]}")
    crashes, refused, weak, rates = [], 0, [], []
    for i in range(args.formulas):
        formula = random_formula(rng, tuple(agent.props), rng.randint(1, args.depth))
        start = time.perf_counter()
        try:
            result = agent.run(formula, episodes=args.episodes, seed=i)
        except ValueError as err:  # PlannerError and every input check are ValueErrors
            refused += 1
            outcome = f"refused: {str(err).splitlines()[0][:140]}"
        except Exception:  # noqa: BLE001  (what the fuzzer is for)
            crashes.append(formula)
            outcome = "CRASH"
            traceback.print_exc()
        else:
            rate = float(result.success.mean())
            rates.append(rate)
            outcome = f"success {rate:.3f}"
            if rate < args.weak:
                weak.append((rate, formula))
        print(f"{i:4d} {time.perf_counter() - start:6.1f} s  {formula}  ->  {outcome}",
              flush=True)
    ran = len(rates)
    mean = sum(rates) / ran if ran else float("nan")
    print(f"\n{ran} ran (mean success {mean:.3f}), {refused} refused, {len(crashes)} crashed")
    for rate, formula in sorted(weak):
        print(f"  success {rate:.3f}: {formula}")
    for formula in crashes:
        print(f"  CRASH: {formula}")
    return 1 if crashes else 0


if __name__ == "__main__":
    sys.exit(main())
