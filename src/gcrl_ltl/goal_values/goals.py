"""Goal-conditioned wrapper: a goal proposition per episode, sparse reward (Alg. 1).

`GoalEnv` turns an environment with `propositions` and `labels(state)` into the
goal-reaching task of the paper: each episode draws a goal proposition g, the
observation is the environment's observation followed by g's goal vector, and
the reward is 1 on the step where g's label becomes true.

* `on_reach="terminate"` (training the agent): reaching g ends the episode
  (a termination); a timeout ends it as a truncation.
* `on_reach="resample"` (collecting goal-chasing data for the goal-value
  function 𝒱): reaching g gives reward 1 and a new goal is drawn uniformly
  among the goals whose label does not hold now; only the timeout ends the
  episode.

Goal vectors: by default a fixed random vector per proposition (the paper's
representation for ZoneEnv and LetterWorld). An env that has an achieved-goal space
(`achieved_goal(obs)`, the goal a state achieves, and `proposition_goals()`, where each
proposition lies in that space; the Ant: torso position and room centres) can be
wrapped with `goal_space="achieved"`: then any state is a goal, and GCSL may relabel a
step with a later state (Alg. 2).

A fresh episode (first reset or auto-reset) draws a new layout and a new goal
whose label does not already hold, so no episode starts solved.

The info fields (`goal`, `labels`, and the episode fields `steps`,
`truncation`, `final_obs`, `rng`) are documented in one table in
`gcrl_ltl.rl.wrappers`; use its constants `GOAL`, `LABELS`, ... as keys.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State

from gcrl_ltl.rl.wrappers import GOAL, LABELS, EpisodeWrapper

DEFAULT_GOAL_DIM = 24
"""Goal vector size for envs that do not declare `goal_dim` (ZoneEnv's 24, App. G.2)."""
_MAX_RESET_TRIES = 16


GOAL_SPACES = ("random", "achieved")
"""`GoalEnv`'s `goal_space` values."""


def has_achieved_goals(env: Env) -> bool:
    """Whether `env` (or what it wraps) defines an achieved-goal space: `achieved_goal(obs)`
    and `proposition_goals()` (e.g. the Ant's torso position and the room centres)."""
    return callable(getattr(env, "achieved_goal", None)) and callable(
        getattr(env, "proposition_goals", None))


def random_goal_vectors(num_goals: int, goal_dim: int, seed: int = 0) -> jax.Array:
    """The paper's goal representation: a fixed random vector per proposition.

    Entries are uniform in [0, 1) (as the reference implementation's vectors).

    Returns:
      float32[num_goals, goal_dim].
    """
    return jax.random.uniform(jax.random.PRNGKey(seed), (num_goals, goal_dim), jnp.float32)


class GoalEnv(EpisodeWrapper):
    """Goal-reaching episodes over an environment's propositions (one instance).

    Observation: `concat(base_obs[B], goal_vectors[goal][G])`, float32[B + G].
    Actions are the environment's.
    """

    step_info_keys = (LABELS,)

    def __init__(
        self,
        env: Env,
        episode_length: int,
        goal_vectors: jax.Array | None = None,
        goal_dim: int | None = None,
        goal_seed: int = 0,
        on_reach: str = "terminate",
        goal_props: Sequence[int | str] | None = None,
        goal_space: str = "random",
    ):
        """Wraps `env`.

        Args:
          env: environment with `propositions` (P names) and `labels(state)`.
          episode_length: timeout in steps (a truncation).
          goal_vectors: float[P, G] goal representations; default
            `random_goal_vectors(P, goal_dim, goal_seed)`.
          goal_dim: G for the default vectors; default `env.goal_dim` if the env
            declares it (LetterWorld: 49, a 7×7 matrix), else `DEFAULT_GOAL_DIM`.
          goal_seed: seed of the default vectors.
          on_reach: "terminate" or "resample" (see the module docstring).
          goal_props: propositions (indices or names) goals are drawn from;
            default all.
          goal_space: where the default goal vectors come from (`GOAL_SPACES`):
            "random", `random_goal_vectors` (the paper's ZoneEnv and LetterWorld);
            "achieved", the env's own goal space: `env.proposition_goals()` [P, G],
            with `env.achieved_goal(obs)` the goal any state achieves (`achieved_goal`),
            so that a learner may relabel a step with a later state (Alg. 2).
        """
        super().__init__(env, episode_length)
        if on_reach not in ("terminate", "resample"):
            raise ValueError(f"on_reach must be 'terminate' or 'resample', got {on_reach!r}")
        self.on_reach = on_reach
        props = tuple(env.propositions)
        if goal_space not in GOAL_SPACES:
            raise ValueError(f"goal_space must be one of {GOAL_SPACES}, got {goal_space!r}")
        if goal_space == "achieved" and not has_achieved_goals(env):
            raise ValueError(f"goal_space='achieved': {type(env).__name__} has no achieved-goal "
                             "space (it defines no achieved_goal/proposition_goals); use "
                             "'random'")
        self.goal_space = goal_space
        if goal_vectors is None and goal_space == "achieved":
            goal_vectors = env.proposition_goals()
        elif goal_vectors is None:
            goal_dim = goal_dim or getattr(env, "goal_dim", DEFAULT_GOAL_DIM)
            goal_vectors = random_goal_vectors(len(props), goal_dim, goal_seed)
        goal_vectors = jnp.asarray(goal_vectors, jnp.float32)
        if goal_vectors.ndim != 2 or goal_vectors.shape[0] != len(props):
            raise ValueError(f"goal_vectors must be [{len(props)}, G], got {goal_vectors.shape}")
        self._goal_vectors = goal_vectors
        unknown = [p for p in goal_props or () if isinstance(p, str) and p not in props]
        if unknown:
            raise ValueError(f"goal_props: unknown proposition(s) {', '.join(map(repr, unknown))}"
                             f"; known: {', '.join(props)}")
        indices = range(len(props)) if goal_props is None else [
            props.index(p) if isinstance(p, str) else int(p) for p in goal_props]
        mask = jnp.zeros(len(props), bool).at[jnp.asarray(list(indices), jnp.int32)].set(True)
        if not bool(mask.any()):
            raise ValueError("goal_props is empty")
        self._goal_mask = mask

    # ---------------------------------------------------------------- properties
    @property
    def propositions(self) -> tuple[str, ...]:
        return tuple(self.env.propositions)

    @property
    def goal_vectors(self) -> jax.Array:
        """float32[P, G]: the goal vector of each proposition."""
        return self._goal_vectors

    @property
    def goal_props(self) -> jax.Array:
        """int32[K]: indices of the propositions goals are drawn from."""
        return jnp.nonzero(self._goal_mask)[0].astype(jnp.int32)

    @property
    def goal_size(self) -> int:
        return int(self._goal_vectors.shape[1])

    @property
    def base_observation_size(self) -> int:
        return int(self.env.observation_size)

    @property
    def observation_size(self) -> int:
        return self.base_observation_size + self.goal_size

    # ----------------------------------------------------------------------- API
    def goal_observation(self, base_obs: jax.Array, goal: jax.Array) -> jax.Array:
        """The observation conditioned on another goal.

        Args:
          base_obs: float[..., B] base observations (`obs[..., :B]`).
          goal: int[...] goal indices (broadcast against `base_obs[..., 0]`).

        Returns:
          float32[..., B + G].
        """
        return self.vector_observation(base_obs, self._goal_vectors[jnp.asarray(goal, jnp.int32)])

    def vector_observation(self, base_obs: jax.Array, vec: jax.Array) -> jax.Array:
        """The observation conditioned on a goal vector (any point of the goal space).

        Args:
          base_obs: float[..., B] base observations.
          vec: float[..., G] goal vectors (broadcast against `base_obs[..., 0]`).

        Returns:
          float32[..., B + G].
        """
        lead = jnp.broadcast_shapes(base_obs.shape[:-1], vec.shape[:-1])
        return jnp.concatenate(
            [jnp.broadcast_to(base_obs, (*lead, base_obs.shape[-1])).astype(jnp.float32),
             jnp.broadcast_to(vec, (*lead, vec.shape[-1]))], axis=-1)

    def achieved_goal(self, base_obs: jax.Array) -> jax.Array:
        """float32[..., G]: the goal each base observation ``[..., B]`` achieves
        (``goal_space="achieved"`` only)."""
        if self.goal_space != "achieved":
            raise ValueError("achieved_goal needs GoalEnv(goal_space='achieved')")
        return self.env.achieved_goal(base_obs)

    def with_goal(self, base_state: State, goal: jax.Array) -> State:
        """Conditions an environment state on `goal` (the first state of an episode).

        With `start`, this builds an episode from a hand-made state:
        `genv.start(genv.with_goal(env.make_state(layout, agent), goal), rng)`.

        Args:
          base_state: a state of the wrapped environment.
          goal: int scalar, the goal proposition's index.
        """
        goal = jnp.asarray(goal, jnp.int32)
        info = {**base_state.info, GOAL: goal, LABELS: self.env.labels(base_state)}
        return base_state.replace(obs=self.goal_observation(base_state.obs, goal), info=info)

    # --------------------------------------------------------------------- hooks
    def reset_episode(self, rng: jax.Array) -> State:
        """A fresh layout and a goal among `goal_props` that does not hold yet.

        The layout is re-drawn (up to 16 times) only while every goal holds.
        """
        def draw(carry):
            key, _, tries = carry
            key, sub = jax.random.split(key)
            return key, self.env.reset(sub), tries + 1

        def all_goals_hold(carry):
            _, s, tries = carry
            solvable = jnp.any(self._goal_mask & ~self.env.labels(s))
            return ~solvable & (tries < _MAX_RESET_TRIES)

        key, base, _ = jax.lax.while_loop(all_goals_hold, draw, draw((rng, None, 0)))
        goal = self._draw_goal(key, self.env.labels(base))
        return self.with_goal(base, goal)

    def transition(
        self, state: State, next_state: State, action: jax.Array, rng: jax.Array
    ) -> tuple[State, jax.Array, jax.Array]:
        """Reward 1 when the goal's label holds after the step; end or new goal."""
        del action
        goal = state.info[GOAL]
        labels = self.env.labels(next_state)
        reached = labels[goal]
        reward = reached.astype(jnp.float32)
        base_done = next_state.done > 0
        if self.on_reach == "terminate":
            terminated = reached | base_done
        else:
            goal = jnp.where(reached, self._draw_goal(rng, labels), goal)
            terminated = base_done
        info = {**next_state.info, GOAL: goal, LABELS: labels}
        obs = self.goal_observation(next_state.obs, goal)
        return next_state.replace(obs=obs, info=info), reward, terminated

    # ------------------------------------------------------------------ internal
    def _draw_goal(self, rng: jax.Array, labels: jax.Array) -> jax.Array:
        """A uniform goal among `goal_props` whose label is false (any goal prop if none)."""
        allowed = self._goal_mask & ~labels
        allowed = jnp.where(jnp.any(allowed), allowed, self._goal_mask)
        return jax.random.categorical(rng, jnp.where(allowed, 0.0, -jnp.inf)).astype(jnp.int32)
