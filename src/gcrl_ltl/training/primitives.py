"""Primitive skills UP, DOWN, LEFT, RIGHT of any environment (Sec. 4, App. G.2).

The goal-conditioned agent on ZoneEnv and Ant-16rooms acts through pretrained
skills that move the robot along the world axes (the paper's convention):

| k | name | world direction |
|---|---|---|
| 0 | UP    | +x |
| 1 | DOWN  | −x |
| 2 | LEFT  | +y |
| 3 | RIGHT | −y |

What a skill sees, what it is rewarded for and how it is trained is the
environment's `envs_mjx.spec.SkillSpec` (`ZONE_SKILLS` in `envs_mjx.zones`: Eq. 7
on the 12 robot sensors; `ANT_SKILLS` in `envs_mjx.ant16rooms`: Eq. 8 on the ant's
27 proprioceptive values). This module is the same for every environment.

**Commands.** One Gaussian policy serves all skills: it sees the skill sensors
and a *command* w ∈ R^4, the weights of the 4 primitives, normalised to sum 1
(`mix_commands`); a single primitive k is the one-hot command e_k. The command's
direction is the unit vector along Σ_k w_k AXES[k] (`command_axis`; zero when
the weights cancel, e.g. UP + DOWN: "stand still"). Trained on one-hot commands
only (`single_commands`, ZoneEnv), the policy is the paper's four primitives; trained
on the 16 mixes (Ant), it also walks the diagonals (module notes below).

**Training** (`PrimitiveTrainingEnv`, `train_primitives`): with the project's PPO
(`gcrl_ltl.rl.ppo`), on the env built with the spec's `train_overrides` (no zones, no
walls, no maze) and its `train_only_overrides` (the Ant: a stricter health, so that an
episode ends where a fall begins), episodes of the spec's length, each with a command drawn
uniformly from the training commands (redrawn after a step with probability
`switch_prob`), rewarded by the spec's reward with v = planar displacement / dt
along the command's axis.

**Acting** (`PrimitiveActionEnv`): discrete action i is one env step with the
deterministic action (the Gaussian mean, clipped to ±1 like a deterministic
Stable-Baselines3 action) for command row i of the action set, scaled by a
temperature and clipped to ±1. The action set is the 4 single primitives
(ZoneEnv, the paper) or the 16 normalised mixes of the reference's Ant
(`mix_commands`). A mix is executed either by the policy conditioned on it
(`mix="command"`) or as the weighted sum of the single primitives' actions
(`mix="torque"`, the reference's). The combined action "s + t" of Fig. 5 is the
sum of two discrete actions' env actions, scaled and clipped the same way.

Train and save the weights (`checkpoints/<spec.checkpoint>.npz` + `.json`):

    python -m gcrl_ltl.training.primitives --env zones --steps 4000000
    python -m gcrl_ltl.training.primitives --env ant16rooms --commands mixes --steps 60000000 \
        --set num_envs=8192 minibatches=32 --max-seconds 400

(`--env envs_mjx.ant16rooms:Ant16Rooms` until `ant16rooms` is registered.) A
checkpoint's metadata records its action set (`action_set`: `"single"` or
`"mixes"`, and `mix`), and `PrimitiveActionEnv.from_checkpoint` builds the matching
wrapper. For mixed commands the CLI evaluates both executions of every mix (the
policy conditioned on it, and the torque sum of the singles, `torque_mix_*` in
the metadata), so the choice between them is read off the sidecar.

Ant, on the 2-core CPU (20 min, 3.9 M env steps, `runs/ant_primitives_cpu.json`):
the deterministic policy stands still (|v| < 0.01 m/s for every command after 50
steps) while the training return rises (−6 → 890 per 1000-step episode: the ant
first learns to stay up at a low control cost). With 512 × 32 steps per update
(`--set num_envs=512 rollout_len=32 minibatches=8`, 17.4 M env steps in 69 min,
`checkpoints/ant_primitives_cpu.json`) it walks: 1.07–1.52 m/s along each axis, but
with ~0.5 m/s of sideways drift and a fall within 300 steps in 19–41 % of the starts
(README, *Environments*). Brax's ant needs O(50 M) env steps to run well, i.e. a GPU.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State, Wrapper

from envs_mjx.spec import SkillSpec
from gcrl_ltl.rl import nn
from gcrl_ltl.rl.ppo import PPOConfig, make_trainer
from gcrl_ltl.rl.wrappers import STEPS, EpisodeWrapper
from gcrl_ltl.training import checkpoint as ck
from gcrl_ltl.training.checkpoint import CHECKPOINT_DIR

DIRECTIONS = ("up", "down", "left", "right")
"""Names of the primitives, in action order."""
AXES = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], np.float32)
"""World-frame unit vector of each primitive, [4, 2]."""
COMMAND_SIZE = len(DIRECTIONS)
"""Size of a command (the weights of the 4 primitives)."""
DIRECTION = "direction"
"""`info` key of `PrimitiveTrainingEnv`: int32, the row of the training commands in force."""
SWITCH_PROB = 0.005
"""Per-step probability of a new command when training the committed primitives.

