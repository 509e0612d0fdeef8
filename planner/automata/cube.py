"""Cubes: conjunctions of literals as pairs of bit masks ``(pos, neg)``.

Bit ``i`` stands for proposition ``i``. A cube denotes the set of letters
``m`` (int masks) with ``m & pos == pos`` and ``m & neg == 0``; ``pos`` and
``neg`` are disjoint. ``TRUE_CUBE = (0, 0)`` denotes every letter. A set of
cubes denotes the union of their letter sets (a guard in disjunctive form).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

Cube = tuple[int, int]

TRUE_CUBE: Cube = (0, 0)


def conj(a: Cube, b: Cube) -> Cube | None:
    """The intersection of two cubes, or None if it is empty."""
    pos, neg = a[0] | b[0], a[1] | b[1]
    return None if pos & neg else (pos, neg)


def implies(a: Cube, b: Cube) -> bool:
    """True iff every letter of cube ``a`` is in cube ``b``."""
    return (b[0] & ~a[0]) == 0 and (b[1] & ~a[1]) == 0


def simplify_cubes(cubes: Iterable[Cube]) -> list[Cube]:
    """An equivalent, smaller list of cubes: subsumed cubes are dropped and two
    cubes that differ only in the sign of one literal are merged
    (``a&b | a&!b`` becomes ``a``), repeatedly. The result is sorted."""
    current = set(cubes)
    if len(current) < 2:
        return list(current)
    while True:
        merged = set()
        for pos, neg in current:
            lits = pos | neg
            while lits:
                bit = lits & -lits
                lits ^= bit
                other = (pos ^ bit, neg | bit) if pos & bit else (pos | bit, neg ^ bit)
                if other in current:
                    merged.add((pos & ~bit, neg & ~bit))
        merged -= current
        current = set(_drop_subsumed(current | merged))
        if not merged:
            return sorted(current)


def _drop_subsumed(cubes: set[Cube]) -> list[Cube]:
    """The cubes not included in another one (fewer literals first: only those
    can include a cube)."""
    kept: list[Cube] = []
    for pos, neg in sorted(cubes, key=lambda c: (c[0] | c[1]).bit_count()):
        for p, n in kept:
            if not p & ~pos and not n & ~neg:
                break
        else:
            kept.append((pos, neg))
    return kept


def cube_to_string(cube: Cube, props: Sequence[str]) -> str:
    """Print a cube as ``a & !b``; the true cube prints as ``true``."""
    literals = []
    for i, name in enumerate(props):
        if cube[0] >> i & 1:
            literals.append(name)
        elif cube[1] >> i & 1:
            literals.append("!" + name)
    return " & ".join(literals) if literals else "true"
