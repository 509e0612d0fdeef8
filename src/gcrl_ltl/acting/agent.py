"""The LTL agent: plan with the learned values, act with reach-avoid, judge with the monitor.

    from gcrl_ltl import LTLAgent
    agent = LTLAgent.load("letters")
    result = agent.run("F(a & F b)", episodes=1000, seed=0)
    print(result.success_rate, result.mean_discounted_return)

For a batch of episodes (paper Sec. 3.2):

1. every episode's initial state is drawn; the goal values at that state
   (``V(s, g)`` and 𝒱(s, g_i, g_j), one jitted call for the whole batch) weigh
   the edges of G_B (Eq. 6) and :mod:`planner` returns each episode's least-cost
   lasso (or a random one, ``random_path=True``, App. F.3);
2. all episodes run as one jitted ``lax.scan``: the pointer into each plan
   advances when the current step's target holds (one automaton transition
   per label), and the action comes from the reach-avoid rule of Fig. 5
   (:mod:`gcrl_ltl.acting.reach_avoid`); cycles repeat forever;
3. with ``replan_every=h`` the rollout stops every h steps and each episode is
   replanned from its current G_B node with the values at its current state;
   with ``replan_on_progress=True`` an episode is replanned right after each
   sub-goal it completes (checked every step, or every h steps), the paper's
   replanning from the current state;
4. every label trace is judged by :class:`planner.monitor.Monitor` (conjunct by
   conjunct for conjunctions too large for one automaton, :mod:`planner.conjunctions`) — success is
   the formula's verdict on the trajectory (LTL3 satisfied, or not violated and
   ending accepting), never "the plan was followed".
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from gcrl_ltl.acting import agent_envs, plan_arrays
from gcrl_ltl.acting import execution as execution_mod
from gcrl_ltl.acting.reach_avoid import reach_avoid
from gcrl_ltl.goal_values import next_labels
from gcrl_ltl.goal_values.values import (
    GoalValueSpec,
    action_scores_all_goals,
    goal_value_places,
    goal_value_table,
    has_places,
    planner_values,
    start_place,
    value_all_goals,
)
from planner._collect import few_full_collections
from planner.planning.conjunctions import (
    ConjunctionMonitor,
    ConjunctionPlanner,
    monitor_for,
    planner_for,
)
from planner.planning.graph import Values
from planner.planning.monitor import Judgement, Monitor, judge_batch
from planner.planning.search import NoExecutablePlanError, Plan, Planner


@dataclass(frozen=True)
class RunResult:
    """Outcome of a batch of episodes.

    Attributes:
        formulas: the formula of each episode, ``N``.
        verdicts: int8 ``[N]``: 1 satisfied, 0 undecided, -1 violated (LTL3, by the monitor).
        success: bool ``[N]``: satisfied, or not violated and ending in an accepting
            state (:meth:`planner.monitor.Monitor.finite_success`; e.g. a
            ``... & G!d`` task whose reach part is done).
        steps: int ``[N]`` env steps until success held for good (-1 if no success).
        discounted_return: float ``[N]``: ``γ^steps`` for successful episodes, else 0.
        accepting_visits: int ``[N]``: accepting-state visits (progress on ω-formulas).
        ended: int ``[N]``: index of the state where the env ended the episode (the Ant
            fell; NaN physics), -1 where it ran to the timeout. The episode is judged
            on its states up to that one; its trace and positions repeat it after.
        traces: bool ``[K, T + 1, P]`` labels of the visited states, ``s_0 … s_T``, of
            the first ``K`` episodes: all of them (``K = N``) unless the run was split
            into batches (``N > batch_size``), then those of the first batch (memory).
        positions: float ``[K, T + 1, 2]`` the agent's position at every step.
        plans: the plan used by each of the first ``K`` episodes (the last one when
            replanning).
        layouts: layout arrays (env specific) of the first ``K`` episodes, for drawing.
        props: the propositions (trace columns).
        seed: the seed the episodes were drawn with.
    """

    formulas: tuple[str, ...]
    verdicts: np.ndarray
    success: np.ndarray
    steps: np.ndarray
    discounted_return: np.ndarray
    accepting_visits: np.ndarray
    ended: np.ndarray
    traces: np.ndarray
    positions: np.ndarray
    plans: tuple[Plan, ...]
    layouts: dict[str, np.ndarray]
    props: tuple[str, ...]
    seed: int

    @property
    def success_rate(self) -> float:
        return float(self.success.mean())

    @property
    def mean_discounted_return(self) -> float:
        return float(self.discounted_return.mean())

    def _replace_scalars_only(self) -> RunResult:
        """This result without its traces, positions, plans and layouts (memory): the
        empty arrays are new ones, not views that would keep the batch's buffers alive."""
        return dataclasses.replace(self, traces=_empty_like(self.traces),
                                   positions=_empty_like(self.positions), plans=(), layouts={})

    @staticmethod
    def combine(parts: Sequence[RunResult], formulas: tuple[str, ...]) -> RunResult:
        """Batches of one run, in order: per-episode scalars concatenated, traces,
        positions, plans and layouts from the batches that kept them."""
        def cat(name: str) -> np.ndarray:
            return np.concatenate([getattr(p, name) for p in parts])

        first = parts[0]
        return RunResult(formulas, cat("verdicts"), cat("success"), cat("steps"),
                         cat("discounted_return"), cat("accepting_visits"), cat("ended"),
                         cat("traces"),
                         cat("positions"), tuple(x for p in parts for x in p.plans),
                         first.layouts, first.props, first.seed)