Measured on ZoneEnv (4 M env steps each, deterministic actions): without
switches the primitives move at 1.44–1.47 m/s along their axis with 0.03–0.06 m/s
sideways drift once under way, but after a switch they recover slowly (mean
Eq. 7 reward 0.58 when the direction changes every 100 steps); with 0.005,
1.41–1.45 m/s, 0.05–0.20 m/s drift, and 0.98 under switches every 100 steps.
The agent switches primitives, so the committed weights use 0.005."""
DEFAULT_CHECKPOINT = CHECKPOINT_DIR / "zone_primitives"
"""The committed ZoneEnv weights."""
KIND = "primitives"
"""`kind` in a primitives checkpoint's metadata (`"zone_primitives"` in older ones)."""
MIXES = ("command", "torque")
"""How a discrete action executes a mix of primitives (module docstring)."""


# ----------------------------------------------------------------------------- commands


def single_commands() -> np.ndarray:
    """float32[4, 4]: the one-hot commands of UP, DOWN, LEFT, RIGHT."""
    return np.eye(COMMAND_SIZE, dtype=np.float32)


def mix_commands() -> np.ndarray:
    """float32[16, 4]: every w ∈ {0, 1}^4 normalised to sum 1 (row 0 = all zero).

    Row i has w_k = bit k of i: rows 1, 2, 4, 8 are UP, DOWN, LEFT, RIGHT; 5 is
    UP + LEFT (+x +y), 6 DOWN + LEFT, 9 UP + RIGHT, 10 DOWN + RIGHT; 3, 12, 15 and
    0 have no direction.
    """
    bits = (np.arange(16)[:, None] >> np.arange(COMMAND_SIZE)) & 1
    return (bits / np.maximum(bits.sum(1, keepdims=True), 1)).astype(np.float32)


def command_names(commands: np.ndarray) -> list[str]:
    """``"up"``, ``"up+left"``, ``"none"``... for each row of ``commands[C, 4]``."""
    return ["+".join(d for d, w in zip(DIRECTIONS, row, strict=True) if w > 0) or "none"
            for row in np.asarray(commands)]


def command_axis(command: jax.Array) -> jax.Array:
    """The world-frame unit vector ``float32[..., 2]`` along Σ_k w_k AXES[k] (0 if it cancels).

    Args:
        command: weights ``float[..., 4]``.
    """
    v = jnp.asarray(command, jnp.float32) @ jnp.asarray(AXES)
    norm = jnp.linalg.norm(v, axis=-1, keepdims=True)
    return jnp.where(norm > 1e-6, v / jnp.maximum(norm, 1e-6), 0.0)


# ----------------------------------------------------------------------------- policy


def activation(skills: SkillSpec) -> str:
    """Hidden activation of the skill policy (its PPO overrides; default tanh)."""
    return str(skills.ppo.get("activation", "tanh"))


def skill_obs(skills: SkillSpec, env_obs: jax.Array, command: jax.Array) -> jax.Array:
    """Policy input ``float32[..., S + 4]``: the skill sensors of ``env_obs[..., O]`` ⊕ the
    command ``float[..., 4]`` (shapes broadcast)."""
    sensors = skills.sensors(env_obs)
    command = jnp.asarray(command, jnp.float32)
    batch = jnp.broadcast_shapes(sensors.shape[:-1], command.shape[:-1])
    return jnp.concatenate([jnp.broadcast_to(sensors, (*batch, sensors.shape[-1])),
                            jnp.broadcast_to(command, (*batch, COMMAND_SIZE))], axis=-1)


