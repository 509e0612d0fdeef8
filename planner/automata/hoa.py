"""HOA (Hanoi Omega-Automata format, v1) output and input.

:func:`to_hoa` writes a state-based Büchi automaton (:class:`Buchi`) with
one line per pair of states, its guard a disjunction of cubes (``[0&!1 | 2] 3``),
or a transition-based generalised Büchi automaton (:class:`TGBA`, Spot's
default output: ``Acceptance: 2 Inf(0)&Inf(1)``, marks on edges).

:func:`from_hoa` reads generalised Büchi automata: an ``Acceptance:`` that is
a conjunction of ``Inf(i)``, ``t`` and ``f``; acceptance marks on states, on
edges, or both; labels that are any Boolean combination of ``t``, ``f``,
proposition numbers, ``! & |`` and parentheses; several edges to one state;
several ``Start:`` lines. It returns a state-based Büchi automaton: read as
is when the condition is one ``Inf`` set marked on states only (or ``t``/``f``),
degeneralised (:mod:`planner.automata.degen`) otherwise. Aliases, implicit
labels, state labels, ``Fin``, disjunctions in the condition and conjunctive
initial states raise :class:`~planner.errors.HOAError`.
"""

from __future__ import annotations

import re
from collections import defaultdict

from planner.automata.buchi import Buchi, Edge
from planner.automata.cube import Cube
from planner.automata.degen import degeneralizations
from planner.automata.hoa_syntax import Reader, acceptance_sets
from planner.automata.tgba import TGBA, TEdge
from planner.errors import HOAError

__all__ = ["from_hoa", "guards", "quote", "to_hoa"]


def _label(cube: Cube) -> str:
    pos, neg = cube
    literals = []
    for i in range(max(pos, neg).bit_length()):
        if pos >> i & 1:
            literals.append(str(i))
        elif neg >> i & 1:
            literals.append(f"!{i}")
    return "&".join(literals) if literals else "t"


def guards(b: Buchi) -> dict[int, dict[int, list[Cube]]]:
    """The cubes of ``b``'s edges, by source then destination."""
    out: dict[int, dict[int, list[Cube]]] = defaultdict(lambda: defaultdict(list))
    for e in b.edges:
        out[e.src][e.dst].append((e.pos, e.neg))
    return out


