"""G_B of Sec. 3.1 on the automata of the paper's figures (Fig. 4 (a), (b), (c))."""

from __future__ import annotations

import numpy as np
import pytest

from planner.automata import translate
from planner.automata.buchi import Buchi, Edge
from planner.planning.graph import build_graph, weights
from planner.planning.search import best_lasso

ANT_FORMULA = (
    "F((room_0_2 | room_2_0) & F(room_2_2 & F((room_2_1 | room_3_2) & F(room_3_1 & "
    "F((room_1_1 | room_3_3) & F room_1_3)))))"
)
ANT_PROPS = ("room_0_2", "room_1_1", "room_1_3", "room_2_0", "room_2_1", "room_2_2",
             "room_3_1", "room_3_2", "room_3_3")


def automaton(props, n, accepting, edges, init=0):
    """A Büchi automaton from ``(src, dst, guard)`` with guards like ``"a & !b"`` / ``"true"``."""
    index = {p: i for i, p in enumerate(props)}
    out = []
    for src, dst, guard in edges:
        pos = neg = 0
        for lit in guard.split("&"):
            lit = lit.strip()
            if lit == "true":
                continue
            if lit.startswith("!"):
                neg |= 1 << index[lit[1:]]
            else:
                pos |= 1 << index[lit]
        out.append(Edge(src, dst, pos, neg))
    return Buchi(tuple(props), n, init, frozenset(accepting), tuple(sorted(out)))


# Fig. 3 (right): 7 states, a `true` self-loop on each, two guards into 1, 3 and 5.
FIG3 = automaton(
    ANT_PROPS, 7, {6},
    [(q, q, "true") for q in range(7)]
    + [(0, 1, "room_0_2"), (0, 1, "room_2_0"), (1, 2, "room_2_2"), (2, 3, "room_2_1"),
       (2, 3, "room_3_2"), (3, 4, "room_3_1"), (4, 5, "room_1_1"), (4, 5, "room_3_3"),
       (5, 6, "room_1_3")],
)

# Fig. 1 (right), Eq. 2 GF(y & XF w) & G!r: accepting 2 has no self-loop; 2 -> 3 is the
# avoidance-only transition (a jump).
FIG1 = automaton(
    ("j", "r", "w", "y"), 4, {2},
    [(0, 0, "!r"), (0, 2, "y & !r"), (1, 1, "!r"), (1, 2, "y & !r"), (2, 3, "!r"),
     (3, 3, "!r"), (3, 1, "w & !r")],
)

# Fig. 2, Eq. 4 !j U (w & (!y U r)).
FIG2 = automaton(
    ("j", "r", "w", "y"), 3, {2},
    [(0, 0, "!j"), (0, 1, "w & !y"), (0, 2, "r & w"), (1, 1, "!y"), (1, 2, "r"),
     (2, 2, "true")],
)


def label_text(g, n):
    """Node label as text (``None`` for the current state)."""
    if not g.node_labelled[n]:
        return None
    names = [p for i, p in enumerate(g.props) if g.node_pos[n] >> i & 1]
    names += ["!" + p for i, p in enumerate(g.props) if g.node_neg[n] >> i & 1]
    return " & ".join(names)


def label_edges(g):
    """The edges of G_B as (source label, target label, kind), a set."""
    return {(label_text(g, int(s)), label_text(g, int(d)), str(k))
            for s, d, k in zip(g.edge_src, g.edge_dst, g.edge_kind, strict=True)}


def test_fig4a_duplicates_states_per_incoming_label():
    g = build_graph(FIG3)
    assert g.n_nodes == 10 and g.n_edges == 12
    by_state = {}
    for n in range(g.n_nodes):
        by_state.setdefault(int(g.node_state[n]), set()).add(label_text(g, n))
    assert by_state == {
        0: {None}, 1: {"room_0_2", "room_2_0"}, 2: {"room_2_2"},
        3: {"room_2_1", "room_3_2"}, 4: {"room_3_1"}, 5: {"room_1_1", "room_3_3"},
        6: {"room_1_3"},
    }
    assert set(g.edge_kind.tolist()) == {"e"}  # true self-loops everywhere: Fig. 4(e)
    assert not g.edge_jump.any()
    assert [label_text(g, n) for n in np.flatnonzero(g.accepting)] == ["room_1_3"]
    assert ("room_0_2", "room_2_2", "e") in label_edges(g)
    assert ("room_2_0", "room_2_2", "e") in label_edges(g)
    assert not g.node_labelled[0] and g.node_labelled[1:].all()


