"""The label model (data, fit, the reach-avoid rule with it): LetterWorld, and ZoneEnv's
per-colour features."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_mjx
from gcrl_ltl.acting.reach_avoid import reach_avoid
from gcrl_ltl.goal_values import next_labels as NL
from gcrl_ltl.rl import nn

SMALL = NL.NextLabelConfig(num_envs=128, length=50, updates=1000, minibatch_size=512)


@pytest.fixture(scope="module")
def env():
    return envs_mjx.make("letters", agent_centric=True)  # as the shipped agent sees it


def test_collect_labels_every_action_by_stepping_the_env(env):
    obs, labels = NL.collect(env, NL.NextLabelConfig(num_envs=4, length=3), jax.random.key(0))
    assert obs.shape == (12, env.observation_size)
    assert labels.shape == (12, len(env.propositions), env.action_size, 1)
    # the first state of walk 0 is a reset: branch it by hand
    state = env.reset(jax.random.split(jax.random.split(jax.random.key(0), 5)[0], 4)[0])
    assert np.allclose(obs[0], state.obs)
    for a in range(env.action_size):
        assert np.array_equal(labels[0, :, a, 0], env.labels(env.step(state, a)))
    assert labels.sum(axis=1).max() <= 1  # letters are exclusive


def test_each_horizon_labels_what_holding_the_action_enters_within_it(env):
    cfg = NL.NextLabelConfig(num_envs=3, length=6, every=3, horizons=(1, 2, 5),
                             keep_action=0.9)
    obs, labels = NL.collect(env, cfg, jax.random.key(2))
    assert obs.shape[0] == 3 * 2 and labels.shape[-1] == 3  # every 3rd state recorded
    state = env.reset(jax.random.split(jax.random.split(jax.random.key(2), 5)[0], 3)[0])
    for a in range(env.action_size):
        seen, s = [], state
        for _ in range(5):
            s = env.step(s, a)
            seen.append(np.asarray(env.labels(s)))
        for k, h in enumerate(cfg.horizons):
            assert np.array_equal(labels[0, :, a, k], np.any(seen[:h], axis=0))
    # entered within h is entered within every longer horizon
    assert bool((labels[..., :-1] <= labels[..., 1:]).all())


def test_fit_predicts_the_labels_of_fresh_layouts(env):
    params, record = NL.fit_next_labels(env, SMALL, eval_env=envs_mjx.make(
        "letters", layout_split="validation", agent_centric=True))
    assert record["losses"][-1] < record["losses"][0]
    check = record["check"]
    assert check["pairs"] == SMALL.num_envs * SMALL.length * env.action_size
    assert check["wrong_label_sets"] < 0.05 and check["recall"] > 0.9
    obs, _ = NL.collect(env, NL.NextLabelConfig(num_envs=2, length=2), jax.random.key(3))
    p = NL.probabilities(params, obs, len(env.propositions), env.action_size)
    assert p.shape == (4, len(env.propositions), env.action_size, 1)
    assert bool(((p >= 0) & (p <= 1)).all())


def test_an_unfitted_model_is_measured_as_wrong(env):
    """The check can fail: a fresh network's predictions are far from the labels."""
    obs, labels = NL.collect(env, NL.NextLabelConfig(num_envs=16, length=10),
                             jax.random.key(1))
    fresh = jax.tree.map(lambda x: x * 0.0, NL.fit(obs, labels, NL.NextLabelConfig(
        updates=1, minibatch_size=16))[0])
    # all logits 0: probability 0.5 everywhere counts as a positive everywhere
    assert NL.report(fresh, obs, labels)["precision"] < 0.2


# 2 propositions (target a = bit 1, danger b = bit 2), 4 actions. Q cannot tell the move
# onto the danger (action 1) from the move next to it (action 0): the label model can.
Q_NOISY = jnp.array([
    [0.97, 1.02, 0.80, 0.85],  # a: action 1 looks best (a lies behind b)
    [0.95, 0.96, 0.80, 0.82],  # b: actions 0 and 1 both close to b
])
ENTERS = jnp.array([
    [0.0, 0.0, 0.0, 0.0],
    [0.01, 0.99, 0.0, 0.0],    # only action 1 steps onto b
])


def test_the_label_model_blocks_only_the_move_that_enters_the_danger():
    v = jnp.asarray([0.95, 0.99])
    args = (Q_NOISY, v, jnp.int32(1), jnp.int32(0), jnp.int32(2), jnp.int32(0), 0.9)
    exact = reach_avoid(*args, enters=ENTERS)
    assert bool(exact.avoiding) and int(exact.goal_action) == 0
    # Fig. 5 blocks by Q ≥ σ: both moves near b are blocked
    fig5 = reach_avoid(*args)
    assert int(fig5.goal_action) not in (0, 1)


