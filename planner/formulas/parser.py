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

#: Deepest nesting of parentheses accepted (keeps recursion bounded).
MAX_DEPTH = 200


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
        for symbol, kind in _SYMBOLS:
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


class _Parser:
    def __init__(self, text: str) -> None:
        self.tokens = tokenize(text)
        self.pos = 0

    def peek(self) -> _Token:
        return self.tokens[self.pos]

    def take(self) -> _Token:
        tok = self.tokens[self.pos]
        self.pos += 1
        return tok

    def expect(self, kind: str, what: str) -> None:
        tok = self.peek()
        if tok.kind != kind:
            raise LTLSyntaxError(tok.column, f"expected {what} but found {_found(tok)}")
        self.pos += 1

    def expression(self, depth: int) -> Formula:
        """Binary operators by operator precedence (shunting-yard, no recursion)."""
        operands = [self.operand(depth)]
        pending: list[str] = []

        def reduce() -> None:
            right, left = operands.pop(), operands.pop()
            operands.append(_BINARY[pending.pop()][2](left, right))

        while self.peek().kind in _BINARY:
            kind = self.take().kind
            prec, right_assoc, _ = _BINARY[kind]
            while pending:
                top = _BINARY[pending[-1]][0]
                if top > prec or (top == prec and not right_assoc):
                    reduce()
                else:
                    break
            pending.append(kind)
            operands.append(self.operand(depth))
        while pending:
            reduce()
        return operands[0]

    def operand(self, depth: int) -> Formula:
        """Prefix operators followed by an atom or a parenthesised expression."""
        prefixes: list[type[Unary]] = []
        while self.peek().kind in _UNARY:
            prefixes.append(_UNARY[self.take().kind])
        tok = self.take()
        if tok.kind == "prop":
            f: Formula = Prop(tok.text)
        elif tok.kind == "const":
            f = TRUE if tok.text in ("true", "1") else FALSE
        elif tok.kind == "(":
            if depth >= MAX_DEPTH:
                raise LTLSyntaxError(tok.column, f"more than {MAX_DEPTH} nested parentheses")
            f = self.expression(depth + 1)
            self.expect(")", "')'")
        else:
            raise LTLSyntaxError(tok.column, f"expected a formula but found {_found(tok)}")
        for op in reversed(prefixes):
            f = op(f)
        return f


def parse(text: str) -> Formula:
    """Parse an LTL formula written in Spot's syntax.

    Args:
        text: e.g. ``"GF(y & XF w) & G!r"``.

    Returns:
        The formula tree.

    Raises:
        LTLSyntaxError: with the 1-based column of the offending token, e.g.
            ``column 7: expected ')' but found end of input``.
    """
    if not isinstance(text, str):
        raise TypeError(f"expected a string, got {type(text).__name__}")
    parser = _Parser(text)
    f = parser.expression(0)
    parser.expect("end", "end of input")
    return f
