"""The reach-avoid rule of Fig. 5 and the plan pointer, on hand-made values."""

import jax.numpy as jnp
import numpy as np
import pytest

from gcrl_ltl.acting import plan_arrays
from gcrl_ltl.acting.reach_avoid import reach_avoid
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


# Relative blocking: a (target) and b (danger), 4 actions; Q ≈ γ^steps with γ = 0.94.
LEAD = 0.94 ** -0.5  # the target must be half a step nearer than the danger
Q_NEXT_TO = jnp.array([
    [1.02, 0.85, 0.80, 0.90],  # a: action 0 steps onto a, a cell next to b
    [0.97, 0.80, 0.99, 0.85],  # b: action 2 steps onto b, action 0 next to it
])


def test_relative_blocking_lets_a_move_onto_a_target_beside_a_danger():
    v = jnp.asarray([0.99, 0.99])
    args = (jnp.int32(A), jnp.int32(0), jnp.int32(B), jnp.int32(0), 0.95)
    fig5 = reach_avoid(Q_NEXT_TO, v, *args)
    relative = reach_avoid(Q_NEXT_TO, v, *args, relative=LEAD)
    assert bool(fig5.avoiding) and int(fig5.goal_action) == 3  # 0 is walled off by b
    assert bool(relative.avoiding) and int(relative.goal_action) == 0


def test_relative_blocking_still_blocks_a_move_onto_the_danger():
    # action 0 now steps onto b, next to a: its target value is a step below b's
    q = Q_NEXT_TO.at[0, 0].set(0.96).at[1, 0].set(1.0)
    d = reach_avoid(q, jnp.asarray([0.99, 0.99]), jnp.int32(A), jnp.int32(0), jnp.int32(B),
                    jnp.int32(0), 0.95, relative=LEAD)
    assert bool(d.avoiding) and int(d.goal_action) not in (0, 2)


def test_when_every_move_is_blocked_only_the_least_dangerous_remains():
    q = jnp.array([
        [0.99, 0.90, 0.98, 0.80],  # a: the target
        [0.96, 0.98, 0.90, 0.99],  # b: danger, worst for action 3 (d)
        [0.99, 0.85, 0.97, 0.86],  # c: danger
    ])
    d = reach_avoid(q, jnp.asarray([0.9, 0.99, 0.99]), jnp.int32(A), jnp.int32(0),
                    jnp.int32(B | C), jnp.int32(0), 0.95)
    # the most dangerous of each move: 0.99, 0.98, 0.97, 0.99 -> only action 2 is left
    # (blocking d alone would take action 0, straight onto c)
    assert bool(d.avoiding) and int(d.goal_action) == 2


def test_tried_actions_come_last_but_never_before_blocked_ones():
    def tried(*counts):
        return jnp.asarray(counts, jnp.int32)

    free = [0.1, 0.5, 0.2]
    assert int(decide(free, pos=B, avoid=C).goal_action) == 1
    again = reach_avoid(Q, jnp.asarray(free), jnp.int32(B), jnp.int32(0), jnp.int32(C),
                        jnp.int32(0), 0.9, tried=tried(0, 1, 0, 0))
    assert int(again.goal_action) == 2  # the second best for b
    danger = jnp.asarray([0.1, 0.5, 0.95])
    args = (Q, danger, jnp.int32(B), jnp.int32(0), jnp.int32(C), jnp.int32(0), 0.9)
    # 1 is blocked (towards c), 2 was tried: the best of the others for b is action 0
    assert int(reach_avoid(*args, tried=tried(0, 0, 1, 0)).goal_action) == 0
    # the blocked action 1 (towards c) stays blocked although it is the only untried one
    assert int(reach_avoid(*args, tried=tried(1, 0, 1, 1)).goal_action) == 2


def test_tried_here_counts_the_actions_taken_at_the_current_position():
    from gcrl_ltl.acting.execution import tried_here

    seen_xy = jnp.asarray([[[1, 2], [1, 3], [1, 2], [1, 2], [0, 0]]], jnp.float32)
    seen_action = jnp.asarray([[3, 2, 3, 0, -1]], jnp.int32)
    counts = tried_here(seen_xy, seen_action, jnp.asarray([[1.0, 2.0]]), 4)
    assert counts.tolist() == [[1, 0, 0, 2]]
    # an empty slot at the current position counts nothing
    assert tried_here(seen_xy, seen_action, jnp.asarray([[0.0, 0.0]]), 4).tolist() == [[0] * 4]


# A held-out layout (test split, seed 0, episode 286) where both cells of i lie next to
# an l that must be avoided until i: Fig. 5 walls i off (Q(s, l, a) ≥ σ for both moves
# onto i) and the agent loops beside it until the timeout.
WALLED = (".ag.i..", "..e.cj.", "jdh....", "..f..k.", "g.ka..h", "..el.f.", "bbd.lic")
WALLED_TASK = "(!f U c) & (!l U (i & (!b U h)))"


@pytest.fixture(scope="module")
def letters_agent():
    """The shipped agent with Fig. 5's rule on Q (its label model set aside)."""
    from gcrl_ltl.acting.agent import LTLAgent

    return LTLAgent.load("letters").without_label_model()


@pytest.mark.parametrize("lead", [None, 0.5])
def test_a_target_beside_a_danger_is_reached_with_relative_blocking(letters_agent, lead,
                                                                     monkeypatch):
    import jax

    from gcrl_ltl.acting import execution

    monkeypatch.setattr(execution, "TARGET_LEAD", lead)
    letters_agent._segments.clear()
    env = letters_agent.env
    layout = jnp.asarray(env.parse_layout(WALLED))
    state = jax.vmap(env.make_state)(layout[None], jnp.asarray([[5, 0]], jnp.int32))
    r = letters_agent.run_tasks([WALLED_TASK], seed=0, timeout=75, sigma=0.95,
                                initial_state=state)
    letters_agent._segments.clear()
    assert int(r.verdicts[0]) != -1  # never on a danger
    assert bool(r.success[0]) == (lead is not None)


def test_a_target_beside_a_danger_is_reached_with_the_label_model():
    import jax

    from gcrl_ltl.acting.agent import LTLAgent

    agent = LTLAgent.load("letters")
    env = agent.env
    layout = jnp.asarray(env.parse_layout(WALLED))
    state = jax.vmap(env.make_state)(layout[None], jnp.asarray([[5, 0]], jnp.int32))
    r = agent.run_tasks([WALLED_TASK], seed=0, timeout=75, sigma=0.95, initial_state=state)
    assert bool(r.success[0])