def test_the_label_model_lets_a_free_move_past_a_danger_through():
    enters = ENTERS.at[1, 1].set(0.0)  # nothing enters b: the best move is taken
    d = reach_avoid(Q_NOISY, jnp.asarray([0.95, 0.99]), jnp.int32(1), jnp.int32(0),
                    jnp.int32(2), jnp.int32(0), 0.9, enters=enters)
    assert not bool(d.avoiding) and int(d.goal_action) == 1


def test_a_random_walk_out_of_a_loop_still_enters_no_danger():
    import jax

    # the best move (1) is safe, 2 and 3 enter b: a draw over every move could take them
    enters = ENTERS.at[1, 1].set(0.0).at[1, 2].set(0.99).at[1, 3].set(0.99)
    v = jnp.asarray([0.95, 0.99])
    for seed in range(20):
        d = reach_avoid(Q_NOISY, v, jnp.int32(1), jnp.int32(0), jnp.int32(2), jnp.int32(0),
                        0.9, jax.random.key(seed), temperature=1.0, explore=jnp.bool_(True),
                        enters=enters)
        assert int(d.goal_action) in (0, 1)


def test_of_equally_good_moves_the_one_away_from_the_danger_is_taken():
    q = jnp.array([[0.94, 0.94, 0.80, 0.80],    # a: actions 0 and 1 equally near
                   [0.95, 0.85, 0.80, 0.80]])   # b: action 0 passes next to b
    none = jnp.zeros((2, 4))
    d = reach_avoid(q, jnp.asarray([0.9, 0.9]), jnp.int32(1), jnp.int32(0), jnp.int32(2),
                    jnp.int32(0), 0.9, enters=none, relative=0.94 ** -0.5)
    assert int(d.goal_action) == 1


# Horizons (1, 4, 16) with log-π scores: action 0 is the best move towards a (bit 1).
SCORES = jnp.array([[0.0, -0.1, -3.0, -3.0],    # a
                    [-0.1, -2.0, -3.0, -4.0]])  # b (bit 2): action 0 also heads for b
NOTHING = jnp.zeros((2, 4, 3))


def test_a_move_entering_the_danger_before_the_target_is_blocked_after_it_is_not():
    args = (SCORES, jnp.asarray([0.9, 0.5]), jnp.int32(1), jnp.int32(0), jnp.int32(2),
            jnp.int32(0), 0.92)
    before = NOTHING.at[1, 0, 1:].set(1.0).at[0, 0, 2].set(1.0)  # b within 4, a within 16
    d = reach_avoid(*args, enters=before)
    assert bool(d.avoiding) and int(d.goal_action) == 1 and not bool(d.combined)
    after = NOTHING.at[0, 0, 1:].set(1.0).at[1, 0, 2].set(1.0)  # a within 4, b later
    d = reach_avoid(*args, enters=after)
    assert not bool(d.avoiding) and int(d.goal_action) == 0


def test_a_shield_keeps_fig5s_combined_action_and_adds_the_models_blocking():
    args = (SCORES, jnp.asarray([0.9, 0.95]), jnp.int32(1), jnp.int32(0), jnp.int32(2),
            jnp.int32(0), 0.92)  # V(s, b) ≥ σ: Fig. 5 fires, d = 0
    d = reach_avoid(*args, enters=NOTHING, shield=True)
    assert bool(d.avoiding) and bool(d.combined) and int(d.goal_action) == 1
    d = reach_avoid(*args, enters=NOTHING.at[1, 1].set(1.0), shield=True)  # 1 enters b too
    assert bool(d.combined) and int(d.goal_action) == 2
    # the model sees the free move (0) entering b: the blocked goal action alone
    d = reach_avoid(*args, enters=NOTHING.at[1, 0].set(1.0), shield=True)
    assert bool(d.avoiding) and not bool(d.combined) and int(d.goal_action) == 1
    # without the shield the model replaces Fig. 5: nothing enters b, nothing is avoided
    d = reach_avoid(*args, enters=NOTHING)
    assert not bool(d.avoiding) and int(d.goal_action) == 0
    assert bool(reach_avoid(*args).combined)  # Fig. 5 alone


# A held-out layout (test split, seed 0, episode 222 of the `danger` family of
# scripts/bench_plans.py): c lies behind h, and the Q of the move onto h (0.98) is a
# step below the Q of c (1.04), so the relative rule let the agent step onto h.
BEHIND = ("hi.ff.g", ".d..c.i", ".akch..", "bge....", "..le.jk", "..a.bdj", "l......")
BEHIND_TASK = "F(c | d) & G !h"


