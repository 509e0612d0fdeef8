"""Throughput of an MJX environment next to the bare MJX physics of the same model.

For each batch size, four loops run in the same process, each a jitted
`lax.scan` of `--steps` env steps over `jax.vmap`ped instances, with one fixed
random action per instance:

* `bare`: `n_substeps` × `mjx.step` on the env's own MJX model (the physics
  alone);
* `env`: the env's `step` (ZoneEnv: physics + wall clamp + sensors + lidar;
  Ant16Rooms: physics + health and NaN checks + observation) and `labels`;
* `env+reset`: the same inside `gcrl_ltl.rl.wrappers.EpisodeWrapper`, stepped
  as the trainers step it (`EpisodeWrapper.batch_step`: a fresh reset, layout and
  observation, is computed for the episodes that end, up to an eighth of the
  batch per step), with `--episode-length` steps per episode, the episodes
  started at random points of it;
* `env+reset, every env`: the same with `jax.vmap(EpisodeWrapper.step)`, which
  computes a reset for every env every step and selects it on `done`;
* with `--sort-shuffle` (ZoneEnv), also `env+reset (sort)`: the reset shuffling the
  zones with `jax.random.permutation`'s batched sort, as before
  `envs_mjx.zones.permutation` (the same layouts).

Prints env steps/s of each (best of 3 interleaved rounds, `--repeats`) and the
ratios to `bare` as the median and quartiles of the per-round ratios: every round
times each loop once, back to back, so a change of the CPU's load between rounds
(this project's shared 2-core machine) cancels in a round's ratio, while the ratio
of two bests can pair a quiet round of one loop with a busy round of the other.
With `--variants`, also the bare physics of the alternatives that the env's
MJX settings were chosen against (ZoneEnv: walls as joint limits or as boxes
in contact, solvers, integrators; Ant16Rooms: which geoms collide with the
maze, broad phase, friction, solver iterations, substeps). The Ant starts at
random free points of the maze (`--env ant16rooms`), so that some touch walls.
Usage:

    python scripts/bench_envs.py --batch 1024 4096 16384 --steps 20
    python scripts/bench_envs.py --batch 1024 --repeats 5 --sort-shuffle
    python scripts/bench_envs.py --batch 4096 --variants
    python scripts/bench_envs.py --batch 1024 --repeats 15 --steps 50 --reset-breakdown
    python scripts/bench_envs.py --env ant16rooms --batch 1024 4096 --steps 10
    python scripts/bench_envs.py --env ant16rooms --batch 1024 --variants
"""

from __future__ import annotations

import argparse
import time

# isort: off
import envs_mjx  # noqa: F401  (first: its import hook keeps MJX's Warp probe off stdout)
# isort: on
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from envs_mjx.ant16rooms import Ant16Rooms, inside_boxes
from envs_mjx.zones import ZoneEnv
from gcrl_ltl.rl.wrappers import STEPS, EpisodeWrapper

REPEATS = 3
"""Default timed rounds (`--repeats`); each round times every loop once
(interleaved, as the CPU may be shared); the fastest call of each loop counts."""


def _compile_scan(step_fn, carry, actions: jax.Array, steps: int):
    """A jitted, warmed-up `steps`-long scan of `step_fn` as a no-argument callable."""

    def body(c, _):
        return step_fn(c, actions), None

    run = jax.jit(lambda c: jax.lax.scan(body, c, None, length=steps)[0])
    jax.block_until_ready(run(carry))  # compile + warm up
    return lambda: jax.block_until_ready(run(carry))


def _round_rates(loops: dict, actions: jax.Array, steps: int,
                 repeats: int = REPEATS) -> dict[str, np.ndarray]:
    """Env steps/s of each `(step_fn, carry)` loop in each of `repeats` interleaved
    rounds (every loop timed once per round): ``{name: float[repeats]}``."""
    batch = actions.shape[0]
    runs = {name: _compile_scan(fn, carry, actions, steps) for name, (fn, carry) in loops.items()}
    rates = {name: np.zeros(repeats) for name in runs}
    for r in range(repeats):
        for name, run in runs.items():
            start = time.perf_counter()
            run()
            rates[name][r] = batch * steps / (time.perf_counter() - start)
    return rates


