"""Fuzz of the CLI's options: random values (ints negative and huge, nan/inf, empty,
unicode, formulas with typos, unknown ``--set`` keys, bad paths) for ``translate``,
``plan``, ``run``, ``eval`` and ``train`` through ``gcrl_ltl.commands.cli.main``.

Every case must end with status 0, or with 1 or 2 and exactly one line on stderr,
never a traceback. Work that a valid command would start is cut short where it is
heavy: training stops where the trainer would begin (after the config is checked and
the env is built), ``eval`` before its table, and ``run`` executes for real only
when it is small (LetterWorld, at most 4 episodes, timeouts 5/20/default, replanning
off or every 5 steps; else it stops after planning).

    python -m pytest tests/test_cli_fuzz.py -q            # 200 seeded cases (CI)
    python -m pytest tests/test_cli_fuzz.py -q -m slow    # 1200 cases
"""

from __future__ import annotations

import contextlib
import functools
import io
import random
import string
import traceback
from collections import Counter
from pathlib import Path

import pytest

from gcrl_ltl.commands import cli

CHECKPOINTS = Path(__file__).resolve().parents[1] / "checkpoints"
LETTERS = "abcdefghijkl"
FORMULAS = ["F a", "F(a & F b)", "!a U b", "GF(a & XF b) & G !c", "F(a & X(!b U c)) & G !d",
            "a U (b U c)", "G(a -> F b)", "FG a", "F a & F b & F c", "(a | b) W c",
            "GF(y & XF w) & G !r", "!j U (w & (!y U r))", "F(a & b)", "X a", "true", "false"]
TYPO_CHARS = "abczFGXURWM!&|()-><~^\"'=1 0é∞\t"


class Reached(BaseException):
    """The point where heavy work would start (a BaseException: handlers let it pass)."""


def number(rng: random.Random) -> str:
    if rng.random() < 0.5:  # a valid value half of the time, so cases get past the checks
        return rng.choice(["1", "2", "3", "5", "20", "0.9", "0.95", "7"])
    return rng.choice([
        str(rng.randint(-10, 10)), str(rng.randint(-10**6, 10**6)), str(10 ** rng.randint(6, 40)),
        str(-(10 ** rng.randint(3, 30))), "nan", "inf", "-inf", "1e308", "-0.0", "0.5", "1e-300",
        "3e6", " 7 ", "0x10", "1_000", "", "é", "∞", "1.5", "2", "1", "0", "0.95", "-1",
    ])


def text(rng: random.Random) -> str:
    alphabet = string.ascii_letters + string.digits + string.punctuation + " éß∞中\t"
    return rng.choice(["", " ", "é", "∞", "中文", "..", "-", "--", "a,a", "a,,b", "x" * 300,
                       "".join(rng.choice(alphabet) for _ in range(rng.randint(1, 12)))])


def formula(rng: random.Random) -> str:
    kind = rng.random()
    if kind < 0.1:
        conjuncts = (f"F {rng.choice(LETTERS)}" for _ in range(rng.randint(50, 600)))
        return rng.choice(["F " * rng.randint(100, 2500) + "a", "X " * rng.randint(50, 200) + "a",
                           " & ".join(conjuncts), "(" * rng.randint(1, 3000) + "a",
                           "G ! " * rng.randint(10, 500) + "b"])
    if kind < 0.2:
        return text(rng)
    f = list(rng.choice(FORMULAS))
    for _ in range(rng.choice([0, 0, 0, 1, 2, 3])):  # typos: drop, insert, replace
        i = rng.randrange(len(f) + 1)
        op = rng.random()
        if op < 0.33 and i < len(f):
            del f[i]
        elif op < 0.66:
            f.insert(i, rng.choice(TYPO_CHARS))
        elif i < len(f):
            f[i] = rng.choice(TYPO_CHARS)
    return "".join(f)


def props(rng: random.Random) -> str:
    if rng.random() < 0.5:
        return ",".join(LETTERS[: rng.randint(1, 12)])
    pool = list(LETTERS) + ["z", "", "a", "é", "1x", "j", "r", "w", "y"]
    return ",".join(rng.choice(pool) for _ in range(rng.randint(0, 6)))


def path(rng: random.Random, tmp: Path, suffix: str = "") -> str:
    return rng.choice([
        f"out{rng.randint(0, 3)}{suffix}", f"sub/dir/x{suffix}", f"{tmp}/a-file/x{suffix}",
        f"/proc/nope/x{suffix}", f"/dev/null/x{suffix}", "", ".", "..", f"{tmp}/damaged.npz",
        f"{tmp}/empty.npz", f"no/such/file{suffix}", f"é∞{suffix}", "a-file",
    ])


