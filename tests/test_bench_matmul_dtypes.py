"""scripts/bench_matmul_dtypes.py: the three products of a dense layer are the right ones,
and the script runs and refuses bad sizes."""

import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from jax import lax

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import bench_matmul_dtypes as bench  # noqa: E402


def test_the_products_are_the_forward_and_both_gradients():
    rng = np.random.default_rng(0)
    x, w, g = rng.normal(size=(5, 3)), rng.normal(size=(3, 3)), rng.normal(size=(5, 3))
    operands = {"forward x W": (x, w), "input grad g Wᵀ": (g, w), "weight grad xᵀ g": (x, g)}
    expected = {"forward x W": x @ w, "input grad g Wᵀ": g @ w.T, "weight grad xᵀ g": x.T @ g}
    for name, (dims, shapes) in bench.PRODUCTS.items():
        u, v = operands[name]
        assert [u.shape, v.shape] == [tuple(s) for s in shapes(5, 3)]
        out = lax.dot_general(jnp.asarray(u), jnp.asarray(v), dims)
        np.testing.assert_allclose(np.asarray(out), expected[name], rtol=1e-5)


def test_the_script_prints_every_row(capsys):
    assert bench.main(["--batch", "16", "--width", "8", "--reps", "2", "--rounds", "1"]) == 0
    out = capsys.readouterr().out
    for name in (*bench.PRODUCTS, "3 MLPs fwd + bwd"):
        assert name in out


def test_bad_sizes_are_refused():
    with pytest.raises(SystemExit):
        bench.main(["--batch", "0"])
