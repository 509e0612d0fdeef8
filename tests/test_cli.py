"""The ``gcrl-ltl`` command line: translate, plan, errors, lazy subcommands, no JAX."""

from __future__ import annotations

import subprocess
import sys

import pytest

from gcrl_ltl.commands import cli


def run(capsys, *argv):
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_translate_prints_hoa_by_default_and_dot_or_summary_on_request(capsys):
    rc, out, err = run(capsys, "translate", "GF(y & XF w) & G!r")
    assert rc == 0 and out.startswith("HOA: v1") and "--END--" in out and err == ""
    rc, out, _ = run(capsys, "translate", "a U b", "--dot")
    assert rc == 0 and out.lstrip().startswith("digraph")
    rc, out, _ = run(capsys, "translate", "a U b", "--summary", "--props", "b,a,c")
    assert rc == 0 and "props: b, a, c" in out and "->" in out


def test_plan_prints_the_lasso_readably(capsys):
    rc, out, _ = run(capsys, "plan", "GF(y & XF w) & G!r", "--props", "j,r,w,y", "--exclusive")
    assert rc == 0
    prefix, cycle = out.split("cycle:")
    assert "reach y" in prefix and "avoid: r" in prefix
    assert "jump" in cycle and "reach w" in cycle and "cost:" in cycle
    rc, out, _ = run(capsys, "plan", "F a", "--omega", "2")
    assert rc == 0 and "stay at the accepting node forever" in out and "cost: 1" in out


@pytest.mark.parametrize("argv, message", [
    (["plan", "F (a &"], "column"),
    (["translate", "F (a &"], "column"),
    (["plan", "F x", "--props", "a,b"], "unknown proposition x"),
    (["plan", "F a & G !a"], "unsatisfiable"),
    (["plan", "F(a & b)", "--exclusive"], "two propositions"),
    (["run", "letters", "F a", "--primitive-temperature", "0.5"],
     "the letters agent acts without primitive skills"),
])
def test_user_errors_are_one_line_and_exit_2(capsys, argv, message):
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


def test_subcommands_are_loaded_lazily(monkeypatch, capsys):
    broken = cli.Command("later", "added by another module", "no_such_module_xyz:configure")
    monkeypatch.setattr(cli, "COMMANDS", cli.COMMANDS + (broken,))
    assert run(capsys, "plan", "F a")[0] == 0  # the other target is never imported
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    assert "later" in capsys.readouterr().out
    with pytest.raises(ModuleNotFoundError):
        cli.main(["later"])


