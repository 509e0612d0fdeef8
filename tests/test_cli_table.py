"""Every class of bad input of issue 12, through the real entry point
(``gcrl_ltl.commands.cli.main``): the exit status (2: usage error, 1: a valid command that
failed) and the one line on stderr — never a traceback."""

from __future__ import annotations

import functools
import shutil
from pathlib import Path

import numpy as np
import pytest

from gcrl_ltl.commands import cli

CHECKPOINTS = Path(__file__).resolve().parents[1] / "checkpoints"
DEEP_F = "F " * 500 + "a"
CONJUNCTS_560 = " & ".join(f"F {c}" for c in "abcdefgh" * 70)

# (argv, status, text of the one line); {tmp} is a fresh directory, {file} a plain file
TABLE = [
    # deep nesting without parentheses
    (["translate", DEEP_F], 0, None),
    (["plan", DEEP_F], 0, None),
    (["plan", CONJUNCTS_560], 0, None),
    (["run", "letters", DEEP_F], 0, None),
    (["run", "letters", CONJUNCTS_560, "--timeout", "20"], 0, None),
    (["plan", "F " * 2000 + "a"], 2, "nested more than 2000 levels deep (the limit "
                                     "planner.formulas.parser.MAX_DEPTH)"),
    # episode counts and other ranges
    (["run", "letters", "F a", "--episodes", "0"], 2,
     "argument --episodes: expected an integer in 1..100000000, got '0'"),
    (["run", "letters", "F a", "--episodes", "-4"], 2, "expected an integer in 1..100000000"),
    (["run", "letters", "F a", "--episodes", "1e308"], 2, "in 1..100000000, got '1e308'"),
    (["eval", "letters", "--episodes", "0"], 2, "expected an integer in 1..100000000, got '0'"),
    (["run", "letters", "F a", "--seed", "-1"], 2,
     "argument --seed: expected an integer in 0..4294967295, got '-1'"),
    (["run", "letters", "F a", "--seed", "1e30"], 2, "in 0..4294967295, got '1e30'"),
    (["run", "letters", "F a", "--replan-every", "-2"], 2,
     "argument --replan-every: expected an integer >= 0, got '-2'"),
    (["run", "letters", "F a", "--sigma", "nan"], 2,
     "argument --sigma: expected a number in (0, 1], got 'nan'"),
    (["run", "letters", "F a", "--timeout", "-3"], 2,
     "argument --timeout: expected an integer in 1..1000000, got '-3'"),
    (["run", "letters", "F a", "--sigma", "1e-300"], 2, "expected a number in (0, 1]"),
    (["run", "letters", "F a", "--unstick", "100"], 2,
     "argument --unstick: expected WINDOW,DISTANCE[,TEMPERATURE] (e.g. 100,0.5) or off, got '100'"),
    (["run", "letters", "F a", "--brace", "2,0.75"], 2,
     "argument --brace: expected MIN_UP,MAX_HEIGHT (e.g. 0.9,0.75) or off, got '2,0.75'"),
    (["run", "letters", "F a", "--brace", "0.9,0.75"], 2,
     "the brace rule needs a body that can tip and an agent over primitive skills; the "
     "letters agent has no posture (EnvSpec.posture)"),
    (["plan", "F a", "--omega", "nan"], 2, "argument --omega: expected a finite number >= 0"),
    # propositions
    (["translate", "F z", "--props", "a,b"], 2, "missing from props: z"),
    (["translate", "F a", "--props", "a,a"], 2, "repeated propositions"),
    (["plan", "F a", "--props", "a,a"], 2, "repeated propositions"),
    (["run", "letters", "F z"], 2, "unknown proposition z"),
    # damaged checkpoints (agent) and a damaged training state
    (["run", "{tmp}/truncated.npz", "F a"], 1, "is damaged or truncated"),
    (["run", "{tmp}/empty.npz", "F a"], 1, "is damaged or truncated"),
    (["run", "{tmp}/flipped.npz", "F a"], 1, "is damaged or truncated"),
    (["run", "{tmp}/missing.npz", "F a"], 2, "no checkpoint"),
    (["train", "letters", "--out", "{tmp}/state", "--resume", "--no-progress"], 1,
     "letters.train.npz is damaged or truncated"),
    # training settings
    (["train", "letters", "--set", "ppo.num_envs=0"], 2, "ppo.num_envs = 0: must be > 0"),
    (["train", "letters", "--set", "ppo.rollout_len=0"], 2, "ppo.rollout_len = 0: must be > 0"),
    (["train", "letters", "--set", "checkpoint_every=0"], 2, "checkpoint_every = 0: must be > 0"),
    (["train", "letters", "--set", "env.config.nope=1"], 2, "--set env.config.nope: no such"),
    (["train", "letters", "--set", "env.config=3"], 2, "--set env.config: no such setting"),
    (["train", "letters", "--set", "ppo=3"], 2, "--set ppo: no such setting"),
    (["train", "letters", "--set", "ppo.lr"], 2, "expected KEY=VALUE"),
    (["train", "letters", "--set", "ppo.lr=1e-3", "ppo.num_envs=0"], 2,
     "ppo.num_envs = 0: must be > 0"),
    (["train", "--set", "ppo.lr=1e-3", "letters"], 2,
     "ENV 'letters' was read as a --set item: write it before --set"),
    (["train"], 2, "the following arguments are required: ENV"),
    (["train", "letters", "--set", "env.config.wrap=maybe"], 2,
     "--set env.config.wrap=maybe: expected a boolean"),
    (["train", "zones", "--preset", "letters"], 2, "preset 'letters' is for letters, not zones"),
    (["train", "letters", "--set", "ppo.lr=abc"], 2, "--set ppo.lr=abc: expected a number"),
    (["train", "letters", "--set", "ppo.num_envs=x"], 2, "expected an integer, got 'x'"),
    (["train", "letters", "--set", "env.goal_props=zz"], 2,
     "goal_props: unknown proposition(s) 'zz'; known: a, b"),
    (["train", "letters", "--set", "env.config.pool_size=0"], 2, "pool_size must be at least 1"),
    (["train", "letters", "--set", "env.config.layout_split=tset"], 2,
     "layout_split must be one of train, validation, test"),
    (["train", "zones", "--set", "env.config.timestep=0"], 2, "ZoneEnv config: timestep = 0"),
    (["train", "zones", "--set", "env.config.zone_radius=-1"], 2,
     "ZoneEnv config: zone_radius = -1"),
    (["train", "letters", "--preset", "nope"], 2, "unknown preset 'nope'"),
    (["train", "letters", "--set", "ppo.lr=nan"], 2, "ppo.lr = nan: must be a finite number"),
    (["train", "letters", "--set", "ppo.gamma=2"], 2, "ppo.gamma = 2.0: must be in (0, 1]"),
    (["train", "letters", "--set", "ppo.total_steps=-1"], 2,
     "ppo.total_steps = -1: must be > 0"),
    (["train", "letters", "--set", "env.name=zones"], 2,
     "the environment is chosen by the ENV argument (letters)"),
    (["train", "zones", "--skills", "--set", "ppo.lr=nan"], 2, "ppo.lr = nan: must be a finite"),
    (["train", "zones", "--skills", "--set", "gamma=0.9"], 2, "--skills takes --set ppo.FIELD"),
    (["train", "letters", "--out", "{tmp}/resumed", "--resume", "--set", "ppo.lr=0.002"], 2,
     "cannot resume with other settings: ppo.lr was 0.001, now 0.002"),
    # unwritable outputs, found before anything runs
    (["run", "letters", "F a", "--plot", "{file}/x.png"], 2, "--plot = "),
    (["run", "letters", "F a", "--plot", "{tmp}/x.txt"], 2,
     "a picture is written as .png, .pdf, .svg, by its extension"),
    (["run", "letters", "F a", "--plot", ""], 2, "--plot = "),
    (["run", "letters", "F a", "--video", ""], 2, "--video = "),
    (["train", "letters", "--out", "{file}/runs"], 2, "--out = "),
    # tasks decided by the initial state
    (["run", "letters", "G a"], 2, "violated by the initial state"),
    (["run", "letters", "X a"], 2, "no executable plan"),
    # suites, presets, subcommands
    (["eval", "letters", "--suite", "nope"], 2, "unknown suite 'nope'"),
    (["config", "nope"], 2, "'nope' is neither a preset"),
    (["nope"], 2, "invalid choice: 'nope'"),
]