def quote(text: str) -> str:
    """``text`` in double quotes, with ``\\`` and ``"`` escaped."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _header(name: str | None, n_states: int, init: int, props: tuple[str, ...],
            acc_name: str, acceptance: str, properties: str) -> list[str]:
    lines = ["HOA: v1"]
    if name is not None:
        lines.append("name: " + quote(name))
    return lines + [
        f"States: {n_states}",
        f"Start: {init}",
        " ".join([f"AP: {len(props)}"] + [quote(p) for p in props]),
        f"acc-name: {acc_name}",
        f"Acceptance: {acceptance}",
        f"properties: trans-labels explicit-labels {properties}",
        "--BODY--",
    ]


def to_hoa(automaton: Buchi | TGBA, name: str | None = None) -> str:
    """The automaton in HOA v1: state-based Büchi acceptance for a
    :class:`Buchi`, transition-based generalised Büchi for a :class:`TGBA`.

    Args:
        automaton: the automaton.
        name: optional value of the ``name:`` header.
    """
    if isinstance(automaton, TGBA):
        return _tgba_to_hoa(automaton, name)
    b = automaton
    lines = _header(name, b.n_states, b.init, b.props, "Buchi", "1 Inf(0)", "state-acc")
    by_pair = guards(b)
    for q in range(b.n_states):
        lines.append(f"State: {q}" + (" {0}" if q in b.accepting else ""))
        for dst, cubes in sorted(by_pair[q].items()):
            lines.append(f"[{' | '.join(_label(c) for c in cubes)}] {dst}")
    lines.append("--END--")
    return "\n".join(lines) + "\n"


def _tgba_to_hoa(g: TGBA, name: str | None) -> str:
    n = g.n_acc
    acc_name = "all" if n == 0 else "Buchi" if n == 1 else f"generalized-Buchi {n}"
    condition = "&".join(f"Inf({i})" for i in range(n)) or "t"
    lines = _header(name, g.n_states, g.init, g.props, acc_name, f"{n} {condition}", "trans-acc")
    by_state: dict[int, dict[tuple[int, int], list[Cube]]] = defaultdict(lambda: defaultdict(list))
    for src, dst, cube, marks in g.edges:
        by_state[src][dst, marks].append(cube)
    for q in range(g.n_states):
        lines.append(f"State: {q}")
        for (dst, marks), cubes in sorted(by_state[q].items()):
            sets = " ".join(str(i) for i in range(n) if marks >> i & 1)
            lines.append(f"[{' | '.join(_label(c) for c in cubes)}] {dst}"
                         + (f" {{{sets}}}" if sets else ""))
    lines.append("--END--")
    return "\n".join(lines) + "\n"


def _marks(r: Reader) -> set[int]:
    """An optional ``{i j …}`` set of acceptance marks."""
    out: set[int] = set()
    if r.peek() == "{":
        r.take()
        while r.peek() != "}":
            out.add(r.integer())
        r.take()
    return out


def from_hoa(text: str) -> Buchi:
    """Read a generalised Büchi automaton written in HOA v1 as a state-based
    Büchi automaton with the same language (see the module docstring).

    Raises:
        HOAError: on malformed input or an unsupported feature.
    """
    r = Reader(text)
    if r.take() != "HOA:" or r.take() != "v1":
        raise HOAError("HOA: the input must start with 'HOA: v1'")
    n_states, starts, props, sets = None, [], None, [0]
    while (tok := r.take()) != "--BODY--":
        args = r.until_header()
        if tok == "States:":
            n_states = _number(args, tok)
        elif tok == "Start:":
            if len(args) > 1:
                raise HOAError("HOA: conjunctive initial states are not supported")
            starts.append(_number(args, tok))
        elif tok == "AP:":
            props = tuple(_unquote(a) for a in args[1:])
            if len(props) != _number(args[:1], tok):
                raise HOAError("HOA: the AP count does not match the names")
        elif tok == "Acceptance:":
            sets = acceptance_sets(args)
        elif tok == "Alias:":
            raise HOAError("HOA: aliases are not supported")
    if not starts:
        raise HOAError("HOA: no initial state (Start:)")
    props = props or ()
    state_marks: dict[int, set[int]] = {}
    edges: list[tuple[int, int, Cube, set[int]]] = []
    while (tok := r.take()) != "--END--":
        if tok != "State:":
            raise HOAError(f"HOA: expected 'State:', found {tok!r}")
        if r.peek() == "[":
            raise HOAError("HOA: state labels are not supported")
        q = r.integer()
        if (r.peek() or "").startswith('"'):  # the optional state name
            r.take()
        state_marks[q] = _marks(r)
        while r.peek() not in ("State:", "--END--"):
            if r.take() != "[":
                raise HOAError("HOA: implicit labels are not supported")
            cubes = r.label(len(props))
            dst = r.integer()
            marks = _marks(r)
            edges += [(q, dst, cube, marks) for cube in cubes]
    if n_states is None:
        n_states = max(set(state_marks) | {e[1] for e in edges} | set(starts), default=0) + 1
    used = starts + [e[1] for e in edges] + sorted(state_marks)
    if any(not 0 <= s < n_states for s in used):
        raise HOAError("HOA: a state number is out of range")
    return _automaton(props, n_states, starts, sets, state_marks, edges)


def _automaton(props: tuple[str, ...], n_states: int, starts: list[int], sets: list[int] | None,
               state_marks: dict[int, set[int]], edges: list[tuple[int, int, Cube, set[int]]]
               ) -> Buchi:
    """The Büchi automaton of the parsed body (see :func:`from_hoa`)."""
    init = starts[0]
    if len(starts) > 1:  # a fresh initial state that starts like each of them
        init = n_states
        n_states += 1
        edges = edges + [(init, d, c, m) for s in dict.fromkeys(starts)
                         for src, d, c, m in edges if src == s]
    on_edges = set().union(*(m for *_, m in edges)) if edges else set()
    if sets is None or not sets or (len(sets) == 1 and sets[0] not in on_edges):
        if sets is None:
            accepting: set[int] = set()
        elif not sets:
            accepting = set(range(n_states))
        else:
            accepting = {q for q, m in state_marks.items() if sets[0] in m}
        plain = tuple(sorted({Edge(s, d, p, n) for s, d, (p, n), _ in edges}))
        return Buchi(props, n_states, init, frozenset(accepting), plain)
    bit = {s: 1 << i for i, s in enumerate(sets)}
    tedges: list[TEdge] = []
    for s, d, cube, marks in edges:
        all_marks = marks | state_marks.get(s, set())
        tedges.append((s, d, cube, sum(bit[m] for m in all_marks if m in bit)))
    g = TGBA(props, n_states, init, len(sets), tuple(sorted(set(tedges))))
    return min(degeneralizations(g), key=lambda b: (b.n_states, len(b.edges)))


def _number(args: list[str], header: str) -> int:
    if len(args) != 1 or not args[0].isdigit():
        raise HOAError(f"HOA: {header} expects one number, found {' '.join(args)!r}")
    return int(args[0])


def _unquote(token: str) -> str:
    if not (token.startswith('"') and token.endswith('"')):
        raise HOAError(f"HOA: expected a quoted string, found {token!r}")
    return re.sub(r"\\(.)", r"\1", token[1:-1])
