"""Lasso search on G_B (Sec. 3.2), the planning API and its errors."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_graph import ANT_FORMULA, ANT_PROPS, FIG1, FIG2, FIG3

from planner import (
    NoExecutablePlanError,
    Plan,
    Planner,
    PlanningError,
    UnknownPropositionError,
    UnsatisfiableError,
    best_lasso,
    build_graph,
    plan,
    planner_for,
    random_lasso,
    weights,
)
from planner.automata import from_hoa
from planner.automata.buchi import Buchi, Edge
from planner.formulas import LTLSyntaxError, holds


def names(props, mask):
    return {p for i, p in enumerate(props) if mask >> i & 1}


def lasso_word(p: Plan):
    """A lasso word that follows the plan: per step an optional travel letter that keeps
    the self-loop constraint, then a letter in the target region (a jump keeps the
    previous letter when it is in the target region)."""

    def run(steps, prev):
        out = []
        for s in steps:
            if s.kind == "jump":
                letter = prev if not names(p.props, s.target_neg) & prev else set()
            else:
                if s.avoid or s.stay:
                    out.append(names(p.props, s.stay))
                letter = names(p.props, s.target_pos)
            out.append(letter)
            prev = letter
        return out, prev

    prefix, last = run(p.prefix, set())
    cycle = run(p.cycle, last)[0] if p.cycle else [names(p.props, p.hold_stay)]
    return prefix, cycle


def route(p: Plan):
    return [" & ".join(sorted(names(p.props, s.target_pos))) for s in p.prefix + p.cycle]


# ---------------------------------------------------------------- hand-built automata


def test_fig1_lasso_loops_through_the_jump():
    g = build_graph(FIG1)
    p = best_lasso(g, *weights(g))
    r, w, y = (1 << FIG1.props.index(x) for x in "rwy")
    assert [(s.kind, s.target_pos, s.avoid) for s in p.prefix] == [("reach", y, r)]
    assert [(s.kind, s.target_pos, s.avoid) for s in p.cycle] == [
        ("jump", 0, 0), ("reach", w, r), ("reach", y, r)]
    assert p.cost == 1 + 5 * 2  # the jump weighs 0


def test_fig2_plan_with_and_without_exclusive():
    g = build_graph(FIG2)
    p = best_lasso(g, *weights(g))
    assert route(p) == ["r & w"] and p.cycle == () and p.cost == 1
    ge = build_graph(FIG2, exclusive=True)
    p = best_lasso(ge, *weights(ge))
    j, y = (1 << FIG2.props.index(x) for x in "jy")
    assert route(p) == ["w", "r"] and [s.avoid for s in p.prefix] == [j, y]
    assert p.cycle == () and p.hold_avoid == p.hold_stay == 0 and p.cost == 2


ROOM = {name: (int(name[5]), int(name[7])) for name in ANT_PROPS}
OBSTACLES = {(1, 0), (2, 3)}


def room_values(props, start=(0, 0)):
    """𝒱 = 0.9^d, d = shortest route over the 4 x 4 rooms, where crossing a room with an
    obstacle costs 4 (a detour) and any other room 1: low value near obstacles."""
    cells = list(itertools.product(range(4), range(4)))
    inf = float("inf")
    d = {(a, b): (0 if a == b else inf) for a in cells for b in cells}
    for a in cells:
        for b in cells:
            if abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1:
                d[a, b] = 4 if b in OBSTACLES else 1
    for k, a, b in itertools.product(cells, cells, cells):
        d[a, b] = min(d[a, b], d[a, k] + d[k, b])
    pos = [ROOM[p] for p in props]

    def values(g_from, g_to):
        return np.array([0.9 ** d[start if f < 0 else pos[f], pos[t]]
                         for f, t in zip(g_from, g_to, strict=True)])

    return values


def test_fig3_values_pick_the_obstacle_free_route():
    g = build_graph(FIG3)
    p = best_lasso(g, *weights(g, room_values(FIG3.props)))
    assert route(p)[0] == "room_0_2" and "room_2_0" not in route(p)
    assert route(p)[4:] == ["room_1_1", "room_1_3"] and "room_3_3" not in route(p)
    assert p.cycle == ()
    uniform = best_lasso(g, *weights(g))
    assert len(uniform.prefix) == 6 and uniform.cost == 6


def test_random_path_covers_the_eight_routes_deterministically():
    g = build_graph(FIG3)
    edge_w, hold_w = weights(g)
    seen = {tuple(route(random_lasso(g, edge_w, hold_w, 5.0, np.random.default_rng(s))))
            for s in range(80)}
    assert len(seen) == 8
    a = random_lasso(g, edge_w, hold_w, 5.0, np.random.default_rng(3))
    assert a == random_lasso(g, edge_w, hold_w, 5.0, np.random.default_rng(3))


def floyd_warshall(n, src, dst, w):
    d = np.full((n, n), np.inf)
    np.fill_diagonal(d, 0.0)
    for s, t, x in zip(src, dst, w, strict=True):
        d[s, t] = min(d[s, t], x)
    for k in range(n):
        d = np.minimum(d, d[:, k : k + 1] + d[k : k + 1, :])
    return d


cube = st.tuples(st.integers(0, 3), st.integers(0, 3)).filter(lambda c: c[0] & c[1] == 0)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 4), data=st.data())
def test_best_lasso_is_the_optimum(n, data):
    edges = data.draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1), cube),
                               max_size=9, unique=True))
    acc = data.draw(st.sets(st.integers(0, n - 1), min_size=1))
    b = Buchi(("a", "b"), n, 0, frozenset(acc),
              tuple(sorted({Edge(s, d, c[0], c[1]) for s, d, c in edges})))
    g = build_graph(b)
    rng = np.random.default_rng(data.draw(st.integers(0, 99)))
    edge_w, hold_w = weights(g, lambda f, t: rng.uniform(0.05, 1.0, f.shape))
    p = best_lasso(g, edge_w, hold_w, 5.0)
    d = floyd_warshall(g.n_nodes, g.edge_src, g.edge_dst, edge_w)
    best = np.inf
    for a in np.flatnonzero(g.accepting):
        into = g.edge_dst == a
        cyc = min([hold_w[a]] + list(d[a, g.edge_src[into]] + edge_w[into]))
        best = min(best, d[0, a] + 5.0 * cyc)
    if p is None:
        assert best == np.inf
    else:
        assert p.cost == pytest.approx(best)
        # the steps follow edges of G_B from the initial node, and the cycle closes
        nodes = [0] + [s.node for s in p.prefix + p.cycle]
        for u, v in itertools.pairwise(nodes):
            assert ((g.edge_src == u) & (g.edge_dst == v)).any()
        end = p.prefix[-1].node if p.prefix else 0
        assert g.accepting[end] and (not p.cycle or p.cycle[-1].node == end)


# ---------------------------------------------------------------- the planning API

def test_ant_formula_values_and_uniform():
    planner = Planner(ANT_FORMULA, exclusive=True)
    p = planner.plan(room_values(planner.props))
    assert route(p)[0] == "room_0_2" and route(p)[4:] == ["room_1_1", "room_1_3"]
    assert all(s.kind == "reach" for s in p.prefix) and p.cycle == ()
    u = planner.plan()
    assert len(u.prefix) == 6 and u.cost == 6
    assert holds(ANT_FORMULA, *lasso_word(p))


def test_values_is_called_once_with_batched_queries():
    planner = Planner(ANT_FORMULA, exclusive=True)
    calls = []

    def values(g_from, g_to):
        calls.append(g_from.shape)
        assert g_from.dtype.kind == "i" and g_from.shape == g_to.shape
        return np.full(g_from.shape, 0.5)

    planner.plan(values)
    assert len(calls) == 1 and calls[0][0] > 1


def test_same_inputs_same_plan_and_cached_translation():
    assert Planner(ANT_FORMULA).graph is Planner(ANT_FORMULA).graph
    v = room_values(tuple(sorted(ANT_PROPS)))
    assert plan(ANT_FORMULA, values=v, exclusive=True) == plan(ANT_FORMULA, values=v,
                                                              exclusive=True)
    a = plan(ANT_FORMULA, exclusive=True, random_path=True, rng=7)
    assert a == plan(ANT_FORMULA, exclusive=True, random_path=True, rng=7)
    assert holds(ANT_FORMULA, *lasso_word(a))


@pytest.mark.parametrize("formula, steps, hold", [
    ("F a", ["a"], ("", "")),
    ("FG a", ["a"], ("a", "")),
    ("F a & G !b", ["a"], ("", "b")),
    ("G !a", [], ("", "a")),
])
def test_empty_cycles_hold_the_self_loop(formula, steps, hold):
    p = plan(formula)
    assert route(p) == steps and p.cycle == ()
    assert (",".join(names(p.props, p.hold_stay)), ",".join(names(p.props, p.hold_avoid))) == hold
    assert holds(formula, *lasso_word(p))


FORMULAS = [
    "GF(y & XF w) & G!r", "!j U (w & (!y U r))", "F(a & X(!b U c)) & G!d",
    "F(a & F(b & F(c & Fd)))", "FG y", "GFw & GFy & G!j", "F(j & !r)", "Fb & (a U b)",
    "GF(o & XF(c & XFd))", "(!p U d) & (!e U (q & (!n U a)))", "a U (b U c)", "GF a -> GF b",
    "F((room_2_0 | room_0_2) & GF(room_2_2 & XF(room_2_1 & XF room_1_1)))", ANT_FORMULA,
]


@pytest.mark.parametrize("formula", FORMULAS)
@pytest.mark.parametrize("exclusive", [False, True])
def test_plans_are_accepting_lassos(formula, exclusive):
    for random_path in (False, True):
        try:
            p = plan(formula, exclusive=exclusive, random_path=random_path, rng=0)
        except NoExecutablePlanError:
            assert exclusive
            continue
        prefix, cycle = lasso_word(p)
        assert holds(formula, prefix, cycle), p.describe()
        assert all(s.avoid & (s.target_pos | s.stay) == 0 for s in p.prefix + p.cycle)
        if exclusive:
            assert all(len(letter) <= 1 for letter in prefix + cycle)


def test_errors():
    with pytest.raises(UnknownPropositionError, match="unknown proposition x .*known: a, b"):
        plan("F x & F a", props=["a", "b"])
    with pytest.raises(UnsatisfiableError, match="unsatisfiable"):
        plan("F a & G !a")
    with pytest.raises(NoExecutablePlanError, match="two propositions"):
        plan("F(a & b)", exclusive=True)
    with pytest.raises(NoExecutablePlanError, match="one step"):
        plan("F(a & X b)")
    with pytest.raises(LTLSyntaxError):
        plan("F (a &")
    assert issubclass(NoExecutablePlanError, PlanningError) and issubclass(PlanningError,
                                                                          ValueError)



def test_the_hold_keeps_the_whole_self_loop():
    # After the plan, stepping on b would leave the accepting state (b is not fatal,
    # it only restarts the wait for c): the hold avoids it.
    p = plan("G(b -> F c)", props=("a", "b", "c"), exclusive=True)
    assert p.cycle == () and p.hold_avoid == 0b010 and p.hold_stay == 0


# ------------------------------------------------------------ from automata

SPOT_GF = """HOA: v1 name: "GF(r & XF y) & G!w" States: 2 Start: 0
AP: 3 "r" "w" "y" acc-name: generalized-Buchi 2 Acceptance: 2 Inf(0)&Inf(1)
properties: trans-labels explicit-labels trans-acc
--BODY--
State: 0 [!1 & !0] 0 [!1 & 0] 1 {0}
State: 1 [!1 & !2] 1 [!1 & 2] 0 {1}
--END--"""


def test_a_planner_from_a_generalised_automaton_plans_the_formula():
    b = from_hoa(SPOT_GF)
    p = Planner(b, exclusive=True).plan()
    assert p.props == ("r", "w", "y")
    assert route(p) == ["r", "y"] or route(p)[-2:] == ["r", "y"]
    prefix, cycle = lasso_word(p)
    assert holds("GF(r & XF y) & G!w", prefix, cycle)
    assert isinstance(planner_for(b, ("j", "r", "w", "y"), exclusive=True), Planner)
    wider = Planner(b, ("j", "r", "w", "y"), exclusive=True).plan()
    assert wider.props == ("j", "r", "w", "y") and holds("GF(r & XF y) & G!w", *lasso_word(wider))


def test_planner_errors_for_automata():
    b = from_hoa(SPOT_GF)
    with pytest.raises(UnknownPropositionError, match="in the automaton; known: r, y"):
        Planner(b, ("r", "y"))
    empty = from_hoa(SPOT_GF.replace("Inf(0)&Inf(1)", "f"))
    with pytest.raises(UnsatisfiableError, match="the automaton .2 states. is unsatisfiable"):
        Planner(empty)
