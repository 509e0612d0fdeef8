"""planner._collect: full collections deferred inside the block, thresholds restored."""

import gc

import pytest

from planner._collect import few_full_collections


def test_thresholds_raised_inside_and_restored_after():
    before = gc.get_threshold()
    with few_full_collections(every=5000):
        inside = gc.get_threshold()
    assert inside == (before[0], before[1], max(before[2], 5000))
    assert gc.get_threshold() == before


def test_restored_after_an_error_and_as_a_decorator():
    before = gc.get_threshold()

    @few_full_collections(every=777)
    def fails():
        assert gc.get_threshold()[2] == max(before[2], 777)
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        fails()
    assert gc.get_threshold() == before
    with pytest.raises(RuntimeError):
        fails()  # a decorator's block is entered afresh on every call
    assert gc.get_threshold() == before
