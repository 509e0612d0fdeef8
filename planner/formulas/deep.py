"""Deeply nested formulas on a stack that fits them.

The rewriting, implication and translation code recurses over the formula
tree (one or a few Python frames per level), which is the clearest way to
write it. Python's default recursion limit (1000 frames) and a thread's
default C stack (8 MiB) would stop that at a few hundred levels, as in
``F F F … a`` 500 deep or 560 conjuncts written without parentheses. So the
public entry points are decorated with :func:`deep`: a call on a formula no
deeper than :data:`SHALLOW` runs as is; a deeper one runs in a worker thread
whose stack and recursion limit are sized from the formula's depth. The
parser refuses formulas deeper than :data:`planner.formulas.parser.MAX_DEPTH`,
which bounds both.

The depth of a formula node is kept in the node (``f._depth``, computed by its
constructor from its children's), so deciding costs nothing.
"""

from __future__ import annotations

import functools
import sys
import threading
from collections.abc import Callable
from typing import Any, TypeVar

#: Formulas up to this depth are handled on the caller's stack.
SHALLOW = 120
#: Recursion-limit frames and C-stack bytes reserved per level of formula depth.
#: Measured on CPython 3.11 at depth 1999: 6 frames and under 1 KiB of C stack per
#: level suffice for parse -> translate -> plan -> monitor (tests/test_deep_formulas.py
#: runs that depth).
FRAMES_PER_LEVEL = 20
STACK_PER_LEVEL = 8 * 1024
_BASE_STACK = 16 * 1024 * 1024

F = TypeVar("F", bound=Callable[..., Any])

_inside = threading.local()
_limit_lock = threading.Lock()
_raised: list[int] = []  # recursion limits wanted by the deep calls running now
_outside = [sys.getrecursionlimit()]  # the limit to restore once none runs


def depth_of(value: Any) -> int:
    """The nesting depth of a formula (0 for anything else)."""
    return getattr(value, "_depth", 0)


def _want_limit(frames: int, release: bool = False) -> None:
    """Register (or ``release``) a raised recursion limit; the process-wide limit is
    the largest one wanted by a running deep call, or, once none runs, the limit set
    before the first of them started."""
    with _limit_lock:
        if release:
            _raised.remove(frames)
        else:
            if not _raised:
                _outside[0] = sys.getrecursionlimit()
            _raised.append(frames)
        sys.setrecursionlimit(max([*_raised, _outside[0]]))


def call_deep(depth: int, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)``, in a worker thread with room for ``depth`` levels
    when ``depth`` exceeds :data:`SHALLOW` (and this thread is not one already).

    Exceptions propagate to the caller unchanged.
    """
    if depth <= SHALLOW or getattr(_inside, "active", False):
        return fn(*args, **kwargs)
    outcome: dict[str, Any] = {}

    def work() -> None:
        _inside.active = True
        try:
            outcome["value"] = fn(*args, **kwargs)
        except BaseException as e:  # handed to the caller below
            outcome["error"] = e

    frames = 1000 + FRAMES_PER_LEVEL * depth
    _want_limit(frames)
    try:
        with _limit_lock:
            previous = threading.stack_size(_BASE_STACK + STACK_PER_LEVEL * depth)
            try:
                worker = threading.Thread(target=work, name="planner-deep-formula",
                                          daemon=True)
                worker.start()
            finally:
                threading.stack_size(previous)
        worker.join()
    finally:
        _want_limit(frames, release=True)
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]


def deep(fn: F) -> F:
    """Decorator: run ``fn`` through :func:`call_deep`, sized by the depth of its
    first argument (a formula)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        return call_deep(depth_of(args[0]) if args else 0, fn, *args, **kwargs)

    return wrapper  # type: ignore[return-value]
