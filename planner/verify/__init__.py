"""Exhaustive differential checks of the translator on bounded lasso words.

:mod:`~planner.verify.words` enumerates every canonical lasso word up to a
length; :mod:`~planner.verify.semantics` evaluates a formula on all of them at
once and :mod:`~planner.verify.acceptance` runs automata (Büchi, TGBA, VWAA)
on them; :mod:`~planner.verify.differential` compares every step of the
translation with the formula; :mod:`~planner.verify.sweep` (``python -m
planner.verify``) runs that over the release set of formulas. NumPy only.
"""

from planner.verify.differential import Disagreement, Report, check, counterexample, default_bound

__all__ = ["Disagreement", "Report", "check", "counterexample", "default_bound"]