def _damaged_copies(tmp: Path) -> None:
    data = (CHECKPOINTS / "letters.npz").read_bytes()
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0xFF
    for name, content in [("truncated", data[: len(data) // 2]), ("empty", b""),
                          ("flipped", bytes(flipped))]:
        (tmp / f"{name}.npz").write_bytes(content)
        shutil.copy(CHECKPOINTS / "letters.json", tmp / f"{name}.json")
    (tmp / "state").mkdir()
    (tmp / "state" / "letters.train.npz").write_bytes(data[:1000])


def _saved_training_state(out: Path) -> None:
    """A training state saved under the preset's settings (its arrays are never read:
    the settings are compared first)."""
    from gcrl_ltl.training import checkpoint as ck
    from gcrl_ltl.training import config as C

    out.mkdir()
    cfg = C.get_preset("letters", "letters")
    ck.save_pytree(out / "letters.train", {"x": np.zeros(1)},
                   {"kind": "train_state", "config": C.to_dict(cfg), "updates": 1, "log": {}})


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("table")
    _damaged_copies(tmp)
    _saved_training_state(tmp / "resumed")
    (tmp / "a-file").write_text("not a directory")
    return tmp


@pytest.fixture(scope="module")
def shipped_agent():
    from gcrl_ltl.acting.agent import LTLAgent

    return LTLAgent.load("letters")


def call(capsys, argv):
    try:
        rc = cli.main(argv)
    except SystemExit as e:  # argparse
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize(("argv", "status", "line"), TABLE,
                         ids=[" ".join(a)[:60] for a, _, _ in TABLE])
def test_bad_input_is_one_line_with_its_exit_status(argv, status, line, workspace,
                                                    shipped_agent, capsys, monkeypatch):
    import gcrl_ltl.commands.agent_cli as agent_cli

    load = agent_cli._load_agent

    @functools.wraps(load)
    def cached(name, **acting):  # the shipped agent once
        if name == "letters" and not acting:
            return shipped_agent
        return load(name, **acting)

    monkeypatch.setattr(agent_cli, "_load_agent", cached)
    argv = [a.replace("{tmp}", str(workspace)).replace("{file}", str(workspace / "a-file"))
            for a in argv]
    rc, out, err = call(capsys, argv)
    assert "Traceback" not in err and rc == status, err
    if status == 0:
        assert err == "" and out
        return
    assert err.count("\n") == 1 and line in err, err
    assert err.startswith("gcrl-ltl")


def test_train_writes_into_runs_unless_told(capsys):
    parser = cli.build_parser(["train"])
    args = parser.parse_args(["train", "letters"])
    assert args.out == "runs" and "checkpoints" not in args.out
