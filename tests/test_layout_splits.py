"""Train / validation / test layouts are disjoint, and the agent evaluates on test."""

from __future__ import annotations

import numpy as np
import pytest

from envs_mjx import layout_splits
from envs_mjx import letters as L
from envs_mjx import zones as Z


def test_permuted_masks_moves_every_bit_like_the_permutation():
    rng = np.random.default_rng(0)
    sym = L._grid_symmetries(7, True)[rng.choice(392, 40, replace=False)]
    masks = rng.integers(0, 1 << 49, 200, dtype=np.uint64)
    bits = np.uint64(1) << np.arange(49, dtype=np.uint64)
    occupied = (masks[:, None] & bits) != 0
    ref = np.array([np.bitwise_or.reduce(np.where(occupied, bits[p], np.uint64(0)), axis=1)
                    for p in sym])
    assert (layout_splits.permuted_masks(masks, sym) == ref).all()


def test_drop_seen_patterns_drops_every_symmetric_image_and_keeps_the_rest():
    sym = L._grid_symmetries(7, True)
    rng = np.random.default_rng(1)
    seen = rng.integers(0, 1 << 49, 50, dtype=np.uint64)
    images = layout_splits.permuted_masks(seen, sym)[rng.integers(0, len(sym), 50),
                                                      np.arange(50)]
    fresh = rng.integers(0, 1 << 49, 50, dtype=np.uint64)
    kept = layout_splits.drop_seen_patterns(np.concatenate([images, fresh]), seen, sym)
    assert set(kept.tolist()) == set(fresh.tolist())


def test_letterworld_splits_share_no_pattern_under_any_grid_symmetry():
    pools = {s: L._clean_pattern_masks(7, 24, 1024, 3, s, True) for s in layout_splits.SPLITS}
    sym = L._grid_symmetries(7, True)
    for later, earlier in (("validation", "train"), ("test", "train"), ("test", "validation")):
        images = layout_splits.permuted_masks(pools[later], sym)
        assert not np.isin(images, pools[earlier]).any(), (later, earlier)
    # the training stream is the one the shipped agents were trained on
    legacy = np.random.default_rng(3)
    assert layout_splits.split_rng(3, "train").random() == legacy.random()


def test_zoneenv_splits_draw_different_layouts():
    c = Z.default_config()
    pools = [Z.layout_pool(256, 0, c.zone_extent, c.robot_extent, c.zone_spacing,
                           c.robot_clearance, s) for s in layout_splits.SPLITS]
    for i in range(3):
        for j in range(i):
            d = np.abs(pools[i][:, None] - pools[j][None]).max(axis=(2, 3))
            assert d.min() > 0.2


def test_unknown_split_is_one_clear_error():
    with pytest.raises(ValueError, match="layout_split must be one of train, validation, test"):
        L.LetterWorldConfig(layout_split="tset")


def test_the_agent_evaluates_on_test_layouts_unless_told_otherwise():
    from gcrl_ltl.acting import agent_envs

    _, setup = agent_envs.load("letters")
    assert setup.env.config.layout_split == "test"
    _, setup = agent_envs.load("letters", layout_split="validation")
    assert setup.env.config.layout_split == "validation"
