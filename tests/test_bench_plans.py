"""The plan-quality benchmark: its optimum on hand-made layouts, its families and runner."""

import itertools

import jax
import numpy as np
import pytest

from gcrl_ltl.evaluation.plan_bench import (
    FAMILIES,
    _letters_danger_roles,
    _zones_danger_roles,
    format_rows,
    run_family,
)
from gcrl_ltl.evaluation.plan_oracle import (
    TAU,
    TOP_SPEED,
    ZONE_DT,
    ChoiceTask,
    letters_optimum,
    steps_for_distance,
    zones_lower_bound,
    zones_path_bound,
)
from planner.planning.search import Planner

LETTERS = "abcdefghijkl"


def layout(rows):
    """A 7x7 letter map from text rows ('.' empty)."""
    return np.array([[-1 if ch == "." else LETTERS.index(ch) for ch in r] for r in rows])


def seq(*groups):
    return tuple(tuple(LETTERS.index(p) for p in g) for g in groups)


def test_disjunction_takes_the_nearer_letter_across_the_wrap():
    lm = layout(["......b", ".......", ".......", "...a...", "....a..", ".......", "......."])
    # a is 6 moves away (both copies), b is 1 move away across the left edge
    assert letters_optimum(lm, (0, 0), ChoiceTask((seq("ab"),))) == 1
    assert letters_optimum(lm, (0, 0), ChoiceTask((seq("a"),))) == 6
    assert letters_optimum(lm, (0, 0), ChoiceTask((seq("a"),)), wrap=False) == 6


def test_sequence_picks_the_instance_that_is_near_the_next_goal():
    # a at (6,0) is 1 move from the start (across the top edge) but 6 from b at (3,3);
    # a at (2,3) is 5 moves away and next to b: 6 moves in all, where the nearest a costs 7
    lm = layout([".......", ".......", "...a...", "...b...", ".......", ".......", "a......"])
    assert letters_optimum(lm, (0, 0), ChoiceTask((seq("a", "b"),))) == 6
    assert letters_optimum(lm, (0, 0), ChoiceTask((seq("a"),))) == 1


def test_conjunction_interleaves_its_sequences_in_the_cheapest_order():
    lm = layout(["a.c.b.d", ".......", ".......", ".......", ".......", ".......", "......."])
    task = ChoiceTask((seq("a", "b"), seq("c", "d")))
    # (0,0)=a at the start counts at once; then c (2), b (2), d (2) along the row
    assert letters_optimum(lm, (0, 1), task) == 1 + 1 + 2 + 2


def test_avoided_letters_are_walls_and_the_detour_is_counted():
    lm = layout(["..ca...", "...c...", ".......", ".......", ".......", ".......", "......."])
    task = ChoiceTask((seq("a"),), avoid=(LETTERS.index("c"),))
    assert letters_optimum(lm, (0, 0), ChoiceTask((seq("a"),))) == 3
    assert letters_optimum(lm, (0, 0), task) == 4  # around the wrap: (0,6), (0,5), (0,4), a
    # the four neighbours of the start (two across the edges) are dangers
    walled = layout([".c....d", "c......", ".......", ".......", ".......", ".......", "d..a..."])
    assert letters_optimum(walled, (0, 0), ChoiceTask((seq("a"),), (2, 3))) == np.inf


def _brute_force(lm, agent, task):
    """Enumerate orders of the events and the instances of each (torus Manhattan)."""
    def d(p, q):
        dr, dc = abs(p[0] - q[0]), abs(p[1] - q[1])
        return min(dr, 7 - dr) + min(dc, 7 - dc)

    events = [(i, k) for i, s in enumerate(task.sequences) for k in range(len(s))]
    best = np.inf
    for order in itertools.permutations(events):
        if any(order.index((i, k)) > order.index((i, k + 1))
               for i, s in enumerate(task.sequences) for k in range(len(s) - 1)):
            continue
        options = [[tuple(rc) for p in task.sequences[i][k] for rc in np.argwhere(lm == p)]
                   for i, k in order]
        for cells in itertools.product(*options):
            pts = [tuple(agent), *cells]
            best = min(best, sum(d(pts[j], pts[j + 1]) for j in range(len(cells))))
    return best


@pytest.mark.parametrize("family", ["or", "seq_or", "conj"])
def test_optimum_matches_brute_force_on_random_layouts(family):
    import envs_mjx

    env = envs_mjx.make("letters")
    sampler = {f.name: f for f in FAMILIES["letters"]}[family].sample
    rng = np.random.default_rng(0)
    for _ in range(8):
        lm, agent = (np.asarray(x) for x in env.sample_layout(
            jax.random.PRNGKey(int(rng.integers(1 << 30)))))
        task = sampler(rng, {"letter_map": lm, "agent": agent}, 12)
        assert letters_optimum(lm, agent, task) == _brute_force(lm, agent, task)


def test_formulas_are_planner_syntax():
    props = tuple(LETTERS)
    tasks = [ChoiceTask((seq("ab", "cd", "ef"),)), ChoiceTask((seq("a", "b"), seq("c", "d"))),
             ChoiceTask((seq("ab"),), avoid=(2,))]
    assert tasks[0].formula(props) == "F((a | b) & F((c | d) & F(e | f)))"
    assert tasks[1].formula(props) == "F(a & F b) & F(c & F d)"
    assert tasks[2].formula(props) == "F(a | b) & G !c"
    for t in tasks:
        Planner(t.formula(props), props, exclusive=True).plan()


