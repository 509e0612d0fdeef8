"""The training pipeline: goal-conditioned PPO (+ Q head) -> 𝒱 regression -> checkpoint.

    gcrl-ltl train letters                  # preset "letters" -> runs/letters.*
    gcrl-ltl train letters --set ppo.total_steps=1e6 --out /tmp/run --resume

(``python -m gcrl_ltl.training.train`` takes the same arguments.)

The Python loop around the jitted update only logs, evaluates and saves. Every
``checkpoint_every`` updates the whole training state (parameters, Adam state,
environment states, running episode statistics, PRNG key) is written to
``<out>/<name>.train.npz``; ``resume=True`` continues from it and gives the same
result as an uninterrupted run.
"""

from __future__ import annotations

import dataclasses
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np

import envs_mjx
from gcrl_ltl.goal_values import next_labels
from gcrl_ltl.goal_values.goal_value_train import (
    check_goal_value_config,
    make_goal_value_trainer,
)
from gcrl_ltl.goal_values.goals import GoalEnv
from gcrl_ltl.goal_values.values import value_all_goals
from gcrl_ltl.rl.networks import act
from gcrl_ltl.rl.ppo import Trainer, TrainState, make_trainer
from gcrl_ltl.training import checkpoint as ck
from gcrl_ltl.training import config as C
from gcrl_ltl.training import validation as V
from gcrl_ltl.training.sanity import evaluate_goal_reaching, goal_value_sanity


def check_primitives(env_cfg: C.EnvConfig, near: str | Path | None = None) -> None:
    """The primitive skills the agent acts through (``env.primitives``) must exist already:
    a path, or a name found in ``near`` (the agent's ``--out``, where ``--skills`` writes
    them) or among the shipped checkpoints (:func:`gcrl_ltl.acting.agent_envs.resolve`).

    Raises:
        ConfigError: one line naming the setting and how to train the skills.
    """
    if not env_cfg.primitives:
        return
    from gcrl_ltl.acting.agent_envs import resolve

    try:
        resolve(env_cfg.primitives, near)
    except FileNotFoundError as e:
        out = f" --out {near}" if near is not None else ""
        raise V.ConfigError(f"env.primitives = {env_cfg.primitives!r}: {e}; train them first "
                            f"with 'gcrl-ltl train {env_cfg.name} --skills{out}'") from None


def build_env(env_cfg: C.EnvConfig, on_reach: str = "terminate", training: bool = False,
              values: bool = False, near: str | Path | None = None) -> GoalEnv:
    """The goal-conditioned env of a config (``on_reach="resample"`` for 𝒱 data);
    ``training=True`` adds ``env_cfg.train_config`` (the episodes the learner collects),
    ``values=True`` ``env_cfg.value_config`` (the episodes 𝒱 is fitted on); ``near``:
    where a primitives name is looked up first (:func:`check_primitives`)."""
    base = envs_mjx.make(env_cfg.name, **{**env_cfg.config,
                                          **(env_cfg.train_config if training else {}),
                                          **(env_cfg.value_config if values else {})})
    if env_cfg.primitives:
        from gcrl_ltl.acting.agent_envs import resolve
        from gcrl_ltl.training.primitives import PrimitiveActionEnv

        base = PrimitiveActionEnv.from_checkpoint(base, resolve(env_cfg.primitives, near),
                                                  env_cfg.primitive_temperature)
    return GoalEnv(base, env_cfg.episode_length, goal_dim=env_cfg.goal_dim,
                   goal_seed=env_cfg.goal_seed, on_reach=on_reach,
                   goal_props=env_cfg.goal_props or None, goal_space=env_cfg.goal_space)


def acting_resample_env(cfg: C.TrainConfig, values: bool = False,
                        near: str | Path | None = None) -> GoalEnv:
    """The resample-mode env of the agent as it acts: its primitives at the temperature it
    acts with (the env spec's, or the trained one), since 𝒱 predicts the agent's returns,
    not the training policy's; ``values=True`` adds ``env.value_config`` (𝒱's data)."""
    acting = envs_mjx.spec(cfg.env.name).agent.acting_temperature(
        cfg.env.primitive_temperature)
    env_cfg = (dataclasses.replace(cfg.env, primitive_temperature=acting)
               if cfg.env.primitives else cfg.env)
    return build_env(env_cfg, on_reach="resample", values=values, near=near)


