"""LetterWorld: a 7×7 grid of letters, in plain JAX (paper Sec. 4, App. G.1).

The environment of LTL2Action (Vaezipoor et al., 2021) that the paper evaluates
on: 12 letters a–l, each at 2 cells, a new random layout and start cell every
episode, four moves. It follows LTL2Action's `LetterEnv` in three details:

* the grid is a torus (stepping off an edge enters on the opposite edge),
  switchable with `wrap`;
* the agent starts on an empty cell (LTL2Action starts it at (0, 0), which is
  never given a letter; on the torus that is the same as a uniform empty cell up
  to a translation, and the paper asks for a random start);
* every layout has *clean paths*: from the start, every cell can be reached
  without stepping on a letter on the way (`clean_paths`).

Only about 1.4 % of uniformly random layouts have clean paths, so LTL2Action's
rejection sampling needs ~70 proposals per reset; under `jax.vmap` a
`while_loop` runs until the unluckiest instance is done, and an auto-reset
computes a reset every step. Instead, the occupancy patterns (which cells carry
letters) are drawn once per process by the same rejection sampling, in NumPy
(about 0.5 s for 4096), into a pool; a reset picks a pattern and a random
symmetry of the grid (the 8 rotations and reflections, and on the torus also
the 49 translations), which preserves clean paths, then assigns the letters to
the occupied cells by a random permutation and the start to a random empty
cell. With an unbounded pool this is exactly
the uniform distribution over clean layouts; 4096 patterns give up to
4096 × 392 occupancy patterns, each with any letter assignment and start.
"""

from __future__ import annotations

import dataclasses
import functools
import string
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State

from envs_mjx import layout_splits
from envs_mjx.spec import AgentSettings, EnvSpec, TaskFamily, frozen

# Moves in (row, col): UP, DOWN, LEFT, RIGHT (LTL2Action's order).
_DELTAS = np.array([(-1, 0), (1, 0), (0, -1), (0, 1)], dtype=np.int32)
_POOL_BATCH = 1 << 16
_POOL_MAX_PROPOSALS = 1 << 24


@dataclasses.dataclass(frozen=True)
class LetterWorldConfig:
    """Configuration of `LetterWorld` (defaults: the paper's environment)."""

    grid_size: int = 7
    """Side of the square grid, in cells."""
    num_letters: int = 12
    """Number of distinct letters; they are the first letters of the alphabet."""
    copies: int = 2
    """Cells per letter; `num_letters * copies` cells carry a letter."""
    wrap: bool = True
    """Torus: a move across an edge enters on the opposite edge (LTL2Action).
    If False, a move into the edge leaves the agent where it is."""
    start_on_empty: bool = True
    """Start the agent on a uniformly random empty cell (LTL2Action); if False,
    on any cell, possibly a letter."""
    clean_paths: bool = True
    """Only layouts in which every cell can be reached from the start without
    stepping on a letter before it (LTL2Action's `_is_valid_map`): the empty
    cells are connected and every letter cell touches one."""
    agent_centric: bool = False
    """Agent-centric view (LTL2Action's `use_agent_centric_view`): the observation is
    rolled on the torus so that the agent is at the centre cell; needs `wrap` and an
    odd `grid_size`."""
    pool_size: int = 4096
    """Number of clean occupancy patterns drawn once (per process) and reused
    under random grid symmetries; only used when `clean_paths`."""
    pool_seed: int = 0
    """Seed of the NumPy generators that draw the pattern pools."""
    layout_split: str = "train"
    """Which disjoint pool of patterns to draw from (`envs_mjx.layout_splits`): training
    uses "train", evaluation "test" (the agent's default), σ sweeps "validation"."""

    def __post_init__(self):
        cells = self.grid_size**2
        if not 1 <= self.num_letters <= 26:
            raise ValueError(f"num_letters must be in 1..26, got {self.num_letters}")
        if not 0 < self.num_letters * self.copies < cells:
            raise ValueError(
                f"{self.num_letters} letters x {self.copies} copies do not fit in "
                f"{cells} cells with one left empty"
            )
        layout_splits.check_split(self.layout_split)
        if self.pool_size < 1:
            raise ValueError(f"pool_size must be at least 1, got {self.pool_size}")
        if self.clean_paths and not self.wrap:
            raise ValueError(
                "clean_paths needs wrap=True: on a bounded grid only about 1 in 10^4 "
                "random 7x7 layouts has clean paths; pass clean_paths=False"
            )