def test_zone_bound_edges_and_acceleration():
    zones = np.array([[1.0, 0.0], [9, 9], [1.0, 2.0], [9, -9], [-1.5, 0.0], [-9, 9],
                      [-9, -9], [9, 0]])
    a = ChoiceTask((((0,),),))
    assert zones_path_bound(zones, (0, 0), a) == pytest.approx(0.75)
    assert zones_path_bound(zones, (0, 0), ChoiceTask((((0,), (1,)),))) == pytest.approx(2.25)
    assert zones_path_bound(zones, (0, 0), ChoiceTask((((0, 2),),))) == pytest.approx(0.75)
    assert zones_path_bound(zones, (0, 0), ChoiceTask((((2,), (0,)),))) == pytest.approx(
        1.25 + 2.0)
    # from rest: never less than at top speed, and about tau / dt more for long paths
    for length in (0.1, 1.0, 3.0, 6.0):
        steps = steps_for_distance(length)
        assert steps >= length / (TOP_SPEED * ZONE_DT)
        t = steps * ZONE_DT
        assert TOP_SPEED * (t - TAU * (1 - np.exp(-t / TAU))) == pytest.approx(length)
    assert steps_for_distance(6.0) - 6.0 / (TOP_SPEED * ZONE_DT) == pytest.approx(
        TAU / ZONE_DT, rel=0.01)
    assert zones_lower_bound(zones, (0, 0), a) == pytest.approx(steps_for_distance(0.75))


def test_danger_roles_put_the_danger_on_the_short_route():
    # a is 3 moves away along row 0 past c; b is 4 moves away (down 3, left 1), off c's way
    lm = layout(["..ca...", ".......", ".......", "......b", ".......", ".......", "......."])
    roles = _letters_danger_roles({"letter_map": lm, "agent": np.array([0, 0])}, 3)
    assert roles == [(0, 1, 2)]
    zones = np.array([[2.0, 0.0], [-9, 9], [0.0, -2.5], [9, 9], [1.0, 0.1], [9, -9],
                      [-9, -9], [-9, 0]])
    roles = _zones_danger_roles({"zones": zones, "robot": np.zeros(2)}, 4)
    assert (0, 1, 2) in roles  # a w zone at (1, 0.1) lies on the straight route to j


@pytest.mark.parametrize("env", ["letters"])
def test_run_family_rows(env):
    from gcrl_ltl.acting.agent import LTLAgent

    agent = LTLAgent.load(env)
    fam = {f.name: f for f in FAMILIES[env]}["or"]
    rows = run_family(agent, fam, 6, seed=1, variants=("planned", "uniform", "random"))
    assert [r.variant for r in rows] == ["planned", "uniform", "random"]
    for r in rows:
        assert r.success.shape == (6,) and r.optimum.shape == (6,)
        ok = r.success
        assert (r.steps[ok] >= r.optimum[ok]).all()  # nothing beats the exact optimum
    assert len(format_rows(rows)) == 3


def test_replanning_after_each_subgoal_plans_the_rest_from_where_the_agent_is():
    import jax.numpy as jnp

    from gcrl_ltl.acting.agent import LTLAgent

    agent = LTLAgent.load("letters")
    env = agent.env
    lm = env.parse_layout([".a.....", ".......", "...b...", ".......", ".......", ".......",
                           ".....a."])
    state = jax.tree.map(lambda x: jnp.asarray(x)[None], env.make_state(lm, np.array([0, 0])))
    once = agent.run_tasks(["F(a & F b)"], initial_state=state, timeout=20)
    again = agent.run_tasks(["F(a & F b)"], initial_state=state, timeout=20,
                            replan_on_progress=True)
    assert once.success[0] and again.success[0]
    assert len(once.plans[0].prefix) == 2          # reach a, then b
    assert again.plans[0].prefix == ()             # last replanned at b: nothing is left
    assert again.steps[0] <= once.steps[0]


def test_every_variant_keeps_the_agents_label_model():
    # ZoneEnv's label model reads each colour's own sensors: an agent rebuilt without
    # them (the ablations, recording) fed it the whole observation and failed.
    import dataclasses

    from gcrl_ltl.acting.agent import LTLAgent
    from gcrl_ltl.evaluation.plan_bench import VARIANTS, variant

    agent = LTLAgent.load("zones")
    obs = jax.vmap(agent.env.reset)(jax.random.split(jax.random.PRNGKey(0), 3)).obs
    expected = np.asarray(agent.entering(obs))
    assert agent.label_sensors is not None and expected.shape[:2] == (3, 4)
    rebuilt = {name: made[0] for name in VARIANTS
               if (made := variant(agent, name, 1)) is not None}
    rebuilt["recording"] = agent.derived(setup=dataclasses.replace(agent.setup))
    assert {"uniform", "const_gv", "fig5", "recording"} <= set(rebuilt)
    rebuilt["uniform, fig5"] = rebuilt["uniform"].without_label_model()
    assert rebuilt["uniform, fig5"].keep_first is False
    for name, other in rebuilt.items():
        if "fig5" in name:
            assert other.entering(obs) is None
        else:
            np.testing.assert_array_equal(np.asarray(other.entering(obs)), expected, name)
