"""What an environment is, declared once: `EnvSpec` and its parts.

Every environment module ends with one `SPEC = EnvSpec(...)` and is named
once in `envs_mjx._SPECS`. Everything above the physics — training presets,
the LTL agent's settings, the primitive skills, pictures, task families and
evaluation suites — reads that spec: the CLI, the trainer, the agent, the
suites and the table scripts never name an environment.

The spec is plain data and callables (no import of `gcrl_ltl`, so `envs_mjx`
stays below it): presets are dotted overrides of `gcrl_ltl.training.config.TrainConfig`
(`{"ppo.lr": 3e-4, ...}`), task families name one of the generic samplers of
`gcrl_ltl.evaluation.tasks` with its parameters. Values fixed by training (γ, goal
vectors, the episode length) are read back from a checkpoint's metadata, not
declared here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any


def frozen(mapping: Mapping[str, Any] | None = None, **items: Any) -> Mapping[str, Any]:
    """A read-only mapping (specs are shared; nothing may mutate them)."""
    return MappingProxyType({**(mapping or {}), **items})


@dataclasses.dataclass(frozen=True)
class TaskFamily:
    """A named family of task formulas.

    Attributes:
      sampler: name of a generic sampler of `gcrl_ltl.evaluation.tasks.SAMPLERS`
        (`"eventually"`, `"until"`, `"pattern"`, `"fixed"`).
      timeout: step limit of an episode in the paper's evaluation.
      description: one line, for listings.
      params: the sampler's parameters (e.g. `pattern="F({a} & F {b})"`).
      rounds: for ω-formulas judged by progress: an episode succeeds when a run
        of the formula's automaton visits accepting states at least this often
        (`planner.monitor.Monitor.accepting_visits`); 0 = the monitor's
        finite-trace success.
    """

    sampler: str
    timeout: int
    description: str = ""
    params: Mapping[str, Any] = dataclasses.field(default_factory=frozen)
    rounds: int = 0


@dataclasses.dataclass(frozen=True)
class AgentSettings:
    """How the LTL agent acts in the environment (Fig. 5, Sec. 3.3).

    Attributes:
      sigma: default danger threshold σ of the reach-avoid rule.
      exclusive: at most one proposition holds at a time (planner option).
      action_scores: what scores actions per goal in Fig. 5's argmax/argmin:
        `"q"` (the Q head, as the paper) or `"policy"` (`log π(a | s, g)`).
      avoid_temperature: randomness of the blocked action when avoiding; 0 is
        Fig. 5's argmax.
      omega: ω of the lasso cost `w(p) + ω·w(q)`.
      combine_when_avoiding: continuous envs over primitives take Fig. 5's
        combined action "s + t" when avoiding; discrete envs take `t`.
      primitive_temperature: action scale of the primitives when acting; None: the
        scale the agent was trained with (its checkpoint's `env.primitive_temperature`,
        `AgentSettings.acting_temperature`).
      replan_every: the agent replans from the current state every this many steps by
        default (Sec. 3.2's replanning; routes to a hold only,
        `gcrl_ltl.acting.execution.on_the_way`; 0: plans once, and replans only where
        the automaton leaves the plan).
      can_stay: the agent can remain inside a proposition's region (brake and hold in a
        zone or room); False where every action moves it elsewhere (LetterWorld's
        cells), and the planner then keeps holds such as `FG a` as a last resort
        (`planner.planning.graph`).
      unstick: `(window, distance[, temperature])`: where the agent's position has moved
        less than `distance` over the last `window` steps while it travels to a target
        (not in a hold), it draws its actions from `softmax(score / temperature)`
        (default `gcrl_ltl.acting.execution.STALL_TEMPERATURE`, nearly uniform; 1 draws
        from the policy itself) instead of taking the best one,
        until it moves again (a policy that parks beside a goal, or pushes into a
        wall's corner next to a door, is at a fixed point of its own mode); None:
        always the best action.
      brace: `(min_up, max_height)`: where the body tips (the z of its up axis,
        `EnvSpec.posture`, is below `min_up`) or rises (its height is above
        `max_height`), the agent sends zero torques until it is steady again: a legged
        body that jumps or rolls goes limp on its belly instead of flipping over (the
        Ant's falls turn its torso over in ~20 steps); None: never.
    """

    sigma: float
    exclusive: bool = True
    action_scores: str = "q"
    avoid_temperature: float = 0.0
    omega: float = 5.0
    combine_when_avoiding: bool = False
    primitive_temperature: float | None = 1.0
    replan_every: int = 0
    can_stay: bool = True
    unstick: tuple[int, float] | tuple[int, float, float] | None = None
    brace: tuple[float, float] | None = None

    def acting_temperature(self, trained: float) -> float:
        """The primitives' action scale when acting, for an agent trained at ``trained``."""
        return trained if self.primitive_temperature is None else self.primitive_temperature


@dataclasses.dataclass(frozen=True)
class SkillSpec:
    """The primitive skills UP/DOWN/LEFT/RIGHT of an environment (App. G.2).

    Attributes:
      checkpoint: name of the committed primitive weights (`checkpoints/<name>.npz`).
      train_overrides: env config for training and evaluating the skills (e.g. no walls).
      train_only_overrides: env config on top of ``train_overrides`` while the skills
        train, not while they are evaluated (the Ant: the episode ends where a fall
        begins, so that the skills learn to keep upright).
      sensors: `obs[..., O'] -> float[..., S]`, what a skill observes; reads fixed
        indices of the env's observation (`O' >= O`: wrappers such as the goal-
        conditioned env append features after the env's `O`).
      sensor_size: S.
      planar_position: `state -> float[2]`, the (x, y) whose velocity is rewarded.
      reward: `(state, next_state, action, velocity[2], axis[2]) -> float[]`,
        the skill reward for moving along the world-frame unit vector `axis`
        (`velocity` = planar displacement / dt).
      episode_length: training episode length.
      ppo: dotted overrides of `gcrl_ltl.rl.ppo.PPOConfig` for training the skills.
      commands: the agent's discrete actions over the skills: `"single"` (the 4
        primitives, as the paper's ZoneEnv) or `"mixes"` (the 16 normalised
        mixes of the reference's Ant); the skills are trained on the same set.
    """

    checkpoint: str
    train_overrides: Mapping[str, Any]
    sensors: Callable[[Any], Any]
    sensor_size: int
    planar_position: Callable[[Any], Any]
    reward: Callable[..., Any]
    episode_length: int = 300
    ppo: Mapping[str, Any] = dataclasses.field(default_factory=frozen)
    commands: str = "single"
    train_only_overrides: Mapping[str, Any] = dataclasses.field(default_factory=frozen)


@dataclasses.dataclass(frozen=True)
class EnvSpec:
    """Everything the project needs to know about one environment.

    Attributes:
      name: registry name (`envs_mjx.make(name)` builds the env).
      description: one line, for `--help` and listings.
      agent: the LTL agent's settings.
      presets: training presets, each a mapping of dotted `TrainConfig`
        overrides; the first is the default.
      families: task families of this environment, by name.
      suites: named evaluation suites: tuples of family names.
      position: `state -> float[2]`, the agent's position (for pictures).
      layout: batched `state -> dict of arrays`, the layouts (for pictures).
      draw: `"module:function"` of the picture of one episode,
        `(layout, positions[T, 2], path, title, ax=None) -> path` (imported only to
        draw; with `ax` it draws into that matplotlib axes, e.g. one cell of a grid).
      skills: the primitive skills, if the agent acts through them.
      layout_splits: the env's config has a `layout_split` field
        (`envs_mjx.layout_splits`): training draws "train" layouts and the agent
        is evaluated on held-out "test" layouts unless told otherwise. False for
        envs with one fixed layout (Ant-16rooms).
      proposition_sensors: `obs[..., O'] -> float[..., P, S]`, what belongs to each
        proposition in an observation (ZoneEnv: the robot's sensors and that colour's
        lidar), for the label model's one network over all propositions
        (`next_labels.per_proposition`); None: only the whole observation.
      posture: `state -> float[2]`, the z of the body's up axis (1 upright, −1 upside
        down) and the body's height, for `AgentSettings.brace`; None: the env has no
        body that can tip.
      shipped_agent: the shipped checkpoint that the env's name stands for where no
        checkpoint has that name (`gcrl-ltl run ant16rooms ...` runs `ant16rooms_upright`);
        None: the checkpoint named as the env, if any.
    """

    name: str
    description: str
    agent: AgentSettings
    presets: Mapping[str, Mapping[str, Any]]
    families: Mapping[str, TaskFamily]
    suites: Mapping[str, tuple[str, ...]]
    position: Callable[[Any], Any]
    layout: Callable[[Any], Mapping[str, Any]]
    draw: str
    skills: SkillSpec | None = None
    layout_splits: bool = False
    proposition_sensors: Callable[[Any], Any] | None = None
    posture: Callable[[Any], Any] | None = None
    shipped_agent: str | None = None

    @property
    def default_preset(self) -> str:
        """The first preset's name."""
        return next(iter(self.presets))