def test_console_entry_point_never_imports_jax():
    code = (
        "import sys\n"
        "from gcrl_ltl.commands.cli import main\n"
        "assert main(['translate', 'GF(y & XF w) & G!r']) == 0\n"
        "assert main(['plan', 'F(a & F b)', '--exclusive']) == 0\n"
        "assert main(['plan', 'F x', '--props', 'a']) == 2\n"
        "import gcrl_ltl, planner\n"
        "planner.plan, planner.Monitor\n"
        "print('jax' in sys.modules, file=sys.stderr)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stderr.strip().splitlines()[-1] == "False"


def test_module_runs_as_a_script():
    def cli_run(*argv):
        return subprocess.run([sys.executable, "-m", "gcrl_ltl.commands.cli", *argv],
                              capture_output=True, text=True, timeout=120)

    done = cli_run("plan", "F a & F b", "--exclusive")
    assert done.returncode == 0 and "prefix:" in done.stdout
    done = cli_run("plan", "X p")
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "exactly one step" in done.stderr


@pytest.mark.parametrize("name", [c.name for c in cli.COMMANDS])
def test_every_registered_subcommand_has_help(name, capsys):
    with pytest.raises(SystemExit) as done:
        cli.main([name, "--help"])
    assert done.value.code == 0 and f"gcrl-ltl {name}" in capsys.readouterr().out


# ------------------------------------------------------------------ help, config, run wording
def _leaves(node, prefix=""):
    import dataclasses

    for f in dataclasses.fields(node):
        value = getattr(node, f.name)
        if dataclasses.is_dataclass(value):
            yield from _leaves(value, f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}"


@pytest.mark.parametrize("preset", ["letters", "zones_cpu", "ant16rooms_cpu"])
def test_config_lists_every_key_set_accepts_with_its_doc(preset, capsys):
    from gcrl_ltl.commands.config_cli import format_value
    from gcrl_ltl.training import config as C

    rc, out, err = run(capsys, "config", preset)
    assert rc == 0 and err == ""
    cfg = C.get_preset(preset)
    shown = {line.split(" = ")[0]: line for line in out.splitlines()
             if " = " in line and not line.startswith(("#", " "))}
    expected = ({k for k in _leaves(cfg)
                 if k not in ("env.name", "env.config", "env.train_config",
                              "env.value_config")}
                | {f"env.{section}.{k}" for k in C.env_config_fields(cfg.env.name)
                   for section in ("config", "train_config", "value_config")})
    assert set(shown) == expected
    lines = out.splitlines()
    for s in C.settings(cfg):
        if s.key == "env.name":
            continue
        i, doc = lines.index(shown[s.key]) + 1, []
        while i < len(lines) and lines[i].startswith("    "):
            doc.append(lines[i].strip())
            i += 1
        assert s.doc and " ".join(doc) == s.doc, s.key  # the docstring follows its key
        value = shown[s.key].split(" = ", 1)[1].split("  [default")[0]
        assert value == format_value(s.value)
        # what is printed is what --set reads back
        assert C.apply_overrides(cfg, [f"{s.key}={value}"]) == cfg or s.key.startswith(
            ("env.config.", "env.train_config.", "env.value_config."))
    assert "[default 0.0003]" in out or preset != "letters"


def test_config_of_an_env_is_its_default_preset(capsys):
    assert run(capsys, "config", "zones")[1] == run(capsys, "config", "zones")[1]
    rc, out, _ = run(capsys, "config", "zones")
    assert rc == 0 and out.startswith("# preset zones of zones")


@pytest.mark.parametrize("argv, shown", [
    (["run", "--help"], ["(default: 1)", "(default: 0)", "default: auto"]),
    (["eval", "--help"], ["paper, avoidance for letters", "(default: 1000)", "(default: paper)"]),
    (["train", "--help"], ["zones, zones_cpu for zones", "gcrl-ltl config PRESET",
                           "(default: runs)"]),
    (["plan", "--help"], ["(default: 5)"]),
])
def test_help_shows_defaults_presets_and_suites(argv, shown, capsys):
    with pytest.raises(SystemExit):
        cli.main(argv)
    text = " ".join(capsys.readouterr().out.split())
    for s in shown:
        assert s in text, s


def _plan(cycle=(), hold_stay=0):
    from planner.planning.search import Plan, PlanStep

    step = PlanStep(target_pos=1, target_neg=0, avoid=0, stay=0, kind="reach", node=1)
    return Plan(props=("a", "b"), prefix=(step,), cycle=cycle, cost=1.0, hold_stay=hold_stay)


def _result(plan, success, steps, verdicts, visits, horizon=75, ended=None):
    import types

    import numpy as np

    n = len(success)
    success = np.array(success)
    return types.SimpleNamespace(
        plans=(plan,), success=success, steps=np.array(steps), verdicts=np.array(verdicts),
        ended=np.full(n, -1) if ended is None else np.array(ended),
        accepting_visits=np.array(visits), traces=np.zeros((n, horizon + 1, 2), bool),
        discounted_return=np.where(success, 0.5, 0.0), success_rate=success.mean(),
        mean_discounted_return=float(np.where(success, 0.5, 0.0).mean()))


def test_run_says_when_the_label_model_keeps_the_agent_off_a_letter():
    import dataclasses

    from gcrl_ltl.commands.run_report import danger_rule

    avoiding = _plan()
    avoiding = dataclasses.replace(avoiding, prefix=(dataclasses.replace(
        avoiding.prefix[0], avoid=2),))
    assert danger_rule(avoiding, True)[0].startswith("danger rule: the moves that enter")
    assert danger_rule(avoiding, False) == [] and danger_rule(_plan(), True) == []
    assert "blocked besides" in danger_rule(avoiding, True, shields=True)[0]


def test_run_output_is_worded_for_the_kind_of_task():
    from gcrl_ltl.commands.run_report import report

    finite = report(_result(_plan(), [True, False], [7, -1], [1, -1], [70, 0]), seed=3)
    assert finite[0] == "episode 0: success after 7 steps"
    assert finite[1] == "episode 1: no success (violated after 75 steps)"
    assert finite[-1].startswith("success rate 0.500, mean steps to success 7.0")
    assert "seed 3" in finite[-1] and not any("accepting" in line for line in finite)
    assert "discounted return 0.25 " in finite[-1]
    long = _result(_plan(), [True, False], [900, -1], [1, -1], [70, 0])
    long.mean_discounted_return = 0.99 ** 900 / 2  # the Ant's legs: not printed as 0.000
    assert "discounted return 5.9e-05 " in report(long, seed=0)[-1]
    assert not any("ended" in line for line in finite)
    fell = report(_result(_plan(), [True, False], [7, -1], [1, 0], [70, 0], ended=[-1, 12]), 0)
    assert fell[1] == ("episode 1: no success (undecided after 12 steps, when the env ended "
                       "the episode)")
    assert fell[-1].startswith("1 of 2 episode(s) ended by the env before the timeout")

    cycle = (_plan().prefix[0],)
    assert _plan(cycle=cycle).kind == "repeat" and _plan().kind == "finite"
    rounds = report(_result(_plan(cycle=cycle), [False] * 2, [-1] * 2, [0, -1], [5, 0]), 0)
    assert rounds[0] == "episode 0: 5 rounds of the cycle completed in 75 steps"
    assert rounds[1].startswith("episode 1: violated")
    assert rounds[-1].startswith("rounds per episode 2.50 (median 2.5), violated 0.500")

    assert _plan(hold_stay=2).kind == "hold"
    held = report(_result(_plan(hold_stay=2), [True, False], [20, -1], [0, 0], [55, 0]), 0)
    assert held[0] == "episode 0: held b for the last 55 of 75 steps"
    assert held[1] == "episode 1: not holding b at the end of 75 steps"
    assert held[-1].startswith("steps holding b at the end 27.5")
