"""The conjuncts' subset constructions (bit-mask sets) are the frozenset construction's."""

from __future__ import annotations

import numpy as np
import pytest

from planner.automata.buchi import trim
from planner.automata.translation import translate
from planner.errors import NoExecutablePlanError
from planner.planning.conjunctions import _component, _idle_accepting

PROPS = tuple("abcdefghijkl")


def reference(b):
    """The construction as it was, on frozensets (the oracle)."""
    letters = [0] + [1 << i for i in range(len(b.props))]

    def settle(states):
        seen = []
        while states not in seen:
            seen.append(states)
            after = b.successors(states, 0)
            if after == states:
                return states
            states = after
        return None

    start = settle(frozenset([b.init]))
    if not start:
        raise NoExecutablePlanError("a conjunct has no run on empty letters")
    index, order, rows = {start: 0}, [start], []
    while len(rows) < len(order):
        row = []
        for letter in letters:
            after = settle(b.successors(order[len(rows)], letter))
            if not after:
                row.append(-1)
                continue
            if after not in index:
                index[after] = len(order)
                order.append(after)
            row.append(index[after])
        rows.append(row)
    ok = _idle_accepting(b)
    return np.array(rows, np.int32), np.array([bool(s & ok) for s in order])


def sequences(rng, n):
    for _ in range(n):
        depth = int(rng.integers(1, 9))
        terms = [" | ".join(rng.choice(PROPS, size=int(rng.integers(1, 3)), replace=False))
                 for _ in range(depth)]
        f = f"F({terms[-1]})"
        for t in reversed(terms[:-1]):
            f = f"F(({t}) & {f})"
        yield f


FIXED = ["!a U (b & (!c U d))", "F(a & X(!b U c))", "G !a", "GF a", "a U (b | X c)",
         "F(a & X b)", "(!a U b) & F c"]


@pytest.mark.parametrize("formula", FIXED + list(sequences(np.random.default_rng(0), 25)))
def test_component_matches_the_frozenset_construction(formula):
    b = trim(translate(formula, PROPS))
    try:
        want = reference(b)
    except NoExecutablePlanError:
        with pytest.raises(NoExecutablePlanError):
            _component(b)
        return
    got = _component(b)
    np.testing.assert_array_equal(got.next, want[0])
    np.testing.assert_array_equal(got.idle_ok, want[1])
