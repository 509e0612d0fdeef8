"""gcrl-ltl: instruct goal-conditioned RL agents with LTL formulas, zero-shot.

The training and acting core is pure JAX; importing this package does not
import JAX: :class:`LTLAgent` (from :mod:`gcrl_ltl.acting.agent`) is loaded on first
use, and the planner (:mod:`planner`) is NumPy/SciPy only.
"""

from __future__ import annotations

from typing import Any

import envs_mjx  # noqa: F401  (cheap: keeps MJX's import noise off stdout)

__version__ = "0.1.0"

__all__ = ["LTLAgent", "__version__"]


def __getattr__(name: str) -> Any:
    if name == "LTLAgent":
        from gcrl_ltl.acting.agent import LTLAgent

        return LTLAgent
    raise AttributeError(f"module 'gcrl_ltl' has no attribute {name!r}")
