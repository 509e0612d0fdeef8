"""Disjoint train / validation / test generators of layouts.

An environment that draws its layouts from a pool (LetterWorld's occupancy
patterns, ZoneEnv's zone placements) takes a config field ``layout_split``: one
of :data:`SPLITS`. Each split has its own NumPy random stream derived from the
pool seed, so training (``"train"``, the default, which keeps the stream that
the shipped agents were trained on) never sees the layouts that evaluation draws
(``"test"``, the agent's default; ``"validation"`` for choosing inference
settings such as σ). Continuous layouts from different streams coincide with
probability 0; discrete ones are filtered explicitly (see
:func:`drop_seen_patterns`).
"""

from __future__ import annotations

import numpy as np

SPLITS = ("train", "validation", "test")
"""Layout splits, in the order in which later ones are kept disjoint from earlier ones."""


def check_split(split: str) -> str:
    """``split`` if it is one of :data:`SPLITS`, else ``ValueError`` naming them."""
    if split not in SPLITS:
        raise ValueError(f"layout_split must be one of {', '.join(SPLITS)}, got {split!r}")
    return split


def split_rng(pool_seed: int, split: str) -> np.random.Generator:
    """The NumPy generator of ``split``'s pool.

    ``"train"`` is ``default_rng(pool_seed)`` (the stream training has always used);
    the others spawn from ``SeedSequence([pool_seed, index])``.
    """
    index = SPLITS.index(check_split(split))
    if index == 0:
        return np.random.default_rng(pool_seed)
    return np.random.default_rng(np.random.SeedSequence([pool_seed, index]))


def earlier_splits(split: str) -> tuple[str, ...]:
    """The splits that ``split``'s layouts must not repeat."""
    return SPLITS[:SPLITS.index(check_split(split))]


def drop_seen_patterns(masks: np.ndarray, seen: np.ndarray,
                       symmetries: np.ndarray) -> np.ndarray:
    """Drop the bit-mask patterns that some symmetry maps onto a ``seen`` pattern.

    Args:
        masks: uint64 ``[N]`` candidate patterns (bit ``c`` set: cell ``c`` occupied).
        seen: uint64 ``[M]`` patterns of earlier splits.
        symmetries: int ``[S, C]`` cell permutations under which layouts are varied.

    Returns:
        uint64 ``[N']``: the candidates none of whose images is in ``seen``.
    """
    images = permuted_masks(masks, symmetries)                              # [S, N]
    return masks[~np.isin(images, np.asarray(seen, np.uint64)).any(axis=0)]


def permuted_masks(masks: np.ndarray, symmetries: np.ndarray, chunk: int = 7) -> np.ndarray:
    """The images of bit-mask patterns under cell permutations.

    Bits are moved ``chunk`` at a time through a lookup table per permutation and
    chunk (``[S, ceil(C / chunk), 2**chunk]``), so the cost is a few gathers per
    permutation instead of one per cell.

    Args:
        masks: uint64 ``[N]``.
        symmetries: int ``[S, C]``: permutation ``s`` moves cell ``c`` to ``sym[s, c]``.

    Returns:
        uint64 ``[S, N]``.
    """
    cells = symmetries.shape[1]
    starts = range(0, cells, chunk)
    values = np.arange(1 << chunk, dtype=np.uint64)
    out = np.zeros((len(symmetries), len(masks)), np.uint64)
    one = np.uint64(1)
    for start in starts:
        width = min(chunk, cells - start)
        table = np.zeros((len(symmetries), 1 << chunk), np.uint64)          # [S, 2^chunk]
        for b in range(width):
            dest = one << symmetries[:, start + b].astype(np.uint64)        # [S]
            table |= np.where((values >> np.uint64(b)) & one, dest[:, None], np.uint64(0))
        part = (masks >> np.uint64(start)) & np.uint64((1 << width) - 1)    # [N]
        out |= table[:, part.astype(np.int64)]
    return out
