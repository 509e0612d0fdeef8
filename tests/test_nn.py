"""MLP init/apply and the action distributions against closed forms."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gcrl_ltl.rl import distributions as D
from gcrl_ltl.rl import nn


def test_mlp_shapes_and_orthogonal_init():
    params = nn.init(jax.random.key(0), (5, 16, 3), final_scale=0.5)
    assert [p["w"].shape for p in params] == [(5, 16), (16, 3)]
    assert all(float(jnp.abs(p["b"]).max()) == 0.0 for p in params)
    w = params[0]["w"]  # 5 x 16 orthogonal with gain sqrt(2): rows orthogonal
    np.testing.assert_allclose(w @ w.T, 2.0 * np.eye(5), atol=1e-5)
    w = params[1]["w"]  # 16 x 3: columns orthonormal times gain
    np.testing.assert_allclose(w.T @ w, 0.25 * np.eye(3), atol=1e-5)
    y = nn.apply(params, jnp.ones((7, 2, 5)))
    assert y.shape == (7, 2, 3)
    assert nn.num_params(params) == 5 * 16 + 16 + 16 * 3 + 3


def test_mlp_apply_matches_manual():
    net = nn.mlp(3, (4,), 2, activation="tanh")
    params = net.init(jax.random.key(1))
    x = jax.random.normal(jax.random.key(2), (6, 3))
    manual = jnp.tanh(x @ params[0]["w"] + params[0]["b"]) @ params[1]["w"] + params[1]["b"]
    np.testing.assert_allclose(net.apply(params, x), manual, rtol=1e-6)


def test_categorical_closed_forms():
    logits = jnp.array([[0.0, 1.0, 2.0], [3.0, 3.0, 3.0]])
    p = np.exp(np.array(logits)) / np.exp(np.array(logits)).sum(-1, keepdims=True)
    a = jnp.array([2, 0])
    np.testing.assert_allclose(D.categorical_log_prob(logits, a), np.log(p[[0, 1], [2, 0]]),
                               rtol=1e-6)
    np.testing.assert_allclose(D.categorical_entropy(logits), -(p * np.log(p)).sum(-1), rtol=1e-6)
    np.testing.assert_array_equal(D.categorical_mode(logits), [2, 0])
    samples = D.categorical_sample(jax.random.key(0), jnp.broadcast_to(logits[0], (20000, 3)))
    np.testing.assert_allclose(np.bincount(np.asarray(samples), minlength=3) / 20000, p[0],
                               atol=0.02)


def test_gaussian_closed_forms():
    mean = jnp.array([[0.5, -1.0]])
    log_std = jnp.array([0.1, -0.3])
    params = D.GaussianParams(mean, log_std)
    x = jnp.array([[0.2, 0.0]])
    std = np.exp(np.array(log_std))
    ref = np.sum(-0.5 * ((np.array(x) - np.array(mean)) / std) ** 2 - np.log(std)
                 - 0.5 * np.log(2 * np.pi))
    np.testing.assert_allclose(D.gaussian_log_prob(params, x), [ref], rtol=1e-6)
    np.testing.assert_allclose(D.gaussian_entropy(params),
                               [np.sum(0.5 * np.log(2 * np.pi * np.e * std**2))], rtol=1e-6)
    np.testing.assert_array_equal(D.gaussian_mode(params), mean)
    big = D.GaussianParams(jnp.broadcast_to(mean, (20000, 2)), log_std)
    s = np.asarray(D.gaussian_sample(jax.random.key(3), big))
    np.testing.assert_allclose(s.mean(0), mean[0], atol=0.03)
    np.testing.assert_allclose(s.std(0), std, rtol=0.03)


@pytest.mark.parametrize("dist", [D.CATEGORICAL, D.DIAG_GAUSSIAN])
def test_bundles_are_consistent(dist):
    if dist is D.CATEGORICAL:
        params = jnp.zeros((4, 3))
    else:
        params = D.GaussianParams(jnp.zeros((4, 2)), jnp.zeros(2))
    a = dist.sample(jax.random.key(0), params)
    assert dist.log_prob(params, a).shape == (4,)
    assert dist.entropy(params).shape == (4,)
