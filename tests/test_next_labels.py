"""The one-step label model (data, fit, the reach-avoid rule with it) on LetterWorld."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_mjx
from gcrl_ltl.acting.reach_avoid import reach_avoid
from gcrl_ltl.goal_values import next_labels as NL

SMALL = NL.NextLabelConfig(num_envs=128, length=50, updates=1000, minibatch_size=512)


@pytest.fixture(scope="module")
def env():
    return envs_mjx.make("letters", agent_centric=True)  # as the shipped agent sees it


def test_collect_labels_every_action_by_stepping_the_env(env):
    obs, labels = NL.collect(env, 4, 3, jax.random.key(0))
    assert obs.shape == (12, env.observation_size)
    assert labels.shape == (12, len(env.propositions), env.action_size)
    # the first state of walk 0 is a reset: branch it by hand
    state = env.reset(jax.random.split(jax.random.split(jax.random.key(0))[0], 4)[0])
    assert np.allclose(obs[0], state.obs)
    for a in range(env.action_size):
        assert np.array_equal(labels[0, :, a], env.labels(env.step(state, a)))
    assert labels.sum(axis=1).max() <= 1  # letters are exclusive


def test_fit_predicts_the_labels_of_fresh_layouts(env):
    params, record = NL.fit_next_labels(env, SMALL, eval_env=envs_mjx.make(
        "letters", layout_split="validation", agent_centric=True))
    assert record["losses"][-1] < record["losses"][0]
    check = record["check"]
    assert check["pairs"] == SMALL.num_envs * SMALL.length * env.action_size
    assert check["wrong_label_sets"] < 0.05 and check["recall"] > 0.9
    obs, _ = NL.collect(env, 2, 2, jax.random.key(3))
    p = NL.probabilities(params, obs, len(env.propositions))
    assert p.shape == (4, len(env.propositions), env.action_size)
    assert bool(((p >= 0) & (p <= 1)).all())


def test_an_unfitted_model_is_measured_as_wrong(env):
    """The check can fail: a fresh network's predictions are far from the labels."""
    obs, labels = NL.collect(env, 16, 10, jax.random.key(1))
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


def test_only_q_scored_agents_of_a_discrete_env_get_one():
    from gcrl_ltl.training import config as C

    assert NL.applies("letters", C.get_preset("letters").env)
    # ZoneEnv acts through primitive skills scored by the policy; the Ant is continuous
    assert not NL.applies("zones", C.get_preset("zones").env)
    assert not NL.applies("ant16rooms", C.get_preset("ant16rooms").env)


def test_the_refit_refuses_an_agent_that_would_not_use_it(capsys):
    with pytest.raises(SystemExit) as e:
        NL.main(["zones", "--evaluate-only"])
    assert e.value.code == 2
    assert "score discrete actions of the env itself by Q" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["letters", "updates=-1"], "next_labels.updates = -1: must be > 0"),
    (["letters", "updates=abc"], "expected an integer"),
    (["letters", "nosuch=1"], "has no field 'nosuch'"),
    (["no-such-agent"], "no checkpoint 'no-such-agent'"),
    (["letters", "--out", "/proc/no/such/dir"], "--out = '/proc/no/such/dir': cannot write"),
])
def test_the_refit_cli_answers_bad_input_in_one_line(args, message, capsys):
    with pytest.raises(SystemExit) as e:
        NL.main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and message in err[-1] and "Traceback" not in "".join(err)
