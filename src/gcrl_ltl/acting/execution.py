"""Executing plans robustly: follow the automaton's real state and replan when it leaves the plan.

The plan of an episode is a lasso of G_B; executing it, the agent reads one
letter per step. What the trajectory really did to the task is the set of
automaton states reached by the letters seen so far: here one row of the
task's subset construction (:mod:`planner.planning.tracking`), advanced by a
table lookup inside the jitted rollout. Each plan step names the automaton
state it expects (:func:`gcrl_ltl.acting.plan_arrays.expected_state`); as soon as that
state is no longer in the set — a letter the plan did not foresee added
obligations or moved the task elsewhere — the rollout stops at that step and
every such episode is replanned from where the automaton really is
(:meth:`planner.planning.search.Planner.start_nodes`) with the values at its
current state, all at once, before the next action.

The first plan is made the same way, after reading the initial state's label
(issue 12: one rule for every env): an episode whose first label already
violates the task, or from whose first label no executable plan exists, is
refused with one line. Plans avoid the letters whose new obligations cost more
than a detour (``avoid_margin``, :func:`planner.planning.search.best_lasso`), and
a plan's hold keeps the agent inside its region (``hold`` of
:func:`gcrl_ltl.acting.reach_avoid.reach_avoid`).

Tasks planned by :class:`planner.planning.conjunctions.ConjunctionPlanner` (too large
for one automaton) are not tracked: their plans are followed as before.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gcrl_ltl.acting import holding, plan_arrays
from gcrl_ltl.acting.reach_avoid import reach_avoid
from gcrl_ltl.goal_values.values import value_all_goals
from planner.errors import NoExecutablePlanError
from planner.planning.conjunctions import planner_for
from planner.planning.search import Plan, Planner
from planner.planning.tracking import Tracker, tracker

MIN_WIDTH = 8
#: Temperature of the blocked action once an episode has detoured for ``patience`` steps
#: without progress (where giving up costly avoidance did not help): the goal and blocked
#: actions are then drawn from softmax(score / T), a random walk out of the loop.
ESCAPE_TEMPERATURE = 0.05
#: Temperature of the actions of an episode stalled in place where the stall rule names
#: none (``AgentSettings.unstick``'s optional third number). With log π scores,
#: softmax(score / 100) = π^0.01 (normalised) draws nearly uniformly among the actions not
#: ruled out. Drawn from the policy itself (1.0), a GCSL Ant that walks into a wall's
#: corner beside a door stays there: 13 of 48 φ6 episodes timed out so, against 2 at 100
#: (docs/ant16rooms.md, *Upright primitives*).
STALL_TEMPERATURE = 100.0


def stall_rule(unstick: Sequence[float]) -> tuple[Any, ...]:
    """``(window, distance[, temperature])`` as the triple, with
    :data:`STALL_TEMPERATURE` where no temperature is given (not checked:
    :func:`gcrl_ltl.acting.agent_envs.check_unstick` checks it)."""
    return (*unstick, STALL_TEMPERATURE)[:3]


class Tables(NamedTuple):
    """The subset constructions of a batch's tasks, padded (see :class:`Tracker`).

    Attributes:
        next: int32 ``[N, D, C]`` subset after a letter column.
        states: bool ``[N, D, S]`` automaton states of each subset.
        dead: int32 ``[N]`` the row of the empty set (-1: the task is not tracked).
    """

    next: jax.Array
    states: jax.Array
    dead: jax.Array


class Segment(NamedTuple):
    """Carry of the tracked rollout (``N`` episodes, ``T`` steps).

    Attributes:
        state: the batched env state.
        ptr: int32 ``[N]`` current plan step.
        row: int32 ``[N]`` subset of automaton states reached (``Tables`` row).
        t: int32 steps done.
        labels: bool ``[T + 1, N, P]`` labels of ``s_0 … s_T`` (filled up to ``t``).
        xy: float ``[T + 1, N, 2]`` positions.
        deviated: bool ``[N]`` the last step took the automaton off the plan.
        progress: bool ``[N]`` the last step completed a plan step.
        stalled: int32 ``[N]`` steps the danger rule turned the agent away since its
            last plan step or plan (a detour that does not get anywhere).
        stuck: bool ``[N]`` ``stalled`` reached the patience (only where relaxable).
        seen_xy: float ``[N, M, 2]`` positions of the last ``M`` steps since the last plan
            step or plan (a ring, slot ``t % M``), and
        seen_action: int32 ``[N, M]`` the action taken there (-1: an empty slot); see
            :func:`tried_here`.
        ended: int32 ``[N]`` index of the state where the env ended the episode
            (``state.done``; it stays so from there), -1 while it runs.
    """

    state: Any
    ptr: jax.Array
    row: jax.Array
    t: jax.Array
    labels: jax.Array
    xy: jax.Array
    deviated: jax.Array
    progress: jax.Array
    stalled: jax.Array
    stuck: jax.Array
    seen_xy: jax.Array
    seen_action: jax.Array
    ended: jax.Array


#: Steps by which a move must bring the target nearer than a danger for the danger not to
#: block it (``relative`` of :func:`gcrl_ltl.acting.reach_avoid.reach_avoid`, Q scores only; None:
#: Fig. 5's blocking).
TARGET_LEAD: float | None = 0.5
#: Steps of (position, action) memory of the tracked rollout (:func:`tried_here`), used
#: where actions are scored by Q (moves whose outcome the position decides).
MEMORY = 16


def on_the_way(arrays: plan_arrays.PlanArrays, ptr: np.ndarray) -> np.ndarray:
    """bool ``[N]``: the episodes a replan on schedule is for, those whose plan leads to
    a hold (a finite task, ``FG a``) and is not there yet.

    Replanning re-chooses the route with the values at the current state (Sec. 3.2). A
    hold reached has nothing left to choose; a real cycle (``GF a & GF b``) was chosen
    together with its prefix for the whole loop (the lasso cost ``w(p) + ω·w(q)``), and
    re-chosen mid-way its order flips: on ZoneEnv (``scripts/eval_execution.py``, 100
    episodes) replanning every 10 steps took ``GF a & GF b`` from 4.04 to 3.87 rounds
    per 1000 steps, 3.99 when only the prefix was replanned, and ``GF a & GF b & GF c``
    from 2.26 to 2.16 / 2.18.
    """
    rows = np.arange(len(ptr))
    loop_start = np.asarray(arrays.loop_start)
    return (ptr < loop_start) & np.asarray(arrays.hold)[rows, loop_start]


def tried_here(seen_xy: jax.Array, seen_action: jax.Array, xy: jax.Array,
               num_actions: int) -> jax.Array:
    """int32 ``[N, A]``: how often each action was taken at the current position ``xy``
    ``[N, 2]`` within the memory (``seen_xy`` ``[N, M, 2]``, ``seen_action`` ``[N, M]``)."""
    here = jnp.all(seen_xy == xy[:, None, :], axis=-1) & (seen_action >= 0)
    taken = seen_action[..., None] == jnp.arange(num_actions)
    return jnp.sum(here[..., None] & taken, axis=1, dtype=jnp.int32)


def empty_memory(n: int) -> tuple[jax.Array, jax.Array]:
    """``(seen_xy, seen_action)`` of ``n`` episodes with nothing remembered."""
    return jnp.zeros((n, MEMORY, 2), jnp.float32), jnp.full((n, MEMORY), -1, jnp.int32)


def default_patience(timeout: int) -> int:
    """Steps of fruitless detours after which avoiding costly letters is given up:
    a tenth of the episode, at least 8."""
    return max(8, timeout // 10)


def default_margin(sigma: float) -> float:
    """The cost of a detour around a letter, ``-2 log σ``: the danger rule turns away
    where ``V(s, g) ≥ σ``, and going around takes about twice that distance."""
    return -2.0 * math.log(sigma)


@functools.lru_cache(maxsize=4096)  # a batch's distinct tasks (<= 4096 episodes)
def tracked_planner(formula: str, props: tuple[str, ...], exclusive: bool, omega: float,
                    can_stay: bool = True) -> tuple[Any, Tracker | None, np.ndarray | None]:
    """``(planner, tracker, node_states)`` of a task for tracked execution; the tracker
    and node states are None for a task that is not tracked (a large conjunction)."""
    p = planner_for(formula, props, exclusive=exclusive, omega=omega, every_state=True,
                    can_stay=can_stay)
    if not isinstance(p, Planner):
        return p, None, None
    t = tracker(p.graph.automaton, exclusive)
    return p, t, (None if t is None else np.asarray(p.graph.node_state))


def tables(trackers: Sequence[Tracker | None], n_columns: int) -> Tables:
    """Pad the trackers of a batch into :class:`Tables` (an untracked task: one row), to
    powers of two of subsets and states: batches of other tasks reuse the compiled
    rollout (padded rows are never reached, padded states never set)."""
    d = _bucket(max([t.next.shape[0] for t in trackers if t is not None] + [1]))
    s = _bucket(max([t.states.shape[1] for t in trackers if t is not None] + [1]))
    nxt = np.zeros((len(trackers), d, n_columns), np.int32)
    states = np.zeros((len(trackers), d, s), bool)
    dead = np.full(len(trackers), -1, np.int32)
    for i, t in enumerate(trackers):
        if t is None:
            continue
        nxt[i, : t.next.shape[0]] = t.next
        states[i, : t.states.shape[0], : t.states.shape[1]] = t.states
        dead[i] = t.dead
    return Tables(jnp.asarray(nxt), jnp.asarray(states), jnp.asarray(dead))


def letter_column(letter: jax.Array, exclusive: bool) -> jax.Array:
    """int32 ``[...]``: the :class:`Tracker` column of letter masks ``[...]``."""
    if not exclusive:
        return letter.astype(jnp.int32)
    low = letter & -letter  # the lowest set bit: 1 << k
    return jnp.where(letter == 0, 0, jax.lax.population_count(low - 1) + 1).astype(jnp.int32)


def on_plan(tabs: Tables, row: jax.Array, plans: plan_arrays.PlanArrays,
            ptr: jax.Array) -> jax.Array:
    """bool ``[N]``: the plan's expected automaton state is among those reached."""
    expected = plan_arrays.expected_state(plans, ptr)
    n = jnp.arange(row.shape[0])
    inside = tabs.states[n, row, jnp.maximum(expected, 0)]
    return (expected < 0) | (tabs.dead < 0) | inside


