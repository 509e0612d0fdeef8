"""Language-preserving reductions of TGBAs and Büchi automata.

* :func:`merge_bisimilar_tgba` / :func:`reduce_buchi` merge states that are
  bisimilar: same acceptance, and for every (class of destination, marks) the
  same guard. This is the state merging of Gastin & Oddoux, iterated to a
  fixpoint (partition refinement).
* :func:`reduce_buchi` also trims the automaton (see :func:`planner.automata.buchi.trim`)
  and merges the cubes between each pair of states; up to
  :data:`planner.automata.simulation.MAX_PROPS` propositions it uses the stronger
  direct simulation instead of bisimulation.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

from planner.automata.buchi import Buchi, Edge, trim
from planner.automata.cube import Cube, simplify_cubes
from planner.automata.simulation import MAX_PROPS, reduce_by_simulation
from planner.automata.tgba import TGBA

_Out = Sequence[Sequence[tuple[int, Cube, int]]]  # per state: (destination, cube, label)


def bisimulation_classes(initial: Sequence[int], out: _Out) -> list[int]:
    """Coarsest partition refining ``initial`` (a class per state) such that
    states of a class have, for each (destination class, label), the same guard.

    Guards are compared through their simplified cube lists, which may fail to
    identify two equal guards (then two states stay apart), never the reverse.

    Returns:
        The class of each state, numbered by first occurrence.
    """
    classes = list(initial)
    n_classes = len(set(classes))
    while True:
        signatures: dict[object, int] = {}
        refined = []
        for q, edges in enumerate(out):
            guards: dict[tuple[int, int], list[Cube]] = defaultdict(list)
            for dst, cube, label in edges:
                guards[classes[dst], label].append(cube)
            signature = (
                classes[q],
                frozenset((key, tuple(simplify_cubes(cs))) for key, cs in guards.items()),
            )
            refined.append(signatures.setdefault(signature, len(signatures)))
        if len(signatures) == n_classes:
            return refined
        classes, n_classes = refined, len(signatures)


def merge_bisimilar_tgba(g: TGBA) -> TGBA:
    """The quotient of ``g`` by bisimilarity (edges labelled by their marks)."""
    out: list[list[tuple[int, Cube, int]]] = [[] for _ in range(g.n_states)]
    for src, dst, cube, marks in g.edges:
        out[src].append((dst, cube, marks))
    classes = bisimulation_classes([0] * g.n_states, out)
    cubes: dict[tuple[int, int, int], list[Cube]] = defaultdict(list)
    for src, dst, cube, marks in g.edges:
        cubes[classes[src], classes[dst], marks].append(cube)
    edges = sorted(
        (s, d, c, m) for (s, d, m), cs in cubes.items() for c in simplify_cubes(cs)
    )
    return TGBA(g.props, max(classes) + 1, classes[g.init], g.n_acc, tuple(edges))


#: Largest automaton reduced by direct simulation, whose fixpoint costs
#: O(states² · edges²) letter-set operations in Python (84 states: 1 s).
MAX_SIMULATION_STATES = 64


def reduce_buchi(b: Buchi) -> Buchi:
    """Trim ``b`` and reduce it by direct simulation (which subsumes
    bisimulation) or, with too many propositions or states for that
    (:data:`MAX_SIMULATION_STATES`), by bisimulation; the cubes between each
    pair of states are merged."""
    b = trim(b)
    if len(b.props) <= MAX_PROPS and b.n_states <= MAX_SIMULATION_STATES:
        return reduce_by_simulation(b)
    out: list[list[tuple[int, Cube, int]]] = [[] for _ in range(b.n_states)]
    for e in b.edges:
        out[e.src].append((e.dst, (e.pos, e.neg), 0))
    classes = bisimulation_classes([int(q in b.accepting) for q in range(b.n_states)], out)
    cubes: dict[tuple[int, int], list[Cube]] = defaultdict(list)
    for e in b.edges:
        cubes[classes[e.src], classes[e.dst]].append((e.pos, e.neg))
    edges = tuple(
        sorted(Edge(s, d, p, n) for (s, d), cs in cubes.items() for p, n in simplify_cubes(cs))
    )
    accepting = frozenset(classes[q] for q in b.accepting)
    return trim(Buchi(b.props, max(classes) + 1, classes[b.init], accepting, edges))
