"""Tiny Brax-style environments for the training tests (fast to learn on CPU).

Both follow the protocol the trainer expects: ``reset(rng) -> State``,
``step(state, action) -> State`` with an auto-reset that draws a fresh start
and goal, ``info["truncation"]`` on timeouts, ``info["final_obs"]`` (the
observation reached, before the reset) and ``done = termination OR truncation``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import State


class ChainGoalEnv:
    """1-D chain of ``n`` cells with goal-conditioned reaching of either end.

    Observation: one-hot position ``[n]`` + goal vector ``[2]`` (one-hot goal).
    Actions (discrete, 2): 0 = left, 1 = right. Propositions: ``("l", "r")`` hold at
    cell 0 / cell ``n - 1``. Reward 1 and termination on reaching the goal cell;
    ``on_reach="resample"`` instead draws a new goal and continues.
    """

    discrete_actions = True
    propositions = ("l", "r")

    def __init__(self, n: int = 6, episode_length: int = 12, on_reach: str = "terminate"):
        self.n = n
        self.episode_length = episode_length
        self.on_reach = on_reach
        self.goal_vectors = jnp.eye(2, dtype=jnp.float32)

    observation_size = property(lambda self: self.n + 2)
    base_observation_size = property(lambda self: self.n)
    goal_size = 2
    action_size = 2

    def goal_observation(self, base_obs: jax.Array, goal: jax.Array) -> jax.Array:
        return jnp.concatenate([base_obs, self.goal_vectors[goal]], axis=-1)

    def labels_of(self, pos: jax.Array) -> jax.Array:
        return jnp.stack([pos == 0, pos == self.n - 1])

    def _fresh(self, rng: jax.Array):
        k_pos, k_goal = jax.random.split(rng)
        pos = jax.random.randint(k_pos, (), 1, self.n - 1)
        goal = jax.random.randint(k_goal, (), 0, 2)
        return pos, goal

    def _obs(self, pos, goal):
        return self.goal_observation(jax.nn.one_hot(pos, self.n), goal)

    def reset(self, rng: jax.Array) -> State:
        rng, key = jax.random.split(rng)
        pos, goal = self._fresh(key)
        obs = self._obs(pos, goal)
        info = {"rng": rng, "pos": pos, "goal": goal, "steps": jnp.zeros((), jnp.int32),
                "truncation": jnp.zeros(()), "final_obs": obs, "labels": self.labels_of(pos)}
        return State(pipeline_state=None, obs=obs, reward=jnp.zeros(()), done=jnp.zeros(()),
                     metrics={}, info=info)

    def step(self, state: State, action: jax.Array) -> State:
        info = state.info
        pos = jnp.clip(info["pos"] + 2 * action - 1, 0, self.n - 1)
        goal = info["goal"]
        steps = info["steps"] + 1
        labels = self.labels_of(pos)
        reached = labels[goal]
        reward = reached.astype(jnp.float32)
        rng, k_goal, k_reset = jax.random.split(info["rng"], 3)
        if self.on_reach == "resample":
            goal = jnp.where(reached, 1 - goal, goal)
            termination = jnp.zeros(())
        else:
            termination = reward
        final_obs = self._obs(pos, goal)
        timeout = (steps >= self.episode_length).astype(jnp.float32)
        truncation = timeout * (1.0 - termination)
        done = jnp.maximum(termination, truncation)
        new_pos, new_goal = self._fresh(k_reset)
        pos = jnp.where(done > 0, new_pos, pos)
        goal = jnp.where(done > 0, new_goal, goal)
        steps = jnp.where(done > 0, 0, steps)
        new_info = {"rng": rng, "pos": pos, "goal": goal, "steps": steps,
                    "truncation": truncation, "final_obs": final_obs, "labels": labels}
        return state.replace(obs=self._obs(pos, goal), reward=reward, done=done, info=new_info)


class PointTargetEnv:
    """1-D point ``x in [-1, 1]`` driven by a continuous action to a target ``+-0.5``.

    Observation: ``(x, target)``; action ``[1]`` in ``[-1, 1]`` moves ``x`` by ``0.2 a``.
    Dense reward ``-|x - target|``; only truncation (``episode_length`` steps).
    """

    discrete_actions = False
    action_range = (-1.0, 1.0)
    observation_size = 2
    action_size = 1

    def __init__(self, episode_length: int = 16):
        self.episode_length = episode_length

    def _fresh(self, rng):
        k_x, k_t = jax.random.split(rng)
        x = jax.random.uniform(k_x, (), minval=-1.0, maxval=1.0)
        target = jnp.where(jax.random.bernoulli(k_t), 0.5, -0.5)
        return x, target

    def reset(self, rng: jax.Array) -> State:
        rng, key = jax.random.split(rng)
        x, target = self._fresh(key)
        obs = jnp.stack([x, target])
        info = {"rng": rng, "steps": jnp.zeros((), jnp.int32), "truncation": jnp.zeros(()),
                "final_obs": obs}
        return State(None, obs, jnp.zeros(()), jnp.zeros(()), {}, info)

    def step(self, state: State, action: jax.Array) -> State:
        x = jnp.clip(state.obs[0] + 0.2 * action[0], -1.0, 1.0)
        target = state.obs[1]
        reward = -jnp.abs(x - target)
        steps = state.info["steps"] + 1
        truncation = (steps >= self.episode_length).astype(jnp.float32)
        final_obs = jnp.stack([x, target])
        rng, key = jax.random.split(state.info["rng"])
        nx, nt = self._fresh(key)
        obs = jnp.where(truncation > 0, jnp.stack([nx, nt]), final_obs)
        info = {"rng": rng, "steps": jnp.where(truncation > 0, 0, steps),
                "truncation": truncation, "final_obs": final_obs}
        return state.replace(obs=obs, reward=reward, done=truncation, info=info)


class GridWalk:
    """A point on a 15 x 15 grid that sees its own (x, y) / 14; 4 moves; propositions at
    the four corners. It has an achieved-goal space: the observed position."""

    propositions = ("sw", "se", "nw", "ne")
    observation_size, action_size, discrete_actions = 2, 4, True
    _corners = jnp.array([[0, 0], [14, 0], [0, 14], [14, 14]], jnp.int32)
    _moves = jnp.array([[1, 0], [-1, 0], [0, 1], [0, -1]], jnp.int32)

    def reset(self, rng):
        xy = jax.random.randint(rng, (2,), 6, 9)
        z = jnp.zeros(())
        return State(xy, (xy / 14.0).astype(jnp.float32), z, z, {}, {})

    def step(self, state, action):
        xy = jnp.clip(state.pipeline_state + self._moves[action], 0, 14)
        return state.replace(pipeline_state=xy, obs=(xy / 14.0).astype(jnp.float32))

    def labels(self, state):
        return jnp.all(self._corners == state.pipeline_state, axis=-1)

    def achieved_goal(self, obs):
        return obs[..., :2]

    def proposition_goals(self):
        return self._corners / 14.0
