"""Formula families for testing the translator: specification patterns and random formulas.

* :data:`DWYER` — the property specification patterns of Dwyer, Avrunin and
  Corbett (ICSE 1999): eleven patterns, each under the five scopes
  (globally, before R, after Q, between Q and R, after Q until R), as
  templates over role propositions: ``p`` the pattern's event, ``s`` and
  ``t`` the other events of chains, ``z`` a constraint, ``q`` and ``r`` the
  scope's delimiters;
* :data:`ETESSAMI_HOLZMANN` (CONCUR 2000) and :data:`SOMENZI_BLOEM` (CAV 2000),
  over ``p0, p1, …``;
* :func:`instances` puts small Boolean formulas in the roles of templates
  (literals, conjunctions, the same proposition in two roles), so that one
  template gives many formulas of its shape;
* :func:`random_formula`: random trees of a given size using every operator.
"""

from __future__ import annotations

import random
from collections.abc import Sequence

from planner.formulas.ast import (
    FALSE,
    TRUE,
    And,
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
    Until,
    WeakUntil,
    Xor,
    atomic_propositions,
    substitute,
)
from planner.formulas.parser import parse

SCOPES = ("globally", "before", "after", "between", "after_until")

#: pattern -> the formula under each scope of :data:`SCOPES`, in that order.
DWYER: dict[str, tuple[str, str, str, str, str]] = {
    "absence": (
        "G!p",
        "Fr -> (!p U r)",
        "G(q -> G!p)",
        "G((q & !r & Fr) -> (!p U r))",
        "G((q & !r) -> (!p W r))",
    ),
    "existence": (
        "Fp",
        "!r W (p & !r)",
        "G!q | F(q & Fp)",
        "G((q & !r) -> (!r W (p & !r)))",
        "G((q & !r) -> (!r U (p & !r)))",
    ),
    "bounded_existence": (  # at most two p-segments
        "!p W (p W (!p W (p W G!p)))",
        "Fr -> ((!p & !r) U (r | ((p & !r) U (r | ((!p & !r) U (r | ((p & !r) U (r | "
        "(!p U r)))))))))",
        "Fq -> (!q U (q & (!p W (p W (!p W (p W G!p))))))",
        "G((q & Fr) -> ((!p & !r) U (r | ((p & !r) U (r | ((!p & !r) U (r | ((p & !r) U "
        "(r | (!p U r))))))))))",
        "G(q -> ((!p & !r) U (r | ((p & !r) U (r | ((!p & !r) U (r | ((p & !r) U (r | "
        "(!p W r) | Gp)))))))))",
    ),
    "universality": (
        "Gp",
        "Fr -> (p U r)",
        "G(q -> Gp)",
        "G((q & !r & Fr) -> (p U r))",
        "G((q & !r) -> (p W r))",
    ),
    "precedence": (  # s precedes p
        "!p W s",
        "Fr -> (!p U (s | r))",
        "G!q | F(q & (!p W s))",
        "G((q & !r & Fr) -> (!p U (s | r)))",
        "G((q & !r) -> (!p W (s | r)))",
    ),
    "response": (  # s responds to p
        "G(p -> Fs)",
        "Fr -> ((p -> (!r U (s & !r))) U r)",
        "G(q -> G(p -> Fs))",
        "G((q & !r & Fr) -> ((p -> (!r U (s & !r))) U r))",
        "G((q & !r) -> ((p -> (!r U (s & !r))) W r))",
    ),
    "precedence_chain_21": (  # s, t precede p
        "Fp -> (!p U (s & !p & X(!p U t)))",
        "Fr -> (!p U (r | (s & !p & X(!p U t))))",
        "G!q | (!q U (q & (Fp -> (!p U (s & !p & X(!p U t))))))",
        "G((q & Fr) -> (!p U (r | (s & !p & X(!p U t)))))",
        "G(q -> (Fp -> (!p U (r | (s & !p & X(!p U t))))))",
    ),
    "precedence_chain_12": (  # p precedes s, t
        "F(s & XFt) -> (!s U p)",
        "Fr -> (!(s & !r & X(!r U (t & !r))) U (r | p))",
        "G!q | (!q U (q & (F(s & XFt) -> (!s U p))))",
        "G((q & Fr) -> (!(s & !r & X(!r U (t & !r))) U (r | p)))",
        "G(q -> ((!(s & !r & X(!r U (t & !r))) U (r | p)) | G!(s & XFt)))",
    ),
    "response_chain_12": (  # p responded by s, t
        "G(p -> F(s & XFt))",
        "Fr -> ((p -> (!r U (s & !r & X(!r U t)))) U r)",
        "G(q -> G(p -> (s & XFt)))",
        "G((q & Fr) -> ((p -> (!r U (s & !r & X(!r U t)))) U r))",
        "G(q -> ((p -> (!r U (s & !r & X(!r U t)))) U (r | G(p -> (s & XFt)))))",
    ),
    "response_chain_21": (  # s, t responded by p
        "G((s & XFt) -> X(F(t & Fp)))",
        "Fr -> (((s & X(!r U t)) -> X(!r U (t & Fp))) U r)",
        "G(q -> G((s & XFt) -> X(!t U (t & Fp))))",
        "G((q & Fr) -> (((s & X(!r U t)) -> X(!r U (t & Fp))) U r))",
        "G(q -> (((s & X(!r U t)) -> X(!r U (t & Fp))) U (r | G((s & XFt) -> X(!t U (t & Fp))))))",
    ),
    "constrained_chain": (  # p responded by s then t, no z in between
        "G(p -> F(s & !z & X(!z U t)))",
        "Fr -> ((p -> (!r U (s & !r & !z & X((!r & !z) U t)))) U r)",
        "G(q -> G(p -> (s & !z & X(!z U t))))",
        "G((q & Fr) -> ((p -> (!r U (s & !r & !z & X((!r & !z) U t)))) U r))",
        "G(q -> ((p -> (!r U (s & !r & !z & X((!r & !z) U t)))) U (r | G(p -> (s & !z & "
        "X(!z U t))))))",
    ),
}

