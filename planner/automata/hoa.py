"""HOA (Hanoi Omega-Automata format, v1) export and import.

:func:`to_hoa` writes a state-based Büchi automaton with one line per pair of
states, its guard a disjunction of cubes (``[0&!1 | 2] 3``). :func:`from_hoa`
reads that and more: labels that are any Boolean combination of ``t``, ``f``,
proposition numbers, ``! & |`` and parentheses; several edges to the same
state; ``Acceptance: 1 Inf(0)`` on states, or ``Acceptance: 0 t`` (every state
accepting). Other features (aliases, implicit labels, state labels,
transition-based or other acceptance conditions, several initial states)
raise ``ValueError``.
"""

from __future__ import annotations

import re
from collections import defaultdict

from planner.automata.buchi import Buchi, Edge
from planner.automata.cube import TRUE_CUBE, Cube, conj, simplify_cubes
from planner.errors import HOAError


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
    out: dict[int, dict[int, list[Cube]]] = defaultdict(lambda: defaultdict(list))
    for e in b.edges:
        out[e.src][e.dst].append((e.pos, e.neg))
    return out


def to_hoa(b: Buchi, name: str | None = None) -> str:
    """The automaton in HOA v1 (state-based Büchi acceptance).

    Args:
        b: the automaton.
        name: optional value of the ``name:`` header.
    """
    lines = ["HOA: v1"]
    if name is not None:
        lines.append("name: " + quote(name))
    lines += [
        f"States: {b.n_states}",
        f"Start: {b.init}",
        " ".join([f"AP: {len(b.props)}"] + [quote(p) for p in b.props]),
        "acc-name: Buchi",
        "Acceptance: 1 Inf(0)",
        "properties: trans-labels explicit-labels state-acc",
        "--BODY--",
    ]
    by_pair = guards(b)
    for q in range(b.n_states):
        lines.append(f"State: {q}" + (" {0}" if q in b.accepting else ""))
        for dst, cubes in sorted(by_pair[q].items()):
            lines.append(f"[{' | '.join(_label(c) for c in cubes)}] {dst}")
    lines.append("--END--")
    return "\n".join(lines) + "\n"


