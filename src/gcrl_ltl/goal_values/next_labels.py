"""The one-step label model: which propositions hold after each action.

``P(g ∈ L(s') | s, a)`` for every proposition ``g`` and discrete action ``a``: an MLP
on the base observation with one sigmoid per (proposition, action). It is the reach
value Q(s, g, a) at discount 0, and the reach-avoid rule uses it on discrete envs to
tell a move *onto* a danger from a move *next to* it
(:func:`gcrl_ltl.acting.reach_avoid.reach_avoid`'s ``enters``). Fig. 5 tells them apart
by thresholding Q ≈ γ^steps: at LetterWorld's γ = 0.94 the two differ by 6 % of Q,
less than the learned Q's error (the shipped Q scores some moves onto a danger at
0.93-0.98 and moves beside one above 1), so the rule either walls off targets next to a
danger or lets the agent step on it. The label model is trained on 0/1 targets and
separates the two by a wide margin.

Data: walks of uniformly random actions from the env's resets (its training layouts),
every action branched at every state (``env.step`` of the same state), the labels of the
successors as targets. Fit: Adam on the binary cross-entropy.

    python -m gcrl_ltl.goal_values.next_labels letters            # in place
    python -m gcrl_ltl.goal_values.next_labels letters --out runs  # a copy
    python -m gcrl_ltl.goal_values.next_labels letters --evaluate-only

``gcrl-ltl train`` fits it after 𝒱 for every discrete env (``next_labels.enabled``).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from gcrl_ltl.rl import nn
from gcrl_ltl.rl.adam import adam_init, adam_update

PARAMS_KEY = "next_labels"
"""The key of the label model in an agent's parameters."""


@dataclass(frozen=True)
class NextLabelConfig:
    """Data and fit of the one-step label model (module docstring)."""

    enabled: bool = True
    """Fit the one-step label model after 𝒱 (envs whose agent scores discrete actions
    by Q, see :func:`applies`; others ignore it)."""
    num_envs: int = 256
    """Random walks in parallel."""
    length: int = 100
    """Steps per walk: ``num_envs * length`` states, each with every action branched."""
    hidden: tuple[int, ...] = (256,)
    """Hidden widths of the MLP."""
    updates: int = 2000
    """Adam steps."""
    minibatch_size: int = 1024
    """States per Adam step."""
    lr: float = 1e-3
    """Adam learning rate."""
    seed: int = 0
    """Seed of the walks, the initialisation and the minibatches."""


def applies(env_name: str, env_cfg: Any) -> bool:
    """Whether agents of this env use a label model: discrete actions of the env itself
    (not primitive skills over a continuous env, which change the labels over many
    steps) scored by Q (``AgentSettings.action_scores``), as on LetterWorld."""
    import envs_mjx

    return (bool(env_cfg.discrete) and not env_cfg.primitives
            and envs_mjx.spec(env_name).agent.action_scores == "q")