ETESSAMI_HOLZMANN = (
    "p0 U (p1 & Gp2)",
    "p0 U (p1 & X(p2 U p3))",
    "p0 U (p1 & X(p2 & F(p3 & XF(p4 & XF(p5 & XFp6)))))",
    "F(p0 & XGp1)",
    "F(p0 & X(p1 & XFp2))",
    "F(p0 & X(p1 U p2))",
    "FGp0 | GFp1",
    "G(p0 -> (p1 U p2))",
    "G(p0 & XF(p1 & XF(p2 & XFp3)))",
    "GFp0 & GFp1 & GFp2 & GFp3 & GFp4",
    "(p0 U (p1 U p2)) | (p1 U (p2 U p0)) | (p2 U (p0 U p1))",
    "G(p0 -> (p1 U (Gp2 | Gp3)))",
)

SOMENZI_BLOEM = (
    "p0 U p1",
    "p0 U (p1 U p2)",
    "!(p0 U (p1 U p2))",
    "GFp0 -> GFp1",
    "Fp0 U Gp1",
    "Gp0 U p1",
    "!(FFp0 <-> Fp)",
    "!(GFp0 -> GFp)",
    "!(GFp0 <-> GFp)",
    "p0 R (p0 | p1)",
    "(Xp0 U Xp1) | !X(p0 U p1)",
    "(Xp0 U p1) | !X(p0 U (p0 & p1))",
    "G(p0 -> Fp1) & ((Xp0 U p1) | !X(p0 U (p0 & p1)))",
    "G(p0 -> Fp1) & ((Xp0 U Xp1) | !X(p0 U p1))",
    "G(p0 -> Fp1)",
    "!G(p0 -> X(p1 R p2))",
    "!(FGp0 | FGp1)",
    "G(Fp0 & Fp1)",
    "Fp0 & F!p0",
    "(Xp1 & p2) R X(((p3 U p0) R p2) U (p3 R p2))",
    "(G(p1 | GFp0) & G(p2 | GF!p0)) | Gp1 | Gp2",
    "(G(p1 | FGp0) & G(p2 | FG!p0)) | Gp1 | Gp2",
    "!((G(p1 | GFp0) & G(p2 | GF!p0)) | Gp1 | Gp2)",
    "!((G(p1 | FGp0) & G(p2 | FG!p0)) | Gp1 | Gp2)",
    "G(p1 | XGp0) & G(p2 | XG!p0)",
    "G(p1 | (Xp0 & X!p0))",
    "p0 | (p1 U p0)",
)