def _best_rates(loops: dict, actions: jax.Array, steps: int,
                repeats: int = REPEATS) -> dict[str, float]:
    """Env steps/s of each `(step_fn, carry)` loop, best of `repeats` interleaved rounds."""
    return {name: float(r.max()) for name, r in _round_rates(loops, actions, steps,
                                                              repeats).items()}


def paired_ratio(rates: np.ndarray, baseline: np.ndarray) -> tuple[float, float, float]:
    """Median and quartiles over rounds of ``rates / baseline`` (both ``float[R]``, the
    same rounds): each round's ratio compares two loops timed back to back, so a load
    that changes between rounds cancels, unlike a ratio of the two bests."""
    q25, q50, q75 = np.quantile(np.asarray(rates) / np.asarray(baseline), [0.25, 0.5, 0.75])
    return float(q50), float(q25), float(q75)


def _bare_step(model: mjx.Model, n_substeps: int):
    def step(d: mjx.Data, a: jax.Array) -> mjx.Data:
        d = d.replace(ctrl=a)
        return jax.lax.fori_loop(0, n_substeps, lambda _, x: mjx.step(model, x), d)
    return step


def _with_labels(env, stepper):
    """A scan step of ``stepper.step`` (the env or a wrapper of it) that also evaluates the
    env's labels, as every consumer of the env does; carry ``(state, label count)``."""
    def step(carry, a):
        s, count = carry
        s = stepper.step(s, a)
        return s, count + env.labels(s).sum()
    return step


def _batched_with_labels(env, batch_step):
    """`_with_labels` for a batched step ``(State[B], actions[B, A]) -> State[B]``."""
    def step(carry, a):
        s, count = carry
        s = batch_step(s, a)
        return s, count + jax.vmap(env.labels)(s).sum(-1)
    return step


def _desynchronised(states: State, episode_length: int, seed: int) -> State:
    """Wrapped states whose episodes are at random points of ``episode_length``, so that
    some end during the timed steps (as in training, where episodes end at any step)."""
    steps = jax.random.randint(jax.random.PRNGKey(seed + 2), states.done.shape, 0,
                               episode_length)
    return states.replace(info={**states.info, STEPS: steps.astype(jnp.int32)})


def _variant_mjcf(env: ZoneEnv, walls: str, solver: str) -> str:
    """ZoneEnv's MJCF with the walls as joint limits (`limits`) or box contacts (`boxes`)."""
    xml = env.mjcf().replace("<option ", f'<option solver="{solver}" ')
    if walls == "limits":
        lim = env.config.wall_inner - env.config.robot_radius
        for axis in ("x", "y"):
            xml = xml.replace(f'name="{axis}" type="slide"',
                              f'name="{axis}" type="slide" limited="true" range="{-lim} {lim}"')
    elif walls == "boxes":
        xml = xml.replace('<geom name="wall_', '<geom contype="1" conaffinity="1" name="wall_')
        xml = xml.replace('<geom name="robot"', '<geom contype="1" conaffinity="1" name="robot"')
    return xml


def bench_variants(batch: int, steps: int, seed: int, repeats: int) -> dict[str, float]:
    """Bare-physics env steps/s of alternative MJX settings at one batch size."""
    env = ZoneEnv()
    variants = {
        "chosen: no constraints, implicitfast": ZoneEnv().mjcf(),
        "no constraints, Euler": ZoneEnv(integrator="euler").mjcf(),
        "walls as joint limits, Newton": _variant_mjcf(env, "limits", "Newton"),
        "walls as joint limits, CG": _variant_mjcf(env, "limits", "CG"),
        "walls as 4 boxes in contact, Newton": _variant_mjcf(env, "boxes", "Newton"),
    }
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(seed), batch))
    actions = jax.random.uniform(jax.random.PRNGKey(seed + 1), (batch, 2), jnp.float32, -1, 1)
    loops = {}
    for name, xml in variants.items():
        model = mjx.put_model(mujoco.MjModel.from_xml_string(xml))
        data0 = mjx.make_data(model)
        data = jax.vmap(lambda q, d0=data0: d0.replace(qpos=q))(states.pipeline_state.qpos)
        loops[name] = (jax.vmap(_bare_step(model, env.config.n_substeps)), data)
    return _best_rates(loops, actions, steps, repeats)