def skill_action(policy: nn.Params, skills: SkillSpec, env_obs: jax.Array, command: jax.Array,
                 temperature: float = 1.0) -> jax.Array:
    """The policy's deterministic env action for a command, ``float32[..., A]``:
    ``clip(temperature · clip(mean, ±1), ±1)``.

    Args:
        policy: skill policy MLP parameters.
        skills: the environment's skill spec.
        env_obs: env observation ``float[..., O]``.
        command: ``float[..., 4]`` (e.g. a row of `single_commands` or `mix_commands`).
        temperature: scale applied to the deterministic action before clipping.
    """
    mean = nn.apply(policy, skill_obs(skills, env_obs, command), activation(skills))
    return jnp.clip(temperature * jnp.clip(mean, -1.0, 1.0), -1.0, 1.0)


def command_actions(policy: nn.Params, skills: SkillSpec, env_obs: jax.Array,
                    commands: jax.Array, temperature: float = 1.0,
                    mix: str = "command") -> jax.Array:
    """Env actions of every command row at once, ``float32[..., C, A]``.

    Args:
        policy, skills, env_obs, temperature: as `skill_action`.
        commands: ``float[..., C, 4]`` (batch dimensions broadcast with ``env_obs``'s).
        mix: ``"command"`` feeds each row to the policy; ``"torque"`` takes
            ``clip(temperature · Σ_k w_k clip(mean_k, ±1), ±1)`` of the 4 single
            primitives' means (identical for one-hot rows).
    """
    commands = jnp.asarray(commands, jnp.float32)
    if mix == "command":
        return skill_action(policy, skills, env_obs[..., None, :], commands, temperature)
    if mix != "torque":
        raise ValueError(f"mix must be one of {MIXES}: {mix!r}")
    singles = skill_action(policy, skills, env_obs[..., None, :], single_commands())  # [..., 4, A]
    return jnp.clip(temperature * jnp.einsum("ck,...ka->...ca", commands, singles), -1.0, 1.0)


# ----------------------------------------------------------------------------- training env


class PrimitiveTrainingEnv(EpisodeWrapper):
    """Episodes for training the command-conditioned skill policy (one instance).

    Over `EpisodeWrapper` (auto-reset, timeouts as truncations): each episode
    draws a row of `commands` uniformly (`info["direction"]`); the reward is the
    skill spec's for that command's axis; the observation is `skill_obs`. With
    `switch_prob` > 0 the command is also redrawn after a step with that
    probability, so that the policy learns to leave any motion, as it must when
    the agent switches primitives. The episode ends early when the env's `done`
    is set (Ant: fallen over).
    """

    discrete_actions = False

    def __init__(self, env: Env, skills: SkillSpec, episode_length: int | None = None,
                 switch_prob: float = 0.0, commands: np.ndarray | None = None):
        """Wraps `env`.

        Args:
            env: the environment (one instance), built with ``skills.train_overrides``.
            skills: its skill spec.
            episode_length: timeout in env steps (default ``skills.episode_length``).
            switch_prob: per-step probability of drawing a new command.
            commands: ``float[C, 4]`` training commands (default `single_commands`).
        """
        super().__init__(env, episode_length or skills.episode_length)
        self.skills = skills
        self.switch_prob = float(switch_prob)
        self.commands = jnp.asarray(single_commands() if commands is None else commands,
                                    jnp.float32)
        self._axes = command_axis(self.commands)
        self._dt = float(self.env.unwrapped.dt)

    @property
    def observation_size(self) -> int:
        return self.skills.sensor_size + COMMAND_SIZE

    def reset(self, rng: jax.Array) -> State:
        """Starts the first episode at a random point of its timeout, so that the
        vmapped episodes do not all end on the same step."""
        rng, key = jax.random.split(rng)
        state = super().reset(rng)
        steps = jax.random.randint(key, (), 0, self.episode_length)
        return state.replace(info={**state.info, STEPS: steps.astype(jnp.int32)})

    def reset_episode(self, rng: jax.Array) -> State:
        k_env, k_dir = jax.random.split(rng)
        state = self.env.reset(k_env)
        row = jax.random.randint(k_dir, (), 0, len(self.commands))
        return state.replace(obs=skill_obs(self.skills, state.obs, self.commands[row]),
                             info={**state.info, DIRECTION: row})

    def transition(self, state: State, next_state: State, action: jax.Array,
                   rng: jax.Array) -> tuple[State, jax.Array, jax.Array]:
        row = state.info[DIRECTION]
        pos = self.skills.planar_position
        velocity = (pos(next_state) - pos(state)) / self._dt
        reward = self.skills.reward(state, next_state, action, velocity, self._axes[row])
        k_switch, k_dir = jax.random.split(rng)
        switch = jax.random.uniform(k_switch) < self.switch_prob
        new_row = jnp.where(switch, jax.random.randint(k_dir, (), 0, len(self.commands)), row)
        next_state = next_state.replace(
            obs=skill_obs(self.skills, next_state.obs, self.commands[new_row]),
            info={**next_state.info, DIRECTION: new_row})
        return next_state, jnp.asarray(reward, jnp.float32), next_state.done > 0


