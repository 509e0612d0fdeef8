"""Plan quality: task families with choices, run under planning variants, against an oracle.

Families (per environment; propositions drawn at random per episode):

| family | LetterWorld | ZoneEnv |
| --- | --- | --- |
| ``or`` | ``F(a \\| b)`` | ``F(a \\| b)`` |
| ``seq_or`` | ``F((a \\| b) & F((c \\| d) & F(e \\| f)))`` | ``F((a \\| b) & F(c \\| d))`` |
| ``conj`` | ``F(a & F b) & F(c & F d)`` (order free) | same |
| ``danger`` | ``F(a \\| b) & G !c`` | same |

In ``danger`` the roles are chosen from the layout where possible: the nearest
instance of ``a`` is nearer than that of ``b``, a ``c`` lies on a shortest route to
it (LetterWorld: on some shortest torus path; ZoneEnv: within 0.5 m of the
straight segment), and none on the route to ``b``: a short route past a danger
against a longer safe one.

The optimum (:mod:`gcrl_ltl.evaluation.plan_oracle`) is exact on LetterWorld and a lower
bound on ZoneEnv. Variants (:data:`VARIANTS`), all on the same layouts and tasks:

* ``planned``: the agent as shipped (its env's replanning schedule,
  ``setup.replan_every``: ZoneEnv replans every 10 steps, LetterWorld plans once);
* ``once``: planning once, at the initial state (``replan_every=0``; the same as
  ``planned`` where the agent plans once);
* ``replan``: replanning after every completed sub-goal with the values at the
  current state (``replan_on_progress``);
* ``periodic``: replanning every episode every ``check_every`` steps from its current
  state (``replan_every``, Sec. 3.2's replanning);
* ``pairwise`` / ``pairwise_replan``: the same with pairwise values only, where the
  agent plans with places (:func:`gcrl_ltl.goal_values.values.has_places`): every leg seen from
  the instance nearest to the agent, not from where the previous leg ended;
* ``first:critic`` / ``first:goal_value``: the first step weighed by the critic
  ``V(s, g)`` or by 𝒱(s, -1, g) (one of them is ``planned``);
* ``const_gv``: 𝒱 replaced by a constant, the first step kept;
* ``fig5``: the danger rule of Fig. 5 on Q in place of the one-step label model
  (:attr:`~gcrl_ltl.acting.agent.LTLAgent.blocks_exactly`; agents that have one);
* ``uniform``: every value a constant (uniform weights);
* ``random``: a random accepting path (``random_path=True``, App. F.3), drawn once.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from gcrl_ltl.acting.agent import LTLAgent
from gcrl_ltl.evaluation.plan_oracle import (
    ChoiceTask,
    grid_distances,
    letters_optimum,
    zones_lower_bound,
)
from gcrl_ltl.goal_values.values import has_places

VARIANTS = ("planned", "once", "replan", "periodic", "pairwise", "pairwise_replan", "first:critic",
            "first:goal_value", "const_gv", "fig5", "uniform", "random")
"""Planning variants, in the order they are run (module docstring)."""

Layout = dict[str, np.ndarray]
"""One episode's layout: LetterWorld ``letter_map [7, 7]``, ``agent [2]``; ZoneEnv
``zones [8, 2]``, ``robot [2]``."""


# ----------------------------------------------------------------------------- families


def _distinct(rng: np.random.Generator, num_props: int, k: int) -> list[int]:
    return [int(x) for x in rng.choice(num_props, k, replace=False)]


def _or(rng, layout, num_props):
    a, b = _distinct(rng, num_props, 2)
    return ChoiceTask((((a, b),),))


def _seq_or(groups: int):
    def sample(rng, layout, num_props):
        p = _distinct(rng, num_props, 2 * groups)
        return ChoiceTask((tuple((p[2 * i], p[2 * i + 1]) for i in range(groups)),))
    return sample


def _conj(rng, layout, num_props):
    a, b, c, d = _distinct(rng, num_props, 4)
    return ChoiceTask((((a,), (b,)), ((c,), (d,))))


def _letters_danger_roles(layout: Layout, num_props: int) -> list[tuple[int, int, int]]:
    """Triples ``(a, b, c)``: ``c`` on a shortest route to the nearest ``a``, none on
    the routes to the (farther) nearest ``b``."""
    lm, agent = layout["letter_map"], tuple(int(x) for x in layout["agent"])
    cells = [tuple(int(x) for x in rc) for rc in np.argwhere(lm >= 0)]
    d = grid_distances(np.zeros(lm.shape, bool), [agent, *cells])
    from_agent = d[0]
    by_letter = {p: [i for i, rc in enumerate(cells) if lm[rc] == p] for p in range(num_props)}

    near = {}
    for p in range(num_props):
        ds = [from_agent[cells[i]] for i in by_letter[p]]
        low = min(ds, default=np.inf)
        near[p] = (low, [i for i, x in zip(by_letter[p], ds, strict=True) if x == low])
    # on[c, p]: some c cell lies on a shortest path to a nearest p cell
    on = np.array([[any(from_agent[cells[x]] + d[1 + x][cells[t]] == near[p][0]
                        for x in by_letter[c] for t in near[p][1])
                    for p in range(num_props)] for c in range(num_props)])
    return [(a, b, c) for a, b, c in itertools.permutations(range(num_props), 3)
            if near[a][0] < near[b][0] and on[c, a] and not on[c, b]]


def _zones_danger_roles(layout: Layout, num_props: int) -> list[tuple[int, int, int]]:
    """Triples ``(a, b, c)`` of colours: a ``c`` zone within 0.5 m of the straight
    route to the nearest ``a`` zone, none near the route to the (farther) nearest ``b``."""
    zones, robot = np.asarray(layout["zones"], float), np.asarray(layout["robot"], float)
    per = len(zones) // num_props

    def nearest(p):
        z = zones[p * per:(p + 1) * per]
        k = int(np.argmin(np.linalg.norm(z - robot, axis=-1)))
        return z[k], float(np.linalg.norm(z[k] - robot))

    def near_segment(c, end):
        seg = end - robot
        z = zones[c * per:(c + 1) * per] - robot
        t = np.clip(z @ seg / max(seg @ seg, 1e-9), 0.0, 1.0)
        return bool(np.any(np.linalg.norm(z - t[:, None] * seg, axis=-1) < 0.5))

    out = []
    for a, b, c in itertools.permutations(range(num_props), 3):
        (za, da), (zb, db) = nearest(a), nearest(b)
        if da < db and near_segment(c, za) and not near_segment(c, zb):
            out.append((a, b, c))
    return out


def _danger(roles: Callable[[Layout, int], list[tuple[int, int, int]]]):
    def sample(rng, layout, num_props):
        found = roles(layout, num_props)
        a, b, c = (found[int(rng.integers(len(found)))] if found
                   else _distinct(rng, num_props, 3))
        return ChoiceTask((((a, b),),), (c,))
    return sample


@dataclass(frozen=True)
class Family:
    """A task family of one environment.

    Attributes:
        name: short name (module docstring).
        timeout: env steps per episode.
        sample: ``(rng, layout, num_props) -> ChoiceTask``.
    """

    name: str
    timeout: int
    sample: Callable[[np.random.Generator, Layout, int], ChoiceTask]


FAMILIES: dict[str, tuple[Family, ...]] = {
    "letters": (Family("or", 75, _or), Family("seq_or", 75, _seq_or(3)),
                Family("conj", 75, _conj), Family("danger", 75, _danger(_letters_danger_roles))),
    "zones": (Family("or", 1000, _or), Family("seq_or", 1000, _seq_or(2)),
              Family("conj", 2000, _conj), Family("danger", 1000, _danger(_zones_danger_roles))),
}
"""The families of each environment (by the agent's ``setup.name``)."""


def layouts(env_name: str, state: Any) -> list[Layout]:
    """Per-episode layouts of a batched env state."""
    if env_name == "letters":
        lm, ag = np.asarray(state.info["letter_map"]), np.asarray(state.info["agent"])
        return [{"letter_map": lm[i], "agent": ag[i]} for i in range(len(lm))]
    z, xy = np.asarray(state.info["zones"]), np.asarray(state.pipeline_state.qpos[:, :2])
    return [{"zones": z[i], "robot": xy[i]} for i in range(len(z))]


def optimum(env_name: str, layout: Layout, task: ChoiceTask) -> float:
    """Exact fewest moves (LetterWorld) or lower bound on the env steps (ZoneEnv)."""
    if env_name == "letters":
        return letters_optimum(layout["letter_map"], layout["agent"], task)
    return zones_lower_bound(layout["zones"], layout["robot"], task)


# ----------------------------------------------------------------------------- variants


class _ConstantValues(LTLAgent):
    """The agent with 𝒱 (and, unless ``keep_first``, the first-step values) constant."""

    def __init__(self, base: LTLAgent, keep_first: bool) -> None:
        super().__init__(base.setup, base.params, base.goal_vectors, base.activation,
                         dataclasses.replace(base.goal_value_spec, places=False),
                         base.label_sensors)
        self.keep_first = keep_first

    def derived(self, **parts: Any) -> LTLAgent:
        """The ablation of :meth:`LTLAgent.derived` of the agent it was built from."""
        plain = LTLAgent(self.setup, self.params, self.goal_vectors, self.activation,
                         self.goal_value_spec, self.label_sensors)
        return _ConstantValues(plain.derived(**parts), self.keep_first)

    def _values_table(self, obs: jax.Array) -> jax.Array:
        table = super()._values_table(obs)
        const = jnp.full_like(table, 0.5)
        return const.at[..., 0, :].set(table[..., 0, :]) if self.keep_first else const


def _with_first_step(base: LTLAgent, first_step: str) -> LTLAgent | None:
    if base.goal_value_spec.input == "concat" and first_step == "goal_value":
        return None
    return base.derived(goal_value_spec=dataclasses.replace(base.goal_value_spec,
                                                            first_step=first_step))


def variant(base: LTLAgent, name: str, check_every: int) -> tuple[LTLAgent, dict] | None:
    """``(agent, run_tasks kwargs)`` of a variant; None if it is the same as ``planned``
    or not available (𝒱(s, -1, g) for the paper's 𝒱)."""
    if name == "planned":
        return base, {}
    if name == "once":
        return None if base.setup.replan_every == 0 else (base, {"replan_every": 0})
    if name == "replan":
        return base, {"replan_on_progress": True, "replan_every": check_every}
    if name == "periodic":
        return None if base.setup.replan_every == check_every else (
            base, {"replan_every": check_every})
    if name in ("pairwise", "pairwise_replan"):
        if not has_places(base.goal_value_spec):
            return None
        agent = base.derived(goal_value_spec=dataclasses.replace(base.goal_value_spec,
                                                                 places=False))
        return agent, ({} if name == "pairwise" else
                       {"replan_on_progress": True, "replan_every": check_every})
    if name.startswith("first:"):
        step = name.split(":", 1)[1]
        if step == base.goal_value_spec.first_step:
            return None
        agent = _with_first_step(base, step)
        return None if agent is None else (agent, {})
    if name == "fig5":
        return (base.without_label_model(), {}) if base.blocks_exactly else None
    if name in ("const_gv", "uniform"):
        return _ConstantValues(base, keep_first=name == "const_gv"), {}
    if name == "random":
        return base, {"random_path": True}
    raise ValueError(f"unknown variant {name!r}; known: {', '.join(VARIANTS)}")


# ----------------------------------------------------------------------------- running


@dataclass(frozen=True)
class Row:
    """One (family, variant) of the benchmark.

    Attributes:
        success: bool ``[N]`` per episode (monitor verdict).
        steps: int ``[N]`` steps to success (-1 if none).
        optimum: float ``[N]`` the oracle's steps.
        seconds: wall time of the runs.
    """

    family: str
    variant: str
    success: np.ndarray
    steps: np.ndarray
    optimum: np.ndarray
    seconds: float

    @property
    def success_rate(self) -> float:
        return float(self.success.mean())

    def mean_steps(self, mask: np.ndarray | None = None) -> float:
        m = self.success & np.isfinite(self.optimum) & (True if mask is None else mask)
        return float(self.steps[m].mean()) if m.any() else float("nan")

    @property
    def ratio(self) -> float:
        """Mean steps over mean optimum, on the successful episodes."""
        m = self.success & np.isfinite(self.optimum)
        return float(self.steps[m].mean() / self.optimum[m].mean()) if m.any() else float("nan")


def run_family(agent: LTLAgent, family: Family, episodes: int, seed: int,
               variants: Sequence[str] = VARIANTS, check_every: int = 1) -> list[Row]:
    """Run every variant of one family on the same ``episodes`` layouts and tasks."""
    name = agent.setup.name
    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    state = jax.jit(jax.vmap(agent.env.reset))(keys)
    lays = layouts(name, state)
    rng = np.random.default_rng(seed)
    tasks = [family.sample(rng, lay, len(agent.props)) for lay in lays]
    formulas = [t.formula(agent.props) for t in tasks]
    opt = np.array([optimum(name, lay, t) for lay, t in zip(lays, tasks, strict=True)])
    rows = []
    for v in variants:
        made = variant(agent, v, check_every)
        if made is None:
            continue
        runner, kwargs = made
        start = time.perf_counter()
        res = runner.run_tasks(formulas, seed=seed, timeout=family.timeout,
                               initial_state=state, **kwargs)
        rows.append(Row(family.name, v, np.asarray(res.success), np.asarray(res.steps), opt,
                        time.perf_counter() - start))
    return rows


HEADER = (f"{'family':<8} {'variant':<17} {'success':>7} {'steps':>7} {'optimum':>7} "
          f"{'steps/opt':>9} {'vs random':>9} {'seconds':>7}")


def format_rows(rows: Sequence[Row]) -> list[str]:
    """Aligned lines (:data:`HEADER`); ``vs random`` is the share of steps saved against
    the ``random`` variant on the episodes both completed."""
    rand = next((r for r in rows if r.variant == "random"), None)
    lines = []
    for r in rows:
        m = r.success & np.isfinite(r.optimum)
        opt = float(r.optimum[m].mean()) if m.any() else float("nan")
        saved = ""
        if rand is not None and r is not rand:
            both = r.success & rand.success
            saved = f"{1 - r.mean_steps(both) / rand.mean_steps(both):>+9.1%}" if both.any() \
                else f"{'-':>9}"
        lines.append(f"{r.family:<8} {r.variant:<17} {r.success_rate:>7.3f} "
                     f"{r.mean_steps():>7.2f} {opt:>7.2f} {r.ratio:>9.3f} {saved:>9} "
                     f"{r.seconds:>7.1f}")
    return lines
