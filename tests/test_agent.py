"""The LTL agent with the shipped LetterWorld weights, judged by the monitor."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gcrl_ltl.acting.agent import LTLAgent
from planner.formulas import LTLSyntaxError
from planner.planning.search import NoExecutablePlanError, UnknownPropositionError

# A hand-made layout: every letter twice, empty rows 1 and 4 and columns 2 and 5.
LAYOUT = [
    "ab.cd.e",
    ".......",
    "fg.hi.j",
    "kl.ab.c",
    ".......",
    "de.fg.h",
    "ij.kl..",
]


@pytest.fixture(scope="module")
def agent():
    return LTLAgent.load("letters")


def _start(agent, cell, n=1):
    env = agent.env
    state = env.make_state(env.parse_layout(LAYOUT), jnp.asarray(cell, jnp.int32))
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *jnp.shape(x))), state)


def test_sequencing_on_a_hand_made_layout(agent):
    result = agent.run_tasks(["F(a & F(h & F l))"], initial_state=_start(agent, (1, 3)),
                             timeout=75)
    assert result.success.all(), result.plans[0].describe()
    visited = [agent.props[i] for i in result.traces[0].argmax(1)[result.traces[0].any(1)]]
    # the monitor's verdict matches what the trace shows: a, then h, then l
    order = [visited.index("a"), visited.index("h", visited.index("a")),
             visited.index("l", visited.index("h", visited.index("a")))]
    assert order == sorted(order)


def test_avoidance_on_a_hand_made_layout(agent):
    # From (4, 3), a is right above; the nearest b is at (3, 4). The agent must reach a b
    # without standing on a or g first.
    result = agent.run_tasks(["(!a & !g) U b"], initial_state=_start(agent, (4, 3)), timeout=75)
    assert result.success.all(), result.plans[0].describe()
    trace = result.traces[0]
    first_b = int(np.argmax(trace[:, agent.props.index("b")]))
    assert not trace[: first_b + 1, [agent.props.index("a"), agent.props.index("g")]].any()


def test_batched_run_on_random_layouts(agent):
    result = agent.run("F(a & F b) & G !c", episodes=64, seed=3)
    assert result.traces.shape == (64, 76, 12)
    assert result.success_rate >= 0.8  # avoiding c all episode long is the hard part
    assert np.all((result.discounted_return > 0) == result.success)
    assert not (result.verdicts == -1).any()  # never stood on c


def test_replanning_and_random_paths_run(agent):
    formula = "F(a & F(b & F c))"
    replanned = agent.run(formula, episodes=32, seed=1, replan_every=10)
    random = agent.run(formula, episodes=32, seed=1, random_path=True)
    assert replanned.success_rate >= 0.9 and random.success_rate >= 0.5


@pytest.mark.parametrize("every", [-3, 2.5, True])
def test_a_replan_schedule_that_is_not_a_step_count_is_refused(agent, every):
    # a negative schedule never ended the rollout
    with pytest.raises(ValueError, match="replan_every must be"):
        agent.run("F a", episodes=2, timeout=5, replan_every=every)


def test_the_default_replan_schedule_is_the_envs_and_zero_plans_once(agent):
    f, kw = "F(a & F(b & F(c & F d)))", dict(episodes=2, seed=1, timeout=40)
    calls = []
    plan_values = agent.plan_values

    def count(run, **more):
        before = len(calls)
        run(f, **kw, **more)
        return len(calls) - before

    agent.plan_values = lambda obs: calls.append(len(obs)) or plan_values(obs)
    try:
        once = count(agent.run)  # LetterWorld plans once by default
        assert count(agent.run, replan_every=0) == once
        every_2 = count(agent.run, replan_every=2)
        assert every_2 > once
        scheduled = agent.derived(setup=dataclasses.replace(agent.setup, replan_every=2))
        scheduled.plan_values = agent.plan_values
        assert count(scheduled.run) == every_2
        assert count(scheduled.run, replan_every=0) == once
        assert count(scheduled.run, random_path=True) == count(agent.run, random_path=True)
    finally:
        del agent.plan_values


def test_replans_on_schedule_are_for_routes_to_a_hold(agent):
    # Scheduled replanning re-chooses the route to a hold with fresh values; a hold
    # reached has nothing left to choose, and a real cycle keeps the order it was planned
    # with (re-chosen mid-way, the order of GF a & GF b flipped and rounds were lost).
    calls = []
    plan_values = agent.plan_values
    agent.plan_values = lambda obs: calls.append(len(obs)) or plan_values(obs)
    try:
        looped = agent.run_tasks(["GF a & GF l"], initial_state=_start(agent, (1, 3)),
                                 timeout=75, replan_every=1)
        in_cycle = len(calls)
        del calls[:]
        done = agent.run_tasks(["F(a & F l)"], initial_state=_start(agent, (1, 3)),
                               timeout=75, replan_every=1)
    finally:
        del agent.plan_values
    assert looped.accepting_visits[0] >= 3 and done.success.all()
    assert in_cycle < 25 and len(calls) < 25  # not one per step of the 75


def test_replanning_every_step_keeps_the_progress(agent):
    # Each replan starts from the node the episode is at, also before the new
    # plan's first step is done (then it is where the plan started, not node 0).
    result = agent.run_tasks(["F(a & F(h & F l))"], initial_state=_start(agent, (1, 3)),
                             timeout=75, replan_every=1)
    assert result.success.all(), result.plans[0].describe()


def test_bad_formulas_fail_before_running(agent):
    with pytest.raises(LTLSyntaxError):
        agent.run("F (a &", episodes=2)
    with pytest.raises(UnknownPropositionError, match="known"):
        agent.run("F z", episodes=2)
    with pytest.raises(NoExecutablePlanError):
        agent.run("F(a & b)", episodes=2)  # two letters never hold at once


def test_batched_runs_keep_memory_bounded_and_give_the_same_episodes(agent):
    whole = agent.run("F(a & F b)", episodes=10, seed=3, timeout=40)
    split = agent.run("F(a & F b)", episodes=10, seed=3, timeout=40, batch_size=4,
                      progress=False)
    np.testing.assert_array_equal(whole.success, split.success)
    np.testing.assert_array_equal(whole.steps, split.steps)
    assert split.traces.shape[0] == 4 and len(split.plans) == 4
    np.testing.assert_array_equal(whole.traces[:4], split.traces)
    with pytest.raises(ValueError, match="no episodes"):
        agent.run_tasks([], seed=0)


def test_an_until_whose_left_side_is_an_eventually_is_done_right_to_left(agent):
    # (F(k | f)) U g is met by reaching g and then k or f. Reaching f first leaves the
    # agent to keep f until g, which it cannot (it left f, replanned, came back: 26 of
    # 100 episodes timed out before stay exits were priced).
    result = agent.run("(F(k | f)) U g", episodes=48, seed=0)
    assert result.success.mean() >= 0.97, result.plans[0].describe()


def test_a_weak_until_is_settled_by_its_right_side_where_a_letter_cannot_be_held(agent):
    # F((g W l) | F X b): g W l holds at an l, or in g kept forever, which LetterWorld's
    # agent cannot do (every action moves it): it reached g, stepped off, replanned and
    # came back until the timeout (0.850 of 100 episodes before holds were priced).
    result = agent.run("F((g W l) | F X b)", episodes=48, seed=0)
    assert result.success.mean() >= 0.97, result.plans[0].describe()


def _ends_on(agent, prop):
    """``agent`` in an env that ends the episode in the first state where ``prop`` holds
    (as the Ant's env ends it when the robot falls)."""
    setup = agent.setup
    column = agent.props.index(prop)

    def act(state, decision):
        nxt = setup.act(state, decision)
        return nxt.replace(done=jnp.maximum(nxt.done, setup.env.labels(nxt)[column]
                                            .astype(jnp.float32)))

    return agent.derived(setup=dataclasses.replace(setup, act=act))


@pytest.mark.parametrize("execution", ["plan", "tracked"])
def test_an_episode_the_env_ends_is_judged_on_its_states_until_then(agent, execution):
    ending = _ends_on(agent, "a")
    plain = agent.run("F(a & F b)", episodes=16, seed=0, timeout=40, execution=execution)
    assert plain.success.mean() > 0.9 and (plain.ended < 0).all()
    r = ending.run("F(a & F b)", episodes=16, seed=0, timeout=40, execution=execution)
    # every episode reaches a, where its env ends it: b is never reached after that
    assert (r.ended > 0).all() and not r.success.any()
    for i, end in enumerate(r.ended):
        a = list(r.props).index("a")
        assert r.traces[i, end, a] and not r.traces[i, :end, a].any()
        # the state stays as it ended: the agent did not move on
        assert (r.traces[i, end:] == r.traces[i, end]).all()
        assert (r.positions[i, end:] == r.positions[i, end]).all()
    # reaching a is judged at the state where the episode ended
    f = ending.run("F a", episodes=16, seed=0, timeout=40, execution=execution)
    assert f.success.all() and (f.steps == f.ended).all()


def test_a_picture_draws_an_ended_episode_until_its_end(agent, tmp_path, monkeypatch):
    from gcrl_ltl.commands import agent_cli
    from gcrl_ltl.rendering import plotting

    ending = _ends_on(agent, "a")
    result = ending.run("F(a & F b)", episodes=2, seed=0, timeout=40)
    drawn = []
    monkeypatch.setattr(plotting, "plot_grid",
                        lambda draw, panels, path, title: drawn.extend(panels) or path)
    agent_cli._plot(ending, result, str(tmp_path / "x.png"), "F(a & F b)")
    for panel, end in zip(drawn, result.ended, strict=True):
        assert len(panel.positions) == end + 1
        assert panel.caption.endswith(f"ended by the env at step {end})")