# ----------------------------------------------------------------------------- discrete actions


def skills_of(env: Env | type) -> SkillSpec:
    """The skill spec of an environment (instance, wrapped or not, or class): its
    module's ``SPEC.skills``, or the module's one `SkillSpec` constant (`ZONE_SKILLS`,
    `ANT_SKILLS`) while the spec names none.

    Raises:
        ValueError: the env's module declares no skills (pass them explicitly).
    """
    cls = env if isinstance(env, type) else type(env.unwrapped)
    module = sys.modules[cls.__module__]
    spec = getattr(module, "SPEC", None)
    if getattr(spec, "skills", None) is not None:
        return spec.skills
    found = [v for v in vars(module).values() if isinstance(v, SkillSpec)]
    if len(found) != 1:
        raise ValueError(f"{module.__name__} declares {len(found)} skill specs; pass `skills`")
    return found[0]


class PrimitiveActionEnv(Wrapper):
    """An env whose discrete actions are primitives or mixes of them (one instance).

    Action i = one env step with the env action of command row i
    (`command_actions`: the 4 single primitives by default, or the 16 mixes of
    `mix_commands`). Observations, states, `labels` and `propositions` are the
    wrapped env's; wrap it in the goal-conditioned wrapper as any env.
    """

    discrete_actions = True

    def __init__(self, env: Env, primitive_params: nn.Params, temperature: float = 1.5,
                 skills: SkillSpec | None = None, commands: np.ndarray | None = None,
                 mix: str = "command"):
        """Wraps `env`.

        Args:
            env: the environment (one instance).
            primitive_params: the skill policy MLP (`load_primitives`).
            temperature: action scale before clipping (ZoneEnv, the reference: 1.25
                in training, 1.5 in evaluation).
            skills: the env's skill spec (default: `skills_of(env)`).
            commands: ``float[A, 4]``, one row per discrete action (default
                `single_commands`; `mix_commands` for the 16 mixes).
            mix: how a mixed row is executed (`command_actions`).
        """
        super().__init__(env)
        if mix not in MIXES:
            raise ValueError(f"mix must be one of {MIXES}: {mix!r}")
        self.primitive_params = primitive_params
        self.temperature = float(temperature)
        self.skills = skills or skills_of(env)
        self.commands = np.asarray(single_commands() if commands is None else commands,
                                   np.float32)
        self.mix = mix

    @classmethod
    def from_checkpoint(cls, env: Env, path: str | Path, temperature: float = 1.0
                        ) -> PrimitiveActionEnv:
        """The action set a primitives checkpoint was made for (its metadata's
        ``action_set``: ``"single"`` or ``"mixes"``, and ``mix``)."""
        policy, meta = load_primitives(path)
        mixes = meta.get("action_set", "single") == "mixes"
        return cls(env, policy, temperature, commands=mix_commands() if mixes else None,
                   mix=meta.get("mix", "command"))

    @property
    def action_size(self) -> int:
        return len(self.commands)

    def step(self, state: State, action: jax.Array) -> State:
        """One env step of discrete action `action` (int scalar)."""
        row = jnp.asarray(self.commands)[action]
        if self.mix == "command":
            a = skill_action(self.primitive_params, self.skills, state.obs, row, self.temperature)
        else:
            a = command_actions(self.primitive_params, self.skills, state.obs, row[None],
                                self.temperature, self.mix)[0]
        return self.env.step(state, a)

    def step_continuous(self, state: State, action: jax.Array) -> State:
        """One env step with a continuous env action (e.g. `combined_action`)."""
        return self.env.step(state, action)

    def primitive_actions(self, obs: jax.Array) -> jax.Array:
        """``float32[..., A, action_size of env]``: every discrete action's env action."""
        return command_actions(self.primitive_params, self.skills, obs, self.commands,
                               self.temperature, self.mix)

    def combined_action(self, obs: jax.Array, k1: jax.Array, k2: jax.Array) -> jax.Array:
        """Fig. 5's "s + t": ``clip(temperature · (a_k1 + a_k2), ±1)`` with ``a_k`` the
        deterministic action of discrete action k at temperature 1; ``float32[..., A_env]``."""
        rows = jnp.asarray(self.commands)[jnp.stack([jnp.asarray(k1), jnp.asarray(k2)], -1)]
        unit = command_actions(self.primitive_params, self.skills, obs, rows, 1.0, self.mix)
        return jnp.clip(self.temperature * unit.sum(axis=-2), -1.0, 1.0)