def ant_starts(env: Ant16Rooms, batch: int, seed: int):
    """Batched Ant states at random free points of the maze (torso ≥ 0.5 from every box)."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-4.0, 32.0, (8 * batch, 2)).astype(np.float32)
    xy = xy[~inside_boxes(xy, margin=0.5)][:batch]
    keys = jax.random.split(jax.random.PRNGKey(seed), batch)
    return jax.jit(jax.vmap(env.reset_to))(keys, jnp.asarray(xy))


def bench_ant_variants(batch: int, steps: int, seed: int, repeats: int) -> dict[str, float]:
    """Bare-physics env steps/s of the Ant's alternative MJX settings at one batch size."""
    variants = {
        "open floor (no maze)": dict(maze=False),
        "chosen: maze, torso collides, pairs 4": {},
        "maze, torso, frictionless walls": dict(wall_condim=1),
        "maze, torso, all 68 pairs (no broad phase)": dict(max_geom_pairs=-1),
        "maze, torso + feet, pairs 8": dict(colliders="torso_feet", max_geom_pairs=8),
        "maze, torso + feet, all pairs": dict(colliders="torso_feet", max_geom_pairs=-1),
        "maze, all geoms, pairs 8": dict(colliders="all", max_geom_pairs=8),
        "maze, torso, Newton 4 iterations": dict(iterations=4),
        "maze, torso, CG 4 iterations": dict(solver="CG", iterations=4),
        "maze, torso, 10 substeps of 0.005 s": dict(timestep=0.005, n_substeps=10),
    }
    actions = jax.random.uniform(jax.random.PRNGKey(seed + 1), (batch, 8), jnp.float32, -1, 1)
    starts = ant_starts(Ant16Rooms(), batch, seed).pipeline_state
    loops = {}
    for name, overrides in variants.items():
        env = Ant16Rooms(**overrides)
        data0 = mjx.make_data(env.mjx_model)
        data = jax.vmap(lambda q, v, d0=data0: d0.replace(qpos=q, qvel=v))(starts.qpos,
                                                                           starts.qvel)
        loops[name] = (jax.vmap(_bare_step(env.mjx_model, env.config.n_substeps)), data)
    return _best_rates(loops, actions, steps, repeats)


def _fixed_zones() -> jax.Array:
    """float32[8, 2]: one layout of the stand-in resets (zones in a row, 0.3 apart)."""
    return jnp.stack([jnp.arange(8.0) * 0.3, jnp.zeros(8)], axis=-1)


class _FixedLayoutReset(EpisodeWrapper):
    """ZoneEnv's reset without its random draws: one fixed layout, the observation built."""

    def reset_episode(self, rng: jax.Array) -> State:
        return self.env.reset_to(rng, _fixed_zones(), jnp.zeros(2), jnp.zeros(()))


class _ConstantReset(EpisodeWrapper):
    """Nothing computed for the reset: the select between a constant state and the stepped one."""

    def reset_episode(self, rng: jax.Array) -> State:
        zero = jnp.zeros((), jnp.float32)
        return State(pipeline_state=self.env._data0, obs=jnp.zeros(self.env.observation_size),
                     reward=zero, done=zero, metrics={}, info={"zones": _fixed_zones()})


def bench_reset_breakdown(batch: int, steps: int, episode_length: int, seed: int,
                          repeats: int) -> dict[str, np.ndarray]:
    """ZoneEnv's auto-reset taken apart: env steps/s per round of the env alone, with the
    reset (layout draws + observation + select), with a fixed layout (observation +
    select), and with a constant reset state (the select alone), next to the bare physics."""
    env = ZoneEnv()
    keys = jax.random.split(jax.random.PRNGKey(seed), batch)
    actions = jax.random.uniform(jax.random.PRNGKey(seed + 1), (batch, env.action_size),
                                 jnp.float32, -1.0, 1.0)
    states = jax.jit(jax.vmap(env.reset))(keys)
    zero = jnp.zeros(batch, jnp.int32)

    loops = {"bare": (jax.vmap(_bare_step(env.mjx_model, env.config.n_substeps)),
                      states.pipeline_state),
             "env": (jax.vmap(_with_labels(env, env)), (states, zero))}
    for name, cls in [("env+reset", EpisodeWrapper), ("reset, fixed layout", _FixedLayoutReset),
                      ("reset, select only", _ConstantReset)]:
        wrapped = cls(env, episode_length)
        start = _desynchronised(jax.jit(jax.vmap(wrapped.reset))(keys), episode_length, seed)
        loops[name + ", every env"] = (jax.vmap(_with_labels(env, wrapped)), (start, zero))
        if cls is EpisodeWrapper:
            loops[name] = (_batched_with_labels(env, wrapped.batch_step), (start, zero))
    return _round_rates(loops, actions, steps, repeats)