def agent(rng: random.Random, tmp: Path) -> str:
    return rng.choice(["letters"] * 6 + ["zones", "ant16rooms", "nope", "", f"{tmp}/damaged.npz",
                                         f"{tmp}/empty.npz", "missing.npz", f"{tmp}/a-file",
                                         str(CHECKPOINTS / "letters.npz"), "../x", "é"])


def set_item(rng: random.Random, keys: list[str]) -> str:
    key = rng.choice(keys + ["nope", "ppo.nope", "env.config.nope", "ppo", "env.config", "",
                             "eval", "ppo..lr", ".", "env.name", "algorithm"])
    value = rng.choice([number(rng), text(rng), "true", "false", "none", "256,256", "(1, 2)",
                        "[]", "-3,4", "gcsl", "ppo", "letters", "zones"])
    return rng.choice([f"{key}={value}", key, f"={value}", f"{key}=", f"{key}=={value}"])


def options(rng: random.Random, pool: dict) -> list[str]:
    """A random subset of the command's options with random values."""
    out: list[str] = []
    for name, make in rng.sample(list(pool.items()), rng.randint(0, min(4, len(pool)))):
        out += [name] if make is None else [name, make()]
    if rng.random() < 0.05:
        out.append(rng.choice(["--nope", "-x", "--", "-", "--episodes"]))
    return out


def case(rng: random.Random, tmp: Path, keys: list[str]) -> list[str]:
    """One random command line."""
    command = rng.choice(["translate", "plan", "run", "run", "eval", "train", "train"])
    common = {"--seed": lambda: number(rng), "--sigma": lambda: number(rng),
              "--replan-every": lambda: number(rng), "--random-path": None}
    if command == "translate":
        head = rng.choice([[formula(rng)], ["-F", path(rng, tmp, ".ltl")], ["-"], [],
                           [formula(rng), "-F", "-"]])
        pool = {"--props": lambda: props(rng), "--dot": None, "--summary": None, "--hoa": None}
    elif command == "plan":
        head = rng.choice([[formula(rng)], ["--hoa", path(rng, tmp, ".hoa")], ["--hoa", "-"], []])
        pool = {"--props": lambda: props(rng), "--exclusive": None,
                "--omega": lambda: number(rng)}
    elif command == "run":
        head = [agent(rng, tmp), formula(rng)] if rng.random() < 0.95 else [agent(rng, tmp)]
        pool = {"--episodes": lambda: number(rng), "--timeout": lambda: number(rng),
                "--plot": lambda: path(rng, tmp, ".png"),
                "--video": lambda: rng.choice(["x.avi", "", "v.gif", f"{tmp}/a-file/v.gif"]),
                **common}
    elif command == "eval":
        head = [agent(rng, tmp)]
        pool = {"--suite": lambda: rng.choice(["paper", "avoidance", "nope", "", "eventually",
                                                "depth_15", text(rng)]),
                "--episodes": lambda: number(rng), **common}
    else:
        head = [rng.choice(["letters", "letters", "zones", "ant16rooms", "nope", "", "é"])]
        pool = {"--preset": lambda: rng.choice(["letters", "zones", "zones_cpu", "ant16rooms_cpu",
                                                 "nope", ""]),
                "--set": lambda: set_item(rng, keys), "--out": lambda: path(rng, tmp),
                "--name": lambda: rng.choice(["x", "", "../x", "a/b", "é", text(rng)]),
                "--resume": None, "--no-progress": None, "--logdir": lambda: path(rng, tmp),
                "--skills": None}
        out = options(rng, pool)
        while rng.random() < 0.5:  # several --set
            out += ["--set", set_item(rng, keys)]
        return [command, *head, *out]
    return [command, *head, *options(rng, pool)]


def _small_run(self, formulas, *args, timeout=None, replan_every=None, **kwargs):
    """``LTLAgent._run_batch``, for real only when small and compiled before."""
    if (len(formulas) > 4 or timeout not in (None, 5, 20) or replan_every not in (None, 5)
            or self.setup.name != "letters"):
        raise Reached
    return _small_run.original(self, formulas, *args, timeout=timeout, replan_every=replan_every,
                               **kwargs)


def _raise(*args, **kwargs):
    raise Reached


@pytest.fixture(scope="module")
def agents():
    from gcrl_ltl.acting.agent import LTLAgent

    return {"letters": LTLAgent.load("letters")}