FIG4A_EDGES = {
    (None, "room_0_2"), (None, "room_2_0"), ("room_0_2", "room_2_2"), ("room_2_0", "room_2_2"),
    ("room_2_2", "room_2_1"), ("room_2_2", "room_3_2"), ("room_2_1", "room_3_1"),
    ("room_3_2", "room_3_1"), ("room_3_1", "room_1_1"), ("room_3_1", "room_3_3"),
    ("room_1_1", "room_1_3"), ("room_3_3", "room_1_3"),
}


def positive_label_edges(g):
    def pos(n):
        return None if not g.node_labelled[n] else " & ".join(
            p for i, p in enumerate(g.props) if g.node_pos[n] >> i & 1)
    return {(pos(int(s)), pos(int(d))) for s, d in zip(g.edge_src, g.edge_dst, strict=True)}


def test_fig4a_from_the_translator_with_exclusive_rooms():
    g = build_graph(translate(ANT_FORMULA), exclusive=True)
    assert positive_label_edges(g) == FIG4A_EDGES
    assert (g.edge_pos != 0).all()


def test_fig4b_jump_inherits_label_and_weighs_zero():
    g = build_graph(FIG1)  # states are renumbered by trim(): compare labels, not numbers
    labels = [label_text(g, n) for n in range(g.n_nodes)]
    assert sorted(labels, key=str) == [None, "w & !r", "y & !r", "y & !r"]
    assert len(set(g.node_state.tolist())) == 4
    edges = label_edges(g)
    assert edges == {(None, "y & !r", "d"), ("y & !r", "y & !r", "f"),
                     ("y & !r", "w & !r", "d"), ("w & !r", "y & !r", "d")}
    jump = int(np.flatnonzero(g.edge_jump)[0])
    assert g.edge_kind[jump] == "f" and g.accepting[g.edge_src[jump]]
    edge_w, hold_w = weights(g)
    assert edge_w[jump] == 0.0
    assert np.isinf(hold_w).all()  # no self-loop on the accepting state
    r = 1 << g.props.index("r")
    assert (g.loop_neg[g.has_loop] == r).all() and (g.loop_pos == 0).all()


def test_fig4c_two_nodes_for_the_accepting_state():
    g = build_graph(FIG2)
    assert g.n_nodes == 4
    acc = sorted(label_text(g, n) for n in np.flatnonzero(g.accepting))
    assert acc == ["r", "r & w"]
    assert label_edges(g) == {(None, "w & !y", "d"), (None, "r & w", "d"), ("w & !y", "r", "d")}
    # with one proposition at a time, `r & w` cannot be the target
    ge = build_graph(FIG2, exclusive=True)
    assert label_edges(ge) == {(None, "w & !y", "d"), ("w & !y", "r", "d")}


def test_fig4b_from_the_translator_has_a_weightless_jump():
    # The translator's automaton need not be the paper's Fig. 1: check what G_B must show.
    b = translate("GF(y & XF w) & G!r")
    r, w, y = (1 << b.props.index(x) for x in "rwy")
    for exclusive in (False, True):
        g = build_graph(b, exclusive=exclusive)
        assert (g.loop_neg[g.has_loop] & r == r).all()  # G!r: every self-loop avoids r
        assert ((g.edge_neg & r) == r).all()
    edge_w, _ = weights(g)  # exclusive: the loop y -> w needs a weightless jump back
    assert g.edge_jump.any() and (edge_w[g.edge_jump] == 0).any()
    pos = {int(p) for p in g.edge_pos}
    assert pos == {0, y, w}


def test_fig4c_from_the_translator():
    # Whatever the translator's guards, with one proposition at a time G_B is Fig. 4(c)
    # without its `r & w` node: reach w avoiding j, then reach r avoiding y.
    b = translate("!j U (w & (!y U r))")
    j, r, w, y = (1 << b.props.index(x) for x in "jrwy")
    g = build_graph(b, exclusive=True)
    assert positive_label_edges(g) == {(None, "w"), ("w", "r")}
    assert set(g.edge_kind.tolist()) == {"d"}
    p = best_lasso(g, *weights(g))
    assert [(s.target_pos, s.avoid) for s in p.prefix] == [(w, j), (r, y)]
    assert {"r & w", "w"} <= {p for _, p in positive_label_edges(build_graph(b))}


def test_exclusive_merges_self_loops_exactly():
    # !j & (!r | !w): with one proposition at a time only j must be avoided
    b = automaton(("j", "r", "w"), 2, {1},
                  [(0, 0, "!j & !r"), (0, 0, "!j & !w"), (0, 1, "w"), (1, 1, "true")])
    assert build_graph(b).loop_neg[0] == 0b011  # one of the cubes: avoid j and r
    assert build_graph(b, exclusive=True).loop_neg[0] == 0b001


