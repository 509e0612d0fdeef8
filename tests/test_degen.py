"""Degeneralisation (planner.automata.degen): the Büchi automata keep the TGBA's language."""

from __future__ import annotations

import pytest

from planner.automata import accepts, translate
from planner.automata.degen import degeneralizations
from planner.automata.tgba import TGBA
from planner.formulas import Not, holds, parse

T = (0, 0)  # the true cube


def test_a_state_leaving_its_scc_through_a_later_state_is_kept() -> None:
    # 0 -> 1 <-> 2 -a-> 3 (accepting loop). {1, 2} is a non-accepting SCC; 1 gets out
    # only through 2, which comes after it in the SCC: one pass in component order
    # judged 1 dead and dropped 0 -> 1, i.e. the whole language.
    g = TGBA(("a",), 4, 0, 1, ((0, 1, T, 0), (1, 2, T, 0), (2, 1, T, 0), (2, 3, (1, 0), 0),
                               (3, 3, T, 1)))
    for b in degeneralizations(g):
        assert b.n_states == 4
        assert accepts(b, [0, 0, 1], [0]) and accepts(b, [], [1])
        assert not accepts(b, [], [0])


# Dwyer et al.'s response chain (p answered by s then t) before r; on this word the
# automaton had lost its accepting run (the TGBA state waiting for s after p was
# pruned with the SCC bug above).
RESPONSE_CHAIN_BEFORE_R = "Fr -> ((p -> (!r U (s & !r & X(!r U t)))) U r)"


@pytest.mark.parametrize("text", [RESPONSE_CHAIN_BEFORE_R,
                                  "Fr -> ((p -> (!r U (s & !r & !z & X((!r & !z) U t)))) U r)"])
def test_dwyer_response_chain_before_r_accepts_its_words(text: str) -> None:
    f = parse(text)
    b = translate(f, ("p", "r", "s", "t", "z"))
    nb = translate(Not(f), b.props)
    prefix, cycle = [{"p"}, {"s"}], [{"r", "t"}]
    assert holds(f, prefix, cycle)

    def mask(letters):
        return [sum(1 << b.props.index(x) for x in letter) for letter in letters]

    assert accepts(b, mask(prefix), mask(cycle))
    assert not accepts(nb, mask(prefix), mask(cycle))
