"""Every error the planner raises on bad input, in one place.

All derive from :class:`PlannerError`, itself a ``ValueError`` (so code that
caught ``ValueError`` before keeps working)::

    PlannerError
    ├── LTLSyntaxError            a formula that does not parse (with its column)
    ├── HOAError                  an automaton text that is malformed or unsupported
    ├── PropositionError          propositions that do not fit (missing, repeated)
    │   └── UnknownPropositionError   (also a PlanningError)
    └── PlanningError             no plan can be made
        ├── UnknownPropositionError
        ├── UnsatisfiableError
        └── NoExecutablePlanError
"""

from __future__ import annotations


class PlannerError(ValueError):
    """Base class of the planner's errors about its input."""


class LTLSyntaxError(PlannerError):
    """A formula that cannot be parsed.

    Attributes:
        column: 1-based column of the offending token in the input text.
    """

    def __init__(self, column: int, message: str) -> None:
        super().__init__(f"column {column}: {message}")
        self.column = column


class HOAError(PlannerError):
    """HOA text that is malformed, or uses a feature that is not supported."""


class PropositionError(PlannerError):
    """Propositions that do not fit: missing from an order, repeated, unknown."""


class PlanningError(PlannerError):
    """A formula or automaton for which no plan can be made."""


class UnknownPropositionError(PlanningError, PropositionError):
    """The formula names a proposition that is not among the known ones."""


class UnsatisfiableError(PlanningError):
    """The formula (or automaton) has an empty language: no behaviour satisfies it."""


class NoExecutablePlanError(PlanningError):
    """The formula is satisfiable, but no accepting lasso can be executed."""
