"""Tracked execution (issue 9): the automaton's subset construction, planning from the real
state, costly letters avoided, holding, and the initial-state rule (issue 12)."""

import jax.numpy as jnp
import numpy as np
import pytest

from gcrl_ltl.acting import execution, plan_arrays
from gcrl_ltl.acting.reach_avoid import reach_avoid
from planner.errors import NoExecutablePlanError
from planner.planning.search import Planner, cost_to_go
from planner.planning.tracking import tracker

PROPS = ("a", "b", "c", "d", "e", "f", "g", "h")
IMPLICATION = "((a | b | c) -> F(d & F(e & F f))) U (g & F h)"
A, B, C = 1, 2, 4


def _letter(*names):
    return sum(1 << PROPS.index(n) for n in names)


def test_tracker_follows_the_automaton_and_dies_on_a_fatal_letter():
    p = Planner("F a & G !b", PROPS, exclusive=True, every_state=True)
    t = tracker(p.graph.automaton, exclusive=True)
    assert t.next.shape[1] == len(PROPS) + 1 and not t.states[t.dead].any()
    assert t.run(np.array([0, _letter("c")])) == 0  # nothing happened
    after_a = t.run(np.array([0, _letter("a")]))
    assert after_a not in (0, t.dead)
    assert t.run(np.array([_letter("a"), _letter("b")])) == t.dead
    assert t.step(t.dead, 0) == t.dead


def test_letter_columns_agree_with_the_tracker():
    t = tracker(Planner("F a", PROPS, exclusive=True).graph.automaton, exclusive=True)
    letters = np.array([0, 1, 2, 4, 128, 6])
    cols = np.asarray(execution.letter_column(jnp.asarray(letters, jnp.int32), True))
    assert cols.tolist() == [t.column(int(x)) for x in letters] == [0, 1, 2, 3, 8, 2]


def test_stepping_on_an_obligation_letter_costs_and_is_avoided():
    p = Planner(IMPLICATION, PROPS, exclusive=True, every_state=True)
    plan = p.plan(avoid_margin=0.5)  # uniform values: every move costs 1
    first = plan.prefix[0]
    assert first.target_pos == _letter("g")
    costs = dict(first.leave_costs)
    assert costs[0] == costs[1] == costs[2] == pytest.approx(3.0)  # d, e, f on top
    assert first.avoid & (A | B | C) == A | B | C
    assert "a (+3.00)" in plan.describe()
    cheap = p.plan(avoid_margin=5.0)  # a detour dearer than three more legs
    assert cheap.prefix[0].avoid & (A | B | C) == 0 and "allowed: a" in cheap.describe()
    assert Planner(IMPLICATION, PROPS, exclusive=True).plan().prefix[0].avoid == 0


def test_cost_to_go_is_the_best_lasso_cost_from_each_node():
    p = Planner(IMPLICATION, PROPS, exclusive=True, every_state=True)
    edge_w, hold_w = p.weights()
    togo = cost_to_go(p.graph, edge_w, hold_w, p.omega)
    for node in range(0, p.graph.n_nodes, 3):
        if np.isfinite(togo[node]):
            assert p.plan(start=node).cost == pytest.approx(togo[node])


def test_planning_from_the_real_state_after_an_unforeseen_letter():
    p = Planner(IMPLICATION, PROPS, exclusive=True, every_state=True)
    t = tracker(p.graph.automaton, exclusive=True)
    row = t.run(np.array([0, _letter("a")]))
    starts = p.start_nodes(np.flatnonzero(t.states[row]).tolist(), _letter("a"))
    plan = p.plan(start=starts)
    targets = [PROPS[s.target_pos.bit_length() - 1] for s in plan.prefix if s.target_pos]
    assert set("defgh") <= set(targets)  # the new obligation and the until's goal
    first = {t: targets.index(t) for t in "defgh"}
    assert first["d"] < first["e"] < first["f"] and first["g"] < first["h"]
    assert plan.start in starts and plan.start != 0  # not the initial node