def learner_env(env_cfg: C.EnvConfig, acting: GoalEnv, on_reach: str = "terminate",
                near: str | Path | None = None) -> GoalEnv:
    """The env the learner collects in: ``acting`` itself (built by :func:`build_env` with
    the same ``on_reach``) unless ``env_cfg.train_config`` changes it."""
    return (build_env(env_cfg, on_reach, training=True, near=near) if env_cfg.train_config
            else acting)


LINES = "lines"
"""``progress=LINES``: instead of bars, a plain line at most every `LINE_EVERY_S`
seconds (logs of long runs, ``gcrl-ltl train --no-progress``)."""
LINE_EVERY_S = 60.0


class PlainProgress:
    """A progress bar's interface (``update``, ``set_postfix``, ``close``) that prints
    ``done/total (pct), elapsed, the postfix`` as one line, at most every ``every_s``
    seconds and at the end."""

    def __init__(self, total: int, initial: int = 0, every_s: float = LINE_EVERY_S) -> None:
        self.total, self.n, self.every_s = total, initial, every_s
        self.t0 = self.t_last = time.perf_counter()

    def update(self, k: int = 1) -> None:
        self.n += k

    def set_postfix(self, **fields: Any) -> None:
        now = time.perf_counter()
        if now - self.t_last < self.every_s and self.n < self.total:
            return
        self.t_last = now
        pct = 100.0 * self.n / max(self.total, 1)
        extra = "".join(f", {k} {v}" for k, v in fields.items())
        print(f"{self.n}/{self.total} upd ({pct:.0f} %), {now - self.t0:.0f} s{extra}",
              flush=True)

    def close(self) -> None:
        pass


def _progress(total: int, initial: int, enabled: bool | str):
    """A tqdm bar (True), plain lines (`LINES`) or nothing (False)."""
    if not enabled:
        return None
    if enabled == LINES:
        return PlainProgress(total, initial)
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, unit="upd", dynamic_ncols=True)


def run_ppo(
    env: Any,
    cfg: C.TrainConfig,
    state_path: Path | None = None,
    resume: bool = False,
    progress: bool | str = True,
    stop_after: int | None = None,
    trainer: Trainer | None = None,
    progress_fn: ProgressFn | None = None,
    max_seconds: float | None = None,
) -> tuple[Trainer, TrainState, dict[str, Any]]:
    """Train PPO on ``env``, saving the training state to ``state_path`` periodically.

    Args:
        env: goal-conditioned env (one instance).
        cfg: configuration (``cfg.ppo`` is used here).
        state_path: where the training state is saved (None: never).
        resume: continue from ``state_path`` if it exists (see :func:`check_resumable`).
        progress: show a tqdm bar with SPS and success rate (`LINES`: plain lines).
        stop_after: stop (after saving) once this many updates are done in total; for
            time-boxed runs and tests.
        trainer: a trainer already built for ``(env, cfg.ppo)`` (reuses its compilation).
        progress_fn: called after every update as ``progress_fn(env_steps, metrics)``
            with the update's metrics flattened to ``{"success_rate": ..., "loss/total":
            ...}`` (Brax's ``train(progress_fn=...)`` convention).
        max_seconds: stop (after saving) once this much wall time has passed in this
            call; ``log["stopped"]`` then says so.

    Returns:
        ``(trainer, train_state, log)`` with ``log`` = updates, env steps, wall time and a
        short learning curve.
    """
    trainer = trainer or make_trainer(env, cfg.ppo, discrete=cfg.env.discrete)
    ts, log = run_updates(trainer, cfg.ppo.num_updates, cfg.ppo.steps_per_update, cfg,
                          jax.random.key(cfg.ppo.seed), state_path, resume, progress,
                          stop_after, progress_fn, max_seconds=max_seconds)
    return trainer, ts, log


ProgressFn = Callable[[int, dict[str, float]], None]
"""``(env_steps, metrics) -> None``, called after every update."""


def flat_metrics(metrics: Any, prefix: str = "") -> dict[str, float]:
    """A metrics NamedTuple (nested ones too) as ``{"name": float, "loss/total": ...}``."""
    out: dict[str, float] = {}
    for name, value in zip(metrics._fields, metrics, strict=True):
        if hasattr(value, "_fields"):
            out.update(flat_metrics(value, f"{prefix}{name}/"))
        else:
            out[f"{prefix}{name}"] = float(np.asarray(value).mean())
    return out


