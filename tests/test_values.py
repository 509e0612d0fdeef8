"""Values for every goal, the planner's table, and the 𝒱 regression (Eq. 5)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from toy_envs import ChainGoalEnv

from gcrl_ltl.goal_values.goal_value_train import (
    GoalValueConfig,
    GoalValueSettingError,
    Unstuck,
    collect_goal_value_data,
    goal_value_loss,
    make_goal_value_trainer,
    sample_goal_value_indices,
)
from gcrl_ltl.goal_values.values import (
    goal_value,
    goal_value_pairs,
    goal_value_table,
    init_goal_value,
    q_all_goals,
    value_all_goals,
)
from gcrl_ltl.rl import nn

ENV = ChainGoalEnv(n=6, episode_length=20, on_reach="resample")


def test_value_and_q_for_all_goals_match_per_goal_evaluation():
    v_params = nn.init(jax.random.key(0), (ENV.observation_size, 8, 1))
    q_params = nn.init(jax.random.key(1), (ENV.observation_size, 8, 2))
    base = jax.random.uniform(jax.random.key(2), (3, 5, ENV.n))
    v = value_all_goals(v_params, base, ENV.goal_vectors)
    q = q_all_goals(q_params, base, ENV.goal_vectors)
    assert v.shape == (3, 5, 2) and q.shape == (3, 5, 2, 2)
    for g in range(2):
        obs = ENV.goal_observation(base, jnp.full(base.shape[:-1], g))
        np.testing.assert_allclose(v[..., g], nn.apply(v_params, obs)[..., 0], atol=1e-6)
        np.testing.assert_allclose(q[..., g, :], nn.apply(q_params, obs), atol=1e-6)


def test_goal_value_table_layout():
    v_params = nn.init(jax.random.key(0), (ENV.observation_size, 8, 1))
    gv_params = init_goal_value(jax.random.key(1), ENV.n, 2, (8,))
    base = jax.random.uniform(jax.random.key(2), (4, ENV.n))
    table = goal_value_table(v_params, gv_params, base, ENV.goal_vectors)
    assert table.shape == (4, 3, 2)
    v = value_all_goals(v_params, base, ENV.goal_vectors)
    np.testing.assert_allclose(table[:, 0], np.clip(v, 1e-6, 1.0), rtol=1e-6)
    np.testing.assert_allclose(table[:, 1, 0], 1.0)
    np.testing.assert_allclose(table[:, 2, 1], 1.0)
    gv = goal_value(gv_params, base, ENV.goal_vectors[jnp.zeros(4, int)],
                    ENV.goal_vectors[jnp.ones(4, int)])
    np.testing.assert_allclose(table[:, 1, 1], gv, rtol=1e-6)
    assert float(table.min()) > 0 and float(table.max()) <= 1


def test_split_first_layer_equals_concatenated_input():
    gv_params = init_goal_value(jax.random.key(3), ENV.n, 2, (8, 8))
    base = jax.random.uniform(jax.random.key(4), (5, ENV.n))
    pairs = goal_value_pairs(gv_params, base, ENV.goal_vectors)  # [5, P, P]
    for i in range(2):
        for j in range(2):
            ref = goal_value(gv_params, base, jnp.broadcast_to(ENV.goal_vectors[i], (5, 2)),
                             jnp.broadcast_to(ENV.goal_vectors[j], (5, 2)))
            np.testing.assert_allclose(pairs[:, i, j], ref, rtol=1e-5)


def test_sampling_indices_respect_eq5():
    rng = np.random.default_rng(0)
    labels = rng.random((30, 16, 5)) < 0.05
    labels[:, 3] = False  # an env where nothing ever holds
    idx = sample_goal_value_indices(jax.random.key(0), jnp.asarray(labels), 20000, 0.5)
    t, n, j, g = (np.asarray(x) for x in (idx.t, idx.n, idx.j, idx.g_from))
    assert np.asarray(idx.valid).all()
    assert labels[t, n, g].all()  # g_t holds at s_t
    assert ((0 <= j) & (j <= t)).all()
    assert not (n == 3).any()
    # P(j = 0) = 0.5 + 0.5 E[1 / (t + 1)]
    expected = 0.5 + 0.5 * np.mean(1.0 / (t + 1))
    assert abs(np.mean(j == 0) - expected) < 0.02
    assert (j[j > 0] <= t[j > 0]).all() and np.mean(j > 0) > 0.4


def _optimal_act(params, rng, obs):
    """Go right for goal "r", left for goal "l"."""
    del params, rng
    return jnp.argmax(obs[..., ENV.n:], -1).astype(jnp.int32)


def _analytic_values(params, base_obs):
    """V(s, g) = 0.9^(d - 1) for the optimal policy (reward on arrival), d = distance."""
    del params
    pos = jnp.argmax(base_obs, -1)
    d = jnp.stack([pos, ENV.n - 1 - pos], -1).astype(jnp.float32)
    return jnp.where(d == 0, 1.0, 0.9 ** (d - 1))


def test_collection_labels_and_values():
    data = collect_goal_value_data(ENV, _optimal_act, _analytic_values, None,
                                   jax.random.key(0), 8, 20)
    assert data.base_obs.shape == (20, 8, ENV.n) and data.values.shape == (20, 8, 2)
    pos = np.asarray(jnp.argmax(data.base_obs, -1))
    np.testing.assert_array_equal(np.asarray(data.labels[..., 0]), pos == 0)
    np.testing.assert_array_equal(np.asarray(data.labels[..., 1]), pos == ENV.n - 1)
    # the last step times the episodes out (20 steps): a timeout is not an ending by the env
    assert not np.asarray(data.ended).any()
    ends = collect_goal_value_data(ChainGoalEnv(n=6, episode_length=20, on_reach="terminate"),
                                   _optimal_act, _analytic_values, None, jax.random.key(0), 8,
                                   20)  # each reach ends its episode
    np.testing.assert_array_equal(np.asarray(ends.ended), np.asarray(ends.reward) > 0)
    assert np.asarray(ends.ended).any()


def _longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for m in mask:
        run = run + 1 if m else 0
        best = max(best, run)
    return best


def test_a_stalled_collection_acts_by_the_stall_rules_policy():
    # always "left": the agent pushes against the chain's end at 0 for good; with the stall
    # rule, 3 steps in place there hand the action to the other policy ("right")
    def position(state):
        return jnp.stack([jnp.argmax(state.obs[:ENV.n]).astype(jnp.float32), 0.0])

    def left(params, rng, obs):
        return jnp.zeros(obs.shape[:-1], jnp.int32)

    def right(params, rng, obs):
        return jnp.ones(obs.shape[:-1], jnp.int32)

    def positions(unstuck):
        data = collect_goal_value_data(ENV, left, _analytic_values, None, jax.random.key(0),
                                       4, 20, unstuck)
        return np.asarray(jnp.argmax(data.base_obs, -1))  # [T, N]

    plain = positions(None)
    np.testing.assert_array_equal(positions(Unstuck(100, 0.5, position, right)), plain)
    assert min(_longest_run(plain[:, n] == 0) for n in range(4)) >= 10
    unstuck = positions(Unstuck(3, 0.5, position, right))
    assert max(_longest_run(unstuck[:, n] == 0) for n in range(4)) <= 4
    with pytest.raises(GoalValueSettingError, match="needs the env's position"):
        make_goal_value_trainer(ENV, _optimal_act, _analytic_values,
                                GoalValueConfig(length=20, unstick_window=5))
    with pytest.raises(GoalValueSettingError, match="unstick_window = -1"):
        make_goal_value_trainer(ENV, _optimal_act, _analytic_values,
                                GoalValueConfig(length=20, unstick_window=-1),
                                position=position)


def test_goal_value_regression_learns_the_chain():
    cfg = GoalValueConfig(hidden=(32,), lr=3e-3, rounds=6, num_envs=32, length=20,
                          samples_per_round=2048, epochs=4, minibatch_size=128)
    init, one_round = make_goal_value_trainer(ENV, _optimal_act, _analytic_values, cfg)
    gs = init(jax.random.key(0))
    for _ in range(cfg.rounds):
        gs, m = one_round(gs, None)
    assert float(m.loss) < 2e-3
    assert abs(float(m.j0_fraction) - 0.5) < 0.1
    # from either end, the other end is n - 1 steps away: 0.9^(n - 2)
    start = jax.nn.one_hot(jnp.array([1, 2, 3, 4]), ENV.n)
    left, right = (jnp.broadcast_to(v, (4, 2)) for v in ENV.goal_vectors)
    l2r = goal_value(gs.params, start, left, right)
    r2l = goal_value(gs.params, start, right, left)
    np.testing.assert_allclose(l2r, 0.9 ** (ENV.n - 2), atol=0.05)
    np.testing.assert_allclose(r2l, 0.9 ** (ENV.n - 2), atol=0.05)


def test_per_leg_regression_on_measured_returns_learns_the_chain():
    cfg = GoalValueConfig(hidden=(32,), lr=3e-3, rounds=6, num_envs=32, length=20,
                          samples_per_round=2048, epochs=4, minibatch_size=128, query="leg",
                          target="return", gamma=0.9)
    init, one_round = make_goal_value_trainer(ENV, _optimal_act, _analytic_values, cfg)
    gs = init(jax.random.key(0))
    for _ in range(cfg.rounds):
        gs, m = one_round(gs, None)
    assert float(m.loss) < 5e-3
    start = jax.nn.one_hot(jnp.array([1, 2, 3, 4]), ENV.n)
    left, right = (jnp.broadcast_to(v, (4, 2)) for v in ENV.goal_vectors)
    np.testing.assert_allclose(goal_value(gs.params, start, left, right), 0.9 ** (ENV.n - 2),
                               atol=0.05)


def test_goal_value_loss_ignores_same_goal_and_invalid():
    gv_params = init_goal_value(jax.random.key(1), ENV.n, 2, (8,))
    base = jnp.ones((2, ENV.n))
    g_from = jnp.array([0, 1])
    pred = goal_value(gv_params, base, ENV.goal_vectors[g_from], ENV.goal_vectors[1 - g_from])
    targets = jnp.stack([jnp.array([123.0, 0.3]), jnp.array([0.7, -9.0])])
    loss = goal_value_loss(gv_params, base, g_from, targets, jnp.array([True, True]),
                           ENV.goal_vectors)
    np.testing.assert_allclose(loss, np.mean((np.asarray(pred) - [0.3, 0.7]) ** 2), rtol=1e-5)
    loss1 = goal_value_loss(gv_params, base, g_from, targets, jnp.array([True, False]),
                            ENV.goal_vectors)
    np.testing.assert_allclose(loss1, (float(pred[0]) - 0.3) ** 2, rtol=1e-5)


# ----------------------------------------------------------------------------- issue 8


def test_letters_view_is_rolled_onto_the_nearest_instance():
    from gcrl_ltl.goal_values.goal_value_inputs import letters_centre_on

    lm = -np.ones((7, 7), int)
    lm[3, 5], lm[0, 0] = 0, 0          # a: 2 moves right of the agent (centre), and far
    lm[1, 3], lm[5, 3] = 1, 1          # b: 2 up and 2 down, a tie
    obs = np.zeros((13, 7, 7), np.float32)
    for p in (0, 1):
        obs[p][lm == p] = 1
    obs[12, 3, 3] = 1
    views, weight = letters_centre_on(jnp.asarray(obs.reshape(-1)), jnp.array(0), 12)
    v = np.asarray(views).reshape(2, 13, 7, 7)
    assert v[0, 0, 3, 3] == 1 and v[0, 12, 3, 3] == 1  # standing on a, agent channel kept
    assert v[0, 0, 3, 1] == 0 and v[0, 1, 1, 1] == 1   # everything moved 2 left
    np.testing.assert_array_equal(np.asarray(weight), [1, 0])
    _, weight_b = letters_centre_on(jnp.asarray(obs.reshape(-1)), jnp.array(1), 12)
    np.testing.assert_array_equal(np.asarray(weight_b), [1, 1])
    here, w_here = letters_centre_on(jnp.asarray(obs.reshape(-1)), jnp.array(-1), 12)
    np.testing.assert_array_equal(np.asarray(here)[0], obs.reshape(-1))
    np.testing.assert_array_equal(np.asarray(w_here), [1, 0])


def test_zone_centres_are_decoded_from_the_lidar():
    import envs_mjx
    from gcrl_ltl.goal_values.goal_value_inputs import zones_decode

    env = envs_mjx.make("zones")
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(3), 256))
    xy, found = (np.asarray(a) for a in zones_decode(state.obs))
    rel = np.asarray(state.info["zones"]).reshape(256, 4, 2, 2) - np.asarray(
        state.pipeline_state.qpos[:, None, None, :2])
    nearest = np.take_along_axis(rel, np.linalg.norm(rel, axis=-1).argmin(-1)[..., None, None],
                                 axis=-2)[..., 0, :]
    err = np.linalg.norm(xy[..., 0, :] - nearest, axis=-1)
    assert found[..., 0].all() and np.mean(err < 1e-3) > 0.97
    assert found[..., 1].mean() > 0.85


def test_legs_and_their_samples():
    from gcrl_ltl.goal_values.goal_value_train import find_legs, leg_samples

    reward = np.zeros((10, 2))
    reward[[2, 5, 8], 0] = 1           # env 0: legs [0..2], [3..5], [6..8]
    reward[[4], 1] = 1                 # env 1: one leg, then one never finished
    goal = np.zeros((10, 2), int)
    goal[:3, 0], goal[3:6, 0], goal[6:, 0] = 1, 2, 3
    goal[:5, 1], goal[5:, 1] = 4, 0
    legs = find_legs(reward, goal)
    np.testing.assert_array_equal(legs.n, [0, 0, 0, 1])
    np.testing.assert_array_equal(legs.start, [0, 3, 6, 0])
    np.testing.assert_array_equal(legs.end, [2, 5, 8, 4])
    np.testing.assert_array_equal(legs.goal, [1, 2, 3, 4])
    np.testing.assert_array_equal(legs.has_next, [True, True, False, False])
    s = leg_samples(legs, 10, 0.5, np.random.default_rng(0), from_here=True)
    pair = s.g_from >= 0
    # pairs (1 -> 2) at states 0..3 and (2 -> 3) at 3..6, each a 3-step next leg
    np.testing.assert_array_equal(s.t[pair], [0, 1, 2, 3, 3, 4, 5, 6])
    np.testing.assert_array_equal(s.g_to[pair], [2] * 4 + [3] * 4)
    np.testing.assert_allclose(s.ret[pair], 0.25)
    np.testing.assert_array_equal(s.arrival[pair], [3] * 4 + [6] * 4)
    here = ~pair
    assert len(s.t[here]) == 3 + 3 + 3 + 5
    np.testing.assert_allclose(s.ret[here][:3], [0.25, 0.5, 1.0])  # from 0, 1, 2 to reach at 2


def test_failed_legs_count_with_return_zero():
    """With reach_within, a leg the env ends (a fall) and a leg still unfinished after
    enough steps are failures; shorter unfinished legs stay unknown."""
    from gcrl_ltl.goal_values.goal_value_train import find_legs, leg_samples

    reward, ended = np.zeros((10, 3)), np.zeros((10, 3), bool)
    reward[2, 0] = 1                   # env 0: reaches at 2, then falls at 5, then 6..9 open
    ended[5, 0] = True
    reward[3, 1] = 1                   # env 1: reaches at 3, then 4..9 unfinished (6 steps)
    reward[7, 2] = 1                   # env 2: reaches at 7, then 8..9 unfinished (2 steps)
    goal = np.zeros((10, 3), int)
    goal[:3, 0], goal[3:6, 0], goal[6:, 0] = 1, 2, 3
    goal[:4, 1], goal[4:, 1] = 1, 2
    goal[:8, 2], goal[8:, 2] = 1, 2
    legs = find_legs(reward, goal, ended, reach_within=3)
    np.testing.assert_array_equal(legs.n, [0, 0, 0, 1, 1, 2])
    np.testing.assert_array_equal(legs.start, [0, 3, 6, 0, 4, 0])
    np.testing.assert_array_equal(legs.end, [2, 5, 9, 3, 9, 7])
    np.testing.assert_array_equal(legs.reached, [1, 0, 0, 1, 0, 1])
    np.testing.assert_array_equal(legs.cut, [0, 0, 1, 0, 1, 0])
    np.testing.assert_array_equal(legs.has_next, [1, 0, 0, 1, 0, 0])
    s = leg_samples(legs, 10, 0.5, np.random.default_rng(0), reach_within=3)
    pair = s.g_from >= 0
    # (1 -> 2) of env 0 ends in the fall, of env 1 in the collection's end: both return 0
    assert set(s.n[pair]) == {0, 1} and np.all(s.ret[pair] == 0.0)
    here = ~pair
    # a cut leg's states with >= 3 steps left: env 0 states 6, 7; env 1 states 4..7
    cut = here & (s.g_to == 3) & (s.n == 0)
    np.testing.assert_array_equal(s.t[cut], [6, 7])
    np.testing.assert_array_equal(s.t[here & (s.n == 1) & (s.g_to == 2)], [4, 5, 6, 7])
    np.testing.assert_array_equal(s.t[here & (s.n == 0) & (s.g_to == 2)], [3, 4, 5])
    assert np.all(s.ret[here & ((s.g_to == 3) | (s.g_to == 2) & (s.n < 2))] == 0.0)
    # without reach_within the failures are not legs, as before
    legs0 = find_legs(reward, goal, ended)
    np.testing.assert_array_equal(legs0.end, [2, 3, 7])
    assert legs0.reached.all() and not legs0.has_next.any()


def _corner_walker(params, rng, obs):
    """Straight to the goal corner along the longer axis, except to "ne" (goal (1, 1)),
    where it wanders: obs = (x, y, goal x, goal y) / 14 (GridWalk's moves +x -x +y -y)."""
    del params
    d = obs[:, 2:4] - obs[:, :2]
    along_x = jnp.abs(d[:, 0]) >= jnp.abs(d[:, 1])
    greedy = jnp.where(along_x, jnp.where(d[:, 0] > 0, 0, 1), jnp.where(d[:, 1] > 0, 2, 3))
    lost = jnp.all(obs[:, 2:4] > 0.99, axis=-1)
    return jnp.where(lost, jax.random.randint(rng, greedy.shape, 0, 4), greedy)


def test_goal_places_value_learns_distances_and_failures():
    """𝒱 on goal places, fit per leg on measured returns with failures (reach_within): from
    where the walker stands it values the corners it drives to by their distance, and the
    corner it never reaches near 0; between corners it ranks the near one above the far."""
    from toy_envs import GridWalk

    from gcrl_ltl.goal_values.goal_value_train import GoalValueConfig, make_goal_value_trainer
    from gcrl_ltl.goal_values.goals import GoalEnv
    from gcrl_ltl.goal_values.values import goal_value_pairs, goal_value_to_goals

    env = GoalEnv(GridWalk(), 60, on_reach="resample", goal_space="achieved")
    cfg = GoalValueConfig(input="goal_places", head="sigmoid", query="leg", target="return",
                          rule="sample", gamma=0.95, first_step="goal_value", reach_within=30,
                          loss="bce", length=60, num_envs=64, rounds=12, samples_per_round=4096,
                          minibatch_size=256, hidden=(64, 64), lr=3e-3)
    init, one_round = make_goal_value_trainer(
        env, _corner_walker, lambda p, b: jnp.zeros((*b.shape[:-1], 4)), cfg)
    gs = init(jax.random.key(0))
    for _ in range(cfg.rounds):
        gs, _ = one_round(gs, None)
    # at states the walker visits (a fresh collection); it drives straight, so the return
    # to a corner it reaches is gamma^(moves - 1)
    walk = collect_goal_value_data(env, _corner_walker,
                                   lambda p, b: jnp.zeros((*b.shape[:-1], 4)), None,
                                   jax.random.key(1), 8, 60)
    cells = np.unique(np.rint(np.asarray(walk.base_obs).reshape(-1, 2) * 14).astype(int), axis=0)
    here = goal_value_to_goals(gs.params, jnp.asarray(cells / 14.0, jnp.float32),
                               jnp.full(len(cells), -1), env.goal_vectors, spec=cfg.spec)
    corners = np.array([[0, 0], [14, 0], [0, 14]])
    moves = np.abs(cells[:, None, :] - corners[None]).sum(-1)
    truth, away = 0.95 ** (moves - 1.0), moves > 0
    pred = np.asarray(here)[:, :3]
    assert np.corrcoef(pred[away], truth[away])[0, 1] > 0.95
    assert np.abs(pred - truth)[away].mean() < 0.05  # measured: 0.018 (0.063 with mse)
    assert float(np.max(here[:, 3])) < 0.01  # "ne" is never reached (0.60 without reach_within)
    pairs = np.asarray(goal_value_pairs(gs.params, jnp.zeros(2), env.goal_vectors,
                                        spec=cfg.spec))
    assert pairs[0, 1] > 0.5 * 0.95 ** 13 and pairs[0, 3] < 0.01  # sw -> se 14, sw -> ne never
    with pytest.raises(ValueError, match="needs goals that are places"):
        make_goal_value_trainer(GoalEnv(GridWalk(), 60, on_reach="resample"), _corner_walker,
                                lambda p, b: jnp.zeros((*b.shape[:-1], 4)), cfg)


def test_leg_targets_of_each_kind():
    """Two pair samples (1 -> 2 and 0 -> 3) and one "from here" sample (-1 -> 2), P = 4."""
    import pytest

    from gcrl_ltl.goal_values.goal_value_train import LegSamples, leg_targets

    ls = LegSamples(t=np.array([0, 1, 2]), n=np.zeros(3, int), g_from=np.array([1, 0, -1]),
                    g_to=np.array([2, 3, 2]), ret=np.array([0.5, 0.6, 0.7]),
                    arrival=np.array([4, 5, 2]))
    at = np.arange(12.0).reshape(3, 4) / 12
    t, m = leg_targets(ls, "return", 4)
    np.testing.assert_array_equal(m, [[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 1, 0]])
    np.testing.assert_allclose(t[m], [0.5, 0.6, 0.7])
    t, m = leg_targets(ls, "critic", 4, at)
    np.testing.assert_array_equal(m, [[1, 0, 1, 1], [0, 1, 1, 1], [1, 1, 1, 1]])
    np.testing.assert_allclose(t, at)
    t, m = leg_targets(ls, "bootstrap", 4, at)
    # pairs: every destination but g_from, from the values at the arrival
    np.testing.assert_array_equal(m, [[1, 0, 1, 1], [0, 1, 1, 1], [0, 0, 1, 0]])
    np.testing.assert_allclose(t[:2], at[:2])
    assert t[2, 2] == 0.7  # from here: the measured return, not the bootstrapped value
    with pytest.raises(ValueError, match="arrival"):
        leg_targets(ls, "bootstrap", 4)


def test_bootstrap_target_is_refused_without_from_here_or_for_concat():
    import pytest

    for kw in ({"from_here": False, "input": "letters_centred"}, {"input": "concat"}):
        cfg = GoalValueConfig(query="leg", target="bootstrap", length=20, **kw)
        with pytest.raises(ValueError, match="bootstrap"):
            make_goal_value_trainer(ENV, _optimal_act, _analytic_values, cfg)


def test_every_input_kind_agrees_across_query_pairs_and_table():
    from gcrl_ltl.goal_values.goal_value_inputs import ZONES_FEATURES
    from gcrl_ltl.goal_values.values import (
        GoalValueSpec,
        goal_value_query,
        goal_value_to_goals,
    )

    cases = [(GoalValueSpec("letters_centred", "linear", "goal_value"), 13 * 49, 12, 49),
             (GoalValueSpec("zones_geometry", "sigmoid", "goal_value"), 76, 4, 24)]
    for spec, b, p, g in cases:
        gv = init_goal_value(jax.random.key(0), b, g, (16,), spec)
        assert gv[0]["w"].shape[0] == (b + g if spec.input == "letters_centred"
                                       else ZONES_FEATURES)
        base = jax.random.uniform(jax.random.key(1), (3, b))
        vecs = jax.random.uniform(jax.random.key(2), (p, g))
        pairs = goal_value_pairs(gv, base, vecs, spec=spec)
        assert pairs.shape == (3, p, p)
        for i, j in [(0, 1), (p - 1, 0)]:
            q = goal_value_query(gv, base, jnp.full(3, i), jnp.full(3, j), vecs, spec=spec)
            np.testing.assert_allclose(q, pairs[:, i, j], rtol=1e-4, atol=1e-5)
        here = goal_value_to_goals(gv, base, jnp.full(3, -1), vecs, spec=spec)
        v_params = nn.init(jax.random.key(4), (b + g, 8, 1))
        table = goal_value_table(v_params, gv, base, vecs, spec=spec)
        np.testing.assert_allclose(table[:, 0], np.clip(here, 1e-6, 1), rtol=1e-4, atol=1e-6)


def _agent(name):
    from gcrl_ltl.acting.agent import LTLAgent

    return LTLAgent.load(name)


def _table(agent, state):
    return np.asarray(agent._values_table(state.obs[None]))[0]  # [P + 1, P]


def _place(lm, letter, cells):
    """Move ``letter``'s two cells to ``cells`` by swapping with what is there."""
    for target in cells:
        if lm[target] == letter:
            continue
        src = next(tuple(rc) for rc in np.argwhere(lm == letter) if tuple(rc) not in cells)
        lm[src], lm[target] = lm[target], lm[src]


def test_shipped_letters_goal_value_ranks_the_nearer_next_goal_higher():
    """In real layouts, rearranged: the nearest a is 2 moves from the agent, a b next to
    it, both c 6 moves from it: 𝒱(s, a, b) > 𝒱(s, a, c), and from where the agent stands
    a (2 moves) beats c (>= 4 moves)."""
    agent = _agent("letters")
    env = agent.env
    a, b, c = (agent.props.index(x) for x in "abc")
    offsets = {a: [(0, 2), (5, 5)], b: [(0, 3), (3, 3)], c: [(3, 6), (4, 5)]}
    for seed in range(4):
        lm, start = (np.array(x) for x in env.sample_layout(jax.random.PRNGKey(seed)))
        for letter, offs in offsets.items():
            _place(lm, letter, [tuple((start + np.array(o)) % 7) for o in offs])
        state = env.make_state(lm, start)
        t = _table(agent, state)
        assert t[1 + a, b] > t[1 + a, c] + 0.1, (seed, t[1 + a, b], t[1 + a, c])
        assert t[0, a] > t[0, c], (seed, t[0, a], t[0, c])


def test_shipped_zones_goal_value_ranks_the_nearer_next_zone_higher():
    """The robot's nearest j zone has an r zone 1.2 m away and both w zones >= 2.6 m away."""
    agent = _agent("zones")
    env = agent.env
    cases = [  # zone i has colour "jrwy"[i // 2]
        np.array([[1.0, 0.0], [-2.0, 2.0], [1.0, 1.2], [-2.0, -2.0],
                  [-2.0, -0.2], [-0.5, 2.2], [2.0, -1.5], [-0.2, -1.8]]),
        np.array([[0.0, 1.0], [2.0, -2.0], [-1.2, 1.0], [2.0, 2.0],
                  [0.2, -2.0], [-2.0, -1.2], [1.8, 0.2], [-1.8, 2.0]]),
    ]
    j, r, w = (agent.props.index(x) for x in "jrw")
    for heading in (0.0, 2.0):
        for zones in cases:
            state = env.reset_to(jax.random.PRNGKey(0), zones, jnp.zeros(2), jnp.float32(heading))
            t = _table(agent, state)
            assert t[1 + j, r] > t[1 + j, w] + 0.02, (t[1 + j, r], t[1 + j, w])


@pytest.mark.parametrize("args, message", [
    (["--env", "nope=1"], "has no config field 'nope'"),
    (["--env", "start_rooms"], "expected FIELD=VALUE"),
    (["--env", "start_rooms=((1, 0),)"], "not a room without an obstacle"),
    (["nope=1"], "GoalValueConfig has no field 'nope'"),  # overrides after the options
    (["reach_within=-3"], "must be >= 0"),
    (["loss=nope"], "must be one of mse, bce"),
    (["loss=bce", "head=linear"], "loss='bce' needs head='sigmoid'"),
    (["input=nope"], "unknown 𝒱 input 'nope'"),
])
def test_the_refit_answers_bad_settings_in_one_line(args, message, capsys):
    from gcrl_ltl.goal_values import refit

    with pytest.raises(SystemExit):
        refit.main(["ant16rooms_cpu", "--evaluate-only", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert "error:" in err[-1] and message in err[-1]  # the usage, then one error line
    assert not any("Traceback" in line for line in err)


def test_the_refit_refuses_places_for_goals_that_are_not_places(capsys, tmp_path):
    from gcrl_ltl.goal_values import refit

    with pytest.raises(SystemExit):  # the shipped CPU Ant has random goal vectors
        refit.main(["ant16rooms_cpu", "input=goal_places", "--out", str(tmp_path)])
    assert "needs goals that are places" in capsys.readouterr().err.strip().splitlines()[-1]
    assert not list(tmp_path.iterdir())
