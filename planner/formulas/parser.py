"""Parser for LTL in Spot's syntax.

Operators, from loosest to tightest binding: ``<->`` and ``xor`` (left
associative), ``->`` (right), ``|`` (left), ``&`` (left), the binary temporal
operators ``U R W M`` (right), and the prefix operators ``! X F G``. Aliases:
``<=> <-->`` for ``<->``, ``^`` for ``xor``, ``=> -->`` for ``->``, ``|| \\/``
for ``|``, ``&& /\\`` for ``&``, ``V`` for ``R``, ``~`` for ``!``, ``[]`` for
``G``, ``<>`` for ``F``, ``1``/``0`` for ``true``/``false``.

Proposition names are letters, digits and underscores, not starting with a
digit, or any text in double quotes. As in Spot, an upper-case operator letter
at the start of a word is an operator, so ``GFa_1`` is ``G(F(a_1))``.
"""

from __future__ import annotations

from typing import NamedTuple

from planner.errors import LTLSyntaxError
from planner.formulas.ast import (
    FALSE,
    TRUE,
    And,
    Binary,
    Equiv,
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
    Unary,
    Until,
    WeakUntil,
    Xor,
)

__all__ = ["LTLSyntaxError", "parse", "tokenize"]

#: Deepest formula accepted: levels of operators from the root to a leaf (``F F a``
#: is 3 deep, parentheses do not count). Deeper text is a syntax error naming this
#: limit; every formula within it is parsed, rewritten and translated (the parser by
#: a loop, the rest on a stack sized for it, see :mod:`planner.formulas.deep`).
MAX_DEPTH = 2000


class _Token(NamedTuple):
    kind: str  # "prop", "const", an operator symbol, "(", ")", "end"
    text: str  # the source text (for a quoted name: the unquoted name)
    column: int


_SYMBOLS = (  # longest first
    ("<-->", "<->"),
    ("-->", "->"),
    ("<->", "<->"),
    ("<=>", "<->"),
    ("->", "->"),
    ("=>", "->"),
    ("&&", "&"),
    ("/\\", "&"),
    ("||", "|"),
    ("\\/", "|"),
    ("[]", "G"),
    ("<>", "F"),
    ("&", "&"),
    ("|", "|"),
    ("!", "!"),
    ("~", "!"),
    ("^", "xor"),
    ("(", "("),
    (")", ")"),
)
#: The symbols by their first character, longest first (what ``tokenize`` tries).
_SYMBOLS_AT: dict[str, tuple[tuple[str, str], ...]] = {
    c: tuple(item for item in _SYMBOLS if item[0][0] == c) for c in {s[0] for s, _ in _SYMBOLS}
}
_WORDS = {"true": "const", "false": "const", "xor": "xor"}
_OPERATOR_LETTERS = {"F": "F", "G": "G", "X": "X", "U": "U", "R": "R", "V": "R", "W": "W", "M": "M"}
_UNARY: dict[str, type[Unary]] = {"!": Not, "X": Next, "F": Finally, "G": Globally}
_BINARY: dict[str, tuple[int, bool, type[Binary]]] = {  # precedence, right associative, node
    "<->": (1, False, Equiv),
    "xor": (1, False, Xor),
    "->": (2, True, Implies),
    "|": (3, False, Or),
    "&": (4, False, And),
    "U": (5, True, Until),
    "R": (5, True, Release),
    "W": (5, True, WeakUntil),
    "M": (5, True, StrongRelease),
}


def _is_word_char(c: str) -> bool:
    return c.isascii() and (c.isalnum() or c == "_")


def _quoted(text: str, i: int) -> tuple[str, int]:
    """Read the quoted name starting at ``text[i] == '"'``; return it and the end index."""
    chars: list[str] = []
    j = i + 1
    while j < len(text):
        c = text[j]
        if c == '"':
            return "".join(chars), j + 1
        if c == "\\" and j + 1 < len(text):
            j += 1
            c = text[j]
        chars.append(c)
        j += 1
    raise LTLSyntaxError(i + 1, "unterminated quoted proposition")