def _bucket(n: int, least: int = 1) -> int:
    """The power of two ≥ ``max(n, least)``: few shapes, few recompilations."""
    return max(least, 1 << (max(n, 1) - 1).bit_length())


def pad_width(plans: Sequence[Plan]) -> int:
    """Steps to pad plans to (a power of two ≥ :data:`MIN_WIDTH`)."""
    return _bucket(max(plan_arrays.width_of(p) for p in plans), MIN_WIDTH)


def stalled(now: jax.Array, before: jax.Array, t: jax.Array, window: int,
            distance: float) -> jax.Array:
    """bool ``[N]``: the stall rule's test, shared by the acting agent
    (:func:`stalled_in_place`) and the 𝒱 collection
    (:func:`gcrl_ltl.goal_values.goal_value_train.collect_goal_value_data`): the position
    ``now`` ``[N, 2]`` at step ``t`` is within ``distance`` of ``before``, where it was
    ``window`` steps earlier; False for the first ``window`` steps."""
    return (t >= window) & (jnp.linalg.norm(now - before, axis=-1) < distance)


def stalled_in_place(xy: jax.Array, t: jax.Array, window: int, distance: float) -> jax.Array:
    """bool ``[N]``: the position at step ``t`` is within ``distance`` of where it was
    ``window`` steps before (``xy`` ``[T + 1, N, 2]``, filled up to ``t``); False for the
    first ``window`` steps."""
    return stalled(xy[t], xy[jnp.maximum(t - window, 0)], t, window, distance)