@pytest.fixture
def sandbox(tmp_path, monkeypatch, agents):
    """A working directory to write into, damaged files, and the heavy steps cut short."""
    import gcrl_ltl.commands.agent_cli as agent_cli
    import gcrl_ltl.evaluation.suites
    import gcrl_ltl.training.primitives
    import gcrl_ltl.training.train
    from gcrl_ltl.acting.agent import LTLAgent

    (tmp_path / "a-file").write_text("not a directory")
    data = (CHECKPOINTS / "letters.npz").read_bytes()
    (tmp_path / "damaged.npz").write_bytes(data[: len(data) // 3])
    (tmp_path / "empty.npz").write_bytes(b"")
    (tmp_path / "tasks.ltl").write_text("F a\nF(a &\n")
    monkeypatch.chdir(tmp_path)
    _small_run.original = LTLAgent._run_batch
    monkeypatch.setattr(LTLAgent, "_run_batch", _small_run)
    training, suites = gcrl_ltl.training, gcrl_ltl.evaluation.suites
    for module, name in [(training.train, "run_ppo"), (training.train, "run_gcsl"),
                         (training.primitives, "main"), (suites, "run_table"),
                         (agent_cli, "_write_video")]:
        monkeypatch.setattr(module, name, _raise)
    load = agent_cli._load_agent

    @functools.wraps(load)
    def cached(name, **acting):
        key = (name, *sorted(acting.items()))
        if key not in agents:
            agents[key] = load(name, **acting)
        return agents[key]

    monkeypatch.setattr(agent_cli, "_load_agent", cached)
    return tmp_path


def run_case(argv: list[str], stdin: str) -> tuple[str, tuple[str, str] | None]:
    """``(outcome, problem)``: outcome ``"0"``, ``"1"``, ``"2"`` (exit status) or
    ``"cut short"``; problem None if the case ended properly, else ``(what, detail)``."""
    out, err = io.StringIO(), io.StringIO()
    try:
        with (contextlib.redirect_stdout(out), contextlib.redirect_stderr(err),
              _stdin(stdin)):
            try:
                rc = cli.main(argv)
            except SystemExit as e:
                rc = e.code
    except Reached:
        return "cut short", None
    except BaseException:  # noqa: B036 - any escape is a traceback for the user
        return "traceback", ("traceback", traceback.format_exc(limit=-3))
    lines = err.getvalue().splitlines()
    if rc == 0:
        return "0", None
    if rc not in (1, 2):
        return str(rc), ("status", f"{rc}: {err.getvalue()[-300:]}")
    if len(lines) != 1 or not lines[0].startswith("gcrl-ltl"):
        return str(rc), ("lines", err.getvalue()[-500:])
    return str(rc), None


@contextlib.contextmanager
def _stdin(content: str):
    import sys

    saved, sys.stdin = sys.stdin, io.StringIO(content)
    try:
        yield
    finally:
        sys.stdin = saved


def fuzz(n: int, seed: int, tmp: Path) -> tuple[list[tuple[list[str], str, str]], Counter]:
    """Run ``n`` random cases: the failures as ``(argv, what, detail)``, and how many
    cases ended how (``(command, outcome)``)."""
    from gcrl_ltl.training import config as C

    keys = [s.key for s in C.settings(C.get_preset("letters", "letters"))]
    keys += [s.key for s in C.settings(C.get_preset("zones", "zones"))]
    rng = random.Random(seed)
    failures, outcomes = [], Counter()
    for _ in range(n):
        argv = case(rng, tmp, sorted(set(keys)))
        stdin = "\n".join(formula(rng) for _ in range(rng.randint(0, 3)))
        outcome, bad = run_case(argv, stdin)
        outcomes[argv[0], outcome] += 1
        if bad is not None:
            failures.append((argv, *bad))
    return failures, outcomes


def _report(failures) -> str:
    return "\n\n".join(f"{[a[:80] for a in argv]}\n{what}: {detail}"
                       for argv, what, detail in failures[:5])


def _check(n: int, seed: int, tmp: Path) -> None:
    failures, outcomes = fuzz(n, seed, tmp)
    print(f"{n} cases, seed {seed}: " + ", ".join(
        f"{command} {outcome}: {k}" for (command, outcome), k in sorted(outcomes.items())))
    assert not failures, f"{len(failures)} of {n} cases failed:\n{_report(failures)}"
    ended = {outcome for (_, outcome) in outcomes}
    assert {"0", "2", "cut short"} <= ended  # the cases reach every kind of ending


def test_fuzz_of_cli_options_200_cases(sandbox):
    _check(200, seed=12, tmp=sandbox)


@pytest.mark.slow
def test_fuzz_of_cli_options_1200_cases(sandbox):
    _check(1200, seed=2024, tmp=sandbox)
