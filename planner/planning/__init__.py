"""Planning on Büchi automata: the graph G_B (:mod:`~planner.planning.graph`), the
least-cost accepting lasso (:mod:`~planner.planning.search`), plans for large
conjunctions (:mod:`~planner.planning.conjunctions`) and the task monitor
(:mod:`~planner.planning.monitor`)."""

from planner.errors import (
    NoExecutablePlanError,
    PlanningError,
    UnknownPropositionError,
    UnsatisfiableError,
)
from planner.planning.conjunctions import (
    ConjunctionMonitor,
    ConjunctionPlanner,
    monitor_for,
    planner_for,
)
from planner.planning.graph import GBGraph, build_graph, weights
from planner.planning.monitor import Monitor
from planner.planning.search import Plan, Planner, PlanStep, best_lasso, plan, random_lasso

__all__ = [
    "ConjunctionMonitor",
    "ConjunctionPlanner",
    "GBGraph",
    "Monitor",
    "NoExecutablePlanError",
    "Plan",
    "PlanStep",
    "Planner",
    "PlanningError",
    "UnknownPropositionError",
    "UnsatisfiableError",
    "best_lasso",
    "build_graph",
    "monitor_for",
    "plan",
    "planner_for",
    "random_lasso",
    "weights",
]
