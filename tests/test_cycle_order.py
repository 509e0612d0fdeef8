"""Issue 9, deliverable 4: the cycle order of GF conjunctions is chosen by the values, and
the monitor counts rounds made in any one order (planner.automata.degen,
planner.automata.translation, planner.planning.search, planner.planning.monitor)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.automata import accepts, translate
from planner.automata.translation import translate_any_order, translate_each_order
from planner.planning.monitor import Monitor
from planner.planning.search import Planner

PROPS = ("a", "b", "c", "d")
GF = ["GF a & GF b & GF c", "GF a & GF b", "GF a & GF b & GF c & GF d",
      "GF(a & XF b) & G!c", "F a & GF b & GF c & G !d", "GF a & GF b & GF c & (!d U a)",
      "(GF a & GF b & GF c) | FG d"]


@pytest.mark.parametrize("formula", GF)
def test_any_and_each_order_automata_keep_the_language(formula: str) -> None:
    base = translate(formula, PROPS)
    variants = [translate_any_order(formula, PROPS), *translate_each_order(formula, PROPS)]
    rng = np.random.default_rng(0)
    for _ in range(1500):
        prefix = rng.integers(0, 16, rng.integers(0, 4)).tolist()
        cycle = rng.integers(0, 16, rng.integers(1, 6)).tolist()
        want = accepts(base, prefix, cycle)
        assert all(accepts(b, prefix, cycle) == want for b in variants), (prefix, cycle)


def test_orders_only_where_they_matter() -> None:
    assert translate_any_order("FG a", PROPS) == translate("FG a", PROPS)
    assert translate_each_order("F(a & F b)", PROPS) == (translate("F(a & F b)", PROPS),)
    assert len(translate_each_order("GF a & GF b & GF c", PROPS)) == 6
    assert translate_any_order("GF a & GF b & GF c", PROPS).n_states > translate(
        "GF a & GF b & GF c", PROPS).n_states


def _targets(steps) -> list[str]:
    return [PROPS[s.target_pos.bit_length() - 1] for s in steps if s.kind == "reach"]


def test_the_values_choose_the_cycle_order() -> None:
    cheap = {(-1, 0), (0, 2), (2, 1), (1, 0)}  # from the start to a, a -> c -> b -> a

    def values(g_from, g_to):
        g_from, g_to = np.broadcast_arrays(np.asarray(g_from), np.asarray(g_to))
        return np.array([0.9 if (int(x), int(y)) in cheap else 0.3
                         for x, y in zip(g_from.ravel(), g_to.ravel(), strict=True)]
                        ).reshape(g_to.shape)

    for every_state in (False, True):
        p = Planner("GF a & GF b & GF c", PROPS, exclusive=True, every_state=every_state)
        plan = p.plan(values)
        assert _targets(plan.prefix) == ["a", "c", "b"]
        assert _targets(plan.cycle) == ["a", "c", "b"]
        # the order a -> b -> c of the degeneralisation costs more under these values
        assert _targets(p.plan().cycle) == ["a", "b", "c"]


def _trace(seq: str) -> np.ndarray:
    t = np.zeros((len(seq), len(PROPS)), bool)
    for i, ch in enumerate(seq):
        if ch != "-":
            t[i, PROPS.index(ch)] = True
    return t


def test_rounds_are_counted_in_any_one_order() -> None:
    m = Monitor("GF a & GF b & GF c", PROPS)
    # three cycles a -> c -> b: three rounds (the order a -> b -> c alone counts one
    # round every two cycles); staying in a zone is no new round
    assert int(m.accepting_visits(_trace("aa-cc-bb-" * 3))) == 3
    assert int(m.accepting_visits(_trace("a-b-c-" * 3))) == 3
    assert int(m.accepting_visits(_trace("abababab"))) == 0
    assert int(Monitor("GF a & GF b", PROPS).accepting_visits(_trace("aa-bb-" * 3))) == 3
    # a fixed-order formula keeps its one automaton
    assert int(Monitor("GF(a & XF b)", PROPS).accepting_visits(_trace("a-b-" * 3))) == 3
