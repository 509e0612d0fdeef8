"""The syntax of HOA v1 text: tokens, Boolean labels, acceptance conditions.

:class:`Reader` splits the text into tokens (comments and blanks dropped) and
parses labels (``t``, ``f``, proposition numbers, ``! & |`` and parentheses)
into lists of cubes; :func:`acceptance_sets` reads an ``Acceptance:`` header.
"""

from __future__ import annotations

import re

from planner.automata.cube import TRUE_CUBE, Cube, conj, simplify_cubes
from planner.errors import HOAError

_TOKEN = re.compile(
    r'\s+|/\*.*?\*/|(?P<str>"(?:[^"\\]|\\.)*")|(?P<hdr>[A-Za-z_][\w-]*:)|(?P<end>--\w+--)'
    r"|(?P<int>\d+)|(?P<id>@?[A-Za-z_][\w-]*)|(?P<sym>[\[\]{}()&|!])",
    re.DOTALL,
)


def tokens(text: str) -> list[str]:
    """The tokens of ``text``: strings, headers (``States:``), section markers
    (``--BODY--``), numbers, identifiers and the symbols ``[]{}()&|!``."""
    out, i = [], 0
    while i < len(text):
        m = _TOKEN.match(text, i)
        if m is None:
            raise HOAError(f"HOA: unexpected character {text[i]!r} at offset {i}")
        if m.lastgroup is not None:
            out.append(m.group())
        i = m.end()
    return out


class Reader:
    """Tokens of HOA text, read one at a time; Boolean labels as cube lists."""

    def __init__(self, text: str) -> None:
        self.tokens = tokens(text)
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


def acceptance_sets(args: list[str]) -> list[int] | None:
    """The sets of an ``Acceptance:`` header that a run must visit infinitely often.

    Args:
        args: the header's tokens, e.g. ``["2", "Inf", "(", "0", ")", "&", "Inf",
            "(", "1", ")"]``: the number of sets, then the condition.

    Returns:
        The set numbers, sorted (``[]`` for ``t``: every run accepts), or None
        for a condition no run meets (``f``).

    Raises:
        HOAError: the condition is not a conjunction of ``Inf``, ``t`` and ``f``
            (generalised Büchi), or names a set beyond the declared count.
    """
    if not args or not args[0].isdigit():
        raise HOAError("HOA: Acceptance: expects a number of sets, then a condition")
    count, rest = int(args[0]), args[1:]
    text = " ".join(rest)
    sets: set[int] = set()
    satisfiable = True
    pos = 0

    def atom() -> None:
        nonlocal pos, satisfiable
        tok = rest[pos] if pos < len(rest) else None
        if tok == "(":
            pos += 1
            conjunction()
            expect(")")
        elif tok in ("t", "f"):
            pos += 1
            satisfiable &= tok == "t"
        elif tok == "Inf":
            pos += 1
            expect("(")
            number = rest[pos] if pos < len(rest) else ""
            if not number.isdigit() or int(number) >= count:
                raise HOAError(f"HOA: bad acceptance set in {text!r} ({count} sets declared)")
            pos += 1
            sets.add(int(number))
            expect(")")
        else:
            raise HOAError(f"HOA: unsupported acceptance {text!r}: only generalised Büchi "
                           "(a conjunction of Inf(i), t, f) is read")

    def conjunction() -> None:
        nonlocal pos
        atom()
        while pos < len(rest) and rest[pos] == "&":
            pos += 1
            atom()

    def expect(symbol: str) -> None:
        nonlocal pos
        if pos >= len(rest) or rest[pos] != symbol:
            raise HOAError(f"HOA: expected {symbol!r} in the acceptance {text!r}")
        pos += 1

    conjunction()
    if pos != len(rest):
        raise HOAError(f"HOA: unsupported acceptance {text!r}: only generalised Büchi "
                       "(a conjunction of Inf(i), t, f) is read")
    return sorted(sets) if satisfiable else None
