"""Adam against its closed form, global-norm clipping, schedules."""

import jax.numpy as jnp
import numpy as np

from gcrl_ltl.rl import adam


def test_adam_constant_gradient_closed_form():
    # With a constant gradient g, mu_t = (1 - b1^t) g and nu_t = (1 - b2^t) g^2, so the
    # bias-corrected step is lr * g / (|g| + eps) every time.
    lr, b1, b2, eps = 0.1, 0.9, 0.999, 1e-8
    params = {"a": jnp.array([1.0, -2.0]), "b": [jnp.array(3.0)]}
    grads = {"a": jnp.array([0.5, -4.0]), "b": [jnp.array(2.0)]}
    state = adam.adam_init(params)
    p = params
    for t in range(1, 6):
        p, state = adam.adam_update(grads, state, p, lr, b1, b2, eps)
        np.testing.assert_allclose(state.mu["a"], (1 - b1**t) * np.array([0.5, -4.0]), rtol=1e-5)
        np.testing.assert_allclose(state.nu["b"][0], (1 - b2**t) * 4.0, rtol=1e-5)
    step = lr * np.array([0.5, -4.0]) / (np.abs([0.5, -4.0]) + eps)
    np.testing.assert_allclose(p["a"], np.array([1.0, -2.0]) - 5 * step, rtol=1e-5)
    np.testing.assert_allclose(p["b"][0], 3.0 - 5 * lr, rtol=1e-5)
    assert int(state.count) == 5


def test_adam_varying_gradient_matches_reference_loop():
    lr, b1, b2, eps = 0.01, 0.8, 0.99, 1e-6
    gs = [np.array([1.0, -0.5]), np.array([0.2, 0.3]), np.array([-2.0, 1.0])]
    p, m, v = np.array([0.1, 0.2]), np.zeros(2), np.zeros(2)
    jp, state = jnp.array(p), adam.adam_init(jnp.array(p))
    for t, g in enumerate(gs, start=1):
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g**2
        p = p - lr * (m / (1 - b1**t)) / (np.sqrt(v / (1 - b2**t)) + eps)
        jp, state = adam.adam_update(jnp.array(g), state, jp, lr, b1, b2, eps)
    np.testing.assert_allclose(jp, p, rtol=1e-5)


def test_clip_by_global_norm():
    grads = {"x": jnp.array([3.0, 0.0]), "y": [jnp.array([0.0, 4.0])]}
    clipped, norm = adam.clip_by_global_norm(grads, 1.0)
    assert np.isclose(norm, 5.0)
    np.testing.assert_allclose(clipped["x"], [0.6, 0.0], rtol=1e-6)
    np.testing.assert_allclose(clipped["y"][0], [0.0, 0.8], rtol=1e-6)
    np.testing.assert_allclose(adam.global_norm(clipped), 1.0, rtol=1e-6)
    same, _ = adam.clip_by_global_norm(grads, 10.0)  # below the threshold: untouched
    np.testing.assert_allclose(same["x"], grads["x"])


def test_schedules():
    lin = adam.linear_schedule(1.0, 0.0, 10)
    np.testing.assert_allclose([lin(jnp.array(c)) for c in (0, 5, 10, 20)], [1, 0.5, 0, 0])
    cos = adam.cosine_schedule(1.0, 0.0, 10)
    np.testing.assert_allclose([cos(jnp.array(c)) for c in (0, 5, 10)], [1, 0.5, 0], atol=1e-6)
    assert float(adam.constant_schedule(0.3)(jnp.array(7))) == np.float32(0.3)
