"""Linear temporal logic: formulas, parsing, printing, rewriting, semantics.

The formula layer of the planner (it imports nothing else of it but
:mod:`planner.errors`). The pieces: :mod:`~planner.formulas.ast` (the formula
tree, printing, NNF), :mod:`~planner.formulas.parser` (Spot's syntax),
:mod:`~planner.formulas.simplifier` (equivalence-preserving rewriting),
:mod:`~planner.formulas.implication` (syntactic classes and implication),
:mod:`~planner.formulas.semantics` (truth on lasso words, the reference for
tests), :mod:`~planner.formulas.families` (the specification-pattern
families and random formulas used to test the translator) and
:mod:`~planner.formulas.deep` (formulas hundreds of levels deep, up to the
parser's ``MAX_DEPTH``, run on a stack sized for them).

Example:
    >>> f = parse("GF(y & XF w) & G!r")
    >>> atomic_propositions(f)
    ('r', 'w', 'y')
    >>> str(f)
    'GF(y & XFw) & G!r'
    >>> holds(f, prefix=[], cycle=[{"y"}, {"w"}])
    True
"""

from planner.formulas.ast import (
    FALSE,
    TRUE,
    And,
    Binary,
    Equiv,
    FalseF,
    Finally,
    Formula,
    Globally,
    Implies,
    Next,
    Not,
    Or,
    Prop,
    Release,
    StrongRelease,
    TrueF,
    Unary,
    Until,
    WeakUntil,
    Xor,
    atomic_propositions,
    negate,
    nnf,
    substitute,
    to_string,
)
from planner.formulas.parser import LTLSyntaxError, parse
from planner.formulas.semantics import holds
from planner.formulas.simplifier import simplify

__all__ = [
    "FALSE",
    "TRUE",
    "And",
    "Binary",
    "Equiv",
    "FalseF",
    "Finally",
    "Formula",
    "Globally",
    "Implies",
    "LTLSyntaxError",
    "Next",
    "Not",
    "Or",
    "Prop",
    "Release",
    "StrongRelease",
    "TrueF",
    "Unary",
    "Until",
    "WeakUntil",
    "Xor",
    "atomic_propositions",
    "holds",
    "negate",
    "nnf",
    "parse",
    "simplify",
    "substitute",
    "to_string",
]
