"""Episode wrapper: timeouts as truncations and auto-reset with fresh layouts.

The protocol every training wrapper speaks, in one place. `state.done` is
float32, 1.0 when the step ended the episode by termination OR truncation
(Brax's convention); the `info` entries are

* `steps` (int32, `EpisodeWrapper`): steps into the episode; 0 after an
  auto-reset.
* `truncation` (float32, `EpisodeWrapper`): 1.0 when the step hit
  `episode_length` and did not terminate.
* `final_obs` (float32[O], `EpisodeWrapper`): observation of the state the step
  reached, before the auto-reset; equals `obs` unless `done`.
* `rng` (PRNG key, `EpisodeWrapper`): the wrapper's key, split every step.
* `goal` (int32, `goals.GoalEnv`): index of the goal proposition that `obs` is
  conditioned on (the new episode's goal after an auto-reset).
* `labels` (bool[P], `goals.GoalEnv`): labels L of the state the step reached,
  before the auto-reset (at a reset: of the first state).

Use the constants `STEPS`, `TRUNCATION`, `FINAL_OBS`, `RNG`, `GOAL`, `LABELS`
of this module as keys.

Termination is `done * (1 - truncation)`. The environment's own entries (e.g.
LetterWorld's `letter_map`, `agent`) sit next to these and describe the state
whose observation is `obs`, i.e. the fresh episode after an auto-reset.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper

STEPS = "steps"
TRUNCATION = "truncation"
FINAL_OBS = "final_obs"
RNG = "rng"
GOAL = "goal"
LABELS = "labels"


def select(pred: jax.Array, on_true, on_false):
    """`jnp.where(pred, a, b)` over two pytrees of the same structure (one instance)."""
    return jax.tree.map(lambda a, b: jnp.where(pred, a, b), on_true, on_false)


class EpisodeWrapper(Wrapper):
    """Episode bookkeeping for one environment instance (vmap it outside).

    Each step: steps the environment, asks `transition` for the reward and the
    termination, cuts the episode at `episode_length` (a truncation, not a
    termination), and when the episode ended replaces the state by a *fresh*
    `reset_episode` (a new layout, unlike Brax's cached-first-state
    `AutoResetWrapper`). `step` (one instance) computes the reset every step and
    chooses it with `jnp.where`; `batch_step` (a batch, as the trainers step it)
    computes it only for the episodes that end. Either way the reset should be
    cheap for MJX environments (sample positions and build `mjx.Data`, but no
    `mjx.step`).

    Subclasses customise two hooks: `reset_episode` (how an episode starts, e.g.
    also drawing a goal) and `transition` (reward and termination of a step, and
    any change of the state such as a new goal). Info keys listed in
    `step_info_keys` describe the step, not the next episode, and keep their
    stepped value through an auto-reset (like `final_obs`).

    Attributes:
      episode_length: steps after which an episode is truncated.
    """

    step_info_keys: tuple[str, ...] = ()
    reset_share: float = 0.125  # `batch_step`: resets computed per step, × the batch

    def __init__(self, env: Env, episode_length: int):
        """Wraps `env`.

        Args:
          env: the environment (one instance).
          episode_length: timeout, in steps (> 0).
        """
        super().__init__(env)
        if episode_length <= 0:
            raise ValueError(f"episode_length must be positive, got {episode_length}")
        self.episode_length = int(episode_length)

    # --------------------------------------------------------------------- hooks
    def reset_episode(self, rng: jax.Array) -> State:
        """Starts a new episode (hook). Default: `env.reset(rng)`.

        Must return a state whose `info` has the same structure as the states
        `transition` returns, minus the wrapper's own keys.
        """
        return self.env.reset(rng)

    def transition(
        self, state: State, next_state: State, action: jax.Array, rng: jax.Array
    ) -> tuple[State, jax.Array, jax.Array]:
        """Reward and termination of a step (hook).

        Default: the environment's own `reward` and `done`.

        Args:
          state: the state the action was taken in.
          next_state: the environment's next state (before any auto-reset).
          action: the action.
          rng: a fresh PRNG key for this step.

        Returns:
          `(next_state, reward float32[], terminated bool[])`; `next_state` may
          be modified (e.g. a new goal), its `obs` becomes `final_obs`.
        """
        del state, action, rng
        return next_state, next_state.reward, next_state.done > 0

    # ----------------------------------------------------------------------- API
    def reset(self, rng: jax.Array) -> State:
        """Starts the first episode.

        Args:
          rng: PRNG key.
        """
        rng, key = jax.random.split(rng)
        return self.start(self.reset_episode(key), rng)

    def start(self, state: State, rng: jax.Array) -> State:
        """Adds the episode fields to a state that begins an episode.

        Useful to start from a hand-made state (e.g. a fixed layout): build it
        the way `reset_episode` would, then call `start`.

        Args:
          state: an episode's first state (as `reset_episode` returns it).
          rng: the PRNG key the wrapper keeps in `info["rng"]`.
        """
        zero = jnp.zeros((), jnp.float32)
        info = {**state.info, STEPS: jnp.zeros((), jnp.int32), TRUNCATION: zero,
                FINAL_OBS: state.obs, RNG: rng}
        return state.replace(reward=zero, done=zero, info=info)

    def step(self, state: State, action: jax.Array) -> State:
        """Steps the environment, ends the episode on termination or timeout.

        Args:
          state: current state (from `reset`, `start` or `step`).
          action: the environment's action.

        Returns:
          The next state, already reset if `done`.
        """
        adv = self._advance(state, action)
        fresh = self.reset_episode(adv.reset_key)
        kept = self._episode_parts(adv.stepped, fresh.info)
        return self._conclude(adv, select(adv.done, self._episode_parts(fresh), kept))

    def batch_step(self, states: State, actions: jax.Array) -> State:
        """`jax.vmap(self.step)` that computes resets only for the episodes that end.

        The same next states as `jax.vmap(self.step)` (each episode's reset draws
        from its own key): the ended episodes are reset `reset_slots(B)` at a time
        in a `lax.while_loop` (once on most steps, not at all when none ends) and
        written into the batch. Use it where the batch is stepped as a whole
        (rollouts); inside a further `vmap` use `jax.vmap(self.step)`.

        Args:
          states: `State[B]`, a batch of states.
          actions: `[B, ...]`, one action per state.

        Returns:
          `State[B]`, the next states.
        """
        adv = jax.vmap(self._advance)(states, actions)
        num = adv.done.shape[0]
        slots = min(self.reset_slots(num), num)
        info_keys = tuple(jax.eval_shape(self.reset_episode, adv.reset_key[0]).info)
        kept = jax.vmap(lambda s: self._episode_parts(s, info_keys))(adv.stepped)
        rank = jnp.cumsum(adv.done) - 1              # [B]: i-th ended episode has rank i
        ended = jnp.sum(adv.done)

        def reset_next(carry):
            first, parts = carry  # resets the ended episodes of ranks first .. first + slots - 1
            todo = adv.done & (rank >= first) & (rank < first + slots)
            rows = jnp.nonzero(todo, size=slots, fill_value=num)[0]     # [slots]; num: none
            keys = adv.reset_key[jnp.minimum(rows, num - 1)]
            fresh = jax.vmap(lambda k: self._episode_parts(self.reset_episode(k)))(keys)
            parts = jax.tree.map(lambda x, f: x.at[rows].set(f, mode="drop"), parts, fresh)
            return first + slots, parts

        _, parts = jax.lax.while_loop(lambda c: c[0] < ended, reset_next,
                                      (jnp.zeros((), ended.dtype), kept))
        return jax.vmap(self._conclude)(adv, parts)

    def reset_slots(self, num_envs: int) -> int:
        """How many resets one pass of `batch_step`'s loop computes:
        `ceil(reset_share · num_envs)`."""
        return max(1, math.ceil(self.reset_share * num_envs))

    # ------------------------------------------------------------------ internals
    def _advance(self, state: State, action: jax.Array) -> _Advanced:
        """One step without the auto-reset (one instance)."""
        rng, key_step, key_reset = jax.random.split(state.info[RNG], 3)
        # The env sees done = 0, as under Brax's AutoResetWrapper.
        inner = self.env.step(state.replace(done=jnp.zeros_like(state.done)), action)
        stepped, reward, terminated = self.transition(state, inner, action, key_step)
        steps = state.info[STEPS] + 1
        timeout = steps >= self.episode_length
        return _Advanced(stepped, jnp.asarray(reward, jnp.float32), terminated,
                         timeout, terminated | timeout, steps, rng, key_reset)

    @staticmethod
    def _episode_parts(state: State, info_keys=None) -> tuple:
        """What an auto-reset replaces: `(pipeline_state, obs, metrics, info)`, the
        info restricted to `info_keys` (default: all of it)."""
        keys = state.info if info_keys is None else info_keys
        return state.pipeline_state, state.obs, state.metrics, {k: state.info[k] for k in keys}

    def _conclude(self, adv: _Advanced, parts: tuple) -> State:
        """The next state from a step and the parts it continues with (one instance)."""
        pipeline_state, obs, metrics, info = parts
        stepped, done = adv.stepped, adv.done
        info = dict(info)
        info.update({k: stepped.info[k] for k in self.step_info_keys})
        info.update({
            STEPS: jnp.where(done, 0, adv.steps).astype(jnp.int32),
            TRUNCATION: (adv.timeout & ~adv.terminated).astype(jnp.float32),
            FINAL_OBS: stepped.obs,
            RNG: adv.rng,
        })
        return stepped.replace(
            pipeline_state=pipeline_state, obs=obs, metrics=metrics, info=info,
            reward=adv.reward, done=done.astype(jnp.float32))


class _Advanced(NamedTuple):
    """One instance's step before the auto-reset."""

    stepped: State           # the env's next state, after `transition`
    reward: jax.Array        # float32[]
    terminated: jax.Array    # bool[]
    timeout: jax.Array       # bool[]
    done: jax.Array          # bool[], terminated | timeout
    steps: jax.Array         # int32[], steps into the episode including this one
    rng: jax.Array           # the wrapper's next key
    reset_key: jax.Array     # the key of this step's fresh episode


def batched_step(env: Env) -> Callable[[State, jax.Array], State]:
    """The batched step of `env` (`State[B], actions[B, ...] -> State[B]`):
    `EpisodeWrapper.batch_step` when `env` is an episode wrapper, else `jax.vmap(env.step)`."""
    return env.batch_step if isinstance(env, EpisodeWrapper) else jax.vmap(env.step)