def probabilities(params: nn.Params, base_obs: jax.Array, num_props: int,
                  activation: str = "relu") -> jax.Array:
    """``P(g ∈ L(s') | s, a)``: ``base_obs [..., B]`` -> ``[..., P, A]`` (Q's layout)."""
    logits = nn.apply(params, base_obs, activation)
    shape = (*logits.shape[:-1], num_props, logits.shape[-1] // num_props)
    return jax.nn.sigmoid(logits.reshape(shape))


def collect(env: Any, num_envs: int, length: int, key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Random-action walks with every action branched.

    Args:
        env: a discrete env with ``reset``, ``step``, ``labels`` and ``action_size``.
        num_envs, length: walks and steps per walk.
        key: PRNG key.

    Returns:
        ``(obs [num_envs * length, B], labels bool [num_envs * length, P, A])``: each
        state's observation and the labels of its successor under every action.
    """
    actions = jnp.arange(env.action_size, dtype=jnp.int32)

    def successors(state):  # bool [P, A]
        nxt = jax.vmap(env.step, in_axes=(None, 0))(state, actions)
        return jax.vmap(env.labels)(nxt).T

    def walk(state, k):
        row = (state.obs, successors(state))
        action = jax.random.randint(k, (), 0, env.action_size, dtype=jnp.int32)
        return env.step(state, action), row

    @jax.jit
    def run(key):
        k_reset, k_walk = jax.random.split(key)
        states = jax.vmap(env.reset)(jax.random.split(k_reset, num_envs))
        keys = jax.random.split(k_walk, (num_envs, length))
        _, (obs, labels) = jax.vmap(lambda s, ks: jax.lax.scan(walk, s, ks))(states, keys)
        return obs.reshape(-1, obs.shape[-1]), labels.reshape(-1, *labels.shape[2:])

    return run(key)


def fit(obs: jax.Array, labels: jax.Array, cfg: NextLabelConfig,
        activation: str = "relu") -> tuple[nn.Params, list[float]]:
    """Fit the MLP on ``obs [N, B]`` -> ``labels bool [N, P, A]``.

    Returns:
        ``(params, losses)``: the fitted layers and the mean loss of each tenth of the fit.
    """
    num_props, num_actions = labels.shape[1:]
    key_init, key_batches = jax.random.split(jax.random.key(cfg.seed))
    params = nn.init(key_init, (obs.shape[-1], *cfg.hidden, num_props * num_actions))
    targets = labels.astype(jnp.float32)
    batch = min(cfg.minibatch_size, obs.shape[0])

    def loss_fn(p, x, y):
        logits = nn.apply(p, x, activation).reshape(y.shape)
        return jnp.mean(jnp.maximum(logits, 0) - logits * y + jnp.log1p(jnp.exp(-jnp.abs(logits))))

    def update(carry, k):
        p, opt = carry
        idx = jax.random.randint(k, (batch,), 0, obs.shape[0])
        loss, grads = jax.value_and_grad(loss_fn)(p, obs[idx], targets[idx])
        p, opt = adam_update(grads, opt, p, cfg.lr)
        return (p, opt), loss

    @jax.jit
    def run(p):
        keys = jax.random.split(key_batches, cfg.updates)
        (p, _), losses = jax.lax.scan(update, (p, adam_init(p)), keys)
        return p, losses

    params, losses = run(params)
    tenths = np.array_split(np.asarray(losses), min(10, cfg.updates))
    return jax.device_get(params), [round(float(t.mean()), 6) for t in tenths]


def report(params: nn.Params, obs: jax.Array, labels: jax.Array,
           activation: str = "relu") -> dict[str, Any]:
    """How well the model predicts ``labels bool [N, P, A]`` at probability 0.5: the share
    of (state, action) pairs whose predicted label set is wrong, and the recall and
    precision of the positive labels (a missed positive is a danger stepped on)."""
    pred = np.asarray(probabilities(params, obs, labels.shape[1], activation)) >= 0.5
    true = np.asarray(labels)
    wrong = (pred != true).any(axis=1)
    hit = (pred & true).sum()
    return {"pairs": int(wrong.size), "wrong_label_sets": round(float(wrong.mean()), 6),
            "recall": round(float(hit / max(true.sum(), 1)), 6),
            "precision": round(float(hit / max(pred.sum(), 1)), 6)}


def fit_next_labels(env: Any, cfg: NextLabelConfig, activation: str = "relu",
                    eval_env: Any = None) -> tuple[nn.Params, dict[str, Any]]:
    """Collect on ``env``, fit, and measure on fresh walks (another seed) of ``eval_env``
    (default ``env``: e.g. its validation layouts).

    Returns:
        ``(params, record)``: the layers and a JSON-able record (config, losses, the
        :func:`report` of the fresh walks as ``check``, wall time).
    """
    start = time.perf_counter()
    key = jax.random.key(cfg.seed)
    obs, labels = collect(env, cfg.num_envs, cfg.length, key)
    params, losses = fit(obs, labels, cfg, activation)
    held_obs, held_labels = collect(eval_env or env, cfg.num_envs, cfg.length,
                                    jax.random.fold_in(key, 1))
    from gcrl_ltl.training.config import to_dict

    return params, {"config": to_dict(cfg), "losses": losses,
                    "check": report(params, held_obs, held_labels, activation),
                    "wall_time_s": round(time.perf_counter() - start, 1)}


FIT_SPLIT, EVAL_SPLIT = "train", "validation"
"""Layout splits of the fit and of its held-out measurement."""


def refit(name: str, cfg: NextLabelConfig, command: str = "") -> tuple[dict, dict]:
    """Fit the label model of the checkpoint ``name`` (its other parameters kept bit for
    bit). Returns ``(params, metadata)`` of the updated checkpoint."""
    from gcrl_ltl.acting import agent_envs
    from gcrl_ltl.training import checkpoint as ck
    from gcrl_ltl.training.train import versions

    ckpt, setup = agent_envs.load(name, layout_split=FIT_SPLIT)
    _, held = agent_envs.load(name, layout_split=EVAL_SPLIT)
    meta = dict(ckpt.metadata)
    activation = meta.get("activation", "relu")
    layers, record = fit_next_labels(setup.env, cfg, activation, held.env)
    params = {**ckpt.params, PARAMS_KEY: layers}
    meta["networks"] = {**meta.get("networks", {}), PARAMS_KEY: ck.layer_widths(layers)}
    meta["training"] = {**meta.get("training", {}), "next_labels": {
        **record, "command": command, "layout_split": FIT_SPLIT,
        "check_layout_split": EVAL_SPLIT,
        "device": f"{jax.devices()[0].platform}:{jax.devices()[0].device_kind}",
        "versions": versions(), "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}}
    return params, meta


def main(argv: Sequence[str] | None = None) -> None:
    """Command line (module docstring)."""
    from gcrl_ltl.acting import agent_envs
    from gcrl_ltl.training import checkpoint as ck
    from gcrl_ltl.training import config as C
    from gcrl_ltl.training import validation as V

    p = argparse.ArgumentParser(prog="python -m gcrl_ltl.goal_values.next_labels",
                                description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("agent", help="shipped checkpoint name (letters) or path")
    p.add_argument("overrides", nargs="*", help="NextLabelConfig fields, key=value")
    p.add_argument("--out", help="output directory (default: next to the checkpoint)")
    p.add_argument("--evaluate-only", action="store_true",
                   help="only measure the checkpoint's label model (validation layouts)")
    args = p.parse_args(argv)
    try:  # a bad name, file, setting or --out: one line, before any work
        path = agent_envs.resolve(args.agent)
        meta = ck.read_metadata(path)
        preset = C.get_preset(C.default_preset(meta["env_name"]), meta["env_name"])
        cfg = C.validate(C.apply_overrides(preset, [f"next_labels.{o}"
                                                    for o in args.overrides])).next_labels
        if args.out and not args.evaluate_only:
            V.check_writable_dir("--out", args.out)
    except (FileNotFoundError, ValueError, KeyError, TypeError) as e:
        p.error(str(e).strip('"'))
    trained = C.replace(preset, **{"env.discrete": bool(meta.get("discrete", False)),
                                   "env.primitives": meta.get("config", {}).get(
                                       "env", {}).get("primitives")})
    if not applies(meta["env_name"], trained.env):
        p.error(f"{args.agent}: the label model is for agents that score discrete actions "
                f"of the env itself by Q (LetterWorld); {meta['env_name']} agents do not")
    if args.evaluate_only:
        ckpt, held = agent_envs.load(args.agent, layout_split=EVAL_SPLIT)
        if PARAMS_KEY not in ckpt.params:
            p.error(f"{args.agent} has no label model; fit one without --evaluate-only")
        obs, labels = collect(held.env, cfg.num_envs, cfg.length,
                              jax.random.fold_in(jax.random.key(cfg.seed), 1))
        print(report(ckpt.params[PARAMS_KEY], obs, labels, meta.get("activation", "relu")))
        return
    command = " ".join(["python -m gcrl_ltl.goal_values.next_labels", args.agent,
                        *args.overrides])
    params, new_meta = refit(args.agent, cfg, command)
    ckpt = ck.load_checkpoint(path)
    out = (Path(args.out) if args.out else path.parent) / path.stem
    print(ck.save_checkpoint(out, params, new_meta, goal_vectors=ckpt.goal_vectors))
    print(new_meta["training"]["next_labels"]["check"])


if __name__ == "__main__":
    main()
