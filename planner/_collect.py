"""Fewer full garbage collections while many automata and plans are built.

Planning a batch of tasks creates hundreds of thousands of small, long-lived
objects (formula nodes, automata, plans held by the caches). Each time enough of
them have survived, CPython runs a full collection, which walks every tracked
object of the process (JAX's included, over a million): on a LetterWorld depth-15
batch that was about 40 % of the planner's time. Young generations are still
collected as usual, so garbage cycles made meanwhile are freed once the full
collections resume (on leaving the block).
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator

#: Young (generation-1) collections between two full ones inside the block
#: (CPython's default is 10).
FULL_EVERY = 1000


@contextlib.contextmanager
def few_full_collections(every: int = FULL_EVERY) -> Iterator[None]:
    """Within the block (or the decorated function), a full collection runs at most
    once every ``every`` generation-1 collections; the thresholds before are restored
    on leaving. Usable as a decorator."""
    before = gc.get_threshold()
    gc.set_threshold(before[0], before[1], max(before[2], every))
    try:
        yield
    finally:
        gc.set_threshold(*before)