def test_replanning_once_the_task_is_done_stays_done():
    # F(a & X(!b U c)) & G !d after a, then c: the automaton is in its accepting state
    # and also (nondeterministically) still in its initial one. Standing outside every
    # region, keeping !d forever costs nothing; the current state's hold used to be
    # weighed by −log(1 − 𝒱(d)) as if the agent could be in d, so a replan restarted
    # the task (reach a, then c) and drove the agent past d.
    p = Planner("F(a & X(!b U c)) & G !d", PROPS, exclusive=True, every_state=True)
    t = tracker(p.graph.automaton, exclusive=True)
    row = t.run(np.array([0, _letter("a"), 0, _letter("c"), 0]))
    starts = p.start_nodes(np.flatnonzero(t.states[row]).tolist(), 0)

    def values(g_from, g_to):  # d is near: being outside d is unlikely by 𝒱 alone
        return np.where(np.asarray(g_to) == PROPS.index("d"), 0.9, 0.5)

    done = p.plan(values, start=starts, letter=0)
    assert done.prefix == () and done.cost == 0.0
    before = p.plan(values, start=starts)  # the letter unknown
    assert before.prefix and before.cost > 0
    inside_d = p.plan(values, start=starts, letter=_letter("d"))  # no free hold inside d
    assert inside_d.cost > 0


class _StubAgent:
    """What :func:`execution.plan_from` asks of an agent: propositions, settings, values."""

    props = PROPS

    class setup:  # noqa: N801  (a namespace standing in for AgentSettings)
        exclusive, omega, can_stay = True, 5.0, True

    def __init__(self, values):
        self.values = values

    def plan_values(self, obs):
        return [self.values] * len(obs)


def test_a_replan_on_schedule_keeps_the_plans_branch_of_the_automaton():
    # F(a & X(!b U c)) after an a: the automaton is after the a *and* still waiting for
    # one. Values that make a near and c far from here (yet near from a) make going back
    # to an a and starting over look cheaper than finishing: a replan that is not a
    # deviation must finish from the state its plan is in.
    f = "F(a & X(!b U c))"
    p, t, node_states = execution.tracked_planner(f, PROPS, True, 5.0)
    row = t.run(np.array([0, _letter("a"), 0]))
    reached = np.flatnonzero(t.states[row])
    assert len(reached) == 2

    def values(g_from, g_to):
        g_from, g_to = np.asarray(g_from), np.asarray(g_to)
        return np.where(g_to == PROPS.index("c"), np.where(g_from < 0, 0.3, 0.95), 0.95)

    agent = _StubAgent(values)
    args = (agent, [f], np.zeros((1, 3), np.float32), np.array([row]), np.array([0]),
            np.ones(1, bool))
    kw = dict(margin=0.2, random_path=False, rng=np.random.default_rng(0))
    anywhere = execution.plan_from(*args, **kw)[0]
    assert [s.target_pos for s in anywhere.prefix] == [A, C]  # starts over
    after_a = int(node_states[p.plan().prefix[0].node])  # the state the plan expects
    kept = execution.plan_from(*args, keep_states=np.array([after_a]), **kw)[0]
    assert [s.target_pos for s in kept.prefix] == [C]
    # a state not reached (a deviation) does not restrict the start
    unreached = next(q for q in range(len(node_states)) if q not in reached.tolist())
    other = execution.plan_from(*args, keep_states=np.array([unreached]), **kw)[0]
    assert [s.target_pos for s in other.prefix] == [A, C]


def test_first_label_decides_which_formulas_are_executable():
    with pytest.raises(NoExecutablePlanError, match="one step"):
        Planner("a", PROPS, exclusive=True)  # the initial node alone
    Planner("a", PROPS, exclusive=True, every_state=True)  # starting on a would do
    with pytest.raises(NoExecutablePlanError, match="one step"):
        Planner("X a", PROPS, exclusive=True, every_state=True)


def test_initial_rows_refuse_a_start_that_violates_the_task():
    letters = np.zeros(3, np.int64)
    with pytest.raises(NoExecutablePlanError, match=r"'G a' is violated by the initial "
                                                    r"state of 3 of 3 episode\(s\)"):
        execution.initial_rows(["G a"] * 3, letters, PROPS, True, 5.0)
    rows = execution.initial_rows(["G a"], np.array([_letter("a")]), PROPS, True, 5.0)
    assert rows[0] >= 0


def test_expected_state_follows_the_plan_pointer():
    p = Planner("F(a & F b)", PROPS, exclusive=True, every_state=True)
    plan = p.plan()
    ns = np.asarray(p.graph.node_state)
    arrays = plan_arrays.stack([plan] * 3, 8, [ns] * 3)
    exp = np.asarray(plan_arrays.expected_state(arrays, jnp.asarray([0, 1, 2])))
    assert exp.tolist() == [ns[plan.start], ns[plan.prefix[0].node], ns[plan.prefix[1].node]]
    untracked = plan_arrays.stack([plan], 8)
    assert int(plan_arrays.expected_state(untracked, jnp.asarray([1]))[0]) == -1


