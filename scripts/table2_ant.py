"""Table 2: φ1–φ8 on Ant-16rooms, the planned agent against the random-path ablation.

    python scripts/table2_ant.py [--agents ant16rooms [PATH ...]] [--episodes 200] [--seed 0]
        [--save rows.json] [--jobs 4] [--primitive-temperature T] [--unstick W,D|off]
        [--brace UP,Z|off]
    python scripts/table2_ant.py --merge seed0.json seed1.json seed2.json

φ1–φ8 are App. E.1/F of the paper (the ``paper`` suite of the ant16rooms spec).
Every episode has a budget of 1000 env steps per sub-goal of its formula
(the family's timeout); success is the monitor's verdict on the trajectory, and
for the ω-formula φ8 at least three accepting visits: the first arrival at
(2,0) or (0,2) enters the accepting state, and each completed loop
(2,2) → (2,1) → (1,1) enters it again, so three visits are two completed loops
(the paper's criterion). "Ours" plans with the learned values (Eq. 6); the
ablation (App. F.3) follows a uniformly random accepting lasso. With several
``--agents`` (independent training seeds) each row is mean ± sd over them, as
the paper reports three seeds. Paper: Ours 0.857–0.967, Ablation 0.533–0.722.

``--save`` writes every agent's success rates to a JSON file; ``--merge`` prints the
table of several such files (seeds or φ evaluated in separate processes or on separate
machines) without running anything. ``--jobs N`` runs the φ in N processes at once, one
φ each, and prints each row as its process ends: on a GPU, whose small batches leave it
mostly idle, four at once took 15 min of wall time for rows that took 37 min one after
the other (H200, three agents, 200 episodes); on a 2-core CPU it gains nothing.
``--primitive-temperature T`` acts every agent's primitives at action scale T instead of
the one it was trained with, ``--unstick W,D[,T]|off`` sets the stall rule
(``AgentSettings.unstick``; off: the agent always takes its policy's mode) and ``--brace
UP,Z|off`` the brace rule (``AgentSettings.brace``; off: the agent never goes limp); files
of different settings are not merged (files written before a rule existed count as off).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax

from gcrl_ltl.acting import agent_envs
from gcrl_ltl.acting.agent import LTLAgent
from gcrl_ltl.evaluation.suites import family_success, suites
from gcrl_ltl.evaluation.tables import mean_sd
from gcrl_ltl.evaluation.tasks import FAMILIES, sample_tasks
from gcrl_ltl.training.checkpoint import read_metadata

PAPER = {  # Table 2: Ours, Ablation (means over 3 seeds)
    "ant16_phi1": (0.967, 0.722), "ant16_phi2": (0.925, 0.713), "ant16_phi3": (0.935, 0.667),
    "ant16_phi4": (0.875, 0.593), "ant16_phi5": (0.868, 0.533), "ant16_phi6": (0.857, 0.565),
    "ant16_phi7": (0.882, 0.617), "ant16_phi8": (0.903, 0.655),
}


def success_rate(agent: LTLAgent, family: str, episodes: int, seed: int,
                 random_path: bool) -> float:
    """Success rate of ``episodes`` episodes of one φ (the family's rule and timeout)."""
    fam = FAMILIES[family]
    formulas = sample_tasks(family, episodes, agent.props, seed)
    result = agent.run_tasks(formulas, seed=seed, timeout=fam.timeout, random_path=random_path)
    return float(family_success(fam, result)[0].mean())


RULES = {"unstick": "stall rule", "brace": "brace rule"}
"""The acting rules (``agent_envs.RULE_PARSERS``) a ``--save`` file records as their option
writes them (``off`` where a file predates the rule)."""


def print_header(agents: list[str], episodes: int, seed: int, device: str,
                 primitive_temperature: float | None = None,
                 rules: dict[str, str] | None = None) -> None:
    acting = ("" if primitive_temperature is None
              else f", primitives acted at temperature {primitive_temperature}")
    acting += "".join(f", {RULES[k]} (--{k}) {v}" for k, v in (rules or {}).items())
    print(f"# Table 2 (Ant-16rooms): agents {', '.join(agents)}, {episodes} episodes "
          f"per spec, seed {seed}, device {device}{acting}")
    print(f"{'spec':<12} {'budget':>6} {'ours':>15} {'ablation':>15} {'paper ours':>10} "
          f"{'paper abl.':>10} {'seconds':>8}")


def print_row(family: str, ours: list[float], ablation: list[float], seconds: float) -> None:
    paper = PAPER.get(family, (float("nan"), float("nan")))
    print(f"{family:<12} {FAMILIES[family].timeout:>6d} {mean_sd(ours):>15} "
          f"{mean_sd(ablation):>15} {paper[0]:>10.3f} {paper[1]:>10.3f} {seconds:>8.1f}",
          flush=True)


def rule_texts(agent: LTLAgent) -> dict[str, str]:
    """The agent's acting rules as their options write them (``A,B[,C]`` or ``off``)."""
    def text(numbers):  # a whole number as itself (a window of 10**6 steps is no "1e+06")
        return "off" if numbers is None else ",".join(
            str(x) if isinstance(x, int) else f"{x:g}" for x in numbers)
    return {k: text(getattr(agent.setup, k)) for k in RULES}


def saved_rules(run: dict) -> dict[str, str]:
    """The acting rules of a ``--save`` record (``off`` for a file from before a rule)."""
    return {k: run.get(k, "off") for k in RULES}


def read_saved(paths: list[str]) -> list[dict]:
    """The ``--save`` files at ``paths`` (exits with one line on a bad file)."""
    runs = []
    for path in paths:
        try:
            run = json.loads(Path(path).read_text())
        except (OSError, ValueError) as err:
            sys.exit(f"table2_ant: cannot read {path}: {err}")
        missing = [k for k in ("agents", "episodes", "seed", "device", "rows")
                   if not isinstance(run, dict) or k not in run]
        if missing:
            sys.exit(f"table2_ant: {path} is not a --save file (missing {', '.join(missing)})")
        runs.append(run)
    return runs


def combine(runs: list[dict]) -> dict:
    """One ``--save`` record of several: each φ's row pools the agents of every run that
    has it (runs of other seeds, or of other φ run apart; one agent twice in a row is
    refused)."""
    settings = {(r["episodes"], r["seed"], r.get("primitive_temperature"),
                 *saved_rules(r).values()) for r in runs}
    if len(settings) > 1:
        sys.exit("table2_ant: the files differ in (episodes, seed, primitive temperature, "
                 f"{', '.join(RULES.values())}): {sorted(settings, key=str)}")
    (episodes, seed, temperature, *_), = settings
    families = dict.fromkeys(f for r in runs for f in r["rows"])
    rows = {}
    for family in sorted(families, key=lambda f: (f not in FAMILIES, f)):
        having = [r for r in runs if family in r["rows"]]
        pooled = [a for r in having for a in r["agents"]]
        if len(set(pooled)) < len(pooled):
            sys.exit(f"table2_ant: {family} has agent(s) twice: {sorted(pooled)}")
        parts = [r["rows"][family] for r in having]
        rows[family] = {key: [x for part in parts for x in part[key]]
                        for key in ("ours", "ablation")}
        rows[family]["seconds"] = sum(part["seconds"] for part in parts)
    return {"agents": list(dict.fromkeys(a for r in runs for a in r["agents"])),
            "episodes": episodes, "seed": seed, "primitive_temperature": temperature,
            **saved_rules(runs[0]),
            "device": ", ".join(sorted({r["device"] for r in runs})), "rows": rows}


def print_table(saved: dict) -> None:
    print_header(saved["agents"], saved["episodes"], saved["seed"], saved["device"],
                 saved.get("primitive_temperature"), saved_rules(saved))
    for family, row in saved["rows"].items():
        print_row(family, row["ours"], row["ablation"], row["seconds"])


def merge(paths: list[str]) -> None:
    """Print the table of several ``--save`` files (:func:`combine`)."""
    print_table(combine(read_saved(paths)))


def write_saved(saved: dict, path: str) -> None:
    """Atomic write of a ``--save`` record: a run cut short keeps what it had."""
    tmp = Path(path).with_suffix(".tmp")
    tmp.write_text(json.dumps(saved, indent=1))
    tmp.replace(path)


def run_in_processes(args: argparse.Namespace, families: tuple[str, ...]) -> dict:
    """Each φ in a process of its own, ``args.jobs`` at once (this script with one
    ``--specs`` and a ``--save`` in a temporary folder); the rows print as they end.
    The children do not preallocate GPU memory, so that several share one card."""
    env = {**os.environ, "XLA_PYTHON_CLIENT_PREALLOCATE": "false"}
    with tempfile.TemporaryDirectory(prefix="table2_ant_") as tmp:
        pending, running, done = list(families), {}, []
        while pending or running:
            while pending and len(running) < args.jobs:
                family = pending.pop(0)
                save = str(Path(tmp) / f"{family}.json")
                log = open(Path(tmp) / f"{family}.log", "w")  # noqa: SIM115 (closed below)
                cmd = [sys.executable, __file__, "--agents", *args.agents, "--episodes",
                       str(args.episodes), "--seed", str(args.seed), "--specs", family,
                       "--save", save]
                if args.primitive_temperature is not None:
                    cmd += ["--primitive-temperature", str(args.primitive_temperature)]
                for rule in RULES:
                    if getattr(args, rule) is not None:
                        cmd.append(f"--{rule}={getattr(args, rule)}")  # "-1,0.75" too
                running[family] = (subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                                    env=env), log, save)
            time.sleep(0.5)
            for family, (proc, log, save) in list(running.items()):
                if proc.poll() is None:
                    continue
                log.close()
                del running[family]
                if proc.returncode != 0:
                    for other, _, _ in running.values():
                        other.kill()
                    tail = Path(log.name).read_text().strip().splitlines()[-5:]
                    sys.exit(f"table2_ant: {family} failed (exit {proc.returncode}):\n"
                             + "\n".join(tail))
                (run,) = read_saved([save])
                row = run["rows"][family]
                print_row(family, row["ours"], row["ablation"], row["seconds"])
                done.append(run)
        return combine(done)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", nargs="+", default=["ant16rooms"],
                        help="checkpoints (names or paths), one per training seed")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--specs", nargs="+", default=None,
                        help="families to run (default: the paper suite, φ1–φ8)")
    parser.add_argument("--save", default=None, help="write the success rates to this JSON")
    parser.add_argument("--jobs", type=int, default=1,
                        help="run the φ in this many processes at once (for a GPU)")
    parser.add_argument("--primitive-temperature", type=float, default=None, metavar="T",
                        help="act the agents' primitives at this action scale (default: "
                             "each agent's own)")
    parser.add_argument("--unstick", default=None, metavar="W,D[,T]|off",
                        help="the stall rule (default: the env's AgentSettings.unstick)")
    parser.add_argument("--brace", default=None, metavar="UP,Z|off",
                        help="the brace rule (default: the env's AgentSettings.brace)")
    parser.add_argument("--merge", nargs="+", default=None, metavar="JSON",
                        help="print the table of these --save files instead of running")
    args = parser.parse_args()
    if args.merge:
        merge(args.merge)
        return
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.primitive_temperature is not None and not args.primitive_temperature > 0:
        parser.error(f"--primitive-temperature must be > 0, got {args.primitive_temperature}")
    acting = {}
    for rule in RULES:
        try:
            if getattr(args, rule) is not None:
                acting[rule] = agent_envs.RULE_PARSERS[rule](getattr(args, rule))
        except ValueError as err:
            parser.error(f"--{rule}: {err}")
    families = tuple(args.specs or suites("ant16rooms")["paper"])
    unknown = [f for f in families if f not in FAMILIES]
    if unknown:
        parser.error(f"unknown --specs {unknown}; known: {sorted(suites('ant16rooms')['paper'])}")
    try:  # a bad name or file: one line, before any process starts
        for name in args.agents:
            env_name = read_metadata(agent_envs.resolve(name)).get("env_name")
            if env_name != "ant16rooms":
                raise ValueError(f"{name} is an agent of {env_name!r}, not of ant16rooms")
    except (FileNotFoundError, ValueError) as err:
        parser.error(str(err).strip('"'))
    if args.jobs > 1 and len(families) > 1:
        print(f"# {len(families)} φ in {min(args.jobs, len(families))} processes at once; "
              "each row prints as its process ends", flush=True)
        saved = run_in_processes(args, families)
        print_table(saved)
        if args.save:
            write_saved(saved, args.save)
        return
    agents = [LTLAgent.load(a, primitive_temperature=args.primitive_temperature, **acting)
              for a in args.agents]
    device = str(jax.devices()[0])
    rules = rule_texts(agents[0])
    print_header(args.agents, args.episodes, args.seed, device, args.primitive_temperature,
                 rules)
    saved = {"agents": args.agents, "episodes": args.episodes, "seed": args.seed,
             "primitive_temperature": args.primitive_temperature, **rules,
             "device": device, "rows": {}}
    for family in families:
        start = time.perf_counter()
        ours = [success_rate(a, family, args.episodes, args.seed, False) for a in agents]
        ablation = [success_rate(a, family, args.episodes, args.seed, True) for a in agents]
        seconds = time.perf_counter() - start
        print_row(family, ours, ablation, seconds)
        saved["rows"][family] = {"ours": ours, "ablation": ablation, "seconds": seconds}
        if args.save:  # after every row: a run cut short keeps what it finished
            write_saved(saved, args.save)


if __name__ == "__main__":
    main()