def run_updates(
    trainer: Any, num_updates: int, steps_per_update: int, cfg: C.TrainConfig,
    key: jax.Array, state_path: Path | None = None, resume: bool = False,
    progress: bool | str = True, stop_after: int | None = None,
    progress_fn: ProgressFn | None = None, keep_last_good: bool = True,
    max_seconds: float | None = None,
) -> tuple[Any, dict[str, Any]]:
    """The Python loop around a jitted ``trainer.update`` (PPO or GCSL).

    It only logs, checks and saves: a NaN/Inf loss stops the run at that update
    (:class:`TrainingDivergedError`, the state before it is saved), the whole
    training state is saved every ``cfg.checkpoint_every`` updates (atomic), and
    ``resume`` continues from the saved state.

    Args:
        trainer: ``init(key) -> state`` (with an ``update`` counter) and
            ``update(state) -> (state, metrics)``; metrics have ``success_rate``,
            ``steps_to_goal`` and a ``loss`` NamedTuple with ``entropy``.
        num_updates: updates of the whole run.
        steps_per_update: env steps per update.
        cfg: the whole configuration (saved with the state, checked on resume).
        key: PRNG key of ``trainer.init``.
        keep_last_good: keep the state before each update in memory, so that a
            diverging update saves it; False for trainers that donate their state (the
            last periodic save is then the last good state).
        max_seconds: a time box: after the update that passes it, the state is saved and
            the loop ends; ``log["stopped"]`` says at which update.

    Returns:
        ``(state, log)``.
    """
    resuming = resume and state_path is not None and ck.paths(state_path)[0].exists()
    if resuming:
        check_resumable(ck.read_metadata(state_path).get("config", {}), C.to_dict(cfg),
                        state_path)
    ts = trainer.init(key)
    log: dict[str, Any] = {"wall_time_s": 0.0, "curve": []}
    if resuming:
        ts, meta = ck.load_pytree(state_path, ts)
        log = meta["log"]
    start = int(ts.update)
    log["started_at_update"] = start
    end = num_updates if stop_after is None else min(stop_after, num_updates)
    bar = _progress(num_updates, start, progress)
    curve_every = max(num_updates // 50, 1)

    def save(u: int) -> None:
        if state_path is not None:
            ck.save_pytree(state_path, ts, {"kind": "train_state", "config": C.to_dict(cfg),
                                            "updates": u, "log": log})

    t_last, saved = time.perf_counter(), start
    deadline = None if max_seconds is None else t_last + max_seconds
    log.pop("stopped", None)
    for u in range(start, end):
        good = ts if keep_last_good else None
        ts, m = trainer.update(ts)
        bad = first_non_finite(m.loss)
        if bad is not None:
            if good is not None:
                ts, saved = good, u
                save(u)
            raise TrainingDivergedError(
                f"update {u + 1}: {bad} is not finite; training stopped"
                + (f", the training state of update {saved} is kept in "
                   f"{ck.paths(state_path)[0]}" if state_path is not None else ""))
        if (u + 1) % curve_every == 0 or u + 1 == end or bar is not None or progress_fn:
            m = jax.device_get(m)
            now = time.perf_counter()
            log["wall_time_s"] += now - t_last
            sps = steps_per_update / max(now - t_last, 1e-9)
            t_last = now
            if progress_fn is not None:
                progress_fn((u + 1) * steps_per_update, {**flat_metrics(m), "sps": sps})
            if (u + 1) % curve_every == 0:
                log["curve"].append({"env_steps": (u + 1) * steps_per_update,
                                     "success_rate": round(float(m.success_rate), 4),
                                     "steps_to_goal": round(float(m.steps_to_goal), 2),
                                     "entropy": round(float(m.loss.entropy), 4)})
            if bar is not None:
                bar.update(1)
                bar.set_postfix(sps=f"{sps:.0f}", success=f"{float(m.success_rate):.3f}",
                                steps=f"{float(m.steps_to_goal):.1f}",
                                ent=f"{float(m.loss.entropy):.2f}")
        out_of_time = deadline is not None and u + 1 < end and time.perf_counter() >= deadline
        if out_of_time:
            log["stopped"] = (f"time limit of {max_seconds:g} s: stopped after update {u + 1} "
                              f"of {num_updates}")
        if (u + 1) % cfg.checkpoint_every == 0 or u + 1 == end or out_of_time:
            save(u + 1)
            saved = u + 1
        if out_of_time:
            break
    if bar is not None:
        bar.close()
    log["updates"] = int(ts.update)
    log["env_steps"] = int(ts.update) * steps_per_update
    return ts, log


def run_gcsl(env: Any, cfg: C.TrainConfig, state_path: Path | None = None,
             resume: bool = False, progress: bool | str = True, stop_after: int | None = None,
             progress_fn: ProgressFn | None = None, max_seconds: float | None = None):
    """Train with GCSL (Alg. 2, :mod:`gcrl_ltl.training.gcsl`) on a resample-mode goal env.

    Returns:
        ``(trainer, state, log)`` as :func:`run_ppo`; ``state.params`` holds the policy,
        critic, Q head and 𝒱.
    """
    from gcrl_ltl.training.gcsl import make_gcsl_trainer

    try:  # settings that only the built env can check (its goals), as one line
        trainer = make_gcsl_trainer(env, cfg.gcsl)
    except ValueError as e:
        raise V.ConfigError(str(e)) from e
    # the update donates its state (the replay buffer is large): no copy is kept, so a
    # diverging run keeps the last periodic save
    ts, log = run_updates(trainer, cfg.gcsl.num_updates, cfg.gcsl.steps_per_update, cfg,
                          jax.random.key(cfg.gcsl.seed), state_path, resume, progress,
                          stop_after, progress_fn, keep_last_good=False,
                          max_seconds=max_seconds)
    return trainer, ts, log


def _both(first: ProgressFn | None, second: ProgressFn) -> ProgressFn:
    if first is None:
        return second

    def call(step: int, metrics: dict[str, float]) -> None:
        first(step, metrics)
        second(step, metrics)

    return call


def tensorboard_logger(logdir: str | Path) -> ProgressFn:
    """A ``progress_fn`` writing every metric as a TensorBoard scalar under ``logdir``
    (``tensorboardX``, installed with Brax); step = env steps."""
    from tensorboardX import SummaryWriter

    writer = SummaryWriter(str(logdir))

    def log(step: int, metrics: dict[str, float]) -> None:
        for name, value in metrics.items():
            writer.add_scalar(name, value, step)
        writer.flush()

    return log


RESUMABLE_FIELDS = ("ppo.total_steps", "gcsl.total_steps", "gcsl.goal_value_fit",
                    "checkpoint_every", "eval.num_envs", "eval.seed")
"""Settings that may change on resume: they do not change the result so far (the run
is extended or shortened; a linear/cosine learning-rate schedule is stretched from the
current update on; GCSL's ``goal_value_fit`` acts after training). The sections fitted
after training (`AFTER_TRAINING`) may change too."""


class TrainingDivergedError(RuntimeError):
    """A loss became NaN or infinite; the message names the update and the metric."""


def first_non_finite(metrics: Any) -> str | None:
    """The name of the first non-finite scalar of a metrics NamedTuple, or None."""
    values = jax.device_get(metrics)
    for name, value in zip(values._fields, values, strict=True):
        if not np.all(np.isfinite(np.asarray(value))):
            return f"{name} = {np.asarray(value).ravel()[0]}"
    return None


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and k != "config":
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _acting_setup(env_name: str, cfg: C.TrainConfig, near: str | Path | None = None) -> Any:
    """The agent's env (:func:`gcrl_ltl.acting.agent_envs.agent_env`: its primitives at the
    acting temperature) on the training layouts."""
    from gcrl_ltl.acting import agent_envs

    config = dict(cfg.env.config)
    split = ({"layout_split": config.get("layout_split", "train")}
             if envs_mjx.spec(env_name).layout_splits else {})
    return agent_envs.agent_env(env_name, config, gamma=C.learner(cfg).gamma,
                                timeout=cfg.env.episode_length,
                                primitives=cfg.env.primitives,
                                trained_temperature=cfg.env.primitive_temperature,
                                primitives_near=near, **split)


AFTER_TRAINING = ("goal_value.", "next_labels.", "env.value_config.")
"""Config sections fitted after the agent's updates: free to change on resume (and absent
from training states saved before the label model existed)."""


def check_resumable(saved: dict[str, Any], now: dict[str, Any], path: Any) -> None:
    """Refuse to resume a training state under settings that change the result so far.

    Raises:
        CheckpointMismatchError: naming every such field with both values.
    """
    a, b = _flat(saved), _flat(now)
    changed = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)
               and k not in RESUMABLE_FIELDS and not k.startswith(AFTER_TRAINING)]
    if changed:
        raise ck.CheckpointMismatchError(
            f"{path}: cannot resume with other settings: "
            + "; ".join(f"{k} was {a.get(k)!r}, now {b.get(k)!r}" for k in changed)
            + f" (only {', '.join(RESUMABLE_FIELDS)} and "
            f"{', '.join(p + '*' for p in AFTER_TRAINING)} may change)")