Q = jnp.array([[0.9, 0.1, 0.2, 0.3], [0.2, 0.8, 0.7, 0.1], [0.1, 0.95, 0.2, 0.3]])


def test_holding_inside_the_stay_region():
    v = jnp.asarray([0.99, 0.1, 0.1])
    args = (Q, v, jnp.int32(A), jnp.int32(0), jnp.int32(0), jnp.int32(A), 0.9)
    free = reach_avoid(*args)
    held = reach_avoid(*args, hold=True)
    assert not bool(free.holding) and not bool(held.avoiding)
    assert bool(held.holding) and int(held.goal_action) == 0
    danger = reach_avoid(Q, jnp.asarray([0.99, 0.1, 0.97]), jnp.int32(A), jnp.int32(0),
                         jnp.int32(C), jnp.int32(A), 0.9, hold=True)
    # an env that can hold still holds (``holding``); one that cannot flees c first
    assert bool(danger.avoiding) and bool(danger.holding) and int(danger.goal_action) != 1


@pytest.fixture(scope="module")
def letters_agent():
    from gcrl_ltl.acting.agent import LTLAgent

    return LTLAgent.load("letters")


def test_one_rule_for_the_initial_state(letters_agent):
    # LetterWorld starts on an empty cell: `G a` and `a` are decided by the first label,
    # `X a` needs a letter in exactly one step; `!a` holds from the start.
    for formula in ("G a", "a"):
        with pytest.raises(NoExecutablePlanError, match="violated by the initial state of 2 "
                                                        r"of 2 episode\(s\) \(first label \{\}"):
            letters_agent.run(formula, episodes=2, timeout=5)
    with pytest.raises(NoExecutablePlanError, match="one step"):
        letters_agent.run("X a", episodes=2, timeout=5)
    r = letters_agent.run("!a", episodes=2, timeout=5)
    assert r.success.all() and (r.steps == 0).all()
    legacy = letters_agent.run("G a", episodes=2, timeout=5, execution="plan")
    assert not legacy.success.any()  # what it did before: accepted, then failed


def test_tracking_recovers_where_following_the_plan_fails(letters_agent):
    rng = np.random.default_rng(0)
    from gcrl_ltl.evaluation.tasks import pattern_sampler

    pattern = "(({p} | {q} | {r}) -> F({s} & F({t} & F {u}))) U ({v} & F {w})"
    tasks = [pattern_sampler(rng, letters_agent.props, pattern) for _ in range(64)]
    old = letters_agent.run_tasks(tasks, seed=1, timeout=75, execution="plan")
    new = letters_agent.run_tasks(tasks, seed=1, timeout=75)
    assert new.success_rate >= 0.95 and new.success_rate > old.success_rate + 0.05


def _conj_choice_episodes(agent, indices, episodes=300, seed=0):
    """Episodes ``indices`` of `scripts/bench_plans.py`'s LetterWorld ``conj`` family."""
    import jax

    from gcrl_ltl.evaluation import plan_bench

    family = next(f for f in plan_bench.FAMILIES["letters"] if f.name == "conj")
    state = jax.jit(jax.vmap(agent.env.reset))(
        jax.random.split(jax.random.PRNGKey(seed), episodes))
    rng = np.random.default_rng(seed)
    tasks = [family.sample(rng, lay, len(agent.props))
             for lay in plan_bench.layouts("letters", state)]
    picked = jax.tree.map(lambda x: x[np.asarray(indices)], state)
    return [tasks[i].formula(agent.props) for i in indices], picked, family.timeout


def test_replanning_on_schedule_keeps_the_memory_that_breaks_loops(letters_agent):
    # In these episodes replanning every step flips the next target between two cells;
    # when each replan cleared the moves tried, the agent stepped between them until
    # the timeout (success 0 of 3); planned once, all three succeed.
    formulas, state, timeout = _conj_choice_episodes(letters_agent, [6, 110, 284])
    once = letters_agent.run_tasks(formulas, timeout=timeout, initial_state=state)
    every = letters_agent.run_tasks(formulas, timeout=timeout, initial_state=state,
                                    replan_every=1)
    assert once.success.all()
    assert every.success.all(), every.steps


