"""The reach-avoid rule of Fig. 5 and the plan pointer, on hand-made values."""

import jax.numpy as jnp
import numpy as np

from gcrl_ltl import plan_arrays
from gcrl_ltl.reach_avoid import reach_avoid
from planner.planning.search import Plan, PlanStep

# 3 propositions (a, b, c), 4 actions.
Q = jnp.array([
    [0.9, 0.1, 0.2, 0.3],   # a: action 0 goes to a
    [0.2, 0.8, 0.7, 0.1],   # b: action 1 best, action 2 second
    [0.1, 0.95, 0.2, 0.3],  # c: action 1 runs into c, action 0 flees it
])
A, B, C = 1, 2, 4


def decide(v, pos=0, neg=0, avoid=0, stay=0, sigma=0.9):
    return reach_avoid(Q, jnp.asarray(v), jnp.int32(pos), jnp.int32(neg), jnp.int32(avoid),
                       jnp.int32(stay), sigma)


def test_reach_without_danger_takes_argmax_q():
    d = decide([0.1, 0.5, 0.2], pos=B, avoid=C)
    assert int(d.goal_action) == 1 and not bool(d.avoiding)


def test_danger_blocks_the_dangerous_action():
    d = decide([0.1, 0.5, 0.95], pos=B, avoid=C)
    assert bool(d.avoiding)
    assert int(d.goal_action) == 2  # best action for b other than action 1 (towards c)
    assert int(d.safe_action) == 0  # argmin Q(s, c, .)


def test_danger_below_threshold_is_ignored():
    d = decide([0.1, 0.5, 0.89], pos=B, avoid=C, sigma=0.9)
    assert not bool(d.avoiding) and int(d.goal_action) == 1


def test_conjunction_target_maximises_the_minimum():
    d = decide([0.5, 0.5, 0.1], pos=A | B)
    # min over a and b per action: [0.2, 0.1, 0.2, 0.1] -> first maximum, action 0
    assert int(d.goal_action) == 0


def test_target_negative_literal_counts_only_near_the_target():
    far = decide([0.1, 0.5, 0.95], pos=B, neg=C)
    near = decide([0.1, 0.95, 0.95], pos=B, neg=C)
    assert not bool(far.avoiding)
    assert bool(near.avoiding) and int(near.goal_action) == 2


def test_pure_negative_target_leaves_the_region():
    d = decide([0.1, 0.1, 0.1], neg=A)
    assert int(d.goal_action) != 0  # action 0 leads into a


def _plan():
    steps = (PlanStep(A, 0, C, 0, "reach", 1), PlanStep(B, 0, 0, 0, "reach", 2))
    return Plan(("a", "b", "c"), prefix=steps[:1], cycle=steps[1:] + (
        PlanStep(A, 0, 0, 0, "reach", 1),), cost=1.0)


def test_pointer_advances_one_step_per_letter_and_loops():
    arrays = plan_arrays.stack([_plan()])
    ptr = jnp.zeros(1, jnp.int32)
    seen = []
    for letter in [0, A, A | B, B, A, B]:
        ptr = plan_arrays.advance(arrays, ptr, jnp.array([letter], jnp.int32))
        seen.append(int(ptr[0]))
    # a done -> 1; b holds -> 2; a missing -> 2; a -> loop back to 1; b -> 2
    assert seen == [0, 1, 2, 2, 1, 2]


def test_empty_cycle_becomes_a_self_looping_hold_step():
    plan = Plan(("a", "b"), prefix=(PlanStep(A, 0, 0, 0, "reach", 1),), cycle=(), cost=1.0,
                hold_stay=A)
    arrays = plan_arrays.stack([plan])
    assert int(arrays.length[0]) == 2 and int(arrays.loop_start[0]) == 1
    ptr = jnp.zeros(1, jnp.int32)
    for letter in [A, A, 0, A]:
        ptr = plan_arrays.advance(arrays, ptr, jnp.array([letter], jnp.int32))
        assert int(ptr[0]) == 1
    assert np.asarray(arrays.stay)[0, 1] == A