def run_goal_value(env_resample: Any, trainer: Trainer, params: dict[str, Any],
                   cfg: C.TrainConfig, progress: bool | str = True) -> tuple[Any, dict[str, Any]]:
    """Regress 𝒱 on goal-chasing trajectories of the trained policy (see ``goal_value_train``).

    Returns:
        ``(goal_value_params, log)``.
    """
    nets, act_name = trainer.nets, C.learner(cfg).activation
    goal_vectors = env_resample.goal_vectors

    def act_fn(p, rng, obs):
        return act(nets, p, rng, obs)[0]

    def value_all(p, base_obs):
        return value_all_goals(p["value"], base_obs, goal_vectors, act_name)

    init, one_round = make_goal_value_trainer(env_resample, act_fn, value_all, cfg.goal_value,
                                              act_name,
                                              position=envs_mjx.spec(cfg.env.name).position)
    gs = init(jax.random.key(cfg.goal_value.seed))
    t0 = time.perf_counter()
    losses = []
    bar = _progress(cfg.goal_value.rounds, 0, progress)
    for _ in range(cfg.goal_value.rounds):
        gs, m = one_round(gs, params)
        losses.append(round(float(m.loss), 6))
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f"{losses[-1]:.5f}")
    if bar is not None:
        bar.close()
    return gs.params, {"wall_time_s": time.perf_counter() - t0, "losses": losses}