# ----------------------------------------------------------------------------- train / save


def skill_ppo_config(skills: SkillSpec, total_steps: int | None = None, seed: int = 0
                     ) -> PPOConfig:
    """PPO for the skills: `PPOConfig` defaults, the spec's overrides, then these arguments.

    Args:
        skills: the skill spec (its ``ppo`` mapping: field names of `PPOConfig`).
        total_steps: env steps in total (default: the spec's or `PPOConfig`'s).
        seed: the seed.
    """
    cfg = dataclasses.replace(PPOConfig(), **dict(skills.ppo), seed=seed)
    return cfg if total_steps is None else dataclasses.replace(cfg, total_steps=total_steps)


def train_primitives(env: Env, skills: SkillSpec, cfg: PPOConfig,
                     switch_prob: float = SWITCH_PROB, commands: np.ndarray | None = None,
                     log_every: int = 10, max_seconds: float | None = None,
                     on_log: Callable[[nn.Params, dict[str, Any]], None] | None = None,
                     ) -> tuple[nn.Params, dict[str, Any]]:
    """Trains the command-conditioned skill policy.

    Args:
        env: the environment (one instance), built with ``skills.train_overrides``.
        skills: its skill spec.
        cfg: PPO hyper-parameters (`skill_ppo_config`).
        switch_prob: see `PrimitiveTrainingEnv`.
        commands: training commands ``float[C, 4]`` (default `single_commands`).
        log_every: updates between progress lines (0: silent).
        max_seconds: stop after the first update past this wall time (the learning-rate
            schedule still spans ``cfg.total_steps``).
        on_log: called with ``(policy_params, log)`` at every progress line (snapshots).

    Returns:
        ``(policy_params, log)``; ``log`` has env steps, wall time and a return curve.
    """
    train_env = PrimitiveTrainingEnv(env, skills, switch_prob=switch_prob, commands=commands)
    trainer = make_trainer(train_env, cfg, discrete=False)
    ts = trainer.init(jax.random.key(cfg.seed))
    curve, start, done = [], time.perf_counter(), 0

    def log() -> dict[str, Any]:
        return {"env_steps": done * cfg.steps_per_update, "updates": done,
                "wall_time_s": round(time.perf_counter() - start, 1), "curve": curve}

    for u in range(cfg.num_updates):
        ts, m = trainer.update(ts)
        done = u + 1
        late = max_seconds is not None and time.perf_counter() - start > max_seconds
        if log_every and (done % log_every == 0 or done == cfg.num_updates or late):
            ret = float(m.episode_return)
            curve.append({"env_steps": done * cfg.steps_per_update,
                          "episode_return": round(ret, 2)})
            print(f"update {done}/{cfg.num_updates}  steps {done * cfg.steps_per_update}  "
                  f"return {ret:.1f}  {time.perf_counter() - start:.0f} s", flush=True)
            if on_log is not None:
                on_log(jax.device_get(ts.params["policy"]), log())
        if late:
            break
    return jax.device_get(ts.params["policy"]), log()


