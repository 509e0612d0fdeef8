"""LTL task planning for goal-conditioned agents (NumPy/SciPy only, never JAX).

The package is layered, each layer using only those before it:

* :mod:`planner.formulas` — LTL formulas: the tree, the parser, the simplifier,
  syntactic implication, the reference semantics on lasso words;
* :mod:`planner.automata` — Büchi automata and the in-process translator
  (VWAA → TGBA → degeneralisation → reductions), HOA in and out, DOT out;
* :mod:`planner.planning` — the graph G_B of the paper (Sec. 3.1), the
  least-cost accepting lasso (Sec. 3.2), the conjunction planner and the task
  monitor;
* :mod:`planner.verify` — exhaustive differential checks of the translator
  on bounded lasso words (for tests and release checks);

and :mod:`planner.errors` holds every error the planner raises.

Example:
    >>> from planner import plan
    >>> p = plan("F a")
    >>> [s.kind for s in p.prefix], p.cycle
    (['reach'], ())

The names below are loaded on first use, so ``import planner`` stays light.
The module paths of the old flat layout (``planner.search``, ``planner.ltl``,
...) still import, see :mod:`planner._legacy`.
"""

from __future__ import annotations

import importlib
from typing import Any

from planner import _legacy

_legacy.install()

_EXPORTS = {
    # formulas
    "Formula": "planner.formulas",
    "parse": "planner.formulas",
    "simplify": "planner.formulas",
    "holds": "planner.formulas",
    # automata
    "Buchi": "planner.automata",
    "Edge": "planner.automata",
    "TGBA": "planner.automata",
    "accepts": "planner.automata",
    "is_empty": "planner.automata",
    "translate": "planner.automata",
    "from_hoa": "planner.automata",
    "to_hoa": "planner.automata",
    "to_dot": "planner.automata",
    # planning
    "GBGraph": "planner.planning",
    "build_graph": "planner.planning",
    "weights": "planner.planning",
    "ConjunctionMonitor": "planner.planning",
    "ConjunctionPlanner": "planner.planning",
    "Monitor": "planner.planning",
    "monitor_for": "planner.planning",
    "planner_for": "planner.planning",
    "Plan": "planner.planning",
    "PlanStep": "planner.planning",
    "Planner": "planner.planning",
    "best_lasso": "planner.planning",
    "plan": "planner.planning",
    "random_lasso": "planner.planning",
    # errors
    "PlannerError": "planner.errors",
    "LTLSyntaxError": "planner.errors",
    "HOAError": "planner.errors",
    "PropositionError": "planner.errors",
    "PlanningError": "planner.errors",
    "UnknownPropositionError": "planner.errors",
    "UnsatisfiableError": "planner.errors",
    "NoExecutablePlanError": "planner.errors",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'planner' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
