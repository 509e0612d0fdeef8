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


def select(pred: jax.Array, on_true, on_false, batched: bool = False):
    """`jnp.where(pred, a, b)` over two pytrees of the same structure: one instance, or
    with ``batched`` a ``[B]`` `pred` over leaves ``[B, ...]``."""
    if not batched:
        return jax.tree.map(lambda a, b: jnp.where(pred, a, b), on_true, on_false)
    return jax.tree.map(
        lambda a, b: jnp.where(pred.reshape(pred.shape + (1,) * (a.ndim - 1)), a, b),
        on_true, on_false)


class EpisodeWrapper(Wrapper):
    """Episode bookkeeping for one environment instance (vmap it outside).

    Each step: steps the environment, asks `transition` for the reward and the
    termination, cuts the episode at `episode_length` (a truncation, not a
    termination), and when the episode ended replaces the state by a *fresh*
    `reset_episode` (a new layout, unlike Brax's cached-first-state
    `AutoResetWrapper`). Per instance (`step`, vmapped) the reset is computed
    every step and chosen with `jnp.where`; on a batch, `step_batch` (what
    `batched_step` gives the trainers) computes the resets of the ended episodes
    only. Either way the reset should be cheap (sample positions and build
    `mjx.Data`, but no `mjx.step`).

    Subclasses customise two hooks: `reset_episode` (how an episode starts, e.g.
    also drawing a goal) and `transition` (reward and termination of a step, and
    any change of the state such as a new goal). Info keys listed in
    `step_info_keys` describe the step, not the next episode, and keep their
    stepped value through an auto-reset (like `final_obs`).

    Attributes:
      episode_length: steps after which an episode is truncated.
    """

    step_info_keys: tuple[str, ...] = ()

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
        end = self._advance(state, action)
        fresh = self.reset_episode(end.key_reset)
        return self._assemble(end, select(end.done, self._body(fresh), self._body(end.stepped,
                                                                                   fresh)))

    def step_batch(self, state: State, action: jax.Array,
                   max_resets: int | None = None) -> State:
        """`jax.vmap(self.step)` that computes the resets of the ended episodes only.

        `step` draws a fresh episode for every instance and keeps it where the
        episode ended; batched, that is a whole batch of resets per step. Here the
        ended instances (at most `max_resets` of them) are gathered, reset, and
        scattered back; a step where more end (e.g. the synchronised timeouts of
        a batch started together) falls back to the reset of every instance. The
        resets use the keys `step` would use, so the states equal `step`'s (up to
        the last bit of float rounding). Call it on a batch, outside any `vmap`
        (under `vmap` its branch becomes a select that computes both ways).

        Args:
          state: a batch of states, leaves ``[B, ...]``.
          action: ``[B, ...]`` actions.
          max_resets: resets computed in a step without the fallback (default
            `default_max_resets(B)`).

        Returns:
          The next states ``[B, ...]``, the ended episodes already reset.
        """
        end = jax.vmap(self._advance)(state, action)
        batch = end.done.shape[0]
        k = min(batch, max_resets or default_max_resets(batch))
        reset = jax.vmap(self.reset_episode)
        fresh_shape = jax.eval_shape(self.reset_episode, end.key_reset[0])
        body = self._body(end.stepped, fresh_shape)

        def every(body):
            fresh = reset(end.key_reset)
            return select(end.done, self._body(fresh), body, batched=True)

        def ended_only(body):
            rows = jnp.nonzero(end.done, size=k, fill_value=batch)[0]
            fresh = reset(end.key_reset[jnp.minimum(rows, batch - 1)])
            return jax.tree.map(lambda b, f: b.at[rows].set(f, mode="drop"), body,
                                self._body(fresh))

        body = jax.lax.cond(end.done.sum() > k, every, ended_only, body)
        return jax.vmap(self._assemble)(end, body)

    def step_without_reset(self, state: State, action: jax.Array) -> State:
        """`step` up to the reset: the state the step reached, with `step`'s reward,
        `done`, `truncation` and `final_obs` (= `obs`). For looking one step ahead
        (e.g. every action's outcome) where the next episode is not needed."""
        end = self._advance(state, action)
        fresh_shape = jax.eval_shape(self.reset_episode, end.key_reset)
        return self._assemble(end, self._body(end.stepped, fresh_shape))

    # ----------------------------------------------------------------- internals
    def _advance(self, state: State, action: jax.Array) -> _StepEnd:
        """The step up to the auto-reset (one instance)."""
        rng, key_step, key_reset = jax.random.split(state.info[RNG], 3)
        # The env sees done = 0, as under Brax's AutoResetWrapper.
        inner = self.env.step(state.replace(done=jnp.zeros_like(state.done)), action)
        stepped, reward, terminated = self.transition(state, inner, action, key_step)
        steps = state.info[STEPS] + 1
        timeout = steps >= self.episode_length
        return _StepEnd(stepped, jnp.asarray(reward, jnp.float32), terminated, timeout,
                        terminated | timeout, steps, rng, key_reset)

    @staticmethod
    def _body(state: State, like: State | None = None) -> tuple:
        """The parts of `state` an auto-reset replaces: pipeline state, obs, metrics and
        the info entries a fresh state (`like`, default `state`) has."""
        keys = (state if like is None else like).info
        return (state.pipeline_state, state.obs, state.metrics,
                {k: state.info[k] for k in keys})

    def _assemble(self, end: _StepEnd, body: tuple) -> State:
        """The next state from the step's end and the (possibly reset) body."""
        pipeline_state, obs, metrics, info = body
        stepped = end.stepped
        info = {**info, **{k: stepped.info[k] for k in self.step_info_keys}}
        info.update({
            STEPS: jnp.where(end.done, 0, end.steps).astype(jnp.int32),
            TRUNCATION: (end.timeout & ~end.terminated).astype(jnp.float32),
            FINAL_OBS: stepped.obs,
            RNG: end.rng,
        })
        return stepped.replace(pipeline_state=pipeline_state, obs=obs, metrics=metrics,
                               info=info, reward=end.reward,
                               done=end.done.astype(jnp.float32))


class _StepEnd(NamedTuple):
    """`EpisodeWrapper._advance`'s result: a step before the auto-reset."""

    stepped: State
    reward: jax.Array
    terminated: jax.Array
    timeout: jax.Array
    done: jax.Array
    steps: jax.Array
    rng: jax.Array
    key_reset: jax.Array


def default_max_resets(batch: int) -> int:
    """Resets `EpisodeWrapper.step_batch` computes per step before falling back to all:
    a sixteenth of the batch (at least 1)."""
    return max(1, batch // 16)


def batched_step(env: Env):
    """``(State[B], action[B]) -> State[B]``: `env.step_batch` for an `EpisodeWrapper`
    (resets only the ended episodes), else ``jax.vmap(env.step)``."""
    if isinstance(env, EpisodeWrapper):
        return env.step_batch
    return jax.vmap(env.step)


def lookahead_step(env: Env):
    """``(State[B], action[B]) -> State[B]``: a vmapped step whose outcome (reward, done,
    `final_obs`) is all that is read, so an `EpisodeWrapper` skips its reset
    (`step_without_reset`)."""
    if isinstance(env, EpisodeWrapper):
        return jax.vmap(env.step_without_reset)
    return jax.vmap(env.step)
