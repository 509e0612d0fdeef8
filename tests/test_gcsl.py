"""GCSL (Alg. 2): relabelling, the goal graph, the replay buffer, and a small learning test."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.sparse.csgraph import floyd_warshall as scipy_floyd_warshall
from toy_envs import GridWalk

from gcrl_ltl.goal_values.values import goal_value_table, policy_log_probs_all_goals, q_all_goals
from gcrl_ltl.rl import nn
from gcrl_ltl.rl.networks import init_params, make_networks
from gcrl_ltl.rl.ppo import PPOConfig
from gcrl_ltl.training.gcsl import Batch, GCSLConfig, gcsl_loss, make_gcsl_trainer
from gcrl_ltl.training.gcsl_data import (
    UNCENSORED,
    Steps,
    buffer_init,
    buffer_insert,
    hindsight_targets,
    relabel,
    sample_indices,
    sample_rows,
)
from gcrl_ltl.training.goal_graph import floyd_warshall, graph_step, plan_episode

A, B, C = 0, 1, 2


def _labels(rows, p=3):
    out = np.zeros((len(rows), p), bool)
    for t, props in enumerate(rows):
        out[t, list(props)] = True
    return out


def _hand_made_collection():
    """Two envs, 6 steps, next-state labels over props (a, b, c).

    env 0: one episode. env 1: terminates at step 2, is truncated at step 4, then a
    third episode starts at step 5.
    """
    env0 = _labels([(), (A,), (), (B,), (A,), ()])
    env1 = _labels([(C,), (), (A,), (C,), (B,), (A,)])
    next_labels = np.stack([env0, env1], axis=1)  # [T, N, P]
    term = np.zeros((6, 2), np.float32)
    trunc = np.zeros((6, 2), np.float32)
    term[2, 1] = 1.0
    trunc[4, 1] = 1.0
    return next_labels, term, trunc


def test_relabelling_gives_the_first_later_occurrences_within_each_episode():
    next_labels, term, trunc = _hand_made_collection()
    rel = relabel(jnp.asarray(next_labels), jnp.asarray(term), jnp.asarray(trunc))
    reach = np.asarray(rel.reach_in)
    tuples = {(int(t), int(n), int(g), int(reach[t, n, g])) for t, n, g in np.argwhere(reach > 0)}
    # (t, env, g, h): g holds at s_{t+h} and at no state between
    expected = {
        (0, 0, A, 2), (0, 0, B, 4), (1, 0, A, 1), (1, 0, B, 3), (2, 0, A, 3), (2, 0, B, 2),
        (3, 0, A, 2), (3, 0, B, 1), (4, 0, A, 1),
        # env 1, episode [0, 2] (terminated): c at s_1, a at s_3
        (0, 1, C, 1), (0, 1, A, 3), (1, 1, A, 2), (2, 1, A, 1),
        # episode [3, 4] (truncated): c, then b; the a at step 5 is another episode's
        (3, 1, C, 1), (3, 1, B, 2), (4, 1, B, 1),
        (5, 1, A, 1),
    }
    assert tuples == expected
    np.testing.assert_array_equal(rel.seg_start, [[0, 0], [0, 0], [0, 0], [0, 3], [0, 3],
                                                  [0, 5]])
    left = np.asarray(rel.left)
    np.testing.assert_array_equal(left[:, 0], [6, 5, 4, 3, 2, 1])
    assert (left[:3, 1] >= UNCENSORED).all()  # terminated: its zeros are exact
    np.testing.assert_array_equal(left[3:, 1], [2, 1, 1])
    # stored later states of the same episode (none after an episode's or the data's end)
    np.testing.assert_array_equal(rel.ahead, [[5, 2], [4, 1], [3, 0], [2, 1], [1, 0],
                                              [0, 0]])

    targets, mask = hindsight_targets(rel.reach_in, rel.left, gamma=0.5, censor_horizon=2)
    targets, mask = np.asarray(targets), np.asarray(mask)
    np.testing.assert_allclose(targets[0, 0], [0.5, 0.125, 0.0])  # gamma^(h - 1)
    np.testing.assert_allclose(targets[3, 1], [0.0, 0.5, 1.0])
    # zeros are kept where >= 2 steps follow or the episode terminated, dropped at the ends
    np.testing.assert_array_equal(mask[:, 0, C], [True] * 5 + [False])
    np.testing.assert_array_equal(mask[:, 1, C], [True, True, True, True, False, False])
    assert mask[reach > 0].all()
    _, all_zeros = hindsight_targets(rel.reach_in, rel.left, 0.5)
    assert np.asarray(all_zeros).all()


def test_minibatch_indices_respect_relabelled_goals_and_episode_bounds():
    next_labels, term, trunc = _hand_made_collection()
    rel = relabel(jnp.asarray(next_labels), jnp.asarray(term), jnp.asarray(trunc))
    labels = np.concatenate([np.zeros((1, 2, 3), bool), next_labels[:-1]])  # L(s_t)
    labels[3, 1] = labels[5, 1] = False  # first states after the resets: unknown
    steps = Steps(jnp.zeros((6, 2, 1)), jnp.zeros((6, 2), jnp.int32), jnp.asarray(labels),
                  rel.reach_in, rel.left, rel.seg_start, rel.ahead,
                  jnp.ones((6, 2), bool))
    buf = buffer_insert(buffer_init(4, 6, 1, 3), steps)
    sample = jax.jit(sample_indices, static_argnums=(2, 3, 4, 5))
    idx = sample(jax.random.key(0), buf, 4, 64, 32, 0.5, 0)
    idx = jax.tree.map(lambda x: np.asarray(x).reshape(-1), idx)
    assert not idx.pi_achieved.any()  # no achieved-goal tuples unless asked
    assert idx.pi_valid.all() and set(idx.pi_slot) == {0, 1} and set(idx.v_slot) == {0, 1}
    reach = np.asarray(rel.reach_in)
    assert (reach[idx.pi_t, idx.pi_slot, idx.pi_goal] > 0).all()
    assert labels[idx.gv_t, idx.gv_slot, idx.gv_from].all()
    seg = np.asarray(rel.seg_start)[idx.gv_t, idx.gv_slot]
    assert ((seg <= idx.gv_j) & (idx.gv_j <= idx.gv_t)).all()
    assert (idx.gv_j == seg).mean() > 0.4  # j0_fraction: the episode's first state
    assert reach[idx.pi_t, idx.pi_slot, idx.pi_goal].max() == 4
    short = jax.tree.map(lambda x: np.asarray(x).reshape(-1),
                         sample(jax.random.key(0), buf, 4, 64, 32, 0.5, 2))
    h = reach[short.pi_t, short.pi_slot, short.pi_goal]
    assert set(h) == {1, 2}  # max_hindsight = 2


def test_achieved_goal_tuples_take_a_later_state_of_the_same_episode():
    next_labels, term, trunc = _hand_made_collection()
    rel = relabel(jnp.asarray(next_labels), jnp.asarray(term), jnp.asarray(trunc))
    labels = np.concatenate([np.zeros((1, 2, 3), bool), next_labels[:-1]])
    steps = Steps(jnp.zeros((6, 2, 1)), jnp.zeros((6, 2), jnp.int32), jnp.asarray(labels),
                  rel.reach_in, rel.left, rel.seg_start, rel.ahead,
                  jnp.ones((6, 2), bool))
    buf = buffer_insert(buffer_init(4, 6, 1, 3), steps)
    sample = jax.jit(sample_indices, static_argnums=(2, 3, 4, 5, 6, 7))
    ahead, seg = np.asarray(rel.ahead), np.asarray(rel.seg_start)
    for max_h in (0, 2):
        idx = jax.tree.map(lambda x: np.asarray(x).reshape(-1),
                           sample(jax.random.key(1), buf, 4, 256, 32, 0.5, max_h, 0.75))
        ach = idx.pi_achieved
        assert 0.4 < ach.mean() < 0.75  # 0.75 of the rows, less those with nothing later
        t, n, f = idx.pi_t[ach], idx.pi_slot[ach], idx.pi_future[ach]
        h = f - t
        assert (h >= 1).all() and (h <= ahead[t, n]).all()
        assert (seg[f, n] == seg[t, n]).all()  # never past the episode's end
        if max_h:
            assert set(h) == {1, 2}
        else:
            assert h.max() == 5
        assert idx.pi_valid.all()
        # the others are proposition tuples, as without achieved goals
        reach = np.asarray(rel.reach_in)
        assert (reach[idx.pi_t[~ach], idx.pi_slot[~ach], idx.pi_goal[~ach]] > 0).all()
        assert (idx.v_future == idx.v_t).all()  # no achieved-goal values asked for


def test_decision_tuples_imitate_only_the_actions_the_policy_drew():
    next_labels, term, trunc = _hand_made_collection()
    rel = relabel(jnp.asarray(next_labels), jnp.asarray(term), jnp.asarray(trunc))
    labels = np.concatenate([np.zeros((1, 2, 3), bool), next_labels[:-1]])
    decided = np.zeros((6, 2), bool)
    decided[[0, 2], 0] = decided[[1, 3], 1] = True  # the other actions were repeated
    steps = Steps(jnp.zeros((6, 2, 1)), jnp.zeros((6, 2), jnp.int32), jnp.asarray(labels),
                  rel.reach_in, rel.left, rel.seg_start, rel.ahead, jnp.asarray(decided))
    buf = buffer_insert(buffer_init(4, 6, 1, 3), steps)
    sample = jax.jit(sample_indices, static_argnums=tuple(range(2, 11)))
    for achieved in (0.0, 0.75):
        every = jax.tree.map(lambda x: np.asarray(x).reshape(-1),
                             sample(jax.random.key(2), buf, 4, 256, 32, 0.5, 0, achieved,
                                    False, 0, False))
        drawn = jax.tree.map(lambda x: np.asarray(x).reshape(-1),
                             sample(jax.random.key(2), buf, 4, 256, 32, 0.5, 0, achieved,
                                    False, 0, True))
        assert not decided[every.pi_t, every.pi_slot].all()  # the test can tell them apart
        ok = drawn.pi_valid
        assert ok.mean() > 0.9 and decided[drawn.pi_t[ok], drawn.pi_slot[ok]].all()
        reach = np.asarray(rel.reach_in)
        prop = ok & ~drawn.pi_achieved
        assert (reach[drawn.pi_t[prop], drawn.pi_slot[prop], drawn.pi_goal[prop]] > 0).all()
        assert (drawn.v_t == every.v_t).all()  # the critic's rows are every step's


def _hand_made_buffer():
    """The hand-made collection relabelled and stored: ``(Relabelled, ReplayBuffer)``."""
    next_labels, term, trunc = _hand_made_collection()
    rel = relabel(jnp.asarray(next_labels), jnp.asarray(term), jnp.asarray(trunc))
    steps = Steps(jnp.zeros((6, 2, 1)), jnp.zeros((6, 2), jnp.int32),
                  jnp.asarray(next_labels), rel.reach_in, rel.left, rel.seg_start, rel.ahead,
                  jnp.ones((6, 2), bool))
    return rel, buffer_insert(buffer_init(4, 6, 1, 3), steps)


def test_achieved_goal_value_rows_take_any_later_state_of_the_same_episode():
    rel, buf = _hand_made_buffer()
    sample = jax.jit(sample_indices, static_argnums=(2, 3, 4, 5, 6, 7, 8))
    plain = sample(jax.random.key(1), buf, 4, 256, 32, 0.5, 2, 0.0, False)
    idx = jax.tree.map(lambda x: np.asarray(x).reshape(-1),
                       sample(jax.random.key(1), buf, 4, 256, 32, 0.5, 2, 0.0, True))
    for name, value in plain._asdict().items():  # the other draws do not change
        if name != "v_future":
            np.testing.assert_array_equal(np.asarray(value).reshape(-1), getattr(idx, name))
    ahead, seg = np.asarray(rel.ahead), np.asarray(rel.seg_start)
    t, n, f = idx.v_t, idx.v_slot, idx.v_future
    none_later = ahead[t, n] == 0
    assert none_later.any() and (f[none_later] == t[none_later]).all()
    h = (f - t)[~none_later]
    assert (h >= 1).all() and (h <= ahead[t, n][~none_later]).all()
    assert h.max() == 5  # max_hindsight bounds the policy tuples only
    assert (seg[f, n] == seg[t, n]).all()


def test_critic_rows_may_regress_a_few_distinct_goals_each():
    rel, buf = _hand_made_buffer()
    sample = jax.jit(sample_indices, static_argnums=(2, 3, 4, 5, 6, 7, 8, 9))
    plain = sample(jax.random.key(1), buf, 4, 256, 32, 0.5, 0, 0.0, False, 0)
    idx = sample(jax.random.key(1), buf, 4, 256, 32, 0.5, 0, 0.0, False, 2)
    assert plain.v_goals is None
    for name, value in plain._asdict().items():  # the other draws do not change
        if name != "v_goals":
            np.testing.assert_array_equal(value, getattr(idx, name))
    goals = np.asarray(idx.v_goals)
    assert goals.shape == (4, 256, 2)
    assert (goals[..., 0] != goals[..., 1]).all() and goals.min() == 0 and goals.max() == 2
    pairs = np.bincount(np.sort(goals, -1).reshape(-1, 2) @ [3, 1], minlength=9)
    assert (pairs[[1, 2, 5]] > 250).all()  # each of the 3 pairs about a third of 1024


def test_floyd_warshall_matches_scipy_and_its_hops_follow_shortest_paths():
    rng = np.random.default_rng(0)
    cost = rng.uniform(0.1, 3.0, (7, 7))
    cost[rng.uniform(size=(7, 7)) < 0.5] = np.inf
    cost[:, 6] = cost[6, :] = np.inf  # an isolated node
    dist, hop = map(np.asarray, floyd_warshall(jnp.asarray(cost, jnp.float32)))
    ref = scipy_floyd_warshall(np.where(np.isfinite(cost), cost, 0.0))
    np.testing.assert_allclose(dist, ref, rtol=1e-5)
    for i in range(7):
        for j in range(7):
            if not np.isfinite(ref[i, j]):
                assert hop[i, j] == -1
                continue
            node, total = i, 0.0
            while node != j:  # walking the hops costs the shortest distance
                total += cost[node, hop[node, j]]
                node = hop[node, j]
            np.testing.assert_allclose(total, ref[i, j], rtol=1e-5)
    # batched over leading axes
    batched = floyd_warshall(jnp.stack([jnp.asarray(cost, jnp.float32)] * 2))[0]
    np.testing.assert_allclose(batched[1], dist)


def test_graph_plan_goes_to_the_node_closest_to_the_goal_by_the_cheapest_path():
    # table rows: start (critic V(s0, .)) then 𝒱(s0, g_i, .); columns: goals a, b, c
    table = jnp.array([[0.2, 0.9, 0.1],
                       [1.0, 0.3, 0.9],
                       [0.9, 1.0, 0.5],
                       [0.5, 0.5, 1.0]])
    nodes = jnp.array([True, True, False])  # a and b reached in training, c not
    plan_episode_, graph_step_ = jax.jit(plan_episode), jax.jit(graph_step)
    plan = plan_episode_(table, nodes, jnp.asarray(C))
    assert int(plan.target) == 1 + A  # 𝒱(a -> c) = 0.9 beats b (0.5) and the start (0.1)
    # start -> a: direct -log 0.2 = 1.61; via b: -log 0.9 - log 0.9 = 0.21
    assert int(plan.hop[0]) == 1 + B
    np.testing.assert_allclose(plan.dist[0], -2 * np.log(0.9), rtol=1e-5)
    last, at_target, hop_goal = graph_step_(plan, jnp.asarray(0), jnp.zeros(3, bool), nodes)
    assert (int(last), bool(at_target), int(hop_goal)) == (0, False, B)
    # c holds, but it is not a graph node: ignored; b holds: from b the next hop is a
    last, at_target, hop_goal = graph_step_(plan, last, jnp.array([False, True, True]), nodes)
    assert (int(last), bool(at_target), int(hop_goal)) == (1 + B, False, A)
    last, at_target, _ = graph_step_(plan, last, jnp.array([True, False, False]), nodes)
    assert (int(last), bool(at_target)) == (1 + A, True)
    # a goal already in the graph is its own g'
    assert int(plan_episode_(table, nodes, jnp.asarray(B)).target) == 1 + B


def _trajectories(*values, t=2, p=2):
    """One trajectory per value, every field filled with it: Steps [t, len(values), ...]."""
    v = jnp.asarray(values, jnp.int32)
    full = lambda *shape: jnp.broadcast_to(v.reshape(1, -1, *[1] * len(shape)),  # noqa: E731
                                           (t, len(values), *shape))
    return Steps(full(1).astype(jnp.float32), full(), jnp.zeros((t, len(values), p), bool),
                 full(p), full(), full(), full(), full() > 0)


def test_replay_buffer_ring_wraps_and_samples_only_filled_slots():
    insert, sample = jax.jit(buffer_insert), jax.jit(sample_rows, static_argnums=2)
    buf = buffer_init(capacity=3, horizon=2, base_size=1, num_props=2)
    buf = insert(buf, _trajectories(1, 2))
    assert (int(buf.ptr), int(buf.size)) == (2, 2)
    t, slot = sample(jax.random.key(0), buf, 1000)
    assert set(np.asarray(slot)) == {0, 1} and set(np.asarray(t)) == {0, 1}
    buf = insert(buf, _trajectories(3, 4))
    assert (int(buf.ptr), int(buf.size)) == (1, 3)
    # slots 0, 1 got trajectories 1, 2; then 3 went to slot 2 and 4 wrapped onto slot 0
    np.testing.assert_array_equal(buf.data.action[0], [4, 2, 3])
    np.testing.assert_array_equal(buf.data.base_obs[1, :, 0], [4.0, 2.0, 3.0])
    np.testing.assert_array_equal(buf.data.reach_in[0, :, 1], [4, 2, 3])
    assert set(np.asarray(sample(jax.random.key(1), buf, 1000)[1])) == {0, 1, 2}
    with pytest.raises(ValueError, match="cannot insert"):
        buffer_insert(buf, _trajectories(5, 6, 7, 8))


def test_gcsl_loss_by_hand():
    base_size, n_goals, n_act = 3, 2, 4
    gv = jnp.eye(n_goals)
    nets = make_networks(base_size + n_goals, n_act, True,
                         PPOConfig(policy_hidden=(5,), value_hidden=(5,), q_hidden=(5,)))
    params = init_params(nets, jax.random.key(0))
    params["policy"][-1]["w"] = params["policy"][-1]["w"] * 100.0  # a non-uniform policy
    rng = np.random.default_rng(0)
    base = rng.normal(size=(4, base_size)).astype(np.float32)
    goal, action = np.array([0, 1, 1, 0]), np.array([3, 0, 2, 1])
    valid = np.array([True, True, False, True])
    target = np.array([[1.0, 0.0], [0.9, 0.0], [0.0, 0.81], [0.0, 0.0]], np.float32)
    mask = np.array([[True, True], [True, False], [True, True], [False, False]])
    obs = np.concatenate([base, np.eye(n_goals)[goal]], -1)
    batch = Batch(jnp.asarray(obs), jnp.asarray(action), jnp.asarray(valid), jnp.asarray(base),
                  jnp.asarray(action), jnp.asarray(target), jnp.asarray(mask))
    total, info = jax.jit(gcsl_loss, static_argnums=2)(params, batch, nets, gv)
    logp = np.asarray(jax.nn.log_softmax(nn.apply(params["policy"], jnp.asarray(obs))))
    nll = -np.mean(logp[np.arange(4), action][valid])
    v = np.zeros((4, n_goals))
    q = np.zeros((4, n_goals))
    for g in range(n_goals):
        obs_g = jnp.asarray(np.concatenate([base, np.tile(np.eye(n_goals)[g], (4, 1))], -1))
        v[:, g] = np.asarray(nn.apply(params["value"], obs_g))[:, 0]
        q[:, g] = np.asarray(nn.apply(params["q"], obs_g))[np.arange(4), action]
    v_loss = 0.5 * np.mean(np.square(v - target)[mask])
    q_loss = 0.5 * np.mean(np.square(q - target)[mask])
    np.testing.assert_allclose([info.policy_nll, info.value, info.q], [nll, v_loss, q_loss],
                               rtol=1e-4)
    np.testing.assert_allclose(total, nll + v_loss + q_loss, rtol=1e-4)
    assert nll > 0.1
    # achieved-goal rows: the same networks on (s_t, achieved goal), weighted
    ach_obs = np.concatenate([base, rng.uniform(size=(4, n_goals))], -1).astype(np.float32)
    ach_target = np.array([0.9, 0.5, 0.3, 1.0], np.float32)
    ach_mask = np.array([True, False, True, True])
    batch = batch._replace(ach_obs=jnp.asarray(ach_obs), ach_target=jnp.asarray(ach_target),
                           ach_mask=jnp.asarray(ach_mask))
    _, info = jax.jit(gcsl_loss, static_argnums=(2, 4, 5))(params, batch, nets, gv, "relu", 0.5)
    v_ach = np.asarray(nn.apply(params["value"], jnp.asarray(ach_obs)))[:, 0]
    q_ach = np.asarray(nn.apply(params["q"], jnp.asarray(ach_obs)))[np.arange(4), action]
    np.testing.assert_allclose(
        [info.value, info.q],
        [v_loss + 0.25 * np.mean(np.square(v_ach - ach_target)[ach_mask]),
         q_loss + 0.25 * np.mean(np.square(q_ach - ach_target)[ach_mask])], rtol=1e-4)
    # each critic row with goals of its own: row r regresses goals v_goals[r]
    v_goals = np.array([[1], [0], [1], [1]])
    sub = Batch(batch.pi_obs, batch.pi_action, batch.pi_valid, batch.v_base, batch.v_action,
                jnp.asarray(np.take_along_axis(target, v_goals, 1)),
                jnp.asarray(np.take_along_axis(mask, v_goals, 1)), jnp.asarray(v_goals))
    _, info = jax.jit(gcsl_loss, static_argnums=2)(params, sub, nets, gv)
    pick = lambda x: np.take_along_axis(x, v_goals, 1)  # noqa: E731
    m = pick(mask)
    np.testing.assert_allclose(
        [info.value, info.q], [0.5 * np.mean(np.square(pick(v) - pick(target))[m]),
                               0.5 * np.mean(np.square(pick(q) - pick(target))[m])], rtol=1e-4)


# ----------------------------------------------------------------------------- learning

HORIZON = 10
HIDDEN = (64, 64)


def _letters_goal_env():
    """A 5x5 LetterWorld with 4 letters, goal-conditioned, 10-step episodes."""
    import envs_mjx
    from gcrl_ltl.goal_values.goals import GoalEnv

    base = envs_mjx.make("letters", grid_size=5, num_letters=4, copies=1, agent_centric=True,
                         pool_size=256)
    return GoalEnv(base, HORIZON, on_reach="resample")


@pytest.fixture(scope="module")
def letters_run():
    """GCSL with the goal graph on a 5x5 LetterWorld with 4 letters, 10-step episodes."""
    env = _letters_goal_env()
    cfg = GCSLConfig(num_envs=64, horizon=HORIZON, total_steps=64 * HORIZON * 100,
                     buffer_size=64 * HORIZON * 10, epochs=2, minibatch_size=128, lr=2e-3,
                     gamma=0.9, policy_hidden=HIDDEN, value_hidden=HIDDEN, q_hidden=HIDDEN,
                     goal_value_hidden=HIDDEN)
    trainer = make_gcsl_trainer(env, cfg)
    ts = trainer.init(jax.random.key(0))
    history = []
    for _ in range(cfg.num_updates):
        ts, m = trainer.update(ts)
        history.append(jax.device_get(m))
    return env, trainer, ts, history


def test_gcsl_learns_to_reach_goals_far_better_than_the_random_policy(letters_run):
    _, _, _, hist = letters_run
    # the first collection runs the initial, near-uniform policy: a random walk
    random_rate = float(hist[0].success_rate)
    final_rate = np.mean([float(m.success_rate) for m in hist[-5:]])
    assert random_rate < 0.45
    assert final_rate > 0.8 and final_rate > random_rate + 0.4
    assert float(hist[-1].loss.policy_nll) < float(hist[0].loss.policy_nll) - 0.3
    assert int(hist[-1].graph_size) == 4
    # the graph is travelled and its targets g' are reached
    assert float(hist[-1].graph_fraction) > 0.05
    assert np.mean([float(m.target_rate) for m in hist[-5:]]) > 0.7
    for m in hist:
        assert all(np.isfinite(np.asarray(x)).all() for x in jax.tree.leaves(m))


def test_buffer_rows_are_relabelled_from_the_collected_labels(letters_run):
    _, _, ts, _ = letters_run
    d = jax.device_get(ts.buffer.data)
    assert int(ts.buffer.size) == ts.buffer.capacity
    # no episode ends before the horizon (resample mode), so L(s_{t+1}) is the next row's
    np.testing.assert_array_equal(d.reach_in[:-1] == 1, d.labels[1:])
    later = d.reach_in[:-1] > 1
    np.testing.assert_array_equal(d.reach_in[:-1][later], d.reach_in[1:][later] + 1)
    assert (d.seg_start == 0).all()


def test_params_have_the_layout_the_ltl_agent_reads(letters_run):
    env, trainer, ts, _ = letters_run
    assert set(ts.params) == {"policy", "value", "q", "goal_value"}
    gv = env.goal_vectors

    @jax.jit
    def read(params, base):
        obs = env.goal_observation(base, jnp.array([2]))
        return (goal_value_table(params["value"], params["goal_value"], base, gv),
                q_all_goals(params["q"], base, gv),
                policy_log_probs_all_goals(params["policy"], base, gv),
                jax.nn.log_softmax(trainer.nets.policy.apply(params["policy"], obs)))

    table, q, logp, logp_2 = read(ts.params, ts.buffer.data.base_obs[0, :1])
    assert table.shape == (1, 5, 4) and bool(jnp.isfinite(table).all())
    assert q.shape == (1, 4, 4)
    np.testing.assert_allclose(jnp.exp(logp).sum(-1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(logp_2, logp[:, 2], rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("persistence", [0.0, 0.5, 1.0])
def test_collection_repeats_the_previous_action_with_the_persistence_probability(persistence):
    from gcrl_ltl.training.gcsl import collect

    env = _letters_goal_env()
    cfg = GCSLConfig(num_envs=256, horizon=HORIZON, policy_hidden=HIDDEN, value_hidden=HIDDEN,
                     q_hidden=HIDDEN, goal_value_hidden=HIDDEN, action_persistence=persistence)
    trainer = make_gcsl_trainer(env, cfg)
    params = trainer.init(jax.random.key(0)).params
    tr, _ = jax.jit(lambda rng: collect(env, trainer.nets, params, jnp.zeros((4,), bool), rng,
                                        cfg.num_envs, HORIZON, 0, cfg.activation, persistence)
                    )(jax.random.key(1))
    action = np.asarray(tr.action)  # [T, N]
    same = (action[1:] == action[:-1]).mean()
    # the initial policy is near-uniform over the 4 moves: 1/4 of the draws repeat anyway
    expected = persistence + (1.0 - persistence) * 0.25
    assert abs(same - expected) < 0.03
    assert len(np.unique(action[0])) == 4  # the first step is always sampled
    decided = np.asarray(tr.decided)
    assert decided[0].all() and abs((1.0 - decided[1:].mean()) - persistence) < 0.03
    assert (action[1:][~decided[1:]] == action[:-1][~decided[1:]]).all()  # repeated ones


# ----------------------------------------------------------------------------- achieved goals


def test_goal_env_in_an_achieved_goal_space():
    from gcrl_ltl.goal_values.goals import GoalEnv

    env = GoalEnv(GridWalk(), 30, goal_space="achieved")
    np.testing.assert_allclose(env.goal_vectors, [[0, 0], [1, 0], [0, 1], [1, 1]])
    obs = jnp.array([[0.25, 0.5], [1.0, 1.0]])  # any point of the goal space
    np.testing.assert_allclose(env.achieved_goal(obs), obs)
    np.testing.assert_allclose(env.vector_observation(obs[0], jnp.array([0.5, 0.75])),
                               [0.25, 0.5, 0.5, 0.75])
    np.testing.assert_allclose(env.goal_observation(obs[0], 3), [0.25, 0.5, 1.0, 1.0])
    with pytest.raises(ValueError, match="no achieved-goal space"):
        GoalEnv(_letters_goal_env().env, 10, goal_space="achieved")
    with pytest.raises(ValueError, match="goal_space must be one of"):
        GoalEnv(GridWalk(), 30, goal_space="states")
    with pytest.raises(ValueError, match="needs GoalEnv"):
        GoalEnv(GridWalk(), 30).achieved_goal(obs)
    for name in ("achieved_goals", "achieved_values"):
        with pytest.raises(ValueError, match=f"{name} > 0"):
            make_gcsl_trainer(GoalEnv(GridWalk(), 30), GCSLConfig(horizon=30, **{name: 1.0}))


def test_gcsl_with_achieved_goals_learns_from_every_state():
    # From the grid's middle a corner is 12-16 moves away: a random walk of 40 steps seldom
    # gets there, so few steps are relabelled with a corner; every step has later states.
    from gcrl_ltl.goal_values.goals import GoalEnv

    env = GoalEnv(GridWalk(), 40, on_reach="resample", goal_space="achieved")
    rates = {}
    for share in (0.0, 1.0):
        cfg = GCSLConfig(num_envs=32, horizon=40, total_steps=32 * 40 * 30,
                         buffer_size=32 * 40 * 10, epochs=2, minibatch_size=128, lr=2e-3,
                         gamma=0.9, max_hindsight=12, achieved_goals=share, use_graph=False,
                         policy_hidden=HIDDEN, value_hidden=HIDDEN, q_hidden=HIDDEN,
                         goal_value_hidden=HIDDEN)
        trainer = make_gcsl_trainer(env, cfg)
        ts = trainer.init(jax.random.key(0))
        hist = []
        for _ in range(cfg.num_updates):
            ts, m = trainer.update(ts)
            hist.append(float(m.success_rate))
        rates[share] = (hist[0], np.mean(hist[-5:]))
    assert rates[1.0][0] < 0.5  # the first collection is a random walk
    assert rates[1.0][1] > 0.9, rates
    assert rates[1.0][1] > rates[0.0][1] + 0.1, rates


def test_achieved_goal_values_rank_places_by_how_far_they_are():
    # The critic on achieved goals values any place of the grid, the corner propositions'
    # alone only the corners: from cells inside the grid, V(s, g) of places inside it (away
    # from the corners it was regressed on) must fall with the number of moves between them.
    from scipy.stats import spearmanr

    from gcrl_ltl.goal_values.goals import GoalEnv

    env = GoalEnv(GridWalk(), 40, on_reach="resample", goal_space="achieved")
    rng = np.random.default_rng(0)
    cell, place = rng.integers(3, 12, (1000, 2)), rng.integers(3, 12, (1000, 2))
    moves = np.abs(cell - place).sum(-1)
    obs = env.vector_observation(jnp.asarray(cell / 14.0, jnp.float32),
                                 jnp.asarray(place / 14.0, jnp.float32))
    corr = {}
    for weight in (0.0, 1.0):
        cfg = GCSLConfig(num_envs=32, horizon=40, total_steps=32 * 40 * 20,
                         buffer_size=32 * 40 * 10, epochs=2, minibatch_size=128, lr=2e-3,
                         gamma=0.9, max_hindsight=12, achieved_goals=1.0,
                         achieved_values=weight, use_graph=False, policy_hidden=HIDDEN,
                         value_hidden=HIDDEN, q_hidden=HIDDEN, goal_value_hidden=HIDDEN)
        trainer = make_gcsl_trainer(env, cfg)
        ts = trainer.init(jax.random.key(0))
        for _ in range(cfg.num_updates):
            ts, _ = trainer.update(ts)
        v = np.asarray(nn.apply(ts.params["value"], obs))[:, 0]
        corr[weight] = spearmanr(v, -moves).statistic
    assert corr[1.0] > 0.85, corr  # measured: 0.91 against 0.76 without
    assert corr[1.0] > corr[0.0] + 0.1, corr
