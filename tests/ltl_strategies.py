"""Hypothesis strategies for LTL tests: random formulas and random lasso words."""

from __future__ import annotations

from hypothesis import strategies as st

from planner import formulas as ltl

PROPS = ("a", "b", "c")

_UNARY = (ltl.Not, ltl.Next, ltl.Finally, ltl.Globally)
_BINARY = (
    ltl.And,
    ltl.Or,
    ltl.Implies,
    ltl.Equiv,
    ltl.Xor,
    ltl.Until,
    ltl.Release,
    ltl.WeakUntil,
    ltl.StrongRelease,
)


def formulas(props: tuple[str, ...] = PROPS, max_leaves: int = 8) -> st.SearchStrategy:
    """Random formula trees over ``props`` using every operator of the AST."""
    leaves = st.sampled_from([ltl.Prop(p) for p in props] + [ltl.TRUE, ltl.FALSE])
    return st.recursive(
        leaves,
        lambda sub: st.one_of(
            st.builds(lambda op, a: op(a), st.sampled_from(_UNARY), sub),
            st.builds(lambda op, a, b: op(a, b), st.sampled_from(_BINARY), sub, sub),
        ),
        max_leaves=max_leaves,
    )


def lassos(props: tuple[str, ...] = PROPS, max_len: int = 4) -> st.SearchStrategy:
    """Random lasso words ``(prefix, cycle)`` as lists of frozensets of names."""
    letter = st.frozensets(st.sampled_from(props))
    return st.tuples(
        st.lists(letter, max_size=max_len), st.lists(letter, min_size=1, max_size=max_len)
    )


def mask(letter: frozenset[str], props: tuple[str, ...]) -> int:
    """The int bit mask of a letter over the ordered ``props``."""
    return sum(1 << i for i, p in enumerate(props) if p in letter)
