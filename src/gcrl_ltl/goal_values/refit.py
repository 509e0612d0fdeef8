"""Refit the goal-value function 𝒱 of a trained agent, keeping its policy, critic and Q.

    python -m gcrl_ltl.goal_values.refit letters            # checkpoints/letters.* in place
    python -m gcrl_ltl.goal_values.refit zones rounds=40 --out runs
    python -m gcrl_ltl.goal_values.refit zones --evaluate-only   # the 𝒱 as it is
    python -m gcrl_ltl.goal_values.refit runs/ant/ant16rooms.npz input=goal_places \
        query=leg target=return loss=bce reach_within=500 ... --env "start_rooms=((0, 1),)"

The data come from the agent's own environment (``gcrl_ltl.acting.agent_envs``: on
ZoneEnv the primitives at the evaluation temperature) in resample mode, on the
training layouts (``layout_split="train"``; the agent is evaluated on
``"test"``), and the calibration is measured on the validation layouts; the
settings are the preset's ``goal_value`` section (``gcrl_ltl.training.config``) with
``key=value`` overrides of its fields. The checkpoint keeps every other
parameter bit for bit; its metadata get the new ``config.goal_value``,
``goal_value_input`` (the :class:`~gcrl_ltl.goal_values.values.GoalValueSpec` the agent
loads), ``networks.goal_value``, ``evaluation.goal_value`` (sanity metrics and
calibration against measured returns) and a ``training.goal_value_refit``
record (command, wall time, losses, versions). ``--env FIELD=VALUE`` changes the env's
config for the fit's data only (e.g. the Ant's episodes start in every free room, so
that legs leave every room); goals are drawn as in training (the checkpoint's
``env.goal_props``, and its ``env.goal_space``, which ``input=goal_places`` needs).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import shlex
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp

import envs_mjx
from gcrl_ltl.acting import agent_envs
from gcrl_ltl.goal_values.goal_value_train import (
    GoalValueConfig,
    GoalValueSettingError,
    check_goal_value_config,
    make_goal_value_trainer,
)
from gcrl_ltl.goal_values.goals import GoalEnv
from gcrl_ltl.goal_values.values import GoalValueSpec, value_all_goals
from gcrl_ltl.rl.nn import apply as nn_apply
from gcrl_ltl.training import checkpoint as ck
from gcrl_ltl.training import config as C
from gcrl_ltl.training.sanity import goal_value_report


def goal_value_config(env_name: str, overrides: Sequence[str] = ()) -> GoalValueConfig:
    """The preset's ``goal_value`` section (the shipped 𝒱's settings live in the env's
    presets, so ``gcrl-ltl train`` fits the same 𝒱), then ``key=value`` overrides of its
    fields."""
    cfg = C.get_preset(env_name)
    cfg = C.apply_overrides(cfg, [f"goal_value.{o}" for o in overrides])
    C.validate(cfg)
    check_goal_value_config(cfg.goal_value)
    return cfg.goal_value


FIT_SPLIT, EVAL_SPLIT = "train", "validation"
"""Layout splits of 𝒱's data and of its calibration (module docstring)."""


def fit_env_overrides(name: str, env_overrides: Mapping[str, Any] | None = None
                      ) -> dict[str, Any]:
    """The env overrides of 𝒱's data: the checkpoint's ``env.value_config`` (what training
    fitted 𝒱 on), then ``env_overrides``."""
    trained = ck.read_metadata(agent_envs.resolve(name)).get("config", {}).get("env", {})
    return {**(trained.get("value_config") or {}), **dict(env_overrides or {})}


def _resample_env(name: str, length: int, split: str,
                  env_overrides: Mapping[str, Any] | None = None) -> tuple[Any, Any, GoalEnv]:
    """``(checkpoint, AgentEnv, resample-mode goal env)``: episodes of ``length`` steps on
    ``split``'s layouts (envs with layout splits), goals drawn as in training
    (the checkpoint's ``env.goal_props`` and ``env.goal_space``); ``env_overrides``
    change fields of the env's config (e.g. the Ant's ``start_rooms``)."""
    env_name = ck.read_metadata(agent_envs.resolve(name))["env_name"]
    splits = {"layout_split": split} if envs_mjx.spec(env_name).layout_splits else {}
    ckpt, setup = agent_envs.load(name, **splits, **dict(env_overrides or {}))
    trained = ckpt.metadata.get("config", {}).get("env", {})
    env = GoalEnv(setup.env, length, goal_vectors=jnp.asarray(ckpt.goal_vectors),
                  on_reach="resample", goal_props=trained.get("goal_props") or None,
                  goal_space=trained.get("goal_space") or "random")
    return ckpt, setup, env