def quote(text: str) -> str:
    """``text`` in double quotes, with ``\\`` and ``"`` escaped."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


_TOKEN = re.compile(
    r'\s+|/\*.*?\*/|(?P<str>"(?:[^"\\]|\\.)*")|(?P<hdr>[A-Za-z_][\w-]*:)|(?P<end>--\w+--)'
    r"|(?P<int>\d+)|(?P<id>@?[A-Za-z_][\w-]*)|(?P<sym>[\[\]{}()&|!])",
    re.DOTALL,
)


def _tokens(text: str) -> list[str]:
    out, i = [], 0
    while i < len(text):
        m = _TOKEN.match(text, i)
        if m is None:
            raise HOAError(f"HOA: unexpected character {text[i]!r} at offset {i}")
        if m.lastgroup is not None:
            out.append(m.group())
        i = m.end()
    return out


class _Reader:
    def __init__(self, text: str) -> None:
        self.tokens = _tokens(text)
        self.pos = 0

    def peek(self) -> str | None:
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def take(self) -> str:
        tok = self.peek()
        if tok is None:
            raise HOAError("HOA: unexpected end of input")
        self.pos += 1
        return tok

    def integer(self) -> int:
        tok = self.take()
        if not tok.isdigit():
            raise HOAError(f"HOA: expected a number, found {tok!r}")
        return int(tok)

    def until_header(self) -> list[str]:
        """The tokens up to the next header or section marker."""
        out = []
        while (tok := self.peek()) is not None and not tok.endswith(":"):
            if tok.startswith("--"):
                break
            out.append(self.take())
        return out

    def label(self, n_ap: int) -> list[Cube]:
        """A bracketed Boolean label as a list of cubes (after ``[``)."""
        cubes = self._disjunction(n_ap, False)
        if self.take() != "]":
            raise HOAError("HOA: expected ']' after a label")
        return cubes

    def _disjunction(self, n_ap: int, negated: bool) -> list[Cube]:
        parts = [self._conjunction(n_ap, negated)]
        while self.peek() == "|":
            self.take()
            parts.append(self._conjunction(n_ap, negated))
        return _combine(parts, and_=negated)

    def _conjunction(self, n_ap: int, negated: bool) -> list[Cube]:
        parts = [self._atom(n_ap, negated)]
        while self.peek() == "&":
            self.take()
            parts.append(self._atom(n_ap, negated))
        return _combine(parts, and_=not negated)

    def _atom(self, n_ap: int, negated: bool) -> list[Cube]:
        tok = self.take()
        if tok == "!":
            return self._atom(n_ap, not negated)
        if tok == "(":
            cubes = self._disjunction(n_ap, negated)
            if self.take() != ")":
                raise HOAError("HOA: expected ')' in a label")
            return cubes
        if tok in ("t", "f"):
            return [TRUE_CUBE] if (tok == "t") != negated else []
        if tok.isdigit() and int(tok) < n_ap:
            bit = 1 << int(tok)
            return [(0, bit) if negated else (bit, 0)]
        if tok.startswith("@"):
            raise HOAError("HOA: aliases are not supported")
        raise HOAError(f"HOA: bad label atom {tok!r}")


def _combine(parts: list[list[Cube]], and_: bool) -> list[Cube]:
    """Conjunction (``and_``) or disjunction of guards given as cube lists."""
    if not and_:
        return [c for part in parts for c in part]
    result = [TRUE_CUBE]
    for part in parts:
        result = [c for a in result for b in part if (c := conj(a, b)) is not None]
    return simplify_cubes(result)


def from_hoa(text: str) -> Buchi:
    """Read a state-based Büchi automaton written in HOA v1.

    Raises:
        ValueError: on malformed input or an unsupported feature.
    """
    r = _Reader(text)
    if r.take() != "HOA:" or r.take() != "v1":
        raise HOAError("HOA: the input must start with 'HOA: v1'")
    n_states, starts, props, all_accepting = None, [], None, False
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
            if args == ["0", "t"]:
                all_accepting = True
            elif args != ["1", "Inf", "(", "0", ")"]:
                raise HOAError(f"HOA: unsupported acceptance {' '.join(args)!r}")
        elif tok == "Alias:":
            raise HOAError("HOA: aliases are not supported")
    if len(starts) != 1:
        raise HOAError("HOA: exactly one initial state is supported")
    props = props or ()
    accepting: set[int] = set()
    edges: list[Edge] = []
    seen_states: set[int] = set()
    while (tok := r.take()) != "--END--":
        if tok != "State:":
            raise HOAError(f"HOA: expected 'State:', found {tok!r}")
        if r.peek() == "[":
            raise HOAError("HOA: state labels are not supported")
        q = r.integer()
        seen_states.add(q)
        if (r.peek() or "").startswith('"'):  # the optional state name
            r.take()
        if r.peek() == "{":
            r.take()
            while r.peek() != "}":
                r.integer()
                accepting.add(q)
            r.take()
        if all_accepting:
            accepting.add(q)
        while r.peek() not in ("State:", "--END--"):
            if r.take() != "[":
                raise HOAError("HOA: implicit labels are not supported")
            cubes = r.label(len(props))
            dst = r.integer()
            if r.peek() == "{":
                raise HOAError("HOA: transition-based acceptance is not supported")
            edges += [Edge(q, dst, pos, neg) for pos, neg in cubes]
    if n_states is None:
        n_states = max(seen_states | {e.dst for e in edges}, default=0) + 1
    if any(not 0 <= s < n_states for s in starts + [e.dst for e in edges] + sorted(seen_states)):
        raise HOAError("HOA: a state number is out of range")
    return Buchi(props, n_states, starts[0], frozenset(accepting), tuple(sorted(set(edges))))


def _number(args: list[str], header: str) -> int:
    if len(args) != 1 or not args[0].isdigit():
        raise HOAError(f"HOA: {header} expects one number, found {' '.join(args)!r}")
    return int(args[0])


def _unquote(token: str) -> str:
    if not (token.startswith('"') and token.endswith('"')):
        raise HOAError(f"HOA: expected a quoted string, found {token!r}")
    return re.sub(r"\\(.)", r"\1", token[1:-1])