def test_self_loop_choice_is_compatible_and_least_restrictive():
    # state 1 has self-loops `a & b` and `!c`; label `c` rules out `!c`
    b = automaton(("a", "b", "c"), 3, {2},
                  [(0, 0, "true"), (0, 1, "c"), (0, 1, "a"), (1, 1, "a & b"), (1, 1, "!c"),
                   (1, 2, "b"), (2, 2, "true")])
    g = build_graph(b)
    loops = {label_text(g, n): (int(g.loop_pos[n]), int(g.loop_neg[n]))
             for n in range(g.n_nodes) if g.node_state[n] == 1}
    assert loops == {"c": (0b011, 0), "a": (0, 0b100)}
    kinds = {label_text(g, int(s)): str(k) for s, k in zip(g.edge_src, g.edge_kind, strict=True)}
    assert kinds["c"] == "d" and kinds[None] == "e"
    # under `exclusive`, `a & b` is unusable: the node labelled c has no self-loop (kind f)
    ge = build_graph(b, exclusive=True)
    kinds = {label_text(ge, int(s)): str(k)
             for s, k in zip(ge.edge_src, ge.edge_kind, strict=True)}
    assert kinds["c"] == "f" and kinds["a"] == "d"


def test_dead_states_and_useless_nodes_are_dropped():
    # state 3 is dead (no accepting cycle); the a&b branch dies under `exclusive`
    b = automaton(("a", "b"), 4, {2},
                  [(0, 0, "true"), (0, 3, "b"), (3, 3, "true"), (0, 1, "a"), (1, 1, "true"),
                   (1, 2, "a & b"), (0, 2, "!a & b"), (2, 2, "true")])
    g = build_graph(b)
    assert 3 not in g.node_state.tolist()
    ge = build_graph(b, exclusive=True)
    assert [label_text(ge, n) for n in range(ge.n_nodes)] == [None, "b & !a"]


def test_weights_eq6_max_over_literals_and_avoidance_targets():
    b = automaton(("a", "b", "c"), 4, {3},
                  [(0, 0, "true"), (0, 1, "a"), (1, 1, "true"), (1, 2, "b & c"), (2, 2, "true"),
                   (2, 3, "!c"), (3, 3, "!a")])
    g = build_graph(b)
    calls = []

    def values(g_from, g_to):
        calls.append((g_from.tolist(), g_to.tolist()))
        table = {(-1, 0): 0.5, (0, 1): 0.25, (0, 2): 0.8, (1, 2): 0.1}
        return np.array([table.get((f, t), 0.9) for f, t in zip(g_from, g_to, strict=True)])

    edge_w, hold_w = weights(g, values)
    assert len(calls) == 1 and len(set(zip(*calls[0], strict=True))) == len(calls[0][0])
    w = {(label_text(g, int(s)), label_text(g, int(d))): float(x)
         for s, d, x in zip(g.edge_src, g.edge_dst, edge_w, strict=True)}
    assert w[(None, "a")] == pytest.approx(-np.log(0.5))
    assert w[("a", "b & c")] == pytest.approx(-np.log(0.25))  # max over (a,b), (a,c)
    # the jump !c from `b & c`: leave c, weighed by -log(1 - V(g_from, c)), max over b, c
    assert w[("b & c", "b & c")] == pytest.approx(max(-np.log(1 - 0.1), -np.log(1 - 0.9)))
    # hold of the accepting node: keep !a from label `b & c` (inherited by the jump)
    acc = int(np.flatnonzero(g.accepting)[0])
    assert hold_w[acc] == pytest.approx(max(-np.log(1 - 0.9), -np.log(1 - 0.9)))
    uni_e, uni_h = weights(g)
    assert set(uni_e.tolist()) == {1.0} and uni_h[acc] == 1.0


def test_weights_clip_values_and_reject_bad_shapes():
    g = build_graph(FIG2)
    edge_w, _ = weights(g, lambda f, t: np.zeros(f.shape))
    assert np.allclose(edge_w, -np.log(1e-6))
    with pytest.raises(ValueError, match="finite goal values"):
        weights(g, lambda f, t: np.zeros(3 + f.shape[0]))
    with pytest.raises(ValueError, match="finite goal values"):
        weights(g, lambda f, t: np.full(f.shape, np.nan))