def tokenize(text: str) -> list[_Token]:
    """Split ``text`` into tokens; the last one has kind ``"end"``."""
    tokens: list[_Token] = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c.isspace():
            i += 1
            continue
        col = i + 1
        if c == '"':
            name, i = _quoted(text, i)
            tokens.append(_Token("prop", name, col))
            continue
        if c.isascii() and c.isdigit():
            j = i
            while j < n and text[j].isascii() and text[j].isdigit():
                j += 1
            tokens.append(_Token("const" if text[i:j] in ("0", "1") else "number", text[i:j], col))
            i = j
            continue
        if c.isascii() and (c.isalpha() or c == "_"):
            if c in _OPERATOR_LETTERS:  # also glued to a name: "GFa" is G F a
                tokens.append(_Token(_OPERATOR_LETTERS[c], c, col))
                i += 1
                continue
            j = i
            while j < n and _is_word_char(text[j]):
                j += 1
            word = text[i:j]
            tokens.append(_Token(_WORDS.get(word, "prop"), word, col))
            i = j
            continue
        for symbol, kind in _SYMBOLS_AT.get(c, ()):
            if text.startswith(symbol, i):
                tokens.append(_Token(kind, symbol, col))
                i += len(symbol)
                break
        else:
            raise LTLSyntaxError(col, f"unexpected character {c!r}")
    tokens.append(_Token("end", "", n + 1))
    return tokens


def _found(tok: _Token) -> str:
    return "end of input" if tok.kind == "end" else repr(tok.text)


def _checked(node: Formula, tok: _Token) -> Formula:
    if node._depth > MAX_DEPTH:
        raise LTLSyntaxError(tok.column, f"formula nested more than {MAX_DEPTH} levels deep "
                                         f"(the limit planner.formulas.parser.MAX_DEPTH)")
    return node


def _parse_tokens(tokens: list[_Token]) -> Formula:
    """Operator-precedence parsing by a loop (no recursion, so any nesting of
    parentheses and operators is read; depth is checked as nodes are built).

    The stack ``pending`` holds ``"("`` markers, prefix operators and binary
    operators, each with its token; a prefix operator applies to the operand
    that completes right after it, so it never waits under a binary one.
    """
    operands: list[Formula] = []
    pending: list[tuple[str, _Token]] = []
    pos = 0

    def reduce() -> None:
        kind, tok = pending.pop()
        right, left = operands.pop(), operands.pop()
        operands.append(_checked(_BINARY[kind][2](left, right), tok))

    def completed() -> None:  # an operand is complete: apply the prefixes before it
        while pending and pending[-1][0] in _UNARY:
            kind, tok = pending.pop()
            operands.append(_checked(_UNARY[kind](operands.pop()), tok))

    while True:
        # an operand: prefix operators and "(" markers, then an atom
        tok = tokens[pos]
        pos += 1
        if tok.kind in _UNARY or tok.kind == "(":
            pending.append((tok.kind, tok))
            continue
        if tok.kind == "prop":
            operands.append(Prop(tok.text))
        elif tok.kind == "const":
            operands.append(TRUE if tok.text in ("true", "1") else FALSE)
        else:
            raise LTLSyntaxError(tok.column, f"expected a formula but found {_found(tok)}")
        completed()
        # then closing parentheses and at most one binary operator
        while True:
            tok = tokens[pos]
            if tok.kind in _BINARY:
                prec, right_assoc, _ = _BINARY[tok.kind]
                while pending and pending[-1][0] in _BINARY:
                    top = _BINARY[pending[-1][0]][0]
                    if top > prec or (top == prec and not right_assoc):
                        reduce()
                    else:
                        break
                pending.append((tok.kind, tok))
                pos += 1
                break
            while pending and pending[-1][0] in _BINARY:
                reduce()
            if tok.kind == ")" and pending:  # pending[-1] is the matching "("
                pending.pop()
                pos += 1
                completed()
                continue
            if pending:  # an unclosed "("
                raise LTLSyntaxError(tok.column, f"expected ')' but found {_found(tok)}")
            if tok.kind != "end":
                raise LTLSyntaxError(tok.column, f"expected end of input but found {_found(tok)}")
            return operands[0]


def parse(text: str) -> Formula:
    """Parse an LTL formula written in Spot's syntax.

    Args:
        text: e.g. ``"GF(y & XF w) & G!r"``.

    Returns:
        The formula tree.

    Raises:
        LTLSyntaxError: with the 1-based column of the offending token, e.g.
            ``column 7: expected ')' but found end of input``; also for a formula
            nested more than :data:`MAX_DEPTH` levels deep.
    """
    if not isinstance(text, str):
        raise TypeError(f"expected a string, got {type(text).__name__}")
    return _parse_tokens(tokenize(text))