class LetterWorld(Env):
    """LetterWorld grid environment (one instance; vectorise with `jax.vmap`).

    Cells are indexed (row, col), row 0 at the top. A letter's proposition holds
    when the agent stands on one of its cells. The base environment gives no
    reward and never terminates (`done` = 0); goals, rewards and timeouts come
    from wrappers.

    ### Action space (discrete, `action_size` = 4; an int32 scalar)

    | action | move | effect on (row, col) |
    |---|---|---|
    | 0 | UP    | (row - 1, col) |
    | 1 | DOWN  | (row + 1, col) |
    | 2 | LEFT  | (row, col - 1) |
    | 3 | RIGHT | (row, col + 1) |

    Off the grid: wraps around if `wrap`, else the agent stays.

    ### Observation space (float32, flat, `observation_size` = 13·7·7 = 637)

    Channel-major: `obs.reshape(13, 7, 7)[k, row, col]`, i.e. flat index
    `k·49 + row·7 + col`.

    | channel k | meaning |
    |---|---|
    | 0 … 11 | 1 where letter `propositions[k]` is, else 0 |
    | 12 | 1 at the agent's cell, else 0 |

    ### State

    `pipeline_state` is None; `state.info` holds

    | key | type | meaning |
    |---|---|---|
    | `letter_map` | int32[7, 7] | letter index at each cell, -1 where empty |
    | `agent` | int32[2] | agent cell (row, col) |

    `step` keeps every other `info` entry untouched, so wrappers may add theirs.
    """

    discrete_actions = True
    """Whether `step` takes an int action (the trainers read it)."""

    def __init__(self, config: LetterWorldConfig | None = None, **overrides):
        """Builds the environment.

        Args:
          config: the configuration; defaults to `LetterWorldConfig()`.
          **overrides: fields of `LetterWorldConfig` to replace.
        """
        config = config or LetterWorldConfig()
        self.config = dataclasses.replace(config, **overrides) if overrides else config
        n = self.config.grid_size
        self._cells = n * n
        self._num_occupied = self.config.num_letters * self.config.copies
        self._letter_of_slot = np.arange(self._num_occupied, dtype=np.int32) // self.config.copies
        if self.config.clean_paths:
            occupied = _clean_pattern_pool(
                n, self._num_occupied, self.config.pool_size, self.config.pool_seed,
                self.config.layout_split, self.config.wrap,
            )
            order = np.argsort(~occupied, axis=1, kind="stable").astype(np.int32)
            self._pool_occupied = order[:, : self._num_occupied]
            self._pool_empty = order[:, self._num_occupied :]
            self._symmetries = _grid_symmetries(n, self.config.wrap)

    # ----------------------------------------------------------------- properties
    @property
    def propositions(self) -> tuple[str, ...]:
        """Names of the propositions: the letters, in channel order."""
        return tuple(string.ascii_lowercase[: self.config.num_letters])

    @property
    def observation_size(self) -> int:
        return (self.config.num_letters + 1) * self._cells

    @property
    def action_size(self) -> int:
        return 4

    @property
    def backend(self) -> str:
        return "jax"

    @property
    def goal_dim(self) -> int:
        """Size of the paper's goal vector for this env: one grid-sized matrix."""
        return self._cells

    # ----------------------------------------------------------------------- API
    def reset(self, rng: jax.Array) -> State:
        """Draws a layout and a start cell.

        Args:
          rng: PRNG key.

        Returns:
          The initial state.
        """
        letter_map, agent = self.sample_layout(rng)
        return self.make_state(letter_map, agent)

    def step(self, state: State, action: jax.Array) -> State:
        """Moves the agent one cell.

        Args:
          state: current state.
          action: int scalar in {0, 1, 2, 3} (see the class docstring).

        Returns:
          The next state (reward 0, done 0).
        """
        n = self.config.grid_size
        pos = state.info["agent"] + jnp.asarray(_DELTAS)[jnp.asarray(action, jnp.int32)]
        pos = pos % n if self.config.wrap else jnp.clip(pos, 0, n - 1)
        info = {**state.info, "agent": pos.astype(jnp.int32)}
        zero = jnp.zeros((), jnp.float32)
        return state.replace(obs=self._observation(info["letter_map"], info["agent"]),
                             reward=zero, done=zero, info=info)

    def labels(self, state: State) -> jax.Array:
        """The labelling function L.

        Args:
          state: a state.

        Returns:
          bool[P]: True for the letter under the agent, if any.
        """
        row, col = state.info["agent"]
        letter = state.info["letter_map"][row, col]
        return jnp.arange(self.config.num_letters) == letter

    def make_state(self, letter_map: jax.Array, agent: jax.Array) -> State:
        """Builds a state from a given layout (hand-made layouts, tests, replays).

        Args:
          letter_map: int[7, 7], letter index per cell, -1 where empty (see
            `parse_layout`).
          agent: int[2], the agent's cell (row, col).

        Returns:
          A state with reward 0 and done 0.
        """
        n = self.config.grid_size
        letter_map = jnp.asarray(letter_map, jnp.int32)
        agent = jnp.asarray(agent, jnp.int32)
        if letter_map.shape != (n, n) or agent.shape != (2,):
            raise ValueError(f"expected letter_map [{n}, {n}] and agent [2], got "
                             f"{letter_map.shape} and {agent.shape}")
        zero = jnp.zeros((), jnp.float32)
        return State(
            pipeline_state=None,
            obs=self._observation(letter_map, agent),
            reward=zero,
            done=zero,
            metrics={},
            info={"letter_map": letter_map, "agent": agent},
        )

    reset_to = make_state

    def sample_layout(self, rng: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Draws a random layout and start cell (jittable, no Python loops).

        Args:
          rng: PRNG key.

        Returns:
          `(letter_map int32[7, 7], agent int32[2])`.
        """
        n, cells, k = self.config.grid_size, self._cells, self._num_occupied
        key_pattern, key_sym, key_letters, key_start = jax.random.split(rng, 4)
        if self.config.clean_paths:
            pattern = jax.random.randint(key_pattern, (), 0, self._pool_occupied.shape[0])
            sym = jnp.asarray(self._symmetries)[
                jax.random.randint(key_sym, (), 0, self._symmetries.shape[0])
            ]
            occupied = sym[jnp.asarray(self._pool_occupied)[pattern]]
            empty = sym[jnp.asarray(self._pool_empty)[pattern]]
            letters = jnp.asarray(self._letter_of_slot)[_permutation(key_letters, k)]
        else:
            perm = _permutation(key_pattern, cells)
            occupied, empty = perm[:k], perm[k:]
            letters = jnp.asarray(self._letter_of_slot)
        letter_map = jnp.full((cells,), -1, jnp.int32).at[occupied].set(letters)
        if self.config.start_on_empty:
            start = empty[jax.random.randint(key_start, (), 0, cells - k)]
        else:
            start = jax.random.randint(key_start, (), 0, cells)
        agent = jnp.stack([start // n, start % n]).astype(jnp.int32)
        return letter_map.reshape(n, n), agent

    def parse_layout(self, rows: Sequence[str]) -> np.ndarray:
        """Reads a layout drawn as text, one string per row, '.' for empty.

        Args:
          rows: `grid_size` strings of `grid_size` characters, letters among
            `propositions`.

        Returns:
          int32[7, 7] letter map (-1 where empty).
        """
        n, props = self.config.grid_size, self.propositions
        if len(rows) != n or any(len(r) != n for r in rows):
            raise ValueError(f"expected {n} rows of {n} characters")
        return np.array([[-1 if ch == "." else props.index(ch) for ch in r] for r in rows],
                        dtype=np.int32)

    # ------------------------------------------------------------------ internal
    def _observation(self, letter_map: jax.Array, agent: jax.Array) -> jax.Array:
        n = self.config.grid_size
        if self.config.agent_centric:
            c = n // 2
            rows = (jnp.arange(n) + agent[0] - c) % n
            cols = (jnp.arange(n) + agent[1] - c) % n
            letter_map = letter_map[rows][:, cols]
            agent = jnp.array([c, c], jnp.int32)
        letters = letter_map.reshape(-1)[None, :] == jnp.arange(self.config.num_letters)[:, None]
        me = (jnp.arange(self._cells) == agent[0] * n + agent[1])[None, :]
        return jnp.concatenate([letters, me], axis=0).astype(jnp.float32).reshape(-1)


def _permutation(rng: jax.Array, n: int) -> jax.Array:
    """A uniform random permutation of range(n), int32[n].

    The rank of n random words (ties broken by index): O(n²) comparisons but no
    sort, several times faster than `jax.random.permutation` under `vmap` on CPU.
    """
    u = jax.random.bits(rng, (n,), jnp.uint32)
    i = jnp.arange(n)
    before = (u[None, :] < u[:, None]) | ((u[None, :] == u[:, None]) & (i[None, :] < i[:, None]))
    return before.sum(axis=1).astype(jnp.int32)


# --------------------------------------------------------------------------------
# Clean occupancy patterns (NumPy, once per process), as 49-bit masks in uint64.
# --------------------------------------------------------------------------------
def _neighbours(mask: np.ndarray, n: int) -> np.ndarray:
    """Cells 4-adjacent (on the torus) to the cells in `mask` (uint64 bit masks)."""
    cells = n * n
    full = np.uint64((1 << cells) - 1)
    col0 = np.uint64(sum(1 << (r * n) for r in range(n)))
    col_last = np.uint64(sum(1 << (r * n + n - 1) for r in range(n)))
    u = np.uint64
    up = (mask >> u(n)) | ((mask << u(cells - n)) & full)
    down = ((mask << u(n)) & full) | (mask >> u(cells - n))
    right = (((mask & ~col_last) << u(1)) & full) | ((mask & col_last) >> u(n - 1))
    left = ((mask & ~col0) >> u(1)) | ((mask & col0) << u(n - 1))
    return up | down | left | right


def _has_clean_paths(occupied: np.ndarray, n: int) -> np.ndarray:
    """Whether, from an empty cell, every cell is reached via empty cells only.

    Args:
      occupied: uint64[B] bit masks of the letter cells (bit row·n + col).
      n: grid side.

    Returns:
      bool[B].
    """
    full = np.uint64((1 << (n * n)) - 1)
    empty = ~occupied & full
    reach = empty & (~empty + np.uint64(1))  # lowest empty cell
    while True:
        new = reach | _neighbours(reach & empty, n)
        if np.array_equal(new, reach):
            return reach == full
        reach = new


@functools.lru_cache(maxsize=8)
def _clean_pattern_masks(n: int, num_occupied: int, size: int, seed: int, split: str,
                         wrap: bool) -> np.ndarray:
    """Draws `size` uniform clean occupancy patterns of `split` by rejection sampling.

    Each split has its own random stream (`layout_splits.split_rng`); a pattern that a
    grid symmetry (the variations applied at reset) maps onto a pattern of an earlier
    split is rejected, so the splits' layouts are disjoint.

    Returns:
      uint64[size]: bit `c` set where cell `c` holds a letter.
    """
    if n * n > 63:
        raise ValueError("clean_paths supports grids of at most 63 cells")
    rng = layout_splits.split_rng(seed, split)
    seen = [_clean_pattern_masks(n, num_occupied, size, seed, s, wrap)
            for s in layout_splits.earlier_splits(split)]
    symmetries = _grid_symmetries(n, wrap) if seen else None
    bits = np.uint64(1) << np.arange(n * n, dtype=np.uint64)
    found, proposals = [], 0
    while sum(len(f) for f in found) < size:
        if proposals >= _POOL_MAX_PROPOSALS:
            raise ValueError(f"too few layouts with clean paths among {proposals} proposals")
        cells = np.argpartition(rng.random((_POOL_BATCH, n * n)), num_occupied, axis=1)
        masks = np.bitwise_or.reduce(bits[cells[:, :num_occupied]], axis=1)
        masks = masks[_has_clean_paths(masks, n)]
        if seen:
            masks = layout_splits.drop_seen_patterns(masks[:size], np.concatenate(seen),
                                                     symmetries)
        found.append(masks)
        proposals += _POOL_BATCH
    return np.concatenate(found)[:size]


def _clean_pattern_pool(n: int, num_occupied: int, size: int, seed: int,
                        split: str = "train", wrap: bool = True) -> np.ndarray:
    """`_clean_pattern_masks` as bool[size, n·n], True where a letter is."""
    masks = _clean_pattern_masks(n, num_occupied, size, seed, split, wrap)
    bits = np.uint64(1) << np.arange(n * n, dtype=np.uint64)
    return (masks[:, None] & bits[None, :]) != 0


def _grid_symmetries(n: int, wrap: bool) -> np.ndarray:
    """Cell permutations that map the grid graph onto itself.

    Returns:
      int32[S, n·n]: `sym[s, cell]` is the image of `cell`; S = 8 (rotations and
      reflections), times n² translations on the torus.
    """
    r, c = np.divmod(np.arange(n * n), n)
    m = n - 1
    dihedral = [(r, c), (c, m - r), (m - r, m - c), (m - c, r),
                (r, m - c), (c, r), (m - r, c), (m - c, m - r)]
    shifts = [(dr, dc) for dr in range(n) for dc in range(n)] if wrap else [(0, 0)]
    return np.array([((rr + dr) % n) * n + (cc + dc) % n
                     for rr, cc in dihedral for dr, dc in shifts], dtype=np.int32)


# ----------------------------------------------------------------------------- spec
def _letters_preset() -> dict:
    """LetterWorld (App. G.4): γ 0.94, Adam lr 1e-3, minibatch 256; hidden sizes and batch
    shape chosen for a 2-core CPU (the paper's (256, 512, 128) MLPs would make a ~6 MB
    checkpoint and train ~3x slower).

    The agent-centric view (LTL2Action's `use_agent_centric_view`: the torus rolled so the
    agent is at the centre) is what makes the task learnable by an MLP: with the absolute
    view the target's direction depends on the agent's cell and the letter's cell jointly,
    and 3e6 steps leave argmax-Q reaching the goal in 23 % of episodes (100 % with the
    agent-centric view). The LTL agent acts by argmax-Q, so the Q targets cover every
    action (`q_all_actions`) and bootstrap from `max_a Q` (`q_bootstrap="max_q"`): at 1e6
    steps argmax-Q then takes 2.78 steps to the goal on average instead of 3.09 (PPO's own
    policy: 3.84)."""
    return {
        "env.config": {"agent_centric": True}, "env.episode_length": 75, "env.discrete": True,
        "ppo.num_envs": 128, "ppo.rollout_len": 32, "ppo.total_steps": 3_000_000,
        "ppo.epochs": 4, "ppo.minibatches": 16, "ppo.gamma": 0.94, "ppo.gae_lambda": 0.95,
        "ppo.clip_eps": 0.2, "ppo.ent_coef": 0.01, "ppo.vf_coef": 0.5, "ppo.q_coef": 0.5,
        "ppo.q_all_actions": True, "ppo.q_bootstrap": "max_q", "ppo.lr": 1e-3,
        "ppo.lr_schedule": "linear", "ppo.max_grad_norm": 0.5,
        "ppo.policy_hidden": (256, 128), "ppo.value_hidden": (128, 128),
        "ppo.q_hidden": (256, 128), "ppo.seed": 0,
        # 𝒱 (Eq. 5) as shipped: the letter-centred input, a linear head started from the
        # critic, regressed per leg on the discounted returns that argmax-Q obtains.
        "goal_value.input": "letters_centred", "goal_value.head": "linear",
        "goal_value.init_from_critic": True, "goal_value.query": "leg",
        "goal_value.target": "return", "goal_value.rule": "q_argmax",
        "goal_value.gamma": 0.94, "goal_value.first_step": "goal_value",
        "goal_value.hidden": (128, 128), "goal_value.lr": 3e-4, "goal_value.rounds": 40,
        "goal_value.num_envs": 256, "goal_value.length": 75,
        "goal_value.samples_per_round": 16384, "goal_value.epochs": 4,
        "goal_value.minibatch_size": 256, "goal_value.states_per_leg": 0,
        "goal_value.j0_fraction": 0.5, "goal_value.seed": 1,
    }


def _layout(state: State) -> dict:
    return {"letter_map": state.info["letter_map"]}


def _position(state: State) -> jax.Array:
    return state.info["agent"].astype(jnp.float32)


SPEC = EnvSpec(
    name="letters",
    layout_splits=True,
    description="LetterWorld: 7x7 torus, 12 letters at 2 cells each, 4 moves (plain JAX)",
    # The paper's σ is 0.92. The shipped agent's Q is regressed to `r + γ max_a' Q`, so
    # Q(s, g, a) ≈ γ^k with k the steps left after `a`: 1 for a move onto `g`, 0.94 for a
    # move next to it. σ = 0.92 then blocks every move next to a danger, which walls off
    # targets that sit beside one; σ = 0.95 blocks only moves onto it
    # (`python scripts/table3_sigma.py --env letters`). Q differs by ~6 % per step, so
    # argmax blocking loops between two cells: a little randomness breaks the loops.
    # Since the rule blocks a move only when it brings the danger nearer than the target
    # (`reach_avoid(relative=...)`), validation episodes choose σ = 0.90 over 0.95
    # (`python scripts/table1_letters.py --sigmas 0.9 0.95`: 0.999 vs 0.998 on validation
    # layouts; avoidance on test layouts 0.991 at 0.90).
    # Every action moves the agent to another cell of the torus, so it cannot hold a
    # letter (`FG a`) but between two neighbouring cells of that letter: can_stay=False.
    agent=AgentSettings(sigma=0.90, exclusive=True, action_scores="q", avoid_temperature=0.05,
                        can_stay=False),
    presets=frozen(letters=frozen(_letters_preset())),
    families=frozen(
        partially_ordered=TaskFamily("eventually", 75, "Eventually_1_5_1_4", frozen(
            min_depth=1, max_depth=5, min_conjunctions=1, max_conjunctions=4)),
        depth_15=TaskFamily("eventually", 225, "partially ordered, depth up to 15", frozen(
            min_depth=1, max_depth=15, min_conjunctions=1, max_conjunctions=4)),
        conjunctions_12=TaskFamily(
            "eventually", 225, "partially ordered, up to 12 conjunctions", frozen(
                min_depth=1, max_depth=5, min_conjunctions=1, max_conjunctions=12)),
        avoidance=TaskFamily("until", 75, "Until_1_3_1_2", frozen(
            min_depth=1, max_depth=3, min_conjunctions=1, max_conjunctions=2)),
    ),
    suites=frozen(
        paper=("partially_ordered", "depth_15", "conjunctions_12", "avoidance"),
        avoidance=("avoidance",),
    ),
    position=_position,
    layout=_layout,
    draw="gcrl_ltl.rendering.plotting:draw_letters",
)
"""LetterWorld for the rest of the project (`envs_mjx.spec`)."""
