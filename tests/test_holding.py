"""Holding inside a stay region with primitive skills (gcrl_ltl.holding.hold_action)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from gcrl_ltl import holding

# four world-frame primitives: +y, -y, +x, -x (their env actions are tagged by value)
AXES = jnp.array([[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]])
ACTS = jnp.array([[1.0, 0.1], [1.0, 0.2], [1.0, 0.3], [1.0, 0.4]])
FAST = 2 * holding.BRAKE_SPEED
SLOW = 0.5 * holding.BRAKE_SPEED


def _act(towards: int, velocity) -> np.ndarray:
    return np.asarray(holding.hold_action(ACTS, AXES, jnp.int32(towards),
                                          jnp.asarray(velocity, jnp.float32)))


def test_fast_brakes_against_the_velocity_whatever_the_region() -> None:
    for towards in range(4):
        np.testing.assert_array_equal(_act(towards, [FAST, 0.0]), ACTS[3])  # moving +x
        np.testing.assert_array_equal(_act(towards, [0.0, -FAST]), ACTS[0])  # moving -y


def test_slow_coasts_inwards_and_steps_back_otherwise() -> None:
    # moving slowly towards the region (+y): coast (zero action)
    np.testing.assert_array_equal(_act(0, [0.2 * SLOW, SLOW]), np.zeros(2))
    # drifting away from it, or standing still: one step of the primitive towards it
    np.testing.assert_array_equal(_act(0, [0.0, -SLOW]), ACTS[0])
    np.testing.assert_array_equal(_act(2, [0.0, 0.0]), ACTS[2])
    np.testing.assert_array_equal(_act(2, [0.0, SLOW]), ACTS[2])  # sideways is not inwards
