"""Graphviz DOT output of Büchi automata."""

from __future__ import annotations

from planner.automata.buchi import Buchi
from planner.automata.cube import cube_to_string
from planner.automata.hoa import guards, quote


def to_dot(b: Buchi) -> str:
    """The automaton in Graphviz DOT: accepting states doubly circled, one
    arrow per pair of states labelled with its guard."""
    lines = ["digraph buchi {", "  rankdir=LR;", '  init [shape=point, label=""];']
    for q in range(b.n_states):
        shape = "doublecircle" if q in b.accepting else "circle"
        lines.append(f"  {q} [shape={shape}];")
    lines.append(f"  init -> {b.init};")
    for q, targets in sorted(guards(b).items()):
        for dst, cubes in sorted(targets.items()):
            label = " | ".join(cube_to_string(c, b.props) for c in cubes)
            lines.append(f"  {q} -> {dst} [label={quote(label)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