def test_graph_arrays_are_read_only():
    g = build_graph(FIG1)
    with pytest.raises(ValueError):
        g.edge_pos[0] = 3
    assert g.out_ptr[-1] == g.n_edges and (np.diff(g.edge_src) >= 0).all()


def test_one_step_moves_from_the_current_state():
    # The initial state has no self-loop: its first letter is the current state's. A goal
    # cannot be reached in that one step (∞), but avoiding q there is likely: weighed by
    # -log(1 - V(s, q)). From a labelled node a one-step move that is not implied is ∞.
    b = automaton(("p", "q"), 4, {2},
                  [(0, 1, "!q"), (0, 2, "q"), (1, 1, "true"), (1, 3, "p"), (3, 2, "q"),
                   (2, 2, "true")])
    g = build_graph(b)
    edge_w, _ = weights(g, lambda f, t: np.where(f < 0, 0.2, 0.9))
    w = {(label_text(g, int(s)), label_text(g, int(d)), str(k)): float(x)
         for s, d, k, x in zip(g.edge_src, g.edge_dst, g.edge_kind, edge_w, strict=True)}
    assert w == {(None, None, "f"): pytest.approx(-np.log(0.8)), (None, "q", "f"): np.inf,
                 (None, "p", "e"): pytest.approx(-np.log(0.2)), ("p", "q", "f"): np.inf}


def _plan_text(p) -> list[str]:
    return [s.describe(p.props).split("   -> ")[0] for s in p.prefix]


def test_a_move_that_keeps_one_region_while_reaching_another_is_a_last_resort():
    # (F(k | f)) U g: after f the automaton's cheapest way on keeps f until g, which
    # under exclusive labels needs a single step from f into g. With values that make
    # that leg look cheap, the plan still goes to g first and to k or f after it.
    from planner.planning.graph import STAY_EXIT_COST
    from planner.planning.search import Planner

    props = ("f", "g", "k")
    near = lambda f, t: np.where(f < 0, 0.5, 0.99)  # noqa: E731
    planner = Planner("(F(k | f)) U g", props, exclusive=True)
    g = planner.graph
    assert g.edge_stay_exit.any()
    loop_keeps = g.loop_pos[g.edge_src] != 0
    assert (g.edge_stay_exit == (loop_keeps & (g.edge_pos & ~g.loop_pos[g.edge_src] != 0))).all()
    edge_w, _ = weights(g, near)
    assert (edge_w[g.edge_stay_exit] >= STAY_EXIT_COST).all()
    p = planner.plan(near)
    reach = [s for s in p.prefix if s.kind == "reach"]
    assert p.cost < STAY_EXIT_COST and reach[0].target_pos == 0b010, p.describe()
    assert all(s.stay == 0 for s in reach), p.describe()
    # without exclusive labels the regions may overlap: no move is a stay exit
    assert not build_graph(g.automaton, exclusive=False).edge_stay_exit.any()
    # where every plan keeps one region while reaching another, it is still planned
    only = Planner("F(a & (a U b))", ("a", "b"), exclusive=True).plan(near)
    assert only.cost >= STAY_EXIT_COST and _plan_text(only)[-1].endswith("stay: a")


def test_where_the_agent_cannot_stay_a_hold_inside_a_region_is_a_last_resort():
    # F((g W l) | F X b): reaching l or b settles it; reaching g leaves "keep g forever".
    # Priced by Eq. 6 alone the hold costs nothing once in g; where every action leaves
    # the region (can_stay=False) it costs STAY_EXIT_COST, and l or b is planned.
    from planner.planning.graph import STAY_EXIT_COST
    from planner.planning.search import Planner

    formula, props = "F((g W l) | F X b)", ("b", "g", "l")
    near_g = lambda f, t: np.where(t == 1, 0.99, 0.3)  # noqa: E731
    stays = Planner(formula, props, exclusive=True).plan(near_g)
    moves = Planner(formula, props, exclusive=True, can_stay=False)
    assert stays.hold_stay == 0b010, stays.describe()
    assert not Planner(formula, props, exclusive=True).graph.hold_in_place.any()
    g = moves.graph
    assert (g.hold_in_place == (g.accepting & (g.loop_pos != 0))).all() and g.hold_in_place.any()
    p = moves.plan(near_g)
    assert p.hold_stay == 0 and p.prefix[-1].target_pos in (0b001, 0b100), p.describe()
    # FG g has no other plan: it is still planned, at the price of the hold
    only = Planner("FG g", props, exclusive=True, can_stay=False).plan(near_g)
    assert only.hold_stay == 0b010 and only.cost >= STAY_EXIT_COST