def time_draws(batch: int, steps: int, seed: int, repeats: int) -> dict[str, float]:
    """Nanoseconds per env of ZoneEnv's reset, its layout draw and single JAX random calls,
    each vmapped over ``batch`` keys in a jitted ``steps``-long scan (best of ``repeats``)."""
    env = ZoneEnv()
    keys = jax.random.split(jax.random.PRNGKey(seed), batch)
    calls = {"env.reset": env.reset, "env.sample_layout": env.sample_layout,
             "jax.random.split(key, 5)": lambda k: jax.random.split(k, 5),
             "jax.random.uniform(key, (9, 2))": lambda k: jax.random.uniform(k, (9, 2)),
             "jax.random.bits(key, (29,))": lambda k: jax.random.bits(k, (29,))}
    out = {}
    for name, fn in calls.items():
        def draw(k, _, fn=fn):
            total = sum(jnp.sum(x.astype(jnp.float32)) for x in jax.tree.leaves(jax.vmap(fn)(k)))
            return k + (total > 1e30).astype(k.dtype)  # keeps the draws alive
        run = _compile_scan(draw, keys, None, steps)
        best = np.inf
        for _ in range(repeats):
            start = time.perf_counter()
            run()
            best = min(best, time.perf_counter() - start)
        out[name] = best / steps / batch * 1e9
    return out


def make_env(name: str):
    """The benchmarked env: `zones` (ZoneEnv) or `ant16rooms` (Ant16Rooms)."""
    return {"zones": ZoneEnv, "ant16rooms": Ant16Rooms}[name]()


def _traced_with_sort_shuffle(step_fn):
    """``step_fn`` traced with ZoneEnv's zone shuffle as ``jax.random.permutation``."""
    import envs_mjx.zones as zones

    def step(carry, a):
        ours, zones.permutation = zones.permutation, jax.random.permutation
        try:
            return step_fn(carry, a)
        finally:
            zones.permutation = ours
    return step