@pytest.fixture(scope="module")
def letters_agent():
    from gcrl_ltl.acting.agent import LTLAgent

    return LTLAgent.load("letters")


def test_the_shipped_agent_has_a_label_model(letters_agent):
    assert letters_agent.blocks_exactly
    assert not letters_agent.without_label_model().blocks_exactly


def test_a_danger_in_front_of_the_target_is_gone_around(letters_agent):
    env = letters_agent.env
    layout = jnp.asarray(env.parse_layout(BEHIND))
    state = jax.vmap(env.make_state)(layout[None], jnp.asarray([[2, 5]], jnp.int32))
    runs = {name: agent.run_tasks([BEHIND_TASK], seed=0, timeout=75, initial_state=state)
            for name, agent in (("exact", letters_agent),
                                ("fig5", letters_agent.without_label_model()))}
    assert bool(runs["exact"].success[0])
    assert int(runs["exact"].steps[0]) == 2  # up, then left onto c
    assert int(runs["fig5"].verdicts[0]) == -1  # the Q rule steps onto h


def test_discrete_agents_get_one_over_primitives_only_with_several_steps():
    from gcrl_ltl.training import config as C

    assert NL.applies("letters", C.get_preset("letters").env)
    zones = C.get_preset("zones")
    assert NL.applies("zones", zones.env, zones.next_labels)  # horizons up to 16 steps
    one_step = C.replace(zones, **{"next_labels.horizons": (1,)})
    assert not NL.applies("zones", one_step.env, one_step.next_labels)
    off = C.replace(zones, **{"next_labels.enabled": False})
    assert not NL.applies("zones", off.env, off.next_labels)
    assert not NL.applies("ant16rooms", C.get_preset("ant16rooms").env)  # continuous


def test_the_refit_refuses_an_agent_that_would_not_use_it(capsys):
    with pytest.raises(SystemExit) as e:
        NL.main(["zones", "horizons=1", "--evaluate-only"])
    assert e.value.code == 2
    assert "over primitive skills only with horizons above 1 step" in capsys.readouterr().err


def test_zone_features_are_the_robot_sensors_and_one_colours_lidar():
    from envs_mjx.zones import PROPOSITIONS, SENSOR_SIZE, zone_proposition_sensors

    obs = jnp.arange(2 * 76, dtype=jnp.float32).reshape(2, 76)
    f = zone_proposition_sensors(obs)
    assert f.shape == (2, len(PROPOSITIONS), SENSOR_SIZE + 16)
    for c in range(len(PROPOSITIONS)):
        assert np.array_equal(f[1, c, :SENSOR_SIZE], obs[1, :SENSOR_SIZE])
        assert np.array_equal(f[1, c, SENSOR_SIZE:], obs[1, SENSOR_SIZE + 16 * c:
                                                           SENSOR_SIZE + 16 * (c + 1)])
    with pytest.raises(ValueError, match="declares no proposition_sensors"):
        NL.model_sensors("letters", NL.NextLabelConfig(per_proposition=True))


def test_a_per_proposition_model_predicts_each_proposition_from_its_own_features():
    """One network for every proposition: a proposition's prediction changes only with
    its own features (and the shared ones)."""
    from envs_mjx.zones import zone_proposition_sensors as sensors

    params = nn.init(jax.random.key(0), (28, 8, 4 * 2))
    obs = jax.random.normal(jax.random.key(1), (3, 76))
    p = NL.probabilities(params, obs, 4, 4, sensors=sensors)
    assert p.shape == (3, 4, 4, 2)
    moved = obs.at[:, 12 + 16:12 + 32].add(1.0)  # the second colour's lidar only
    q = NL.probabilities(params, moved, 4, 4, sensors=sensors)
    assert np.allclose(p[:, [0, 2, 3]], q[:, [0, 2, 3]])
    assert not np.allclose(p[:, 1], q[:, 1])


@pytest.mark.parametrize("args, message", [
    (["letters", "updates=-1"], "next_labels.updates = -1: must be > 0"),
    (["letters", "updates=abc"], "expected an integer"),
    (["letters", "nosuch=1"], "has no field 'nosuch'"),
    (["no-such-agent"], "no checkpoint 'no-such-agent'"),
    (["letters", "--out", "/proc/no/such/dir"], "--out = '/proc/no/such/dir': cannot write"),
    (["letters", "per_proposition=true"], "letters declares no proposition_sensors"),
    (["zones", "horizons=1,2", "--evaluate-only"], "measures the model as it was fitted"),
])
def test_the_refit_cli_answers_bad_input_in_one_line(args, message, capsys):
    with pytest.raises(SystemExit) as e:
        NL.main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and message in err[-1] and "Traceback" not in "".join(err)