def evaluate_primitives(policy: nn.Params, skills: SkillSpec, env: Env, steps: int = 300,
                        warmups: tuple[int, ...] = (0,), num_envs: int = 64, seed: int = 1,
                        temperature: float = 1.0, commands: np.ndarray | None = None,
                        mix: str = "command") -> dict[int, dict[str, dict[str, float]]]:
    """Per command: mean velocity along its axis and mean absolute sideways drift.

    Runs each command deterministically for `steps` env steps from `env.reset`
    states (ZoneEnv: uniform heading; the Ant's training env: uniform yaw) and
    averages the per-step planar velocities of steps ``warmup..steps`` of the
    episodes still running (for a command without a direction, "v_dir" is 0 and
    "v_perp_abs" is the mean speed).

    Args:
        policy, skills: the skill policy and spec.
        env: the environment built with ``skills.train_overrides``.
        steps, num_envs, seed: rollout length, starts, seed.
        warmups: the first steps to leave out, one summary each.
        temperature, commands, mix: as `command_actions` (default `single_commands`).

    Returns:
        ``{warmup: {name: {"v_dir": m/s, "v_perp_abs": m/s, "done": fraction ended}}}``.
    """
    commands = np.asarray(single_commands() if commands is None else commands, np.float32)
    pos = skills.planar_position

    def run(key: jax.Array, row: jax.Array) -> tuple[jax.Array, jax.Array]:
        def body(carry, _):
            s, done = carry
            a = command_actions(policy, skills, s.obs, row[None], temperature, mix)[0]
            s2 = env.step(s, a)
            done = done | (s2.done > 0)
            return (s2, done), ((pos(s2) - pos(s)) / env.dt, done)
        return jax.lax.scan(body, (env.reset(key), jnp.zeros((), bool)), None, length=steps)[1]

    keys = jax.random.split(jax.random.PRNGKey(seed), num_envs)
    vel, done = jax.jit(jax.vmap(jax.vmap(run, in_axes=(0, None)), in_axes=(None, 0)))(
        keys, jnp.asarray(commands))                                        # [C, N, T, (2)]
    vel, done = np.asarray(vel), np.asarray(done)
    axes = np.asarray(command_axis(commands))
    out: dict[int, dict[str, dict[str, float]]] = {}
    for warmup in warmups:
        out[warmup] = {}
        for c, name in enumerate(command_names(commands)):
            v = vel[c, :, warmup:][~done[c, :, warmup:]]                   # [n, 2]
            v_dir = v @ axes[c]
            v_perp = (v[:, 0] * axes[c, 1] - v[:, 1] * axes[c, 0] if axes[c].any()
                      else np.linalg.norm(v, axis=-1))
            out[warmup][name] = {"v_dir": round(float(v_dir.mean()), 4),
                                 "v_perp_abs": round(float(np.abs(v_perp).mean()), 4),
                                 "done": round(float(done[c, :, -1].mean()), 4)}
    return out


def summarize_velocities(per_command: dict[str, dict[str, float]]) -> dict[str, float]:
    """The mean over the commands that have a direction of one `evaluate_primitives` entry.

    Args:
        per_command: ``{name: {"v_dir", "v_perp_abs", "done"}}`` (one warm-up's results).

    Returns:
        ``{"commands": n, "v_dir", "v_perp_abs", "done" (means over the n), "done_max"}``:
        how fast the directional commands move, how much they drift sideways, and the
        share of runs that ended (the Ant fell) within the evaluation, on average and for
        the worst command.

    Raises:
        ValueError: no command of ``per_command`` has a direction.
    """
    rows = [v for name, v in per_command.items()
            if command_axis(jnp.asarray(_command_of(name))).any()]
    if not rows:
        raise ValueError(f"no command with a direction among {sorted(per_command)}")

    def mean(key: str) -> float:
        return round(float(np.mean([r[key] for r in rows])), 4)

    return {"commands": len(rows), "v_dir": mean("v_dir"), "v_perp_abs": mean("v_perp_abs"),
            "done": mean("done"), "done_max": round(float(max(r["done"] for r in rows)), 4)}


