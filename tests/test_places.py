"""Place-aware prefix search (planner.planning.places) and LetterWorld's places."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from planner import Planner
from planner.planning.places import Places

GAMMA = 0.9


def line_places(cells: dict[int, list[int]], n: int = 31, start: int = 15,
                props: str = "abcd") -> Places:
    """Places on a line of ``n`` cells: letter ``props[g]`` at ``cells[g]``, values
    ``γ^distance`` to the nearest instance, pairwise values from the instance of
    ``g_from`` nearest to ``start`` (what a pairwise 𝒱 sees)."""
    pos = np.arange(n)
    value = np.ones((n, len(props)))
    arrive = np.repeat(pos[:, None], len(props), 1)
    tie = arrive.copy()
    for g, where in cells.items():
        d = np.abs(pos[:, None] - np.asarray(where)[None])          # [n, k]
        order = np.argsort(d, axis=1, kind="stable")
        arrive[:, g] = np.asarray(where)[order[:, 0]]
        if len(where) > 1:
            near = d[pos, order[:, 1]] == d[pos, order[:, 0]]
            tie[:, g] = np.where(near, np.asarray(where)[order[:, 1]], arrive[:, g])
        else:
            tie[:, g] = arrive[:, g]
        value[:, g] = GAMMA ** d.min(1)

    def pairs(g_from, g_to):
        g_from, g_to = np.asarray(g_from), np.asarray(g_to)
        at = np.where(g_from < 0, start, arrive[start, np.clip(g_from, 0, None)])
        return value[at, g_to]

    return Places(value, arrive, start, pairs, tie)


def targets(plan) -> list[str]:
    return [plan.props[s.target_pos.bit_length() - 1] for s in plan.prefix if s.target_pos]


def test_the_later_legs_start_where_the_earlier_ones_ended():
    # a (1 away) leads to the c at 11, 9 from the nearest d; b (2 away) to the c at 20,
    # next to a d. The pairwise values see every c -> d leg from the c nearest the
    # start (11) and take a; from where the agent really is, b is 7 moves shorter.
    places = line_places({0: [14], 1: [17], 2: [11, 20], 3: [21, 2]})
    planner = Planner("F((a | b) & F(c & F d))", "abcd", exclusive=True)
    assert targets(planner.plan(places.pairs)) == ["a", "c", "d"]
    plan = planner.plan(places)
    assert targets(plan) == ["b", "c", "d"]
    assert plan.cost == pytest.approx(-np.log(GAMMA) * (2 + 3 + 1))


def test_the_order_of_free_sequences_is_chosen_from_the_places_reached():
    # F(a & F b) & F(c & F d): every order of the four legs is planned on one automaton;
    # the places decide it (a's b is next to it, c's d is far from the c reached).
    places = line_places({0: [13], 1: [12], 2: [18], 3: [28]})
    plan = Planner("F(a & F b) & F(c & F d)", "abcd", exclusive=True).plan(places)
    assert targets(plan) == ["a", "b", "c", "d"]
    assert plan.cost == pytest.approx(-np.log(GAMMA) * (2 + 1 + 6 + 10))


def test_an_equally_near_pair_of_instances_is_weighed_by_its_mean():
    # both a's are 3 away: the agent may end at either, so the a -> c leg is the mean
    # of the two (c next to one of them); a single b 4 away leads to a c 1 away.
    places = line_places({0: [12, 18], 1: [11], 2: [10, 22]})
    assert places.after((15,), 0) == (12, 18)
    np.testing.assert_allclose(places.row((12, 18))[2], (GAMMA ** 2 + GAMMA ** 4) / 2)
    assert places.after((12, 18), 2) == (10, 22)
    plan = Planner("F((a | b) & F c)", "abcd", exclusive=True).plan(places)
    assert targets(plan) == ["b", "c"]


def test_a_danger_on_the_way_costs_a_detour():
    # c lies between the agent and a (3 moves); b is 4 moves the other way, c is 6 off
    # its way: a detour of 2 moves' cost makes b the cheaper goal; none leaves a.
    places = line_places({0: [18], 1: [11], 2: [17]})
    planner = Planner("F(a | b) & G !c", "abcd", exclusive=True)
    assert targets(planner.plan(places)) == ["a"]
    detour = -2 * np.log(GAMMA)
    careful = dataclasses.replace(places, detour=detour)
    danger = careful.danger(planner.graph, (15,))
    np.testing.assert_allclose(sorted(danger), [0.0, detour], atol=1e-12)
    plan = planner.plan(careful)
    assert targets(plan) == ["b"] and plan.cost == pytest.approx(-4 * np.log(GAMMA))
    # c two moves off the way to a (excess of 2 moves: exactly one detour) costs nothing
    off = dataclasses.replace(line_places({0: [18], 1: [11], 2: [19]}), detour=detour)
    np.testing.assert_allclose(off.danger(planner.graph, (15,)), 0.0, atol=1e-12)


@pytest.mark.parametrize("formula", ["F(a & F(b & F c)) & G !d", "GF(a & XF b) & G !c",
                                     "!a U (b & (!c U d))", "F(a | b) & F(c | d)",
                                     "FG a | GF b", "G(a -> F b) & F c"])
def test_one_place_per_proposition_is_the_pairwise_search(formula):
    rng = np.random.default_rng(0)
    planner = Planner(formula, "abcd", exclusive=True)
    for _ in range(5):
        table = rng.uniform(0.05, 1.0, (5, 4))  # row 0: from the current state

        def pairs(g_from, g_to, t=table):
            return t[np.asarray(g_from) + 1, np.asarray(g_to)]

        arrive = np.broadcast_to(np.arange(1, 5), (5, 4))
        places = Places(table, arrive, 0, pairs)
        for margin in (None, 0.3):
            want, got = (planner.plan(v, avoid_margin=margin) for v in (pairs, places))
            assert got.cost == pytest.approx(want.cost)
            assert got.prefix == want.prefix and got.cycle == want.cycle


def test_letters_places_are_the_nearest_instances_on_the_torus():
    from gcrl_ltl.goal_values.goal_value_inputs import letters_centre_on, letters_places

    lm = -np.ones((7, 7), int)
    lm[3, 5], lm[0, 0] = 0, 0          # a: 2 moves right of the agent (centre), and far
    lm[1, 3], lm[5, 3] = 1, 1          # b: 2 up and 2 down, a tie
    obs = np.zeros((13, 7, 7), np.float32)
    for p in (0, 1):
        obs[p][lm == p] = 1
    obs[12, 3, 3] = 1
    views, arrive, tie = (np.asarray(x) for x in letters_places(jnp.asarray(obs.reshape(-1)), 12))
    assert views.shape == (49, 13 * 49) and arrive.shape == tie.shape == (49, 12)
    centre, cell = 24, lambda r, c: 7 * r + c
    assert arrive[centre, 0] == tie[centre, 0] == cell(3, 5)
    assert {arrive[centre, 1], tie[centre, 1]} == {cell(1, 3), cell(5, 3)}
    assert arrive[cell(6, 6), 0] == cell(0, 0)      # one move down and one right, wrapped
    assert arrive[centre, 5] == centre               # no instance: stays
    rolled, _ = letters_centre_on(jnp.asarray(obs.reshape(-1)), jnp.array(0), 12)
    np.testing.assert_array_equal(views[cell(3, 5)], np.asarray(rolled)[0])
    np.testing.assert_array_equal(views[centre], obs.reshape(-1))


def test_the_letters_agent_plans_from_the_instances_it_will_reach():
    # From the agent (row 3, col 3): a is 1 move away and leads to the c at (3, 0), 5
    # moves from the nearest d; b is 3 away and leads to the c at (0, 4), next to a d.
    # Pairwise 𝒱 sees the c -> d leg from the c nearest the agent, (3, 0), and takes a.
    import jax
    import jax.numpy as jnp

    from gcrl_ltl.acting.agent import LTLAgent

    agent = LTLAgent.load("letters")
    pairwise = LTLAgent(agent.setup, agent.params, agent.goal_vectors, agent.activation,
                        dataclasses.replace(agent.goal_value_spec, places=False))
    lm = agent.env.parse_layout(["....cd.", "....b..", ".......", "c.a....", ".......",
                                 ".......", "...d..."])
    state = jax.tree.map(lambda x: jnp.asarray(x)[None], agent.env.make_state(lm, np.array([3, 3])))
    task = ["F((a | b) & F(c & F d))"]
    assert isinstance(agent.plan_values(state.obs)[0], Places)
    runs = [a.run_tasks(task, initial_state=state, timeout=30) for a in (agent, pairwise)]
    plans = [a.make_plans(task, state.obs)[0] for a in (agent, pairwise)]
    assert [targets(p)[0] for p in plans] == ["b", "a"]
    assert all(r.success[0] for r in runs)
    assert runs[0].steps[0] == 5 and runs[1].steps[0] > 5


ZONE_COLOURS = "jrwy"  # zone i of a ZoneEnv layout has colour ZONE_COLOURS[i // 2]


def test_zones_places_are_the_zones_and_where_each_colour_is_reached():
    import jax

    import envs_mjx
    from gcrl_ltl.goal_values.goal_value_inputs import zones_features, zones_places

    env = envs_mjx.make("zones")
    zones = np.array([[1.0, 0.0], [-2.0, 2.0], [1.0, 1.2], [-2.0, -2.0],
                      [-2.0, -0.2], [-0.5, 2.2], [2.0, -1.5], [-0.2, -1.8]], np.float32)
    state = env.reset_to(jax.random.PRNGKey(0), zones, jnp.zeros(2), jnp.float32(0.7))
    feats, arrive, tie = (np.asarray(x) for x in zones_places(state.obs[None]))
    assert feats.shape == (1, 9, 4, 28) and arrive.shape == tie.shape == (1, 9, 4)
    # places 0..7 are the zones, nearer one of each colour first; 8 is the robot
    near_first = np.array([0, 1, 2, 3, 4, 5, 7, 6])   # y: zone 7 is nearer than zone 6
    where = np.concatenate([zones[near_first], np.zeros((1, 2))])
    for m in range(9):
        for c in range(4):
            if m < 8 and m // 2 == c:
                assert arrive[0, m, c] == tie[0, m, c] == m
                continue
            d = np.linalg.norm(where[2 * c:2 * c + 2] - where[m], axis=1)
            assert arrive[0, m, c] == 2 * c + int(np.argmin(d)), (m, c)
            want_tie = 2 * c + 1 - int(np.argmin(d)) if abs(d[0] - d[1]) < 0.25 else arrive[0, m, c]
            assert tie[0, m, c] == want_tie, (m, c)
    # from the robot the input is 𝒱(s, -1, g)'s
    here = zones_features(jnp.broadcast_to(state.obs, (4, state.obs.shape[-1])),
                          -jnp.ones(4, jnp.int32), jnp.arange(4))
    np.testing.assert_allclose(feats[0, 8], np.asarray(here), atol=1e-5)


def test_the_zones_agent_plans_from_the_zones_it_will_reach():
    # F((j | r) & F(w & F y)) from the centre: j (0.9 m) leads to the w at (2, 0), 2 m
    # from the nearest y; r (1.2 m) to the w at (0, -2.3), 1.1 m from a y. The pairwise
    # values see both w -> y legs from the w nearest the robot, (2, 0), and take j;
    # from the zone the robot really reaches, r is 0.6 m shorter.
    import jax

    from gcrl_ltl.acting.agent import LTLAgent

    agent = LTLAgent.load("zones")
    assert isinstance(agent.plan_values(
        agent._reset(jax.random.split(jax.random.PRNGKey(0), 1)).obs)[0], Places)
    pairwise = agent.derived(goal_value_spec=dataclasses.replace(agent.goal_value_spec,
                                                                 places=False))
    zones = np.array([[0.9, 0.0], [-0.8, 2.1], [0.0, -1.2], [0.8, 2.1],
                      [2.0, 0.0], [0.0, -2.3], [1.1, -2.2], [2.0, 2.0]], np.float32)
    state = agent.env.reset_to(jax.random.PRNGKey(0), zones, jnp.zeros(2), jnp.float32(0.0))
    state = jax.tree.map(lambda x: x[None], state)
    task = ["F((j | r) & F(w & F y))"]
    plans = [a.make_plans(task, state.obs)[0] for a in (agent, pairwise)]
    names = [targets(plan) for plan in plans]
    assert [n[0] for n in names] == ["r", "j"], names
    runs = [a.run_tasks(task, initial_state=state, timeout=1000) for a in (agent, pairwise)]
    assert all(r.success[0] for r in runs)
    assert runs[0].steps[0] < runs[1].steps[0], (runs[0].steps[0], runs[1].steps[0])


def test_the_letters_values_chained_from_the_start_follow_the_places():
    # On LetterWorld the value of a leg from the place reached is 𝒱 on the same rolled view
    # as the pairwise query (the same numbers at leg starts), while from the episode's
    # start only the places know where the earlier legs have brought the agent.
    from gcrl_ltl.goal_values import refit
    from gcrl_ltl.goal_values.values import GoalValueSpec
    from gcrl_ltl.training.sanity import goal_value_calibration

    cfg = refit.goal_value_config("letters")
    ckpt, setup, env = refit._resample_env("letters", cfg.length, "validation")
    out = goal_value_calibration(env, dict(ckpt.params),
                                 GoalValueSpec.from_dict(ckpt.metadata["goal_value_input"]),
                                 cfg.rule, setup.gamma, ckpt.metadata.get("activation", "relu"),
                                 num_envs=64, length=cfg.length, seed=2026)
    assert out["goal_value_places"]["pairs"] == out["goal_value"]["pairs"] > 500
    assert abs(out["goal_value_places"]["corr"] - out["goal_value"]["corr"]) < 0.01
    assert out["chained_places"]["pairs"] == out["chained_pairwise"]["pairs"] > 500
    assert out["chained_places"]["corr"] > out["chained_pairwise"]["corr"] + 0.2, out
