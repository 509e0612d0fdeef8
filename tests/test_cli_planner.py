"""``gcrl-ltl translate -F FILE`` / ``-`` (formulas one per line) and ``gcrl-ltl plan --hoa``."""

from __future__ import annotations

import io

import pytest

from gcrl_ltl.commands import cli
from planner.automata import from_hoa, to_hoa, translate
from planner.automata.translation import stages


def run(capsys, *argv, stdin=None, monkeypatch=None):
    if stdin is not None:
        monkeypatch.setattr("sys.stdin", io.StringIO(stdin))
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def automata(hoa_stream: str) -> list:
    """The automata of a stream of HOA texts."""
    return [from_hoa(part + "--END--\n") for part in hoa_stream.split("--END--\n")[:-1]]


FORMULAS = "# two tasks\nF(a & F b)\n\n  G(a -> X b)  \n"


def test_translate_reads_one_formula_per_line_from_a_file(capsys, tmp_path):
    path = tmp_path / "tasks.ltl"
    path.write_text(FORMULAS)
    rc, out, err = run(capsys, "translate", "-F", str(path))
    assert rc == 0 and err == ""
    assert automata(out) == [translate("F(a & F b)"), translate("G(a -> X b)")]
    assert out.count("HOA: v1") == 2 and 'name: "G(a -> Xb)"' in out
    rc, out, _ = run(capsys, "translate", "--file", str(path), "--summary", "--props", "b,a")
    assert rc == 0 and out.count("formula:") == 2 and "\n\nformula: G(a -> Xb)" in out
    assert out.count("props: b, a") == 2
    rc, out, _ = run(capsys, "translate", "-F", str(path), "--dot")
    assert rc == 0 and out.count("digraph") == 2


@pytest.mark.parametrize("argv", [["translate", "-"], ["translate", "-F", "-"]])
def test_translate_reads_stdin(capsys, monkeypatch, argv):
    rc, out, _ = run(capsys, *argv, stdin=FORMULAS, monkeypatch=monkeypatch)
    assert rc == 0 and automata(out) == [translate("F(a & F b)"), translate("G(a -> X b)")]


@pytest.mark.parametrize(("argv", "stdin", "message"), [
    (["translate", "-"], "F a\nF (a &\n", "<stdin>:2: column 7"),
    (["translate", "-"], "# nothing\n\n", "no formula in <stdin>"),
    (["translate", "-F", "/no/such/file"], None, "cannot read /no/such/file"),
    (["translate", "F a", "-F", "-"], None, "not both"),
    (["translate"], None, "give a formula"),
    (["translate", "F a", "--props", "b"], None, "missing from props: a"),
])
def test_translate_errors_are_one_line(capsys, monkeypatch, argv, stdin, message):
    rc, out, err = run(capsys, *argv, stdin=stdin, monkeypatch=monkeypatch)
    assert rc == 2 and out == "" and err.count("\n") == 1 and message in err


SPOT_TGBA = """HOA: v1
name: "GF(r & XF y) & G!w"
States: 2
Start: 0
AP: 3 "r" "w" "y"
acc-name: generalized-Buchi 2
Acceptance: 2 Inf(0)&Inf(1)
properties: trans-labels explicit-labels trans-acc
--BODY--
State: 0
[!0&!1] 0
[0&!1] 1 {0}
State: 1
[!1&!2] 1
[!1&2] 0 {1}
--END--
"""


def test_plan_reads_an_automaton(capsys, monkeypatch, tmp_path):
    path = tmp_path / "task.hoa"
    path.write_text(SPOT_TGBA)
    rc, out, err = run(capsys, "plan", "--hoa", str(path), "--props", "j,r,w,y", "--exclusive")
    assert rc == 0 and err == "", err
    assert f"automaton: {path}" in out and "props: j, r, w, y" in out
    assert "reach r" in out and "reach y" in out and "avoid: w" in out
    ours = to_hoa(stages("GF(r & XF y) & G!w").merged)
    rc, out, _ = run(capsys, "plan", "--hoa", "-", stdin=ours, monkeypatch=monkeypatch)
    assert rc == 0 and "reach r" in out and "cycle:" in out


@pytest.mark.parametrize(("argv", "stdin", "message"), [
    (["plan", "F a", "--hoa", "-"], "", "one of them"),
    (["plan"], None, "one of them"),
    (["plan", "--hoa", "-"], "HOA: v1 States: 1 Start: 0 Acceptance: 1 Fin(0) --BODY-- "
                              "State: 0 [t] 0 --END--", "only generalised Büchi"),
    (["plan", "--hoa", "-", "--props", "r,y"], SPOT_TGBA, "unknown proposition w"),
    (["plan", "--hoa", "/no/such.hoa"], None, "cannot read /no/such.hoa"),
])
def test_plan_errors_are_one_line(capsys, monkeypatch, argv, stdin, message):
    rc, out, err = run(capsys, *argv, stdin=stdin, monkeypatch=monkeypatch)
    assert rc == 2 and out == "" and err.count("\n") == 1 and message in err, err
