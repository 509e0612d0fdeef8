"""The label model: which propositions an action enters, within a few steps.

``P(g entered within h steps | s, a)`` for every proposition ``g``, discrete action ``a``
and horizon ``h`` of ``NextLabelConfig.horizons``: an MLP on the base observation with
one sigmoid per (proposition, action, horizon). "Entered" means that ``g`` holds at one
of the states ``s_1 … s_h`` reached by taking ``a`` ``h`` times. At ``h = 1`` it is the
reach value Q(s, g, a) at discount 0. The reach-avoid rule uses it to tell a move *into*
a danger from a move *past* it (:func:`gcrl_ltl.acting.reach_avoid.reach_avoid`'s
``enters``):

* LetterWorld (one horizon, ``h = 1``): Fig. 5 tells them apart by thresholding
  Q ≈ γ^steps. At γ = 0.94 the two differ by 6 % of Q, less than the learned Q's error
  (the shipped Q scores some moves onto a danger at 0.93-0.98 and moves beside one above
  1), so the rule either walls off targets next to a danger or lets the agent step on it.
* ZoneEnv (primitive skills, horizons up to 16 steps): the robot has momentum, so what
  an action enters shows only over several steps, and Fig. 5's combined action "s + t"
  of two primitives does not brake (the primitives' forward thrusts add up). A model of
  what each primitive enters within 16 steps lets the rule keep to the primitives that
  enter no danger before the target.

The model is trained on 0/1 targets and separates the cases by a wide margin.

Data: walks from the env's resets (its training layouts). At each step the walk keeps
its action with probability ``keep_action`` (else draws one uniformly), and on a share of
its steps (drawn per walk, uniform in [0, ``toward_goals``]) takes the agent's best action
towards a random goal (redrawn now and then), so that states of fast approaches to
regions are seen as the agent produces them. Every ``every`` steps the state is recorded
and every action is branched: held for ``max(horizons)`` steps from that state
(``env.step``), the labels of the states reached are the targets. Fit: Adam on the
binary cross-entropy.

    python -m gcrl_ltl.goal_values.next_labels letters            # in place
    python -m gcrl_ltl.goal_values.next_labels zones --out runs   # a copy
    python -m gcrl_ltl.goal_values.next_labels letters --evaluate-only

``gcrl-ltl train`` fits it after 𝒱 where :func:`applies` says so.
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
    """Data and fit of the label model (module docstring)."""

    enabled: bool = True
    """Fit the label model after 𝒱 (where :func:`applies`)."""
    num_envs: int = 256
    """Walks in parallel."""
    length: int = 100
    """Steps per walk; every ``every``-th state is recorded with every action branched."""
    every: int = 1
    """Walk steps between two recorded states (> 1 decorrelates the data of long walks)."""
    horizons: tuple[int, ...] = (1,)
    """Increasing step counts ``h`` of the model's outputs (enters within ``h`` steps)."""
    keep_action: float = 0.0
    """Probability that a walk keeps its previous action (0: uniformly random actions)."""
    toward_goals: float = 0.0
    """Largest share of a walk's steps taken by the agent's best action towards a goal."""
    per_proposition: bool = False
    """One network applied to each proposition's own features (the env spec's
    ``proposition_sensors``: e.g. the robot's sensors and one colour's lidar), predicting
    that proposition; False: one network on the whole observation for all propositions."""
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


def applies(env_name: str, env_cfg: Any, cfg: NextLabelConfig | None = None) -> bool:
    """Whether agents of this env get a label model: discrete actions, and for actions
    that are primitive skills over a continuous env (which change the labels over many
    steps) a horizon above one step."""
    cfg = cfg or NextLabelConfig()
    return (cfg.enabled and bool(env_cfg.discrete)
            and (not env_cfg.primitives or max(cfg.horizons) > 1))


