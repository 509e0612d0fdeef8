"""The jitted PPO update against a reference written here: bit-identical results.

The reference is the update as committed before the learner's speed work (rollout ->
critic -> GAE -> Q targets -> a ``lax.scan`` over epochs of a ``lax.scan`` over
minibatches of Adam steps, each epoch on a shuffled copy of the batch), built from the
same loss and optimiser functions; ``make_trainer``'s update (composed of its phases,
with whatever speed changes it has) must give the same parameters, optimiser state,
environment state and loss metrics to the last bit, for discrete actions (critic and
max-Q bootstraps, targets for the action taken or every action) and continuous ones.
Both run in this process.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from toy_envs import ChainGoalEnv, PointTargetEnv

from gcrl_ltl.rl import adam
from gcrl_ltl.rl.gae import compute_gae
from gcrl_ltl.rl.losses import q_targets
from gcrl_ltl.rl.networks import act, critic
from gcrl_ltl.rl.ppo import (
    Batch,
    PPOConfig,
    SGDCarry,
    TrainState,
    bootstrap_value,
    lr_schedule,
    make_trainer,
    ppo_loss,
    q_targets_all_actions,
)
from gcrl_ltl.rl.rollout import RolloutCarry, rollout


def reference_update(env, cfg: PPOConfig, nets):
    """The update as a straightforward sequence of steps (no sharding)."""
    schedule = lr_schedule(cfg)
    v_step = jax.vmap(env.step)
    n, mb = cfg.steps_per_update, cfg.minibatch_size
    branch_q = nets.discrete and cfg.q_all_actions

    def sgd_step(c, minibatch):
        grads, info = jax.grad(ppo_loss, has_aux=True)(c.params, minibatch, nets, cfg)
        clipped = {k: adam.clip_by_global_norm(g, cfg.max_grad_norm) for k, g in grads.items()}
        norm = adam.global_norm([nrm for _, nrm in clipped.values()])
        params, opt_state = adam.adam_update({k: g for k, (g, _) in clipped.items()},
                                             c.opt_state, c.params,
                                             schedule(c.opt_state.count), eps=cfg.adam_eps)
        return SGDCarry(params, opt_state), info._replace(grad_norm=norm)

    def update(ts):
        rng, k_roll, k_sgd = jax.random.split(ts.rng, 3)
        extras = (lambda s: q_targets_all_actions(v_step, nets, ts.params, s, cfg.gamma,
                                                  cfg.q_bootstrap)) if branch_q else None
        carry, tr, _ = rollout(v_step, lambda k, o: act(nets, ts.params, k, o),
                               RolloutCarry(ts.env_state, ts.episode, k_roll),
                               cfg.rollout_len, extras)
        values = critic(nets, ts.params, tr.obs)
        next_values = critic(nets, ts.params, tr.final_obs)
        adv, targets = compute_gae(tr.reward, values, next_values, tr.termination,
                                   tr.truncation, cfg.gamma, cfg.gae_lambda)
        if branch_q:
            q_tgt = tr.extras
        elif nets.discrete:
            boot = bootstrap_value(nets, ts.params, tr.final_obs, cfg.q_bootstrap)
            q_tgt = q_targets(tr.reward, boot, tr.termination, cfg.gamma)
        else:
            q_tgt = jnp.zeros_like(tr.reward)
        batch = jax.tree.map(lambda x: x.swapaxes(0, 1).reshape(n, *x.shape[2:]),
                             Batch(tr.obs, tr.action, tr.log_prob, adv, targets, q_tgt))

        def epoch(c, key):
            perm = jax.random.permutation(key, n)[: cfg.minibatches * mb]
            shuffled = jax.tree.map(
                lambda x: x[perm].reshape(cfg.minibatches, mb, *x.shape[1:]), batch)
            return jax.lax.scan(sgd_step, c, shuffled)

        c, infos = jax.lax.scan(epoch, SGDCarry(ts.params, ts.opt_state),
                                jax.random.split(k_sgd, cfg.epochs))
        loss = jax.tree.map(jnp.mean, infos)
        return TrainState(c.params, c.opt_state, carry.env_state, carry.episode, rng,
                          ts.update + 1), loss

    return jax.jit(update)


CASES = {
    "discrete, critic bootstrap": (ChainGoalEnv, {}),
    "discrete, every action, max-Q": (ChainGoalEnv, {"q_all_actions": True,
                                                     "q_bootstrap": "max_q"}),
    "continuous": (PointTargetEnv, {"ent_coef": 0.0}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_update_is_bit_identical_to_the_reference(case):
    env_cls, extra = CASES[case]
    env = env_cls(episode_length=12)
    cfg = PPOConfig(num_envs=16, rollout_len=8, total_steps=16 * 8 * 3, epochs=3,
                    minibatches=4, lr=3e-3, gamma=0.9, **extra)
    trainer = make_trainer(env, cfg)
    ref = reference_update(env, cfg, trainer.nets)
    ts_new = ts_ref = trainer.init(jax.random.key(3))
    for _ in range(3):
        ts_new, m = trainer.update(ts_new)
        ts_ref, loss = ref(ts_ref)
        for a, b in zip(jax.tree.leaves(loss), jax.tree.leaves(m.loss), strict=True):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    leaves_new = jax.tree.leaves((ts_new.params, ts_new.opt_state, ts_new.env_state.obs))
    leaves_ref = jax.tree.leaves((ts_ref.params, ts_ref.opt_state, ts_ref.env_state.obs))
    assert len(leaves_new) == len(leaves_ref)
    for a, b in zip(leaves_new, leaves_ref, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert int(ts_new.update) == 3
