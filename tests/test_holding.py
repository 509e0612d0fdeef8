"""Holding inside a stay region with primitive skills (gcrl_ltl.acting.holding.hold_action)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from gcrl_ltl.acting import holding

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


def _plans(pos, stay, hold, length, loop_start):
    """PlanArrays-like rows (only the fields :func:`holding.approaching` reads)."""
    from types import SimpleNamespace
    return SimpleNamespace(pos=jnp.asarray(pos, jnp.int32), stay=jnp.asarray(stay, jnp.int32),
                           hold=jnp.asarray(hold, bool), length=jnp.asarray(length, jnp.int32),
                           loop_start=jnp.asarray(loop_start, jnp.int32))


def test_approaching_only_before_holding_the_target_region() -> None:
    # row 0: reach a (bit 0), then hold a (FG a); row 1: reach a, then hold b;
    # row 2: reach a, then reach b, looping (GF a & GF b): no hold at all
    plans = _plans(pos=[[1, 1], [1, 2], [1, 2]], stay=[[0, 1], [0, 2], [0, 0]],
                   hold=[[False, True], [False, True], [False, False]],
                   length=[2, 2, 2], loop_start=[1, 1, 0])
    at_reach = np.asarray(holding.approaching(plans, jnp.zeros(3, jnp.int32)))
    np.testing.assert_array_equal(at_reach, [True, False, False])
    # on the hold step itself (it loops onto itself): back into the region after leaving it
    at_hold = np.asarray(holding.approaching(plans, jnp.ones(3, jnp.int32)))
    np.testing.assert_array_equal(at_hold, [True, True, False])


def test_approach_brakes_when_close_and_fast_only() -> None:
    fast = [1.5 * holding.APPROACH_SPEED, 0.0]
    slow = [0.5 * holding.APPROACH_SPEED, 0.0]
    close, far = holding.APPROACH_VALUE + 0.01, holding.APPROACH_VALUE - 0.01
    got = [bool(holding.approach_brakes(jnp.float32(v), jnp.asarray(x, jnp.float32)))
           for v, x in ((close, fast), (close, slow), (far, fast), (far, slow))]
    assert got == [True, False, False, False]


def test_region_value_is_the_least_over_the_positive_literals() -> None:
    v = jnp.array([0.5, 0.9, 0.7, 0.95])
    assert float(holding.region_value(v, jnp.int32(0b1010))) == np.float32(0.9)
    assert float(holding.region_value(v, jnp.int32(0b0101))) == np.float32(0.5)
    assert float(holding.region_value(v, jnp.int32(0))) == 0.0


def test_brake_points_against_the_velocity() -> None:
    np.testing.assert_array_equal(holding.brake_action(ACTS, AXES, jnp.array([0.0, 1.0])),
                                  ACTS[1])
    np.testing.assert_array_equal(holding.brake_action(ACTS, AXES, jnp.array([-1.0, 0.2])),
                                  ACTS[2])