def _command_of(name: str) -> np.ndarray:
    """float32[4]: the normalised command named ``"up+left"``, ``"none"``... (`command_names`)."""
    parts = [] if name == "none" else name.split("+")
    unknown = set(parts) - set(DIRECTIONS)
    if unknown:
        raise ValueError(f"unknown direction(s) {sorted(unknown)} in command {name!r}")
    w = np.array([float(d in parts) for d in DIRECTIONS], np.float32)
    return w / max(w.sum(), 1.0)


def save_primitives(path: str | Path, policy: nn.Params, skills: SkillSpec, env: Env,
                    metadata: dict[str, Any]) -> Path:
    """Writes the policy with `gcrl_ltl.training.checkpoint` (``<path>.npz`` + ``<path>.json``)."""
    meta = {"kind": KIND, "directions": list(DIRECTIONS), "axes": AXES.tolist(),
            "observation": f"{skills.sensor_size} skill sensors + command (4 weights)",
            "observation_size": skills.sensor_size + COMMAND_SIZE,
            "action_size": int(env.action_size), "activation": activation(skills),
            "episode_length": skills.episode_length, **metadata}
    return ck.save_checkpoint(path, {"policy": policy}, meta)


def load_primitives(path: str | Path = DEFAULT_CHECKPOINT) -> tuple[nn.Params, dict[str, Any]]:
    """Reads primitive weights: ``(policy_params, metadata)``.

    Raises:
        FileNotFoundError: no checkpoint at `path`.
        ck.CheckpointMismatchError: not a primitives checkpoint of this layout.
    """
    ckpt = ck.load_checkpoint(path)
    meta = ckpt.metadata
    if meta.get("kind") not in (KIND, "zone_primitives") or meta.get("directions") != list(
            DIRECTIONS):
        raise ck.CheckpointMismatchError(f"{path}: not a primitives checkpoint")
    return ckpt.params["policy"], meta


def _parse_fields(like: Any, items: list[str]) -> dict[str, Any]:
    """``FIELD=VALUE`` strings as ``{field: value}``, each value parsed like the field of
    the dataclass instance ``like`` (JSON for tuples and booleans)."""
    fields = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not hasattr(like, name):
            raise SystemExit(f"error: expected FIELD=VALUE with a field of "
                             f"{type(like).__name__}, got {item!r}")
        kind = type(getattr(like, name))
        try:
            parsed = json.loads(value) if kind in (tuple, bool) else kind(value)
            fields[name] = tuple(parsed) if kind is tuple else parsed
        except (ValueError, TypeError):
            raise SystemExit(f"error: {item!r}: {name} takes a {kind.__name__}"
                             + (" in JSON, e.g. [0.2,0.75]" if kind is tuple else "")) from None
    return fields


def _parse_overrides(cfg: PPOConfig, items: list[str]) -> PPOConfig:
    """``FIELD=VALUE`` strings applied to ``cfg`` (`_parse_fields`)."""
    return dataclasses.replace(cfg, **_parse_fields(cfg, items))


