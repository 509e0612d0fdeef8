"""Deeply nested formulas: parsed by a loop, rewritten, translated, planned and
monitored on a stack sized for them, refused past the named limit — never a
RecursionError."""

from __future__ import annotations

import sys

import pytest

from gcrl_ltl.commands import cli
from planner.automata import translate
from planner.errors import LTLSyntaxError, UnknownPropositionError
from planner.formulas import (
    And,
    Finally,
    Next,
    Prop,
    holds,
    negate,
    nnf,
    parse,
    simplify,
    to_string,
)
from planner.formulas.deep import SHALLOW
from planner.formulas.parser import MAX_DEPTH
from planner.planning import monitor_for, planner_for


def chain(op: str, n: int, atom: str = "a") -> str:
    return f" {op} ".join([atom] * n)


DEEP = {  # text -> depth of its tree
    "F^500": ("F " * 500 + "a", 501),
    "560 conjuncts": (" & ".join(f"F p{i % 5}" for i in range(560)), 561),
    "560 distinct conjuncts": (" & ".join(f"p{i}" for i in range(560)), 560),
    "X^500": ("X " * 500 + "a", 501),
    "U chain 200": (" U ".join(f"p{i % 3}" for i in range(200)), 200),
    "G!G! 600": ("G ! " * 300 + "a", 601),
    "-> chain 700": (" -> ".join(f"p{i % 3}" for i in range(700)), 700),
    "parentheses 5000": ("(" * 5000 + "F a" + ")" * 5000, 2),
    "nested F(a & F(...)) 300": ("F(a & " * 150 + "b" + ")" * 150, 301),
}


def run(capsys, *argv):
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("name", list(DEEP))
def test_deep_formulas_translate_through_the_cli(capsys, name):
    text, depth = DEEP[name]
    f = parse(text)
    assert f._depth == depth
    rc, out, err = run(capsys, "translate", text, "--summary")
    assert rc == 0 and err == "" and "states:" in out


@pytest.mark.parametrize("name", ["F^500", "560 conjuncts", "G!G! 600", "-> chain 700",
                                  "parentheses 5000", "nested F(a & F(...)) 300"])
def test_deep_formulas_plan_through_the_cli(capsys, name):
    rc, out, err = run(capsys, "plan", DEEP[name][0])
    assert rc == 0 and err == "" and "cost:" in out, err


def test_deep_formulas_have_the_automata_of_their_simplified_forms():
    assert translate("F " * 500 + "a") == translate("F a")
    assert translate(DEEP["560 conjuncts"][0]) == translate(
        "F p0 & F p1 & F p2 & F p3 & F p4")
    x = translate("X " * 500 + "a")  # one state per X, and the accepting sink
    assert x.n_states == 502


def test_deep_formula_judged_by_the_monitor_and_the_semantics():
    text = "X " * 300 + "a"
    assert holds(text, prefix=[set()] * 300, cycle=[{"a"}])
    assert not holds(text, prefix=[set()] * 299, cycle=[set()])
    m = monitor_for(DEEP["560 conjuncts"][0], tuple(f"p{i}" for i in range(5)))
    import numpy as np

    trace = np.eye(5, dtype=bool)[None]  # p0, p1, ... p4 one after the other
    assert m.finite_success(trace)[0][0]


def test_api_built_formulas_hash_compare_print_and_rewrite_without_recursion():
    def tower(n):
        f = Prop("a")
        for _ in range(n):
            f = Finally(Next(f))
        return f

    f, g = tower(3000), tower(3000)  # 6001 deep, built without the parser
    assert f is not g and f == g and hash(f) == hash(g)
    assert f != tower(2999) and f != And(f, f)
    text = to_string(f)
    assert text.startswith("FXFX") and text.endswith("a")
    assert nnf(f) == f and negate(negate(f)) == f
    assert simplify(tower(900)) == parse("X" * 900 + "F a")  # F X f = X F f


def test_the_recursion_limit_is_restored_and_errors_cross_the_worker():
    before = sys.getrecursionlimit()
    deep = "F(a & " * (SHALLOW + 50) + "zz" + ")" * (SHALLOW + 50)
    with pytest.raises(UnknownPropositionError, match="zz"):
        planner_for(deep, ("a",)).plan()
    translate(deep)
    assert sys.getrecursionlimit() == before


@pytest.mark.parametrize("text", [
    "F " * MAX_DEPTH + "a",
    "X " * (MAX_DEPTH + 10) + "a",
    chain("U", MAX_DEPTH + 1),
    "!" * MAX_DEPTH + "a",
    "(" * MAX_DEPTH + "F " * MAX_DEPTH + "a" + ")" * MAX_DEPTH,
])
def test_past_the_limit_one_line_naming_it(capsys, text):
    with pytest.raises(LTLSyntaxError, match=f"nested more than {MAX_DEPTH} levels"):
        parse(text)
    for command in ("translate", "plan"):
        rc, out, err = run(capsys, command, text)
        assert rc == 2 and out == "" and err.count("\n") == 1, err
        assert "planner.formulas.parser.MAX_DEPTH" in err and "Traceback" not in err


def test_at_the_limit_everything_still_works(capsys):
    rc, out, err = run(capsys, "plan", "F " * (MAX_DEPTH - 1) + "a")
    assert rc == 0 and "reach a" in out, err
    rc, out, err = run(capsys, "translate", "!" * (MAX_DEPTH - 1) + "a", "--summary")
    assert rc == 0 and "states:" in out, err