def make_segment(agent: Any, timeout: int, exclusive: bool):
    """The jitted tracked rollout of ``agent``: runs from ``carry.t`` until
    ``t_end``, or until a step takes some episode off its plan (or completes a plan
    step, with ``stop_on_progress``), whichever comes first.

    Returns:
        ``run(carry, t_end, plans, tabs, tracked, relaxable, stop_on_progress, sigma,
        key) -> Segment``; ``relaxable`` (bool ``[N]``): episodes that stop when stuck.
    """
    patience = default_patience(timeout)
    env, setup = agent.env, agent.setup
    act = holding.acting(setup)
    q_scores = setup.action_scores == "q"
    relative = setup.gamma ** -TARGET_LEAD if q_scores and TARGET_LEAD is not None else None
    turn_temperature = agent.turn_temperature
    unstick = setup.unstick
    window, distance, stall_temperature = (stall_rule(unstick) if unstick
                                           else (None, None, STALL_TEMPERATURE))

    def rule(q, v, pos, neg, avoid, stay, sigma, rng, hold, explore, wander, tried, enters):
        temperature = jnp.where(wander, jnp.float32(stall_temperature),
                                jnp.where(explore, ESCAPE_TEMPERATURE,
                                          jnp.float32(turn_temperature)))
        return reach_avoid(q, v, pos, neg, avoid, stay, sigma, rng, temperature=temperature,
                           danger_from_q=q_scores, hold=hold, explore=explore | wander,
                           relative=relative, tried=tried, enters=enters,
                           shield=setup.combines)

    def step(c: Segment, plans, tabs, tracked, relaxable, sigma, key) -> Segment:
        letter = plan_arrays.letter_mask(c.labels[c.t])
        q = agent._action_scores(c.state.obs)
        v = value_all_goals(agent.params["value"], c.state.obs, agent.goal_vectors,
                            agent.activation)
        pos, neg, avoid, stay = plan_arrays.current(plans, c.ptr)
        rows = jnp.arange(c.ptr.shape[0])
        inside = (stay != 0) & ((letter & stay) == stay)
        hold = inside & plans.hold[rows, c.ptr]
        keys = jax.random.split(jax.random.fold_in(key, c.t), c.ptr.shape[0])
        # a detour that keeps failing is broken up by drawing the actions at random
        explore = c.stalled >= patience
        # a policy at a fixed point of its own mode (parked beside the goal, pushing
        # into a wall's corner) draws its actions nearly uniformly until it moves again
        wander = (stalled_in_place(c.xy, c.t, window, distance) & (pos != 0)
                  & ~plans.hold[rows, c.ptr]) if unstick else jnp.zeros_like(explore)
        # actions already taken here for this plan step come last (no loops); only where
        # the position is the state (Q-scored moves: a robot at rest repeats its position)
        tried = (tried_here(c.seen_xy, c.seen_action, c.xy[c.t], q.shape[-1]) if q_scores
                 else None)
        decision = jax.vmap(rule, in_axes=(0, 0, 0, 0, 0, 0, None, 0, 0, 0, 0, 0, 0))(
            q, v, pos, neg, avoid, stay, sigma, keys, hold, explore, wander, tried,
            agent.entering(c.state.obs))
        prev = c.xy[jnp.maximum(c.t - 1, 0)]
        value = jax.vmap(holding.region_value)(v, pos)
        state = jax.vmap(act)(c.state, decision, decision.holding, prev,
                              holding.approaching(plans, c.ptr), value)
        labels = jax.vmap(env.labels)(state)
        new_letter = plan_arrays.letter_mask(labels)
        ptr = plan_arrays.advance(plans, c.ptr, new_letter)
        row = tabs.next[rows, c.row, letter_column(new_letter, exclusive)]
        deviated = tracked & (row != tabs.dead) & ~on_plan(tabs, row, plans, ptr)
        progress = ptr != c.ptr
        turned = decision.avoiding & ~plans.hold[rows, c.ptr]
        stalled = jnp.where(progress, 0, c.stalled + turned.astype(jnp.int32))
        slot = c.t % MEMORY
        seen_xy = c.seen_xy.at[:, slot].set(c.xy[c.t])
        seen_action = jnp.where(progress[:, None], -1,
                                c.seen_action.at[:, slot].set(decision.goal_action))
        return Segment(state, ptr, row, c.t + 1, c.labels.at[c.t + 1].set(labels),
                       c.xy.at[c.t + 1].set(jax.vmap(setup.position)(state)), deviated,
                       progress, stalled, relaxable & (stalled >= patience), seen_xy,
                       seen_action,
                       jnp.where((c.ended < 0) & (state.done > 0), c.t + 1, c.ended))

    @jax.jit
    def run(carry: Segment, t_end, plans, tabs, tracked, relaxable, stop_on_progress, sigma,
            key):
        def cond(c: Segment):
            stop = jnp.any(c.deviated | c.stuck | (c.progress & stop_on_progress))
            return (c.t < t_end) & ~stop

        carry = carry._replace(deviated=jnp.zeros_like(carry.deviated),
                               progress=jnp.zeros_like(carry.progress),
                               stuck=jnp.zeros_like(carry.stuck))
        return jax.lax.while_loop(
            cond, lambda c: step(c, plans, tabs, tracked, relaxable, sigma, key), carry)

    return run


