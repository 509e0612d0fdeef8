"""scripts/flops_train.py's matmul FLOP count of an MLP against XLA's own count."""

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import pytest

from gcrl_ltl.rl import nn

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
from flops_train import mlp_flops  # noqa: E402


def test_mlp_flops_by_hand():
    # forward 2 (3*4 + 4*5) = 64; weight grads 64; input grads of the second layer 2*20
    assert mlp_flops((3, 4, 5), backward=False) == 64
    assert mlp_flops((3, 4, 5)) == 64 + 64 + 40


@pytest.mark.parametrize("backward", [False, True])
def test_mlp_flops_match_xla_cost_analysis(backward):
    sizes, batch = (64, 256, 256, 4), 512
    params = nn.init(jax.random.key(0), sizes)
    x = jnp.ones((batch, sizes[0]), jnp.float32)

    def loss(p):
        return jnp.sum(nn.apply(p, x))

    fn = jax.grad(loss) if backward else loss
    cost = jax.jit(fn).lower(params).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    counted = batch * mlp_flops(sizes, backward)
    # XLA also counts the elementwise work (bias, relu, its mask): a few percent here
    assert counted <= cost["flops"] <= 1.08 * counted