def probabilities(params: nn.Params, base_obs: jax.Array, num_props: int,
                  num_actions: int, activation: str = "relu",
                  sensors: Any = None) -> jax.Array:
    """``P(g entered within h steps | s, a)``: ``base_obs [..., B]`` -> ``[..., P, A, K]``
    for the ``K`` horizons the model was fitted with (Q's layout per horizon).
    ``sensors``: the env's ``proposition_sensors`` for a model fitted per proposition."""
    if sensors is not None:  # one network, each proposition's features -> [..., P, A * K]
        logits = nn.apply(params, sensors(base_obs), activation)
    else:
        logits = nn.apply(params, base_obs, activation)
    shape = (*base_obs.shape[:-1], num_props, num_actions, -1)
    return jax.nn.sigmoid(logits.reshape(shape))


def model_sensors(env_name: str, cfg: NextLabelConfig) -> Any:
    """The per-proposition features of ``env_name`` where ``cfg.per_proposition`` (its
    spec's ``proposition_sensors``), else None; ValueError if the env has none."""
    if not cfg.per_proposition:
        return None
    import envs_mjx

    sensors = envs_mjx.spec(env_name).proposition_sensors
    if sensors is None:
        raise ValueError(f"next_labels.per_proposition: {env_name} declares no "
                         f"proposition_sensors in its spec")
    return sensors


