"""Büchi automata of F-sequences built directly, without the translation pipeline.

A *sequence* is ``F(t_0 & F(t_1 & ... F(t_{n-1})))`` where every term ``t_i`` is a
proposition or a disjunction of propositions and consecutive terms share no
proposition (LetterWorld's "partially ordered" tasks are conjunctions of such
sequences). The translator (:mod:`planner.automata.translation`) gives it the
automaton of greedy progress: chain state ``c_k`` waits for ``t_k`` (self-loop
``!t_k``) and a letter moves it past every term it satisfies in a row, to ``c_j``
on ``t_k & ... & t_{j-1} & !t_j`` or to the accepting ``done`` state (``true``
self-loop) on ``t_k & ... & t_{n-1}``, guards as simplified cubes. States are
numbered breadth-first from ``c_0 = 0``, the successors of a state in the order
``done``, then chain states by index. Its negation (what the monitor translates,
``negate(f)``) is the same chain without ``done``, every state accepting, numbered
the same way.

:func:`sequence_automaton` returns these automata in about a millisecond
instead of the pipeline's tens of milliseconds per sequence shape, and None for every
other formula. They are the pipeline's up to the numbering of states (an isomorphism
keeping the initial state, the accepting states and every guard; the pipeline's
numbering follows its own exploration order), checked on random sequences in
``tests/test_translation_cache.py`` with the monitor's verdicts and the planner's plans.
:func:`disabled` turns it off (to compare with the pipeline).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from functools import lru_cache

from planner.automata.buchi import Buchi, Edge
from planner.automata.cube import Cube, simplify_cubes
from planner.formulas.ast import And, Finally, Formula, Globally, Or, Prop, negate

_enabled = True


@contextlib.contextmanager
def disabled() -> Iterator[None]:
    """Within the block, :func:`sequence_automaton` returns None (the pipeline runs)."""
    global _enabled
    before, _enabled = _enabled, False
    try:
        yield
    finally:
        _enabled = before


MAX_TERMS = 64
"""Longest sequence built here (longer ones, and their negations, go to the pipeline)."""


def _term(f: Formula) -> frozenset[str] | None:
    """The propositions of a disjunction of propositions, else None."""
    names, todo = set(), [f]
    while todo:
        g = todo.pop()
        if isinstance(g, Or):
            todo += [g.left, g.right]
        elif isinstance(g, Prop):
            names.add(g.name)
        else:
            return None
    return frozenset(names)


def sequence_terms(f: Formula) -> list[frozenset[str]] | None:
    """``[t_0, ..., t_{n-1}]`` (proposition sets) of a sequence (at most
    :data:`MAX_TERMS` terms), else None."""
    terms: list[frozenset[str]] = []
    while len(terms) < MAX_TERMS:
        if not isinstance(f, Finally):
            return None
        body = f.arg
        if isinstance(body, And) and isinstance(body.right, Finally):
            term, f = _term(body.left), body.right
        else:
            term, f = _term(body), None
        if term is None or (terms and term & terms[-1]):
            return None
        terms.append(term)
        if f is None:
            return terms
    return None


def _globally_depth(f: Formula) -> int:
    """How many ``G`` are nested along the right spine of ``f`` (``G(x | G(y | ...))``)."""
    depth = 0
    while isinstance(f, Globally) and depth <= MAX_TERMS:
        depth += 1
        f = f.arg.right if isinstance(f.arg, Or) else f.arg
    return depth


@lru_cache(maxsize=4096)
def _chain_edges(masks: tuple[int, ...]) -> tuple[tuple[int, int, tuple[Cube, ...]], ...]:
    """``(k, j, cubes)``: the guard from chain state ``k`` to ``j`` (``j = n``: done).

    Once per sequence of term masks: a sequence and its negation share them."""
    n = len(masks)
    out = []
    for k in range(n):
        out.append((k, k, [(0, masks[k])]))
        product = {0}  # minimal positive masks of t_k & ... & t_{j-1}
        for j in range(k + 1, n + 1):
            bits = [1 << b for b in range(masks[j - 1].bit_length()) if masks[j - 1] >> b & 1]
            product = _minimal({p | b for p in product for b in bits})
            neg = masks[j] if j < n else 0
            cubes = [(p, neg) for p in product if not p & neg]
            if cubes:
                out.append((k, j, tuple(simplify_cubes(cubes))))
    return tuple(out)


def _minimal(masks: set[int]) -> set[int]:
    """The masks that contain no other mask of the set."""
    kept: list[int] = []
    for m in sorted(masks, key=int.bit_count):
        if not any(k & m == k for k in kept):
            kept.append(m)
    return set(kept)


def sequence_automaton(f: Formula, props: Sequence[str]) -> Buchi | None:
    """The translator's automaton of a sequence or of its negation, else None.

    Args:
        f: a formula (as parsed; a negation as :func:`planner.formulas.negate` writes it).
        props: the automaton's propositions in bit order (containing ``f``'s).
    """
    if not _enabled:
        return None
    return _sequence_automaton(f, tuple(props))


@lru_cache(maxsize=4096)
def _sequence_automaton(f: Formula, props: tuple[str, ...]) -> Buchi | None:
    """:func:`sequence_automaton`, once per formula (the planner, the conjunction split
    and the monitor ask for the same automata)."""
    terms, positive = sequence_terms(f), True
    if terms is None and 0 < _globally_depth(f) <= MAX_TERMS:
        g = negate(f)
        terms, positive = sequence_terms(g), False
        if terms is None or negate(g) != f:
            return None
    if terms is None:
        return None
    masks = tuple(sum(1 << props.index(p) for p in t) for t in terms)
    n = len(masks)
    chain = _chain_edges(masks)
    if not positive:
        chain = [(k, j, cubes) for k, j, cubes in chain if j < n]
    number = _bfs_numbers(n, chain, positive)
    edges = [Edge(number[k], number[j], pos, neg) for k, j, cubes in chain for pos, neg in cubes]
    if positive:
        edges.append(Edge(1, 1, 0, 0))
        n_states, accepting = n + 1, frozenset((1,))
    else:
        n_states, accepting = n, frozenset(range(n))
    return Buchi(tuple(props), n_states, 0, accepting, tuple(sorted(edges)))


def _bfs_numbers(n: int, chain: list[tuple[int, int, list]], positive: bool) -> dict[int, int]:
    """State numbers in breadth-first order from ``c_0``, ``done`` (``n``) before the
    chain states and chain states by index (the translator's order)."""
    succ: dict[int, set[int]] = {k: set() for k in range(n + 1)}
    for k, j, _ in chain:
        succ[k].add(j)
    order, seen = [0], {0}
    for q in order:
        for j in sorted(succ[q], key=lambda j: (j != n, j)):
            if j not in seen:
                seen.add(j)
                order.append(j)
    if positive and len(order) != n + 1 or not positive and len(order) != n:
        raise AssertionError("a chain state is unreachable")  # excluded by sequence_terms
    return {q: i for i, q in enumerate(order)}