def _label_text(letter: int, props: Sequence[str]) -> str:
    names = [p for i, p in enumerate(props) if letter >> i & 1]
    return "{" + ", ".join(names) + "}"


def plan_from(agent: Any, formulas: Sequence[str], obs: jax.Array, rows: np.ndarray,
              letters: np.ndarray, only: np.ndarray, *, margin: float | np.ndarray,
              random_path: bool,
              rng: np.random.Generator, fallback_nodes: np.ndarray | None = None,
              strict: np.ndarray | None = None,
              keep_states: np.ndarray | None = None) -> list[Plan | None]:
    """Plan the episodes in ``only`` (bool ``[N]``) from where their automata are.

    Args:
        agent: the :class:`~gcrl_ltl.acting.agent.LTLAgent`.
        formulas: ``N`` tasks.
        obs: ``[N, O]`` current observations (one batched value query for all).
        rows: int ``[N]`` subsets reached; letters: int ``[N]`` current letter masks.
        only: which episodes to plan.
        margin: the avoid margin, one for all or float ``[N]`` (``inf``: avoid only
            letters that end every run).
        random_path, rng: the ablation of App. F.3.
        fallback_nodes: int ``[N]`` start nodes of untracked tasks (default 0).
        strict: int ``[N]`` letter masks each episode avoids whenever they add cost
            (``avoid_strict`` of :func:`planner.planning.search.best_lasso`).
        keep_states: int ``[N]`` the automaton state each episode's current plan is in
            (-1: none). Where it is among the reached states, the episode is planned
            from it alone: a replan that is not a deviation (on schedule, on progress)
            keeps the plan's branch of the automaton. The reached states of a task like
            ``F(a & X(!b U c))`` after an ``a`` include the one still waiting for ``a``,
            and learned values can make going back to an ``a`` and starting over look
            cheaper than finishing; the agent would then leave a task it was completing.

    Returns:
        a plan per episode in ``only`` (None where no executable lasso starts from
        the reached states), None elsewhere.
    """
    idx = np.flatnonzero(only)
    if idx.size == 0:
        return [None] * len(formulas)
    # one value query for the episodes to plan, padded to a power of two (few shapes)
    pick = np.concatenate([idx, np.full(_bucket(idx.size) - idx.size, idx[0])])
    per_episode = dict(zip(idx.tolist(), agent.plan_values(jnp.asarray(obs)[pick]),
                           strict=False))
    margins = np.broadcast_to(np.asarray(margin, np.float64), (len(formulas),))
    out: list[Plan | None] = []
    for i, f in enumerate(formulas):
        if not only[i]:
            out.append(None)
            continue
        planner, trk, _ = tracked_planner(f, agent.props, agent.setup.exclusive,
                                          agent.setup.omega, agent.setup.can_stay)
        values = per_episode[i]
        if trk is None:
            start = 0 if fallback_nodes is None else int(fallback_nodes[i])
        else:
            reached = np.flatnonzero(trk.states[rows[i]]).tolist()
            keep = -1 if keep_states is None else int(keep_states[i])
            start = planner.start_nodes([keep] if keep in reached else reached,
                                        int(letters[i]))
            if not start:
                out.append(None)
                continue
        try:
            kw = {} if trk is None else {
                "avoid_margin": float(margins[i]),
                "avoid_strict": 0 if strict is None else int(strict[i]),
                "letter": int(letters[i])}
            out.append(planner.plan(values, random_path=random_path, rng=rng, start=start,
                                    **kw))
        except NoExecutablePlanError:
            out.append(None)
    return out