def bench(batch: int, steps: int, episode_length: int, seed: int, repeats: int,
          env_name: str = "zones", sort_shuffle: bool = False) -> dict[str, np.ndarray]:
    """Env steps/s of the four loops (five with ``sort_shuffle``) at one batch size, per
    interleaved round (`_round_rates`)."""
    env = make_env(env_name)
    model = env.mjx_model
    key_reset, key_act = jax.random.split(jax.random.PRNGKey(seed))
    keys = jax.random.split(key_reset, batch)
    actions = jax.random.uniform(key_act, (batch, env.action_size), jnp.float32, -1.0, 1.0)

    wrapped = EpisodeWrapper(env, episode_length)
    if env_name == "ant16rooms":
        states = ant_starts(env, batch, seed)
        wstates = jax.jit(jax.vmap(wrapped.start))(states, keys)
    else:
        states = jax.jit(jax.vmap(env.reset))(keys)
        wstates = jax.jit(jax.vmap(wrapped.reset))(keys)
    wstates = _desynchronised(wstates, episode_length, seed)
    zero = jnp.zeros(batch, jnp.int32)
    loops = {
        "bare": (jax.vmap(_bare_step(model, env.config.n_substeps)), states.pipeline_state),
        "env": (jax.vmap(_with_labels(env, env)), (states, zero)),
        "env+reset": (_batched_with_labels(env, wrapped.batch_step), (wstates, zero)),
        "env+reset, every env": (jax.vmap(_with_labels(env, wrapped)), (wstates, zero)),
    }
    if sort_shuffle and env_name == "zones":
        loops["env+reset (sort)"] = (
            _traced_with_sort_shuffle(_batched_with_labels(env, wrapped.batch_step)),
            (wstates, zero))
    return _round_rates(loops, actions, steps, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", choices=("zones", "ant16rooms"), default="zones")
    parser.add_argument("--batch", type=int, nargs="+", default=[1024, 4096, 16384])
    parser.add_argument("--steps", type=int, default=20, help="timed env steps per loop")
    parser.add_argument("--episode-length", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=REPEATS, help="interleaved timed rounds")
    parser.add_argument("--sort-shuffle", action="store_true",
                        help="also env+reset with the zone shuffle as jax.random.permutation")
    parser.add_argument("--variants", action="store_true",
                        help="bare physics of the alternative MJX settings instead")
    parser.add_argument("--reset-breakdown", action="store_true",
                        help="ZoneEnv: the auto-reset's cost taken apart (layout draws, "
                             "observation, select; ns per env of the random draws) instead")
    args = parser.parse_args()
    if min(*args.batch, args.steps, args.episode_length, args.repeats) < 1:
        parser.error("--batch, --steps, --episode-length and --repeats must be positive")
    env = make_env(args.env)
    print(f"device: {jax.devices()[0].device_kind} ({jax.default_backend()}), "
          f"jax {jax.__version__}, seed {args.seed}")
    c = env.config
    if args.env == "zones":
        print(f"ZoneEnv: {c.n_substeps} x {c.timestep} s physics steps, integrator "
              f"{c.integrator}, walls {c.walls} (clamp, no contacts)")
    else:
        print(f"Ant16Rooms: {c.n_substeps} x {c.timestep} s physics steps, {c.solver} "
              f"{c.iterations} it / {c.ls_iterations} ls, maze {c.maze}, colliders "
              f"{c.colliders}, max_geom_pairs {c.max_geom_pairs}, wall condim {c.wall_condim}")
    if args.reset_breakdown:
        if args.env != "zones":
            parser.error("--reset-breakdown is for --env zones")
        print("env steps/s (best round) and x bare: median [quartiles] of the rounds' paired "
              "ratios")
        for batch in args.batch:
            rounds = bench_reset_breakdown(batch, args.steps, args.episode_length, args.seed,
                                           args.repeats)
            for name, r in rounds.items():
                print("batch {:>6}  {:<34} {:>9.0f}  {:.2f} [{:.2f}-{:.2f}]".format(
                    batch, name, r.max(), *paired_ratio(r, rounds["bare"])), flush=True)
            for name, ns in time_draws(batch, args.steps, args.seed, args.repeats).items():
                print(f"batch {batch:>6}  {name:<32} {ns:>7.0f} ns per env", flush=True)
        return
    variants = bench_variants if args.env == "zones" else bench_ant_variants
    if args.variants:
        for batch in args.batch:
            for name, rate in variants(batch, args.steps, args.seed, args.repeats).items():
                print(f"batch {batch:>6}  {name:<44} {rate:>9.0f} env steps/s", flush=True)
        return
    print(f"{'batch':>6} {'bare':>10} {'env':>10} {'env+reset':>10} {'env/bare':>18} "
          f"{'env+reset/bare':>18}   (env steps/s: best round; ratios: median [quartiles] "
          f"of the {args.repeats} rounds' paired ratios)")
    for batch in args.batch:
        rounds = bench(batch, args.steps, args.episode_length, args.seed, args.repeats,
                       args.env, args.sort_shuffle)
        best = {name: r.max() for name, r in rounds.items()}
        ratio = {name: "{:.2f} [{:.2f}-{:.2f}]".format(*paired_ratio(r, rounds["bare"]))
                 for name, r in rounds.items()}
        print(f"{batch:>6} {best['bare']:>10.0f} {best['env']:>10.0f} {best['env+reset']:>10.0f} "
              f"{ratio['env']:>18} {ratio['env+reset']:>18}", flush=True)
        print(f"{'':>6} env+reset, a reset computed for every env every step: "
              f"{best['env+reset, every env']:.0f} env steps/s, {ratio['env+reset, every env']} "
              "x bare", flush=True)
        if "env+reset (sort)" in rounds:
            print(f"{'':>6} env+reset with the sort shuffle: {best['env+reset (sort)']:.0f} env "
                  f"steps/s, {ratio['env+reset (sort)']} x bare", flush=True)


if __name__ == "__main__":
    main()