def _policy_sample(activation: str):
    def sample(p, rng, obs):  # the PPO policy (categorical)
        return jax.random.categorical(rng, nn_apply(p["policy"], obs, activation)).astype(
            jnp.int32)
    return sample


def evaluate(name: str, gv_cfg: GoalValueConfig, eval_episodes: int = 1024,
             eval_seed: int = 2024, split: str = EVAL_SPLIT) -> dict[str, Any]:
    """The checkpoint's 𝒱 as it is (``evaluation.goal_value_report``) on ``split``'s layouts;
    ``gv_cfg`` gives the collection length and the acting rule."""
    ckpt, setup, env = _resample_env(name, gv_cfg.length, split)
    activation = ckpt.metadata.get("activation", "relu")
    spec = GoalValueSpec.from_dict(ckpt.metadata.get("goal_value_input"))
    cfg = dataclasses.replace(gv_cfg, input=spec.input, head=spec.head,
                              first_step=spec.first_step)
    report = goal_value_report(env, dict(ckpt.params), cfg, setup.gamma, activation,
                               _policy_sample(activation), eval_episodes, eval_seed)
    return {**report, "layout_split": split}


def refit(name: str, gv_cfg: GoalValueConfig, progress: bool = True,
          eval_episodes: int = 1024, eval_seed: int = 2024,
          command: str = "", env_overrides: Mapping[str, Any] | None = None) -> tuple[dict, dict]:
    """Fit 𝒱 for the checkpoint ``name`` on the training layouts and evaluate it on the
    validation layouts (``command``: recorded). ``env_overrides`` change the env's config
    for the fit's data only (e.g. the Ant's ``start_rooms``), on top of the checkpoint's
    ``env.value_config``; the evaluation uses the agent's env.

    Returns:
        ``(params, metadata)`` of the updated checkpoint.
    """
    env_overrides = fit_env_overrides(name, env_overrides)
    ckpt, setup, env = _resample_env(name, gv_cfg.length, FIT_SPLIT, env_overrides)
    meta = dict(ckpt.metadata)
    activation = meta.get("activation", "relu")
    goal_vectors = jnp.asarray(ckpt.goal_vectors)
    params = dict(ckpt.params)

    def value_all(p, base_obs):
        return value_all_goals(p["value"], base_obs, goal_vectors, activation)

    sample = _policy_sample(activation)
    init, one_round = make_goal_value_trainer(env, sample, value_all, gv_cfg, activation,
                                              position=setup.position)
    gs = init(jax.random.key(gv_cfg.seed))
    start, losses = time.perf_counter(), []
    for r in range(gv_cfg.rounds):
        gs, m = one_round(gs, params)
        losses.append(round(float(m.loss), 6))
        if progress:
            print(f"round {r + 1}/{gv_cfg.rounds}  loss {losses[-1]:.6f}  "
                  f"{time.perf_counter() - start:.0f} s", flush=True)
    fit_s = time.perf_counter() - start
    params["goal_value"] = jax.device_get(gs.params)
    _, _, env_eval = _resample_env(name, gv_cfg.length, EVAL_SPLIT)
    report = {**goal_value_report(env_eval, params, gv_cfg, setup.gamma, activation, sample,
                                  eval_episodes, eval_seed), "layout_split": EVAL_SPLIT}
    config = meta.get("config", {})
    meta["config"] = {**config, "goal_value": C.to_dict(gv_cfg),  # what this 𝒱 was fitted on
                      "env": {**config.get("env", {}), "value_config": dict(env_overrides)}}
    meta["goal_value_input"] = gv_cfg.spec.to_dict()
    meta["networks"] = {**meta.get("networks", {}),
                        "goal_value": ck.layer_widths(params["goal_value"])}
    meta["evaluation"] = {**meta.get("evaluation", {}), "goal_value": report}
    from gcrl_ltl.training.train import versions

    meta["training"] = {**meta.get("training", {}), "goal_value_refit": {
        "command": command,
        "how": "𝒱 refit on the shipped policy, critic and Q (gcrl_ltl.goal_values.refit)",
        "layout_split": FIT_SPLIT, "env_overrides": env_overrides,
        "wall_time_s": round(fit_s, 1), "losses": losses,
        "device": f"{jax.devices()[0].platform}:{jax.devices()[0].device_kind}",
        "versions": versions(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}}
    return params, meta


def main(argv: Sequence[str] | None = None) -> None:
    """Command line (module docstring)."""
    p = argparse.ArgumentParser(prog="python -m gcrl_ltl.goal_values.refit",
                                description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("agent", help="shipped checkpoint name (letters, zones) or path")
    p.add_argument("overrides", nargs="*", help="GoalValueConfig fields, key=value")
    p.add_argument("--preset", help="config preset (default: the checkpoint's env)")
    p.add_argument("--out", help="output directory (default: next to the checkpoint)")
    p.add_argument("--eval-episodes", type=int, default=1024)
    p.add_argument("--env", action="append", default=[], metavar="FIELD=VALUE",
                   help="change a field of the env's config for the fit's data (a Python "
                        "literal), e.g. start_rooms='((0, 0), (0, 1))', on top of the "
                        "checkpoint's env.value_config; repeatable")
    p.add_argument("--evaluate-only", action="store_true",
                   help="only measure the checkpoint's 𝒱 (validation layouts); writes nothing")
    args = p.parse_intermixed_args(argv)  # overrides may follow the options
    try:  # a bad name, file or setting: one line, before any work
        path = agent_envs.resolve(args.agent)
        env_name = ck.read_metadata(path)["env_name"]
        gv_cfg = goal_value_config(args.preset or env_name, args.overrides)
        env_overrides = _env_overrides(env_name, args.env)
    except (FileNotFoundError, ValueError, KeyError, TypeError) as e:
        p.error(str(e).strip('"'))
    if args.evaluate_only:
        print(_summary(evaluate(args.agent, gv_cfg, args.eval_episodes)))
        return
    command = " ".join(["python -m gcrl_ltl.goal_values.refit", args.agent, *args.overrides,
                        *(f"--env {shlex.quote(e)}" for e in args.env),
                        f"--eval-episodes {args.eval_episodes}"])
    try:  # what the env must offer (goal_places) is checked before the first round
        params, meta = refit(args.agent, gv_cfg, eval_episodes=args.eval_episodes,
                             command=command, env_overrides=env_overrides)
    except GoalValueSettingError as e:
        p.error(str(e))
    ckpt = ck.load_checkpoint(path)
    out = (Path(args.out) if args.out else path.parent) / path.stem
    saved = ck.save_checkpoint(out, params, meta, goal_vectors=ckpt.goal_vectors)
    print(saved)
    print(_summary(meta["evaluation"]["goal_value"]))


def _env_overrides(env_name: str, items: Sequence[str]) -> dict[str, Any]:
    """``FIELD=VALUE`` strings to env config overrides, checked by building the config.

    Raises:
        ValueError: no ``=``, a field the env's config lacks, or a value it refuses.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, eq, text = item.partition("=")
        if not eq:
            raise ValueError(f"--env {item!r}: expected FIELD=VALUE")
        try:
            out[key.strip()] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            out[key.strip()] = text
    config_cls = C.env_config_class(env_name)
    fields = {f.name for f in dataclasses.fields(config_cls)} if config_cls else set()
    unknown = sorted(set(out) - fields)
    if unknown:
        raise ValueError(f"--env: {env_name} has no config field {unknown[0]!r}; known: "
                         f"{', '.join(sorted(fields))}")
    if out:
        config_cls(**out)
    return out


def _summary(report: dict[str, Any]) -> str:
    cal = report.get("calibration", {})
    parts = [f"{k}: corr {v['corr']}, mae {v['mae']} ({v['pairs']} pairs)"
             for k, v in cal.items() if isinstance(v, dict)]
    return "\n".join(parts)


if __name__ == "__main__":
    main()