def dwyer() -> list[tuple[str, Formula]]:
    """The 55 Dwyer patterns as ``("pattern/scope", formula)``."""
    return [
        (f"{name}/{scope}", parse(text))
        for name, texts in DWYER.items()
        for scope, text in zip(SCOPES, texts, strict=True)
    ]


def etessami_holzmann() -> list[tuple[str, Formula]]:
    """The 12 formulas of Etessami and Holzmann as ``("eh-i", formula)``."""
    return [(f"eh-{i + 1}", parse(t)) for i, t in enumerate(ETESSAMI_HOLZMANN)]


def somenzi_bloem() -> list[tuple[str, Formula]]:
    """The 27 formulas of Somenzi and Bloem as ``("sb-i", formula)``."""
    return [(f"sb-{i + 1}", parse(t)) for i, t in enumerate(SOMENZI_BLOEM)]


def pattern_formulas() -> list[tuple[str, Formula]]:
    """:func:`dwyer`, :func:`etessami_holzmann` and :func:`somenzi_bloem` together."""
    return dwyer() + etessami_holzmann() + somenzi_bloem()


def _role_filler(rng: random.Random, props: Sequence[str]) -> Formula:
    """A small Boolean formula over ``props``: mostly a literal, sometimes a
    conjunction or disjunction of two literals."""

    def literal() -> Formula:
        a = Prop(rng.choice(props))
        return Not(a) if rng.random() < 0.25 else a

    roll = rng.random()
    if roll < 0.7:
        return literal()
    return (And if roll < 0.85 else Or)(literal(), literal())


def instances(templates: Sequence[Formula], rng: random.Random, count: int,
              props: Sequence[str]) -> list[Formula]:
    """``count`` formulas, each a random template of ``templates`` with every
    proposition replaced by a random small Boolean formula over ``props`` (so
    two roles may share a proposition, or a role be negated)."""
    out = []
    for _ in range(count):
        template = rng.choice(templates)
        roles = atomic_propositions(template)
        out.append(substitute(template, {r: _role_filler(rng, props) for r in roles}))
    return out


_UNARY = (Not, Next, Finally, Globally)
_BINARY = (And, Or, Implies, Equiv, Xor, Until, Release, WeakUntil, StrongRelease)


def random_formula(rng: random.Random, n_leaves: int, props: Sequence[str]) -> Formula:
    """A random formula tree with ``n_leaves`` leaves (propositions of ``props``,
    rarely ``true``/``false``) over every operator of the AST; unary operators
    are added with probability 1/3 above each node."""
    if n_leaves <= 1:
        roll = rng.random()
        f: Formula = TRUE if roll < 0.05 else FALSE if roll < 0.1 else Prop(rng.choice(props))
    else:
        left = rng.randint(1, n_leaves - 1)
        op = rng.choice(_BINARY)
        f = op(random_formula(rng, left, props), random_formula(rng, n_leaves - left, props))
    while rng.random() < 1 / 3:
        f = rng.choice(_UNARY)(f)
    return f