class LTLAgent:
    """A trained goal-conditioned agent that follows LTL formulas zero-shot.

    Args:
        setup: the environment the agent acts in and its settings
            (:class:`gcrl_ltl.acting.agent_envs.AgentEnv`).
        params: ``{"policy", "value", "q", "goal_value"}`` network parameters, and
            ``"next_labels"`` where the checkpoint has a label model.
        goal_vectors: ``[P, G]`` goal representation the networks were trained with.
        activation: hidden activation of the networks.
        goal_value_spec: what 𝒱 reads and where the first step's values come from
            (checkpoint metadata ``goal_value_input``; default the paper's 𝒱).
        label_sensors: the per-proposition features the label model was fitted on
            (:func:`gcrl_ltl.goal_values.next_labels.fitted_sensors`); None: the whole
            observation.
    """

    def __init__(self, setup: agent_envs.AgentEnv, params: dict[str, Any],
                 goal_vectors: jax.Array, activation: str = "relu",
                 goal_value_spec: GoalValueSpec | None = None,
                 label_sensors: Any = None) -> None:
        self.setup = setup
        self.env = setup.env
        self.props = tuple(self.env.propositions)
        self.params = params
        self.goal_vectors = jnp.asarray(goal_vectors)
        self.activation = activation
        self.goal_value_spec = goal_value_spec or GoalValueSpec()
        self.label_sensors = label_sensors
        self._table = jax.jit(self._values_table)
        self._places = jax.jit(self._values_places)
        self._reset = jax.jit(jax.vmap(self.env.reset))  # one jit: compiled once per shape
        self._chunks: dict[int, Any] = {}
        self._segments: dict[int, Any] = {}

    @classmethod
    def load(cls, name_or_path: str, **env_overrides: Any) -> LTLAgent:
        """Build an agent from a checkpoint: a shipped name (``"letters"``) or a path.

        ``primitive_temperature=T`` acts an agent over primitive skills at action scale T
        instead of its own (its training's, or its env's ``AgentSettings``);
        ``unstick=(window, distance[, temperature])`` or ``False`` sets the stall rule
        instead of the env's (``AgentSettings.unstick``), ``brace=(min_up, max_height)``
        or ``False`` the brace rule (``AgentSettings.brace``); the other keywords change
        fields of the env config."""
        ckpt, setup = agent_envs.load(name_or_path, **env_overrides)
        return cls(setup, ckpt.params, ckpt.goal_vectors,
                   ckpt.metadata.get("activation", "relu"),
                   GoalValueSpec.from_dict(ckpt.metadata.get("goal_value_input")),
                   next_labels.fitted_sensors(ckpt.metadata))

    @property
    def blocks_exactly(self) -> bool:
        """Whether the danger rule blocks the actions that enter a danger, by the label
        model (:mod:`gcrl_ltl.goal_values.next_labels`, where the checkpoint has one),
        instead of Fig. 5's thresholds on the action scores."""
        return next_labels.PARAMS_KEY in self.params

    @property
    def turn_temperature(self) -> float:
        """Randomness of the turn where the danger rule fires: none with the label model,
        which leaves no loop for a random turn to break (the memory orders the moves)."""
        return 0.0 if self.blocks_exactly else self.setup.avoid_temperature

    def entering(self, obs: jax.Array) -> jax.Array | None:
        """``P(g entered within h steps | s, a)`` by the label model, ``obs [N, O] ->
        [N, P, A, K]``, for the danger rule's ``enters``; None without one (Fig. 5's rule)."""
        if not self.blocks_exactly:
            return None
        return next_labels.probabilities(self.params[next_labels.PARAMS_KEY], obs,
                                         len(self.props), self.env.action_size,
                                         self.activation, self.label_sensors)

    def derived(self, *, setup: agent_envs.AgentEnv | None = None,
                params: dict[str, Any] | None = None,
                goal_value_spec: GoalValueSpec | None = None) -> LTLAgent:
        """The same agent with the given parts replaced (ablations, recording); the
        rest, the label model's sensors included, is shared."""
        return type(self)(setup or self.setup, self.params if params is None else params,
                          self.goal_vectors, self.activation,
                          goal_value_spec or self.goal_value_spec, self.label_sensors)

    def without_label_model(self) -> LTLAgent:
        """The same agent with Fig. 5's danger rule alone (thresholds on the action scores),
        without the label model (an ablation; the other parameters are shared)."""
        return self.derived(params={k: v for k, v in self.params.items()
                                    if k != next_labels.PARAMS_KEY})

    # ------------------------------------------------------------------ planning
    def planner(self, formula: str) -> Planner | ConjunctionPlanner:
        """The cached planner of a formula over this env's propositions (a
        :class:`~planner.conjunctions.ConjunctionPlanner` for conjunctions too
        large for one automaton)."""
        return planner_for(formula, self.props, exclusive=self.setup.exclusive,
                           omega=self.setup.omega, can_stay=self.setup.can_stay)

    def _action_scores(self, obs: jax.Array) -> jax.Array:
        """``[N, P, A]`` how good each action is for each goal: Q, or ``log π`` (see AgentEnv)."""
        return action_scores_all_goals(self.params, obs, self.goal_vectors, self.activation,
                                       self.setup.action_scores)

    def _values_table(self, obs: jax.Array) -> jax.Array:
        return goal_value_table(self.params["value"], self.params["goal_value"], obs,
                                self.goal_vectors, self.activation, spec=self.goal_value_spec)

    def _values_places(self, obs: jax.Array) -> tuple[jax.Array, ...]:
        table = self._values_table(obs)
        return (table, *goal_value_places(self.params["goal_value"], obs, self.goal_vectors,
                                          table[..., 0, :], self.activation,
                                          spec=self.goal_value_spec))

    def plan_values(self, obs: jax.Array) -> list[Values]:
        """Each episode's planner values at ``obs [N, O]``, one batched query: the
        pairwise table, or places where 𝒱 locates them
        (:func:`gcrl_ltl.goal_values.values.has_places`), with a detour around a danger
        on the way costing ``-2 log σ`` (the agent's σ), or nothing where the agent has a
        one-step label model (:attr:`blocks_exactly`: it steps past a danger on a
        shortest route; any charge for passing one made it choose longer routes:
        ``danger`` in ``scripts/bench_plans.py``)."""
        if not has_places(self.goal_value_spec):
            return [planner_values(t) for t in np.asarray(self._table(obs))]
        tables = [np.asarray(x) for x in self._places(obs)]
        detour = 0.0 if self.blocks_exactly else execution_mod.default_margin(self.setup.sigma)
        start = start_place(self.goal_value_spec, tables[1].shape[1])
        return [planner_values(*row, detour=detour, start=start)
                for row in zip(*tables, strict=True)]

    def make_plans(self, formulas: Sequence[str], obs: jax.Array, *, random_path: bool = False,
                   rng: np.random.Generator | None = None,
                   start_nodes: Sequence[int] | None = None,
                   only: np.ndarray | None = None) -> list[Plan | None]:
        """Plan each episode at its state ``obs[i]`` (one batched value query for all).

        With ``start_nodes`` (replanning) an episode whose node has no executable
        lasso left gets ``None``; so does every episode outside ``only`` (bool ``[N]``).
        """
        per_episode = self.plan_values(obs)
        plans: list[Plan | None] = []
        for i, formula in enumerate(formulas):
            if only is not None and not only[i]:
                plans.append(None)
                continue
            values = per_episode[i]
            start = 0 if start_nodes is None else int(start_nodes[i])
            try:
                plans.append(self.planner(formula).plan(
                    values, random_path=random_path, rng=rng, start=start))
            except NoExecutablePlanError:
                if start_nodes is None:
                    raise
                plans.append(None)
        return plans

    # ------------------------------------------------------------------ acting
    def _chunk_fn(self, length: int):
        """Jitted rollout of ``length`` steps: (state, ptr, plans, sigma, key) -> ..."""
        if length in self._chunks:
            return self._chunks[length]
        env, setup = self.env, self.setup

        def body(carry, key):
            state, ptr, plans, sigma = carry
            labels = jax.vmap(env.labels)(state)
            ptr = plan_arrays.advance(plans, ptr, plan_arrays.letter_mask(labels))
            q = self._action_scores(state.obs)
            v = value_all_goals(self.params["value"], state.obs, self.goal_vectors,
                                self.activation)
            pos, neg, avoid, stay = plan_arrays.current(plans, ptr)
            keys = jax.random.split(key, ptr.shape[0])
            decision = jax.vmap(  # the danger rule as in tracked execution
                functools.partial(reach_avoid, temperature=self.turn_temperature,
                                  danger_from_q=setup.action_scores == "q",
                                  shield=setup.combines),
                in_axes=(0, 0, 0, 0, 0, 0, None, 0))(q, v, pos, neg, avoid, stay, sigma, keys,
                                                     enters=self.entering(state.obs))
            out = (labels, jax.vmap(setup.position)(state), state.done > 0)
            state = jax.vmap(setup.act)(state, decision)
            return (state, ptr, plans, sigma), out

        @jax.jit
        def run(state, ptr, plans, sigma, key):
            (state, ptr, _, _), (labels, xy, ended) = jax.lax.scan(
                body, (state, ptr, plans, sigma), jax.random.split(key, length))
            return state, ptr, labels, xy, ended

        self._chunks[length] = run
        return run

    def _segment_fn(self, timeout: int):
        """The jitted tracked rollout (:func:`gcrl_ltl.acting.execution.make_segment`)."""
        if timeout not in self._segments:
            self._segments[timeout] = execution_mod.make_segment(self, timeout,
                                                             self.setup.exclusive)
        return self._segments[timeout]

    def run(self, formula: str, episodes: int = 1000, seed: int = 0, **kwargs: Any) -> RunResult:
        """Run ``episodes`` episodes of one formula; see :meth:`run_tasks`."""
        return self.run_tasks([formula] * episodes, seed=seed, **kwargs)

    @few_full_collections()  # the batch's automata and plans: many long-lived objects
    def run_tasks(self, formulas: Sequence[str], seed: int = 0, *, timeout: int | None = None,
                  sigma: float | None = None, replan_every: int | None = None,
                  random_path: bool = False, initial_state: Any = None,
                  replan_on_progress: bool = False, batch_size: int = 4096,
                  progress: bool | None = None, execution: str = "tracked",
                  avoid_margin: float | None = None) -> RunResult:
        """Run one episode per formula, in batches of at most ``batch_size`` episodes.

        Memory does not grow with N beyond the per-episode scalars: each batch is
        planned, rolled out and judged on its own, and only the first batch's traces,
        positions, plans and layouts are kept (see :class:`RunResult`). Episode ``i``
        gets the same layout whatever the batch size (its reset key is the i-th of
        ``N``); each batch's rollout has its own PRNG stream, so only stochastic
        choices (randomised blocking, random paths) depend on the batching.

        Args:
            formulas: N LTL formulas over this env's propositions (Spot syntax).
            seed: seeds the layouts (and the random paths of the ablation).
            timeout: env steps per episode (default: the env's).
            sigma: danger threshold σ of Fig. 5 (default: the env's).
            replan_every: replan every episode from its current state every h steps
                (Sec. 3.2); 0: plan once (and where the automaton leaves the plan);
                default: the env's ``setup.replan_every`` (``AgentSettings``),
                or 0 with ``replan_on_progress`` or ``random_path`` (the ablation follows
                one random lasso).
            random_path: follow a random accepting lasso (ablation, App. F.3).
            replan_on_progress: replan an episode from its current state as soon as
                it completes a step of its plan (checked every ``replan_every`` steps,
                default every step), instead of every episode every h steps.
            initial_state: a batched env state to start from (hand-made layouts);
                default ``N`` fresh resets. Given, the episodes run as one batch.
            batch_size: episodes per batch.
            progress: a progress bar over batches (default: when there are several).
            execution: ``"tracked"`` (default): plan from the automaton's state after
                the initial label, follow the automaton during the rollout and replan
                an episode as soon as it leaves its plan, avoid letters whose new
                obligations cost more than a detour, hold inside a plan's hold region
                (:mod:`gcrl_ltl.acting.execution`); ``"plan"``: the behaviour before (plan at
                the initial node, follow the plan's steps, avoid only fatal letters).
            avoid_margin: detour cost for ``"tracked"`` (default ``-2 log σ``,
                :func:`gcrl_ltl.acting.execution.default_margin`).

        Raises:
            planner errors (:class:`planner.search.PlanningError`,
            :class:`planner.ltl.LTLSyntaxError`) before anything runs; with
            ``"tracked"``, :class:`planner.errors.NoExecutablePlanError` also for an
            initial state that already violates a task or leaves no executable plan.
        """
        formulas = tuple(formulas)
        if not formulas:
            raise ValueError("no episodes to run (formulas is empty)")
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        if replan_every is not None and (isinstance(replan_every, bool)
                                         or int(replan_every) != replan_every
                                         or replan_every < 0):
            raise ValueError(f"replan_every must be a whole number of steps >= 0 (0: plan "
                             f"once; None: the agent's default), got {replan_every!r}")
        if replan_every is None:
            replan_every = 0 if replan_on_progress or random_path else self.setup.replan_every
        if execution not in ("tracked", "plan"):
            raise ValueError(f"execution must be 'tracked' or 'plan', got {execution!r}")
        if sigma is not None and not np.float32(sigma) > 0 or sigma is not None and sigma > 1:
            raise ValueError(f"sigma must be in (0, 1] (and above float32's smallest value), "
                             f"got {sigma!r}")
        for f in set(formulas):  # parse/translate/check every formula up front
            if execution == "tracked":
                execution_mod.tracked_planner(f, self.props, self.setup.exclusive,
                                              self.setup.omega, self.setup.can_stay)
            else:
                self.planner(f)
        options = dict(timeout=timeout, sigma=sigma, replan_every=int(replan_every) or None,
                       random_path=random_path, replan_on_progress=replan_on_progress,
                       execution=execution, avoid_margin=avoid_margin)
        n = len(formulas)
        if initial_state is not None or n <= batch_size:
            keys = None if initial_state is not None else episode_keys(seed, 0, n, n)
            return self._run_batch(formulas, seed, keys, initial_state,
                                   np.random.default_rng(seed), 1, **options)
        rng = np.random.default_rng(seed)
        starts = range(0, n, batch_size)
        bar = None
        if progress is not False:
            from tqdm.auto import tqdm

            bar = tqdm(total=n, unit="ep", dynamic_ncols=True, leave=False)
        parts = []
        for b, lo in enumerate(starts):
            hi = min(lo + batch_size, n)
            r = self._run_batch(formulas[lo:hi], seed, episode_keys(seed, lo, hi, n), None, rng,
                                1 + b, **options)
            parts.append(r if b == 0 else r._replace_scalars_only())
            if bar is not None:
                bar.update(hi - lo)
        if bar is not None:
            bar.close()
        return RunResult.combine(parts, formulas)

    def _run_batch(self, formulas: tuple[str, ...], seed: int, keys: Any, initial_state: Any,
                   rng: np.random.Generator, rollout_stream: int, *, timeout: int | None,
                   sigma: float | None, replan_every: int | None, random_path: bool,
                   replan_on_progress: bool, execution: str = "plan",
                   avoid_margin: float | None = None) -> RunResult:
        """One batch of :meth:`run_tasks`: reset (``keys``) or ``initial_state``, plan,
        roll out (PRNG stream ``rollout_stream`` of ``seed``), judge.

        """
        n = len(formulas)
        timeout = self.setup.timeout if timeout is None else int(timeout)
        sigma = jnp.float32(self.setup.sigma if sigma is None else sigma)
        if initial_state is None:
            state = self._reset(keys)
        else:
            state = initial_state
        layouts = {k: np.asarray(v) for k, v in self.setup.layout(state).items()}
        key = jax.random.fold_in(jax.random.PRNGKey(seed), rollout_stream)
        if execution == "tracked":
            margin = (execution_mod.default_margin(float(sigma)) if avoid_margin is None
                      else float(avoid_margin))
            traces, positions, plans, _, ended = execution_mod.rollout(
                self, formulas, state, timeout=timeout, sigma=float(sigma),
                replan_every=replan_every, replan_on_progress=replan_on_progress,
                random_path=random_path, rng=rng, key=key, margin=margin)
            return self._judge(formulas, traces, positions, plans, layouts, seed, ended)
        plans = self.make_plans(formulas, state.obs, random_path=random_path, rng=rng)
        arrays = plan_arrays.stack(plans)
        ptr = jnp.zeros(n, jnp.int32)
        plan_starts = np.zeros(n, np.int64)  # the node each episode's plan starts from
        every = int(replan_every) if replan_every else (1 if replan_on_progress else timeout)
        chunk = min(every, timeout)
        labels_parts, xy_parts, ended_parts, done = [], [], [], 0
        while done < timeout:
            length = min(chunk, timeout - done)
            key, sub = jax.random.split(key)
            before = np.asarray(ptr)
            state, ptr, labels, xy, ended = self._chunk_fn(length)(state, ptr, arrays, sigma,
                                                                   sub)
            labels_parts.append(np.asarray(labels))
            xy_parts.append(np.asarray(xy))
            ended_parts.append(np.asarray(ended))
            done += length
            only = np.asarray(ptr) != before if replan_on_progress else None
            if (replan_every or replan_on_progress) and done < timeout and (
                    only is None or only.any()):
                plans, arrays, ptr, plan_starts = self._replan(
                    formulas, state, plans, arrays, ptr, plan_starts, random_path, rng, only)
        final_labels = np.asarray(jax.vmap(self.env.labels)(state))[None]
        final_xy = np.asarray(jax.vmap(self.setup.position)(state))[None]
        traces = np.concatenate(labels_parts + [final_labels]).transpose(1, 0, 2)
        positions = np.concatenate(xy_parts + [final_xy]).transpose(1, 0, 2)
        ended = np.concatenate(ended_parts + [np.asarray(state.done > 0)[None]])  # [T + 1, N]
        return self._judge(formulas, traces, positions, plans, layouts, seed,
                           np.where(ended.any(0), ended.argmax(0), -1))

    def _replan(self, formulas, state, plans, arrays, ptr, plan_starts, random_path, rng,
                only=None):
        """Replan every episode (or those in ``only``) from its current node; keep the old
        plan where none is left.

        Returns the plans, their arrays, the pointers and the node each plan starts from.
        """
        ptr = np.asarray(ptr)
        sources = plan_arrays.source_nodes(arrays, ptr, plan_starts)
        new = self.make_plans(formulas, state.obs, random_path=random_path, rng=rng,
                              start_nodes=sources, only=only)
        kept = np.array([p is None for p in new])
        plans = [old if p is None else p for old, p in zip(plans, new, strict=True)]
        ptr = jnp.asarray(np.where(kept, ptr, 0), jnp.int32)
        return plans, plan_arrays.stack(plans), ptr, np.where(kept, plan_starts, sources)

    def _judge(self, formulas, traces, positions, plans, layouts, seed, ended) -> RunResult:
        """Judge every trace ``[N, T + 1, P]`` by its formula's monitor, an episode the env
        ended at state ``ended[i] >= 0`` on its states up to that one."""
        monitors = [_monitor(f, self.props) for f in formulas]
        j = judge_prefixes(monitors, traces, ended)
        ret = np.where(j.success, self.setup.gamma ** np.maximum(j.success_step, 0), 0.0)
        return RunResult(formulas, j.verdict, j.success, j.success_step, ret,
                         j.accepting_visits, ended, traces, positions, tuple(plans), layouts,
                         self.props, seed)