def versions() -> dict[str, str]:
    """Versions of Python, JAX, NumPy, MuJoCo, the project, and its source revision."""
    from importlib.metadata import PackageNotFoundError, version

    def installed(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "not installed"

    return {"python": platform.python_version(), "jax": jax.__version__,
            "jaxlib": installed("jaxlib"), "numpy": np.__version__,
            "mujoco": installed("mujoco"), "mujoco_mjx": installed("mujoco-mjx"),
            "brax": installed("brax"), "gcrl_ltl": installed("gcrl-ltl"),
            **source_revision()}


def source_revision() -> dict[str, str]:
    """``git_commit`` (40 hex digits, or ``"unknown"`` outside a git checkout) and
    ``source_state``: ``"clean"``, or ``"uncommitted changes <sha256 of git diff HEAD>"``.

    A copy of the tree without ``.git`` (a remote GPU machine) reports what its launcher
    recorded in ``GCRL_LTL_GIT_COMMIT`` and ``GCRL_LTL_SOURCE_STATE`` (``python -m
    gcrl_ltl.training.train --source-env`` prints them for the current checkout)."""
    import hashlib
    import os

    launcher = os.environ.get("GCRL_LTL_GIT_COMMIT", "")
    if len(launcher) == 40 and not (Path(__file__).resolve().parents[3] / ".git").exists():
        return {"git_commit": launcher, "source_state": os.environ.get(
            "GCRL_LTL_SOURCE_STATE", "unknown") + " (recorded by the launcher)"}

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", *args], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=False)

    try:
        head = git("rev-parse", "HEAD")
        commit = head.stdout.strip()
        if head.returncode != 0 or len(commit) != 40:
            return {"git_commit": "unknown", "source_state": "not a git checkout"}
        dirty = git("status", "--porcelain", "--untracked-files=no").stdout.strip()
        diff = git("diff", "HEAD").stdout
    except OSError:
        return {"git_commit": "unknown", "source_state": "git not available"}
    state = (f"uncommitted changes {hashlib.sha256(diff.encode()).hexdigest()[:16]}"
             if dirty else "clean")
    return {"git_commit": commit, "source_state": state}


def train_goal_conditioned(
    env_name: str,
    preset: str | None = None,
    overrides: Sequence[str] = (),
    out_dir: str | Path = "runs",
    resume: bool = False,
    progress: bool | str = True,
    name: str | None = None,
    stop_after: int | None = None,
    progress_fn: ProgressFn | None = None,
    logdir: str | Path | None = None,
    max_seconds: float | None = None,
) -> Path:
    """Train a goal-conditioned agent and its goal-value function; save the checkpoint.

    Args:
        env_name: ``envs_mjx`` environment name (sets ``env.name``).
        preset: config preset (default: ``env_name``).
        overrides: ``key=value`` strings (see :mod:`gcrl_ltl.training.config`).
        out_dir: directory of ``<name>.npz/.json`` and of the training state.
        resume: continue from ``<out>/<name>.train.npz`` if present.
        progress: tqdm progress bars; `LINES`: a plain line a minute instead (logs);
            False: nothing.
        name: checkpoint name (default: ``env_name``).
        stop_after: stop PPO after this many updates (the training state is saved; no
            final checkpoint); resume later with ``resume=True``.
        progress_fn: ``(env_steps, metrics) -> None`` after every update (see
            :func:`run_ppo`).
        logdir: also write every metric as a TensorBoard scalar there.
        max_seconds: time box of the PPO / GCSL updates: when it runs out, the agent
            trained so far is finished and saved as usual (PPO: 𝒱 is still regressed) and
            its sidecar's ``training.stopped`` says after how many updates; ``resume=True``
            with a larger box continues from the saved training state.

    Returns:
        Path of the final ``.npz`` (or of the training state if stopped early).
    """
    t_start = time.perf_counter()
    # the code this process runs: a checkout that moves on during a long run must not
    # relabel it with a later commit
    started_with = versions()
    cfg = C.get_preset(preset or C.default_preset(env_name), env_name)
    cfg = C.apply_overrides(cfg, overrides)
    if cfg.env.name != env_name:
        raise V.ConfigError(f"env.name = {cfg.env.name!r}: the environment is chosen by the "
                            f"ENV argument ({env_name}), not by an override")
    C.validate(cfg)
    name = name or env_name
    out = V.check_writable_dir("--out", out_dir)
    check_primitives(cfg.env, out)
    # 𝒱 fitted after training: PPO's, GCSL's with goal_value_fit=legs (else Alg. 2's inside
    # its loop)
    fits_goal_value = cfg.algorithm == "ppo" or cfg.gcsl.goal_value_fit == "legs"
    try:  # 𝒱's settings and a label model's features: say so before training
        if fits_goal_value:
            check_goal_value_config(cfg.goal_value)
        next_labels.model_sensors(env_name, cfg.next_labels)
    except ValueError as e:
        raise V.ConfigError(str(e)) from e
    state_path = out / f"{name}.train"
    if logdir is not None:
        V.check_writable_dir("--logdir", logdir)
        progress_fn = _both(progress_fn, tensorboard_logger(logdir))
    env = build_env(cfg.env, near=out)  # the env the agent acts in: sanity evaluation, metadata
    if fits_goal_value:  # what 𝒱's input needs of the env (e.g. places), before training
        try:
            check_goal_value_config(cfg.goal_value, env)
        except ValueError as e:
            raise V.ConfigError(str(e)) from e
    if cfg.algorithm == "gcsl":
        env_resample = build_env(cfg.env, on_reach="resample", near=out)  # 𝒱's sanity check
        trainer, ts, log = run_gcsl(learner_env(cfg.env, env_resample, "resample", out), cfg,
                                    state_path, resume, progress, stop_after, progress_fn,
                                    max_seconds)
        if log["updates"] < cfg.gcsl.num_updates and "stopped" not in log:
            return ck.paths(state_path)[0]
        params = dict(ts.params)
        timing = {"gcsl_wall_time_s": round(log["wall_time_s"], 1)}
        how = ("goal-conditioned supervised learning with the goal graph (Alg. 2): hindsight-"
               "relabelled maximum likelihood for the policy, hindsight returns for V and Q, "
               "and the goal-value function regressed with it (Eq. 5)")
        if cfg.gcsl.goal_value_fit == "legs":
            params["goal_value"], gv_log = run_goal_value(
                acting_resample_env(cfg, values=True, near=out), trainer, ts.params, cfg,
                progress)
            timing.update(goal_value_wall_time_s=round(gv_log["wall_time_s"], 1),
                          goal_value_losses=gv_log["losses"])
            how += ("; the agent ships instead a goal-value function fitted after training "
                    "on the returns of the legs it drives (gcsl.goal_value_fit=legs)")
    else:
        trainer, ts, log = run_ppo(learner_env(cfg.env, env, near=out), cfg, state_path, resume,
                                   progress, stop_after, progress_fn=progress_fn,
                                   max_seconds=max_seconds)
        if log["updates"] < cfg.ppo.num_updates and "stopped" not in log:
            return ck.paths(state_path)[0]
        env_resample = acting_resample_env(cfg, near=out)  # also 𝒱's sanity check
        gv_params, gv_log = run_goal_value(acting_resample_env(cfg, values=True, near=out)
                                           if cfg.env.value_config else env_resample,
                                           trainer, ts.params, cfg, progress)
        params = {"policy": ts.params["policy"], "value": ts.params["value"],
                  "q": ts.params["q"], "goal_value": gv_params}
        timing = {"ppo_wall_time_s": round(log["wall_time_s"], 1),
                  "goal_value_wall_time_s": round(gv_log["wall_time_s"], 1),
                  "goal_value_losses": gv_log["losses"]}
        how = ("goal-conditioned PPO with a Q head (Alg. 1), then regression of the "
               "goal-value function on goal-chasing trajectories (Eq. 5)")
        if next_labels.applies(env_name, cfg.env, cfg.next_labels):
            activation = C.learner(cfg).activation
            acting_env = _acting_setup(env_name, cfg, out)  # the env the agent acts in
            scores = next_labels.agent_scores(params, env.goal_vectors, activation,
                                              acting_env.action_scores)
            params[next_labels.PARAMS_KEY], record = next_labels.fit_next_labels(
                acting_env.env, cfg.next_labels, activation, scores=scores,
                sensors=next_labels.model_sensors(env_name, cfg.next_labels))
            timing["next_labels"] = {**record, "check_layout_split": "training (fresh walks)"}
            how += ", and the label model of the reach-avoid rule"
    if not fits_goal_value:  # Alg. 2 regresses the paper's 𝒱 (concatenated input)
        cfg = C.replace(cfg, **{"goal_value.input": "concat", "goal_value.head": "sigmoid",
                                "goal_value.first_step": "critic"})
    evaluation = evaluate_goal_reaching(env, trainer.nets, params, cfg)
    evaluation["goal_value"] = goal_value_sanity(env_resample, trainer.nets, params, cfg)
    device = jax.devices()[0]
    meta = {
        "kind": "agent",
        "env_name": env_name,
        "env_config": dict(cfg.env.config),
        "episode_length": cfg.env.episode_length,
        "goal_seed": cfg.env.goal_seed,
        **ck.env_metadata(env),
        "discrete": cfg.env.discrete,
        "activation": C.learner(cfg).activation,
        "networks": {k: ck.layer_widths(v) for k, v in params.items()},
        "config": C.to_dict(cfg),
        "goal_value_input": cfg.goal_value.spec.to_dict(),
        "training": {
            "command": " ".join(["gcrl-ltl train", env_name,
                                 *([f"--preset {preset}"] if preset else []),
                                 *(f"--set {o}" for o in overrides),
                                 *([f"--max-seconds {max_seconds:g}"] if max_seconds else [])]),
            "algorithm": cfg.algorithm, "how": how,
            "env_steps": log["env_steps"], "updates": log["updates"], **timing,
            **({"stopped": log["stopped"]} if "stopped" in log else {}),
            "total_wall_time_s": round(time.perf_counter() - t_start, 1),
            "resumed": bool(resume), "seed": C.learner(cfg).seed,
            "device": f"{device.platform}:{device.device_kind} x{jax.device_count()}",
            "curve": log["curve"],
        },
        "evaluation": evaluation,
        "versions": started_with,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    return ck.save_checkpoint(out / name, params, meta, goal_vectors=env.goal_vectors)


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m gcrl_ltl.training.train ...`` is ``gcrl-ltl train ...`` (one entry point);
    ``--source-env`` prints the source revision as shell assignments for a launcher."""
    from gcrl_ltl.commands.cli import main as cli_main

    argv = sys.argv[1:] if argv is None else list(argv)
    if argv == ["--source-env"]:
        rev = source_revision()
        print(f"export GCRL_LTL_GIT_COMMIT={rev['git_commit']}\n"
              f"export GCRL_LTL_SOURCE_STATE='{rev['source_state']}'")
        return
    sys.exit(cli_main(["train", *argv]))


if __name__ == "__main__":
    main()