def main(argv: list[str] | None = None) -> None:
    """CLI: train (or re-evaluate), evaluate and save an environment's primitives."""
    import envs_mjx
    from gcrl_ltl.training.train import versions

    parser = argparse.ArgumentParser(description="Train the primitive skills (Eq. 7 / Eq. 8).")
    parser.add_argument("--env", default="zones",
                        help="registered environment (zones, ant16rooms) or module:Class")
    parser.add_argument("--steps", type=int, default=None,
                        help="env steps in total (default: the skill spec's)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--switch-prob", type=float, default=SWITCH_PROB)
    parser.add_argument("--commands", choices=("single", "mixes"), default=None,
                        help="train on the 4 one-hot commands or on the 16 mixes "
                             "(default: the skill spec's)")
    parser.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                        help="PPOConfig overrides, e.g. num_envs=2048")
    parser.add_argument("--env-set", nargs="*", default=[], metavar="FIELD=VALUE",
                        help="env config fields while training, on top of the skill spec's "
                             "train_overrides and train_only_overrides, e.g. "
                             "healthy_z=[0.2,1.0] min_up=-1 (the Ant's health as Brax's)")
    parser.add_argument("--max-seconds", type=float, default=None,
                        help="stop training after this wall time (snapshots: <out>_partial)")
    parser.add_argument("--log-every", type=int, default=10, help="updates between logs")
    parser.add_argument("--evaluate", metavar="CHECKPOINT", default=None,
                        help="no training: re-evaluate these weights and rewrite their metadata")
    parser.add_argument("--eval-temperatures", type=float, nargs="*", default=[1.0, 1.5])
    parser.add_argument("--eval-envs", type=int, default=64, help="starts per command")
    parser.add_argument("--eval-steps", type=int, default=300, help="steps per evaluation")
    parser.add_argument("--out", default=None, help="default: checkpoints/<spec.checkpoint>")
    args = parser.parse_args(argv)
    if ":" in args.env:
        module, _, name = args.env.partition(":")
        cls = getattr(importlib.import_module(module), name)
    else:
        cls = envs_mjx.env_class(args.env)
    skills = skills_of(cls)
    args.commands = args.commands or skills.commands
    env = cls(**dict(skills.train_overrides))  # the skills are evaluated on this one
    env_overrides = {**skills.train_only_overrides, **_parse_fields(env.config, args.env_set)}
    device = jax.devices()[0].device_kind
    if args.evaluate:
        policy, meta = load_primitives(args.evaluate)
        out = args.out or args.evaluate
        commands = mix_commands() if meta.get("action_set") == "mixes" else single_commands()
    else:
        cfg = _parse_overrides(skill_ppo_config(skills, args.steps, args.seed), args.set)
        commands = mix_commands() if args.commands == "mixes" else single_commands()
        print(f"device: {device}, env {args.env}, seed {args.seed}, {cfg.num_updates} updates "
              f"of {cfg.steps_per_update} steps, commands {args.commands}", flush=True)
        out = args.out or str(CHECKPOINT_DIR / skills.checkpoint)
        meta = {"env": args.env, "action_set": args.commands, "mix": "command",
                "command": " ".join(["python -m gcrl_ltl.training.primitives",
                                     *(argv or sys.argv[1:])]),
                "ppo": dataclasses.asdict(cfg), "switch_prob": args.switch_prob,
                "env_overrides": env_overrides,
                "training_commands": command_names(commands), "seed": args.seed,
                "device": device, "versions": versions(),
                "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}

        def snapshot(policy: nn.Params, log: dict[str, Any]) -> None:
            save_primitives(f"{out}_partial", policy, skills, env, {**meta, "log": log})

        train_env = cls(**{**skills.train_overrides, **env_overrides}) if env_overrides else env
        policy, log = train_primitives(train_env, skills, cfg, switch_prob=args.switch_prob,
                                       commands=commands, log_every=args.log_every,
                                       max_seconds=args.max_seconds,
                                       on_log=snapshot if args.max_seconds else None)
        meta["log"] = log
        print("saved", save_primitives(out, policy, skills, env, meta), flush=True)
    runs = [(t, "command") for t in args.eval_temperatures]
    if runs and len(commands) > len(DIRECTIONS):
        runs.append((1.0, "torque"))
    velocities: dict[str, Any] = {}
    summaries: dict[str, Any] = {}
    for t, mix in runs:
        per_warmup = evaluate_primitives(policy, skills, env, args.eval_steps, (0, 50),
                                         args.eval_envs, temperature=t, commands=commands,
                                         mix=mix)
        tag = "" if mix == "command" else "torque_mix_"
        velocities.update({f"{tag}temperature_{t}_from_step_{w}": v
                           for w, v in per_warmup.items()})
        print(json.dumps({f"{tag}temperature_{t}": per_warmup}, indent=1), flush=True)
        summary = summarize_velocities(per_warmup[50])
        summaries[f"{tag}temperature_{t}_from_step_50"] = summary
        print(f"{tag}temperature {t}: the {summary['commands']} directional commands move at "
              f"{summary['v_dir']:.2f} m/s along their axis, drift {summary['v_perp_abs']:.2f} "
              f"m/s, and {100 * summary['done']:.1f} % of the runs end within {args.eval_steps} "
              f"steps (worst command {100 * summary['done_max']:.1f} %)", flush=True)
    if runs:
        meta.update(velocities=velocities, velocity_summary=summaries, evaluation=(
            f"{args.eval_steps} steps from env.reset on {device}, {args.eval_envs} starts per "
            "command, deterministic actions; torque_mix_*: mixes as weighted sums of the "
            "single primitives' actions"))
        print("saved", save_primitives(out, policy, skills, env, meta))

if __name__ == "__main__":
    main()