def judge_prefixes(monitors: Sequence[Any], traces: np.ndarray, ended: np.ndarray
                   ) -> Judgement:
    """:func:`~planner.planning.monitor.judge_batch` of ``traces[i, :ended[i] + 1]`` (the
    whole trace where ``ended[i] < 0``): one walk per distinct length.

    Args:
        monitors: ``N`` monitors; traces: bool ``[N, T + 1, P]``; ended: int ``[N]``.
    """
    n, length = traces.shape[:2]
    if n == 0:
        return judge_batch(monitors, traces)
    cut = np.where(np.asarray(ended) < 0, length, np.asarray(ended) + 1)
    out = None
    for size in np.unique(cut):
        idx = np.flatnonzero(cut == size)
        part = judge_batch([monitors[i] for i in idx], traces[idx, :size])
        if out is None:
            out = [np.empty(n, x.dtype) for x in part]
        for o, x in zip(out, part, strict=True):
            o[idx] = x
    return Judgement(*out)


def _empty_like(a: np.ndarray) -> np.ndarray:
    """A fresh ``[0, ...]`` array of ``a``'s trailing shape and dtype (owns no buffer)."""
    return np.empty((0,) + a.shape[1:], a.dtype)


def episode_keys(seed: int, lo: int, hi: int, n: int) -> jax.Array:
    """Reset keys of episodes ``lo … hi - 1`` of ``n``: rows ``lo:hi`` of
    ``jax.random.split(PRNGKey(seed), n)``, without making the other rows.

    Under JAX's partitionable Threefry (``jax_threefry_partitionable``, the default)
    row ``i`` of a split is ``fold_in(key, i)``, whatever ``n``; otherwise the rows
    depend on ``n`` and are cut from the whole split.

    Returns:
        uint32 ``[hi - lo, 2]`` raw keys.
    """
    key = jax.random.PRNGKey(seed)
    if not jax.config.jax_threefry_partitionable:
        return jax.random.split(key, n)[lo:hi]
    return _fold_in_range(key, jnp.arange(lo, hi, dtype=jnp.uint32))


@jax.jit
def _fold_in_range(key: jax.Array, index: jax.Array) -> jax.Array:
    return jax.vmap(jax.random.fold_in, (None, 0))(key, index)


@functools.lru_cache(maxsize=4096)  # a batch's distinct tasks (<= 4096 episodes)
def _monitor(formula: str, props: tuple[str, ...]) -> Monitor | ConjunctionMonitor:
    return monitor_for(formula, props)