def initial_rows(formulas: Sequence[str], letters: np.ndarray, props: tuple[str, ...],
                 exclusive: bool, omega: float, can_stay: bool = True) -> np.ndarray:
    """int ``[N]``: each task's subset after the initial label.

    Raises:
        NoExecutablePlanError: the first label of some episode already violates its
            task (one line naming the task, how many episodes and the label).
    """
    rows = np.zeros(len(formulas), np.int64)
    dead: dict[str, list[int]] = {}
    for i, f in enumerate(formulas):
        _, trk, _ = tracked_planner(f, props, exclusive, omega, can_stay)
        if trk is None:
            continue
        rows[i] = trk.step(0, int(letters[i]))
        if rows[i] == trk.dead:
            dead.setdefault(f, []).append(i)
    for f, idx in dead.items():
        n = sum(g == f for g in formulas)
        raise NoExecutablePlanError(
            f"'{f}' is violated by the initial state of {len(idx)} of {n} episode(s) "
            f"(first label {_label_text(int(letters[idx[0]]), props)}): the start already "
            "decides it, so no plan can satisfy it")
    return rows


def refuse_unplanned(formulas: Sequence[str], plans: Sequence[Plan | None],
                     letters: np.ndarray, props: tuple[str, ...]) -> None:
    """Raise for the first episode without an initial plan.

    Raises:
        NoExecutablePlanError: one line naming the task and its first label.
    """
    for i, p in enumerate(plans):
        if p is None:
            raise NoExecutablePlanError(
                f"no executable plan for '{formulas[i]}' from the initial label "
                f"{_label_text(int(letters[i]), props)}: every accepting run then needs a "
                "transition in exactly one step")


