"""bfloat16 against float32 for the learner's matmuls on this machine, in one process.

    python scripts/bench_matmul_dtypes.py                    # minibatch 1024, width 256
    python scripts/bench_matmul_dtypes.py --batch 4096 --width 512

A dense layer ``y = x W`` (``x [B, H]``, ``W [H, H]``) costs three products per Adam
step: the forward ``x W``, the input gradient ``g Wᵀ`` and the weight gradient
``xᵀ g`` (contracting the batch axis). Each is timed as a jitted ``lax.scan`` of
``--reps`` products in float32 and in bfloat16 with float32 accumulation
(``preferred_element_type``), interleaved for ``--rounds`` rounds (the fastest counts),
and printed in GFLOP/s with the bfloat16 / float32 ratio. Last, one Adam-free gradient
step of three ``(H, H)`` relu MLPs (``[B, 100] -> H -> H -> 4``, the ``zones_cpu``
learner's shapes) with every matmul input cast to bfloat16 against float32: what a
bfloat16 learner would gain end to end on this CPU's XLA.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
from jax import lax

F32, BF16 = jnp.float32, jnp.bfloat16
PRODUCTS = {  # name -> (dimension numbers of lax.dot_general, operand shapes from B, H)
    "forward x W": ((((1,), (0,)), ((), ())), lambda b, h: ((b, h), (h, h))),
    "input grad g Wᵀ": ((((1,), (1,)), ((), ())), lambda b, h: ((b, h), (h, h))),
    "weight grad xᵀ g": ((((0,), (0,)), ((), ())), lambda b, h: ((b, h), (b, h))),
}


def _scan(fn, args, reps: int):
    """A jitted, warmed-up scan of ``reps`` calls of ``fn(first + acc, *rest)``: the
    operands are arguments and each call reads the running sum ``acc`` (a scalar, ~0),
    so XLA can neither fold the products into constants nor hoist them out of the loop."""
    def run(first, *rest):
        def body(acc, _):
            moved = first + (acc * 1e-30).astype(first.dtype)
            return acc + jnp.sum(fn(moved, *rest)), None
        return lax.scan(body, jnp.float32(0), None, length=reps)[0]
    jitted = jax.jit(run)
    jitted(*args).block_until_ready()
    return lambda: jitted(*args).block_until_ready()


def _mlp_step(dtype, batch: int, width: int):
    """``(grad(x, nets), (x, nets))``: the gradients of three relu MLPs with matmul
    inputs in ``dtype`` and their arguments."""
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    sizes = (100, width, width, 4)
    nets = [[jax.random.normal(k, (a, b), F32) * 0.05
             for k, a, b in zip(jax.random.split(key, 3), sizes[:-1], sizes[1:], strict=True)]
            for key in keys[:3]]
    x = jax.random.normal(keys[3], (batch, sizes[0]), F32)

    def apply(x, ws):
        h = x
        for i, w in enumerate(ws):
            h = jnp.dot(h.astype(dtype), w.astype(dtype), preferred_element_type=F32)
            h = jax.nn.relu(h) if i < len(ws) - 1 else h
        return jnp.mean(h ** 2)

    grad = jax.grad(lambda all_ws, x: sum(apply(x, ws) for ws in all_ws))
    return (lambda x, all_ws: grad(all_ws, x)), (x, nets)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=1024, help="rows B (a minibatch)")
    ap.add_argument("--width", type=int, default=256, help="hidden width H")
    ap.add_argument("--reps", type=int, default=64, help="products per timed scan")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved timed rounds")
    args = ap.parse_args(argv)
    if min(args.batch, args.width, args.reps, args.rounds) < 1:
        ap.error("--batch, --width, --reps and --rounds must be >= 1")
    b, h = args.batch, args.width
    print(f"device {jax.devices()[0]}, jax {jax.__version__}: B = {b}, H = {h}, "
          f"best of {args.rounds} rounds of {args.reps} products")
    runs, flops = {}, {}
    for name, (dims, shapes) in PRODUCTS.items():
        for dtype in (F32, BF16):
            ops = [jnp.ones(s, dtype) for s in shapes(b, h)]
            runs[name, dtype] = _scan(
                lambda u, v, d=dims: lax.dot_general(u, v, d, preferred_element_type=F32),
                ops, args.reps)
            flops[name, dtype] = 2.0 * b * h * h * args.reps
    for dtype in (F32, BF16):
        grad, mlp_args = _mlp_step(dtype, b, h)
        runs["MLP step", dtype] = _scan(
            lambda *a, g=grad: sum(jnp.sum(w) for w in jax.tree.leaves(g(*a))),
            mlp_args, args.reps)
    best = dict.fromkeys(runs, float("inf"))
    for _ in range(args.rounds):
        for key, run in runs.items():
            start = time.perf_counter()
            run()
            best[key] = min(best[key], time.perf_counter() - start)
    print(f"{'product':<20} {'float32':>12} {'bfloat16':>12} {'bf16 / f32':>10}")
    for name in PRODUCTS:
        f32, bf16 = (flops[name, d] / best[name, d] / 1e9 for d in (F32, BF16))
        print(f"{name:<20} {f32:>8.0f} GF/s {bf16:>8.0f} GF/s {bf16 / f32:>9.2f}x")
    f32_ms, bf16_ms = (best["MLP step", d] / args.reps * 1e3 for d in (F32, BF16))
    print(f"{'3 MLPs fwd + bwd':<20} {f32_ms:>9.2f} ms {bf16_ms:>9.2f} ms "
          f"{f32_ms / bf16_ms:>9.2f}x faster")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
