"""GAE, PPO losses and small learning tests of the jitted PPO update."""

import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from toy_envs import ChainGoalEnv, PointTargetEnv

from gcrl_ltl.goal_values.values import q_all_goals
from gcrl_ltl.rl import losses
from gcrl_ltl.rl.gae import compute_gae
from gcrl_ltl.rl.networks import critic, init_params
from gcrl_ltl.rl.ppo import PPOConfig, make_trainer, q_targets_all_actions


def gae_loop(r, v, v_next, term, trunc, gamma, lam):
    """Reference: per environment, backwards in time."""
    t_len, b = r.shape
    adv = np.zeros_like(r)
    for i in range(b):
        running = 0.0
        for t in reversed(range(t_len)):
            delta = r[t, i] + gamma * (1 - term[t, i]) * v_next[t, i] - v[t, i]
            done = max(term[t, i], trunc[t, i])
            running = delta + gamma * lam * (1 - done) * running
            adv[t, i] = running
    return adv, adv + v


def test_gae_matches_python_loop_with_truncation_and_termination():
    rng = np.random.default_rng(0)
    t_len, b = 9, 4
    r = rng.normal(size=(t_len, b)).astype(np.float32)
    v = rng.normal(size=(t_len, b)).astype(np.float32)
    v_next = rng.normal(size=(t_len, b)).astype(np.float32)
    term = np.zeros((t_len, b), np.float32)
    trunc = np.zeros((t_len, b), np.float32)
    term[2, 0] = term[6, 1] = term[8, 3] = 1.0
    trunc[4, 0] = trunc[3, 2] = trunc[8, 1] = 1.0  # env 0 has both kinds
    adv, ret = compute_gae(*map(jnp.asarray, (r, v, v_next, term, trunc)), 0.9, 0.8)
    ref_adv, ref_ret = gae_loop(r, v, v_next, term, trunc, 0.9, 0.8)
    np.testing.assert_allclose(adv, ref_adv, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(ret, ref_ret, rtol=1e-5, atol=1e-6)
    # a truncated step bootstraps from V(final_obs); a terminated one does not
    np.testing.assert_allclose(adv[4, 0], r[4, 0] + 0.9 * v_next[4, 0] - v[4, 0], rtol=1e-5)
    np.testing.assert_allclose(adv[2, 0], r[2, 0] - v[2, 0], rtol=1e-5)


def test_clipped_policy_loss_by_hand():
    logp = jnp.log(jnp.array([1.5, 0.5, 1.1]))  # ratios against old log-prob 0
    adv = jnp.array([2.0, -1.0, 1.0])
    loss, frac = losses.clipped_policy_loss(logp, jnp.zeros(3), adv, 0.2)
    # min(1.5*2, 1.2*2)=2.4 ; min(0.5*-1, 0.8*-1)=-0.8 ; min(1.1, 1.1)=1.1
    np.testing.assert_allclose(loss, -(2.4 - 0.8 + 1.1) / 3, rtol=1e-6)
    np.testing.assert_allclose(frac, 2 / 3, rtol=1e-6)


def test_value_and_q_losses_by_hand():
    np.testing.assert_allclose(losses.value_loss(jnp.array([1.0, 2.0]), jnp.array([0.0, 4.0])),
                               0.5 * (1 + 4) / 2)
    y = losses.q_targets(jnp.array([1.0, 0.0]), jnp.array([5.0, 2.0]), jnp.array([1.0, 0.0]), 0.5)
    np.testing.assert_allclose(y, [1.0, 1.0])
    q = jnp.array([[0.0, 3.0], [1.0, 0.0]])
    np.testing.assert_allclose(losses.q_loss(q, jnp.array([1, 0]), y), 0.5 * (4 + 0) / 2)


def _train(env, cfg, discrete=None):
    trainer = make_trainer(env, cfg, discrete)
    ts = trainer.init(jax.random.key(cfg.seed))
    history = []
    for _ in range(cfg.num_updates):
        ts, m = trainer.update(ts)
        history.append(m)
    return trainer, ts, history


@pytest.fixture(scope="module")
def chain_run():
    env = ChainGoalEnv(n=6, episode_length=12)
    cfg = PPOConfig(num_envs=32, rollout_len=16, total_steps=32 * 16 * 25, epochs=4,
                    minibatches=4, lr=3e-3, gamma=0.9, gae_lambda=0.95, ent_coef=0.01)
    return env, _train(env, cfg)


def test_ppo_solves_goal_chain(chain_run):
    _, (_, _, hist) = chain_run
    last = hist[-3:]
    assert min(float(m.success_rate) for m in last) > 0.97
    # optimal path length from a uniform start in 1..4 to either end is 2.5 on average
    assert np.mean([float(m.steps_to_goal) for m in last]) < 3.2


def test_q_head_and_critic_regress_to_the_chain_values(chain_run):
    env, (trainer, ts, hist) = chain_run
    assert float(hist[-1].loss.q) < 0.01
    base = jax.nn.one_hot(jnp.arange(1, env.n - 1), env.n)  # interior cells
    q = q_all_goals(ts.params["q"], base, env.goal_vectors)  # [cells, goals, A]
    greedy = np.asarray(jnp.argmax(q, -1))
    np.testing.assert_array_equal(greedy[:, 0], 0)  # goal "l": go left
    np.testing.assert_array_equal(greedy[:, 1], 1)  # goal "r": go right
    # V(s, g) ~ gamma^(d - 1) with d the distance to the goal (reward on arrival)
    obs = env.goal_observation(base, jnp.zeros(env.n - 2, jnp.int32))
    v = critic(trainer.nets, ts.params, obs)
    np.testing.assert_allclose(v, 0.9 ** np.arange(0, env.n - 2), atol=0.08)


def test_ppo_continuous_point_reaches_target():
    env = PointTargetEnv(episode_length=16)
    cfg = PPOConfig(num_envs=32, rollout_len=16, total_steps=32 * 16 * 40, epochs=4,
                    minibatches=4, lr=3e-3, gamma=0.9, ent_coef=0.0, init_log_std=-0.5)
    _, ts, hist = _train(env, cfg)
    # reward -|x - target| summed over 16 steps; a uniform start is on average 0.75 away
    # and closes 0.2 per step: the optimum is about -1.6, standing still about -12
    assert np.mean([float(m.episode_return) for m in hist[-5:]]) > -2.5
    assert float(ts.params["log_std"][0]) < -0.5  # exploration noise shrank


def test_metrics_are_finite(chain_run):
    _, (_, _, hist) = chain_run
    for m in hist:
        assert all(np.isfinite(np.asarray(x)).all() for x in jax.tree.leaves(m))


def test_branched_q_targets_match_the_taken_action():
    env = ChainGoalEnv(n=6, episode_length=12)
    trainer = make_trainer(env, PPOConfig(num_envs=8, rollout_len=4, minibatches=2))
    params = init_params(trainer.nets, jax.random.key(0))
    v_step = jax.vmap(env.step)
    state = jax.vmap(env.reset)(jax.random.split(jax.random.key(1), 8))
    targets = jax.jit(lambda p, s, how: q_targets_all_actions(v_step, trainer.nets, p, s, 0.9,
                                                              how), static_argnums=2)
    for how in ("critic", "max_q"):
        all_q = targets(params, state, how)  # [B, A]
        for a in range(2):
            nxt = v_step(state, jnp.full((8,), a, jnp.int32))
            term = nxt.done * (1 - nxt.info["truncation"])
            final = nxt.info["final_obs"]
            boot = (critic(trainer.nets, params, final) if how == "critic"
                    else trainer.nets.q.apply(params["q"], final).max(-1))
            np.testing.assert_allclose(all_q[:, a], losses.q_targets(nxt.reward, boot, term, 0.9),
                                       rtol=1e-5, atol=1e-6)


def test_q_head_on_every_action_learns_both_directions():
    env = ChainGoalEnv(n=6, episode_length=12)
    cfg = PPOConfig(num_envs=32, rollout_len=16, total_steps=32 * 16 * 25, epochs=4,
                    minibatches=4, lr=3e-3, gamma=0.9, q_all_actions=True)
    _, ts, _ = _train(env, cfg)
    pos = np.arange(1, env.n - 1)
    q = q_all_goals(ts.params["q"], jax.nn.one_hot(pos, env.n), env.goal_vectors)
    # goal "l" (cell 0): Q*(s, left) = 0.9^(pos - 1), Q*(s, right) = 0.9^(pos + 1); the
    # right move from cell 4 reaches cell 5, never visited with goal "l", so its V is a guess
    np.testing.assert_allclose(q[:, 0, 0], 0.9 ** (pos - 1), atol=0.06)
    np.testing.assert_allclose(q[:-1, 0, 1], 0.9 ** (pos[:-1] + 1), atol=0.06)
    assert (q[:, 0, 0] > q[:, 0, 1] + 0.1).all() and (q[:, 1, 1] > q[:, 1, 0] + 0.1).all()


_TWO_DEVICES = """
import jax, numpy as np
from toy_envs import ChainGoalEnv
from gcrl_ltl.rl.ppo import PPOConfig, make_trainer
assert jax.device_count() == 2
env = ChainGoalEnv(n=6, episode_length=12)
out = {}
for dp in (True, False):
    cfg = PPOConfig(num_envs=16, rollout_len=8, total_steps=16 * 8 * 3, epochs=2, minibatches=2,
                    lr=3e-3, gamma=0.9, data_parallel=dp)
    trainer = make_trainer(env, cfg)
    ts = trainer.init(jax.random.key(0))
    for _ in range(cfg.num_updates):
        ts, m = trainer.update(ts)
    out[dp] = ts
    if dp:
        assert len(ts.env_state.obs.sharding.device_set) == 2
for a, b in zip(jax.tree.leaves(out[True].params), jax.tree.leaves(out[False].params)):
    np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)
print("OK")
"""


def test_data_parallel_over_two_host_devices_matches_one_device():
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2",
           "JAX_PLATFORMS": "cpu", "PYTHONPATH": os.pathsep.join(
               [str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")])}
    res = subprocess.run([sys.executable, "-c", _TWO_DEVICES], env=env, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0 and "OK" in res.stdout, res.stderr[-2000:]