def test_replan_on_progress_replans_only_on_progress(letters_agent):
    # ``replan_every`` with ``replan_on_progress`` is how often progress is checked (as
    # in plan-following execution), not a schedule for replanning every episode.
    formulas, state, timeout = _conj_choice_episodes(letters_agent, list(range(24)))
    by_step = letters_agent.run_tasks(formulas, timeout=timeout, initial_state=state,
                                      replan_on_progress=True, replan_every=1)
    by_progress = letters_agent.run_tasks(formulas, timeout=timeout, initial_state=state,
                                          replan_on_progress=True)
    np.testing.assert_array_equal(by_step.traces, by_progress.traces)
    everything = letters_agent.run_tasks(formulas, timeout=timeout, initial_state=state,
                                         replan_every=1)
    assert not np.array_equal(everything.traces, by_progress.traces)


def test_stalled_in_place_compares_with_the_position_a_window_ago():
    xy = jnp.zeros((11, 3, 2)).at[:, 1, 0].set(jnp.arange(11.0)).at[5:, 2, 1].set(0.3)
    # episode 0 never moves, 1 moves 1 a step, 2 moved 0.3 at step 5
    assert execution.stalled_in_place(xy, jnp.int32(3), 4, 0.5).tolist() == [False] * 3
    assert execution.stalled_in_place(xy, jnp.int32(4), 4, 0.5).tolist() == [True, False,
                                                                              True]
    assert execution.stalled_in_place(xy, jnp.int32(6), 4, 0.25).tolist() == [True, False,
                                                                               False]


def test_the_stall_rule_draws_actions_only_where_the_agent_stalls(letters_agent):
    import dataclasses

    def with_rule(unstick):
        return letters_agent.derived(setup=dataclasses.replace(letters_agent.setup,
                                                               unstick=unstick))

    tasks = ["F(a & F(b & F c))"] * 16
    assert letters_agent.setup.unstick is None  # LetterWorld's agent has no stall rule
    plain = letters_agent.run_tasks(tasks, seed=3, timeout=40)
    never = with_rule((1000, 0.5)).run_tasks(tasks, seed=3, timeout=40)  # a window > T
    np.testing.assert_array_equal(never.traces, plain.traces)
    always = with_rule((1, 100.0)).run_tasks(tasks, seed=3, timeout=40)  # every step
    assert not np.array_equal(always.positions, plain.positions)
    assert always.success.mean() < plain.success.mean()  # drawn moves wander


def test_unstick_settings_are_checked_in_one_line():
    from gcrl_ltl.acting.agent_envs import check_unstick, parse_unstick

    assert parse_unstick("off") is False and check_unstick(False) is None
    assert parse_unstick("100,0.5") == (100, 0.5, execution.STALL_TEMPERATURE)
    assert parse_unstick("100,0.5,1") == (100, 0.5, 1.0) == check_unstick((100, 0.5, 1))
    for bad in ("100", "0,0.5", "10,-1", "1.5,2", "a,b", "1,2,0", "1,2,3,4", "1,2,x"):
        with pytest.raises(ValueError, match="WINDOW,DISTANCE"):
            parse_unstick(bad)
    for bad in ((0, 1.0), (True, 1.0), 3, (2, 0.0), (2, 1.0, -1.0), (2, 1.0, 1.0, 1.0)):
        with pytest.raises(ValueError, match="whole number of steps"):
            check_unstick(bad)


def test_brace_settings_are_checked_in_one_line(letters_agent):
    from gcrl_ltl.acting.agent_envs import agent_env, check_brace, parse_brace
    from gcrl_ltl.acting.holding import tipping

    assert parse_brace("off") is False and check_brace(False) is None
    assert parse_brace("0.9,0.75") == (0.9, 0.75)
    for bad in ("0.9", "2,0.75", "0.9,0", "a,b", "1,2,3"):
        with pytest.raises(ValueError, match="MIN_UP,MAX_HEIGHT"):
            parse_brace(bad)
    for bad in ((-1.5, 1.0), 3, (0.5, -1.0), ("x", 1.0)):
        with pytest.raises(ValueError, match="up-axis z in"):
            check_brace(bad)
    with pytest.raises(ValueError, match="no posture"):  # LetterWorld has no body to tip
        agent_env("letters", gamma=0.9, timeout=10, brace=(0.9, 0.75))
    assert letters_agent.setup.brace is None
    posture = jnp.array([[1.0, 0.5], [0.8, 0.5], [1.0, 0.9], [-1.0, 0.1]])  # (up z, height)
    np.testing.assert_array_equal(tipping(posture, 0.9, 0.75), [False, True, True, True])