def collect(env: Any, cfg: NextLabelConfig, key: jax.Array,
            scores: Any = None) -> tuple[jax.Array, jax.Array]:
    """Walks with every action branched at the recorded states (module docstring).

    Args:
        env: a discrete env with ``reset``, ``step``, ``labels`` and ``action_size``.
        cfg: ``num_envs``, ``length``, ``every``, ``horizons``, ``keep_action`` and
            ``toward_goals``.
        key: PRNG key.
        scores: ``obs [B] -> [P, A]`` the agent's action scores per goal, for the walks'
            steps towards goals; None: no such steps.

    Returns:
        ``(obs [M, B], entered bool [M, P, A, K])`` with ``M = num_envs * (length //
        every)``: each recorded state's observation and, per action and horizon, whether
        holding the action enters each proposition within that many steps.
    """
    num_actions = env.action_size
    actions = jnp.arange(num_actions, dtype=jnp.int32)
    horizons = jnp.asarray(cfg.horizons, jnp.int32) - 1
    every = max(1, min(cfg.every, cfg.length))
    num_props = len(env.propositions)

    def held(state, action):  # bool [K, P]
        def one(s, _):
            s = env.step(s, action)
            return s, env.labels(s)

        _, labels = jax.lax.scan(one, state, None, length=max(cfg.horizons))
        return jax.lax.cummax(labels.astype(jnp.int32), axis=0)[horizons].astype(bool)

    def branched(state):  # bool [P, A, K]
        return jax.vmap(held, in_axes=(None, 0))(state, actions).transpose(2, 0, 1)

    def step(carry, k):
        state, action, goal, share = carry
        k_keep, k_new, k_goal, k_greedy, k_redraw = jax.random.split(k, 5)
        fresh = jax.random.randint(k_new, (), 0, num_actions, dtype=jnp.int32)
        action = jnp.where(jax.random.uniform(k_keep) < cfg.keep_action, action, fresh)
        taken = action
        if scores is not None and cfg.toward_goals > 0:
            best = jnp.argmax(scores(state.obs)[goal]).astype(jnp.int32)
            taken = jnp.where(jax.random.uniform(k_greedy) < share, best, action)
            goal = jnp.where(jax.random.uniform(k_redraw) < 0.01,
                             jax.random.randint(k_goal, (), 0, num_props), goal)
        return (env.step(state, taken), action, goal, share), None

    def record(carry, k):
        row = (carry[0].obs, branched(carry[0]))
        carry, _ = jax.lax.scan(step, carry, jax.random.split(k, every))
        return carry, row

    @jax.jit
    def run(key):
        k_reset, k_walk, k_action, k_goal, k_share = jax.random.split(key, 5)
        n = cfg.num_envs
        carry = (jax.vmap(env.reset)(jax.random.split(k_reset, n)),
                 jax.random.randint(k_action, (n,), 0, num_actions, dtype=jnp.int32),
                 jax.random.randint(k_goal, (n,), 0, num_props),
                 jax.random.uniform(k_share, (n,), maxval=cfg.toward_goals))
        keys = jax.random.split(k_walk, (n, cfg.length // every))
        _, (obs, entered) = jax.vmap(lambda c, ks: jax.lax.scan(record, c, ks))(carry, keys)
        return obs.reshape(-1, obs.shape[-1]), entered.reshape(-1, *entered.shape[2:])

    return run(key)


def fit(obs: jax.Array, labels: jax.Array, cfg: NextLabelConfig, activation: str = "relu",
        sensors: Any = None) -> tuple[nn.Params, list[float]]:
    """Fit the MLP on ``obs [N, B]`` -> ``labels bool [N, P, A, K]`` (per proposition on
    ``sensors(obs) [N, P, S]`` where given, see :func:`probabilities`).

    Returns:
        ``(params, losses)``: the fitted layers and the mean loss of each tenth of the fit.
    """
    if sensors is not None:  # every (state, proposition) is one sample
        features = sensors(obs)  # [N, P, S]
        inputs = features.reshape(-1, features.shape[-1])
        targets = labels.reshape(inputs.shape[0], -1).astype(jnp.float32)
    else:
        inputs, targets = obs, labels.reshape(obs.shape[0], -1).astype(jnp.float32)
    key_init, key_batches = jax.random.split(jax.random.key(cfg.seed))
    params = nn.init(key_init, (inputs.shape[-1], *cfg.hidden, targets.shape[-1]))
    batch = min(cfg.minibatch_size, inputs.shape[0])

    def loss_fn(p, x, y):
        logits = nn.apply(p, x, activation)
        return jnp.mean(jnp.maximum(logits, 0) - logits * y + jnp.log1p(jnp.exp(-jnp.abs(logits))))

    def update(carry, k):
        p, opt = carry
        idx = jax.random.randint(k, (batch,), 0, inputs.shape[0])
        loss, grads = jax.value_and_grad(loss_fn)(p, inputs[idx], targets[idx])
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
           activation: str = "relu", sensors: Any = None) -> dict[str, Any]:
    """How well the model predicts ``labels bool [N, P, A, K]`` at probability 0.5: the
    share of (state, action) pairs with any label wrong (any proposition, any horizon),
    and the recall and precision of the positive labels (a missed positive is a danger
    entered)."""
    num_props, num_actions = labels.shape[1:3]
    pred = np.asarray(probabilities(params, obs, num_props, num_actions, activation,
                                    sensors)) >= 0.5
    true = np.asarray(labels)
    wrong = (pred != true).any(axis=(1, 3))
    hit = (pred & true).sum()
    return {"pairs": int(wrong.size), "wrong_label_sets": round(float(wrong.mean()), 6),
            "recall": round(float(hit / max(true.sum(), 1)), 6),
            "precision": round(float(hit / max(pred.sum(), 1)), 6)}


def fit_next_labels(env: Any, cfg: NextLabelConfig, activation: str = "relu",
                    eval_env: Any = None, scores: Any = None,
                    sensors: Any = None) -> tuple[nn.Params, dict[str, Any]]:
    """Collect on ``env`` (``scores``: see :func:`collect`), fit (per proposition on
    ``sensors``, :func:`model_sensors`), and measure on fresh walks (another seed) of
    ``eval_env`` (default ``env``: e.g. its validation layouts).

    Returns:
        ``(params, record)``: the layers and a JSON-able record (config, losses, the
        :func:`report` of the fresh walks as ``check``, wall time).
    """
    start = time.perf_counter()
    key = jax.random.key(cfg.seed)
    obs, labels = collect(env, cfg, key, scores)
    params, losses = fit(obs, labels, cfg, activation, sensors)
    held_obs, held_labels = collect(eval_env or env, cfg, jax.random.fold_in(key, 1), scores)
    from gcrl_ltl.training.config import to_dict

    return params, {"config": to_dict(cfg), "losses": losses,
                    "check": report(params, held_obs, held_labels, activation, sensors),
                    "wall_time_s": round(time.perf_counter() - start, 1)}


def agent_scores(params: dict[str, Any], goal_vectors: jax.Array, activation: str,
                 scores: str) -> Any:
    """``obs [B] -> [P, A]``: an agent's action scores per goal (for :func:`collect`)."""
    from gcrl_ltl.goal_values.values import action_scores_all_goals

    goals = jnp.asarray(goal_vectors)
    return lambda obs: action_scores_all_goals(params, obs, goals, activation, scores)


def fitted_config(metadata: dict[str, Any]) -> dict[str, Any]:
    """The config a checkpoint's label model was fitted with (its sidecar's
    ``training.next_labels.config``); empty without one."""
    return metadata.get("training", {}).get("next_labels", {}).get("config") or {}


def fitted_sensors(metadata: dict[str, Any]) -> Any:
    """The per-proposition features a checkpoint's label model was fitted on, or None."""
    per_proposition = bool(fitted_config(metadata).get("per_proposition"))
    return model_sensors(metadata["env_name"], NextLabelConfig(per_proposition=per_proposition))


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
    scores = agent_scores(ckpt.params, ckpt.goal_vectors, activation, setup.action_scores)
    layers, record = fit_next_labels(setup.env, cfg, activation, held.env, scores,
                                     model_sensors(meta["env_name"], cfg))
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
        fitted = fitted_config(meta)
        if args.evaluate_only and fitted:  # measure the model with the walks it was fit on
            preset = C.replace(preset, **{f"next_labels.{k}": tuple(v) if isinstance(v, list)
                                           else v for k, v in fitted.items()})
        cfg = C.validate(C.apply_overrides(preset, [f"next_labels.{o}"
                                                    for o in args.overrides])).next_labels
        model_sensors(meta["env_name"], cfg)  # per_proposition needs the env's features
        if args.out and not args.evaluate_only:
            V.check_writable_dir("--out", args.out)
    except (FileNotFoundError, ValueError, KeyError, TypeError) as e:
        p.error(str(e).strip('"'))
    trained = C.replace(preset, **{"env.discrete": bool(meta.get("discrete", False)),
                                   "env.primitives": meta.get("config", {}).get(
                                       "env", {}).get("primitives")})
    if not applies(meta["env_name"], trained.env, cfg):
        p.error(f"{args.agent}: the label model is for agents with discrete actions, over "
                f"primitive skills only with horizons above 1 step (next_labels.horizons="
                f"{','.join(map(str, cfg.horizons))}; next_labels.enabled={cfg.enabled})")
    shape = {"horizons": list(cfg.horizons), "per_proposition": cfg.per_proposition}
    if args.evaluate_only and fitted and any(fitted.get(k) != v for k, v in shape.items()):
        p.error(f"--evaluate-only measures the model as it was fitted: next_labels.horizons "
                f"and per_proposition are the checkpoint's ({fitted.get('horizons')}, "
                f"{fitted.get('per_proposition')})")
    if args.evaluate_only:
        ckpt, held = agent_envs.load(args.agent, layout_split=EVAL_SPLIT)
        if PARAMS_KEY not in ckpt.params:
            p.error(f"{args.agent} has no label model; fit one without --evaluate-only")
        scores = agent_scores(ckpt.params, ckpt.goal_vectors, meta.get("activation", "relu"),
                              held.action_scores)
        obs, labels = collect(held.env, cfg, jax.random.fold_in(jax.random.key(cfg.seed), 1),
                              scores)
        print(report(ckpt.params[PARAMS_KEY], obs, labels, meta.get("activation", "relu"),
                     model_sensors(meta["env_name"], cfg)))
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
