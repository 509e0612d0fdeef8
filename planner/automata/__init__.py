"""ω-automata and the LTL → Büchi translator.

Data: :class:`~planner.automata.buchi.Buchi` (state-based Büchi, cube guards) and
:class:`~planner.automata.tgba.TGBA` (transition-based generalised Büchi).
The translator (:func:`translate`, :mod:`~planner.automata.translation`) runs
Gastin & Oddoux's pipeline: :mod:`~planner.automata.vwaa` →
:mod:`~planner.automata.tgba` → :mod:`~planner.automata.degen`, with the
reductions of :mod:`~planner.automata.reduce` and
:mod:`~planner.automata.simulation`. :mod:`~planner.automata.hoa` reads and
writes HOA v1, :mod:`~planner.automata.dot` writes DOT.
"""

from planner.automata.buchi import (
    Buchi,
    Edge,
    accepting_lasso,
    accepts,
    is_empty,
    live_states,
    trim,
    with_props,
)
from planner.automata.dot import to_dot
from planner.automata.hoa import from_hoa, to_hoa
from planner.automata.tgba import TGBA
from planner.automata.translation import translate

__all__ = [
    "TGBA",
    "Buchi",
    "Edge",
    "accepting_lasso",
    "accepts",
    "from_hoa",
    "is_empty",
    "live_states",
    "to_dot",
    "to_hoa",
    "translate",
    "trim",
    "with_props",
]