def rollout(agent: Any, formulas: Sequence[str], state: Any, *, timeout: int, sigma: float,
            replan_every: int | None, replan_on_progress: bool, random_path: bool,
            rng: np.random.Generator, key: jax.Array, margin: float
            ) -> tuple[np.ndarray, np.ndarray, list[Plan], np.ndarray]:
    """Plan from the initial labels, roll out with tracking, replan on deviation.

    Args:
        agent: the :class:`~gcrl_ltl.acting.agent.LTLAgent`.
        formulas: ``N`` tasks; state: the batched initial env state.
        timeout: steps ``T``; sigma: danger threshold σ.
        replan_every: also replan every episode from its real state every h steps
            (with ``replan_on_progress``: only how often progress is checked, as
            in plan-following execution; tracked segments stop on progress anyway).
        replan_on_progress: also replan an episode after each plan step it completes.
        random_path, rng: the ablation of App. F.3; key: the rollout's PRNG key.
        margin: the avoid margin (:func:`default_margin`).

    Returns:
        ``(traces bool[N, T + 1, P], positions float[N, T + 1, 2], plans, replans int[N],
        ended int[N])``: the last plan of each episode, how many times it was replanned
        because its automaton left the plan, and the index of the state where the env
        ended it (-1: it ran to the timeout; the trace repeats that state after it).

    Raises:
        NoExecutablePlanError: see :func:`initial_rows` and :func:`refuse_unplanned`.
    """
    setup, props, n = agent.setup, agent.props, len(formulas)
    exclusive = setup.exclusive
    labels0 = jax.vmap(agent.env.labels)(state)
    letters = np.asarray(plan_arrays.letter_mask(labels0))
    rows = initial_rows(formulas, letters, props, exclusive, setup.omega, setup.can_stay)
    plans = plan_from(agent, formulas, state.obs, rows, letters, np.ones(n, bool),
                      margin=margin, random_path=random_path, rng=rng)
    refuse_unplanned(formulas, plans, letters, props)
    found = [tracked_planner(f, props, exclusive, setup.omega, setup.can_stay)
             for f in formulas]
    node_states = [ns for _, _, ns in found]
    tabs = tables([t for _, t, _ in found], (len(props) + 1) if exclusive else 1 << len(props))
    tracked = jnp.asarray([t is not None for _, t, _ in found])
    width = pad_width(plans)
    arrays = plan_arrays.stack(plans, width, node_states)
    run = agent._segment_fn(timeout)
    p = labels0.shape[-1]
    carry = Segment(
        state, jnp.zeros(n, jnp.int32), jnp.asarray(rows, jnp.int32), jnp.int32(0),
        jnp.zeros((timeout + 1, n, p), bool).at[0].set(labels0),
        jnp.zeros((timeout + 1, n, 2), jnp.float32).at[0].set(
            jax.vmap(setup.position)(state)),
        jnp.zeros(n, bool), jnp.zeros(n, bool), jnp.zeros(n, jnp.int32), jnp.zeros(n, bool),
        *empty_memory(n), jnp.where(state.done > 0, 0, -1).astype(jnp.int32))
    relaxed = np.zeros(n, bool)  # gave up avoiding costly letters (stuck detouring)
    replans = np.zeros(n, np.int64)
    strict = np.zeros(n, np.int64)  # letters that took each episode off its plan
    plan_starts = np.zeros(n, np.int64)  # where untracked plans start (replan_every)
    every = int(replan_every) if replan_every else timeout
    sigma = jnp.float32(sigma)
    while int(carry.t) < timeout:
        t_end = min(timeout, (int(carry.t) // every + 1) * every)
        carry = run(carry, jnp.int32(t_end), arrays, tabs, tracked,
                    tracked & ~jnp.asarray(relaxed), jnp.asarray(bool(replan_on_progress)),
                    sigma, key)
        t = int(carry.t)
        if t >= timeout:
            break
        deviated = np.asarray(carry.deviated)
        relaxed |= np.asarray(carry.stuck)
        only = deviated | np.asarray(carry.stuck) | (np.asarray(carry.progress)
                                                    & replan_on_progress)
        if replan_every and not replan_on_progress and t % every == 0:
            only = only | on_the_way(arrays, np.asarray(carry.ptr))
        if not only.any():
            continue
        letters = np.asarray(plan_arrays.letter_mask(carry.labels[t]))
        strict |= np.where(deviated, letters, 0)
        sources = plan_arrays.source_nodes(arrays, np.asarray(carry.ptr), plan_starts)
        # off the plan: from every state reached; else from the state the plan is in
        keep = np.where(deviated, -1, np.asarray(plan_arrays.expected_state(arrays, carry.ptr)))
        new = plan_from(agent, formulas, carry.state.obs, np.asarray(carry.row), letters, only,
                        margin=np.where(relaxed, np.inf, margin), random_path=random_path,
                        rng=rng, fallback_nodes=sources, strict=strict, keep_states=keep)
        lost = deviated & np.array([q is None for q in new])
        replans += deviated & ~lost
        if lost.any():  # nothing executable from there: stop tracking, keep the old plan
            tracked = tracked & ~jnp.asarray(lost)
        fresh = np.array([q is not None for q in new])
        plans = [q if q is not None else old for old, q in zip(plans, new, strict=True)]
        if fresh.any():
            idx = np.flatnonzero(fresh)
            if max(plan_arrays.width_of(plans[i]) for i in idx) > width:
                width = pad_width(plans)
                arrays = plan_arrays.stack(plans, width, node_states)
            else:
                arrays = plan_arrays.replace_rows(arrays, idx, [plans[i] for i in idx],
                                                  [node_states[i] for i in idx])
            # the memory of moves tried and of fruitless detours (already cleared by a
            # step's progress) is cleared where the automaton left the plan or avoidance
            # was given up; a replan on schedule keeps it, or a target that flips between
            # two places from one replan to the next would loop between them for good
            forget = jnp.asarray(fresh & (deviated | np.asarray(carry.stuck)))
            carry = carry._replace(
                ptr=jnp.where(jnp.asarray(fresh), 0, carry.ptr),
                stalled=jnp.where(forget, 0, carry.stalled),
                seen_action=jnp.where(forget[:, None], -1, carry.seen_action))
            plan_starts = np.where(fresh, sources, plan_starts)
    traces = np.asarray(carry.labels).transpose(1, 0, 2)
    positions = np.asarray(carry.xy).transpose(1, 0, 2)
    return traces, positions, plans, replans, np.asarray(carry.ended, np.int64)

