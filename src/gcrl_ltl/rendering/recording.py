"""Recorded episodes of the LTL agent: the physics state at every step, and what the agent did.

:func:`record` runs the agent exactly as :meth:`gcrl_ltl.acting.agent.LTLAgent.run` does
(same weights, same layouts, same PRNG streams, same execution) and keeps,
besides the usual :class:`~gcrl_ltl.acting.agent.RunResult`, every step's MuJoCo
``qpos`` for envs simulated with MJX, so that :mod:`gcrl_ltl.rendering.video` renders the
very rollout that was judged. The rollout code is not touched: whatever path it
takes, ``RunResult.positions[i, t]`` is what ``setup.position`` returned for the
state ``s_t``. The recording agent's ``position`` also hands that state's
``qpos`` to the host (an unordered ``io_callback``) with the episode's first
position (`EPISODE_KEY`, set by the recording env's ``reset``) and a step counter
that its env and ``act`` advance (`COUNT_KEY`; both in ``state.info``, which the
envs' ``step`` keeps), and :func:`record` finds the state of every returned
position again: episode ``i``'s states are those sent with its first position
``positions[i, 0]``, in the order of their counts. Two episodes may then stand at
bit-identical positions at the same step (robots pinned in the same corner by
the walls); a recording whose states do not match the returned positions, or
two episodes that start at the same position, fail rather than guess.

:func:`track` says, for each step of one recorded episode, which step of its
plan the agent was pursuing (the pointer rule of :mod:`gcrl_ltl.acting.plan_arrays`
replayed on the label trace; only when the plan was never replaced during the
run), which states the formula's automaton was in, and the LTL3 verdict known
so far (:mod:`planner` monitors).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from gcrl_ltl.acting import plan_arrays
from gcrl_ltl.acting.agent import LTLAgent, RunResult
from planner.planning.conjunctions import ConjunctionMonitor, monitor_for
from planner.planning.search import Plan


def physics_env(env: Any) -> Any | None:
    """The MuJoCo-simulated env under ``env`` and its wrappers (the first with an
    ``mj_model``, following ``.env``), or None for an env without physics."""
    while env is not None:
        if hasattr(env, "mj_model"):
            return env
        env = getattr(env, "env", None)
    return None


@dataclass(frozen=True)
class Recording:
    """Episodes of one formula, recorded for rendering.

    Attributes:
        result: the run, as :meth:`LTLAgent.run` returns it (``positions``
            float ``[K, T + 1, 2]``).
        qpos: float ``[K, T + 1, nq]`` the physics state ``qpos`` at every step,
            None for an env without physics (LetterWorld).
        dt: seconds per env step, None for an env without a clock.
        env_name: the registered env (``envs_mjx.spec(env_name)``).
        replanned: the run replanned (``RunResult.plans`` then holds each
            episode's last plan only, so :func:`track` shows no plan step).
    """

    result: RunResult
    qpos: np.ndarray | None
    dt: float | None
    env_name: str
    replanned: bool


def record(agent: LTLAgent, formula: str, episodes: int = 1, seed: int = 0,
           **run_kwargs: Any) -> Recording:
    """Runs ``episodes`` episodes of ``formula`` as :meth:`LTLAgent.run` does, recording
    every step's ``qpos`` too (see the module docstring).

    Args:
        agent: the agent (not modified).
        formula: LTL formula over the env's propositions.
        episodes, seed, **run_kwargs: as for :meth:`LTLAgent.run_tasks`.

    Returns:
        The :class:`Recording`.

    Raises:
        RecordingError: a step's physics state did not reach the host, or was ambiguous.
    """
    sim = physics_env(agent.env)
    sink: dict[bytes, dict[int, tuple[bytes, np.ndarray]]] = {}
    recorder = agent  # an env without physics: nothing more to record
    if sim is not None:  # a new agent: its rollouts differ from the agent's jitted ones
        setup = agent.setup
        setup = dataclasses.replace(
            setup, env=_CountingEnv(setup.env, setup.position), act=_counting_act(setup.act),
            position=_recording_position(setup.position, sink))
        recorder = agent.derived(setup=setup)
    rounds, restore = _count_calls(recorder, "plan_values")  # one call per planning round
    try:
        result = recorder.run(formula, episodes=episodes, seed=seed, **run_kwargs)
    finally:
        restore()
    replanned = bool(run_kwargs.get("replan_every") or run_kwargs.get("replan_on_progress")
                     or rounds[0] > 1)
    qpos = None if sim is None else _look_up(result.positions, sink)
    dt = None if sim is None else float(sim.dt)
    return Recording(result, qpos, dt, agent.setup.name, replanned)


class RecordingError(RuntimeError):
    """The physics states of a run could not be recorded."""


COUNT_KEY = "recording_count"
"""``state.info`` key of the recording agent's step counter (int32)."""
EPISODE_KEY = "recording_episode"
"""``state.info`` key of the episode's first position (float32 ``[2]``), its name."""


def _tick(before: Any, after: Any) -> Any:
    return after.replace(info={**after.info, COUNT_KEY: before.info[COUNT_KEY] + 1})


class _CountingEnv:
    """The agent's env with a step counter and the episode's first ``position`` in
    ``state.info`` (every other attribute is the env's; ``step_continuous`` only where
    the env has it)."""

    def __init__(self, env: Any, position: Any) -> None:
        self.env, self.position = env, position
        if hasattr(env, "step_continuous"):
            self.step_continuous = lambda s, a: _tick(s, env.step_continuous(s, a))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    def reset(self, rng: Any) -> Any:
        state = self.env.reset(rng)
        return state.replace(info={**state.info, COUNT_KEY: jnp.zeros((), jnp.int32),
                                   EPISODE_KEY: self.position(state).astype(jnp.float32)})

    def step(self, state: Any, action: Any) -> Any:
        return _tick(state, self.env.step(state, action))


def _counting_act(act: Any) -> Any:
    """``act`` (a closure over the unwrapped env) that also advances the counter."""
    return lambda state, decision: _tick(state, act(state, decision))


def _recording_position(position: Any, sink: dict) -> Any:
    """``position`` that also sends the state's episode, counter and ``qpos`` to ``sink``:
    ``sink[bytes of the episode's first position][counter] = (bytes of the float32
    position, qpos)``."""
    from jax.experimental import io_callback

    def store(episode, count, xy, qpos) -> None:
        by_count = sink.setdefault(np.asarray(episode, np.float32).tobytes(), {})
        by_count[int(count)] = (np.asarray(xy, np.float32).tobytes(), np.asarray(qpos, np.float64))

    def recording_position(state):
        xy = position(state).astype(jnp.float32)
        io_callback(store, None, state.info[EPISODE_KEY], state.info[COUNT_KEY], xy,
                    state.pipeline_state.qpos)
        return xy

    return recording_position


def _look_up(positions: np.ndarray, sink: dict) -> np.ndarray:
    """float ``[K, T + 1, nq]``: the state of every returned position. Episode ``i``'s
    states are those sent under its first position, in the order of their counts (the
    counter grows every step); each must be at the position returned for it."""
    xy = np.ascontiguousarray(positions, np.float32)
    names = [episode[0].tobytes() for episode in xy]
    if len(set(names)) < len(names):
        raise RecordingError("recording failed: two episodes start at the same position, "
                             "so their physics states cannot be told apart")
    out = []
    for name, episode in zip(names, xy, strict=True):
        sent = [sink.get(name, {})[c] for c in sorted(sink.get(name, {}))]
        if len(sent) != len(episode) or any(
                at != x.tobytes() for (at, _), x in zip(sent, episode, strict=True)):
            bad = abs(len(sent) - len(episode)) + sum(
                at != x.tobytes() for (at, _), x in zip(sent, episode, strict=False))
            raise RecordingError(f"recording failed: {bad} of {len(episode)} positions do not "
                                 "match the physics states sent")
        out.append(np.stack([q for _, q in sent]))
    return np.stack(out)


def _count_calls(obj: Any, name: str) -> tuple[list[int], Any]:
    """Wraps the attribute ``obj.name`` to count its calls; returns the (live) one-element
    count and a function that puts the attribute back."""
    count, inner = [0], getattr(obj, name)

    def counted(*args, **kwargs):
        count[0] += 1
        return inner(*args, **kwargs)

    setattr(obj, name, counted)
    return count, lambda: setattr(obj, name, inner)


# ------------------------------------------------------------------ what happened when
@dataclass(frozen=True)
class Track:
    """Step-by-step account of one episode, for captions (``T + 1`` steps).

    Attributes:
        plan_step: int ``[T + 1]`` index of the plan step pursued at each step
            (into ``plan_steps``), None when the run replanned.
        plan_steps: the plan's steps as ``(part, description)``, part ``"prefix"``,
            ``"cycle"`` or ``"hold"`` (the one step of a plan without a cycle), in the
            order ``plan_step`` indexes.
        states: the automaton's states after reading each step's label, as text
            (``{0,2}``; one set per conjunct for a large conjunction).
        verdict: int8 ``[T + 1]`` the LTL3 verdict known at each step
            (1 satisfied, 0 undecided, -1 violated).
        decided: the step at which the verdict became final, -1 if never.
        settled: the step after which nothing changes the outcome: ``decided``, else the
            step from which a successful episode stayed accepting to its end
            (``RunResult.steps``), else -1.
    """

    plan_step: np.ndarray | None
    plan_steps: tuple[tuple[str, str], ...]
    states: tuple[str, ...]
    verdict: np.ndarray
    decided: int
    settled: int


def plan_pointers(plan: Plan, trace: np.ndarray) -> np.ndarray:
    """The agent's plan pointer at every step, replayed from the labels.

    At step t the agent reads the label of ``s_t``, advances the pointer if the
    current step's target holds, then acts for the (new) step
    (:func:`gcrl_ltl.acting.plan_arrays.advance`); this returns the pointer after
    that advance.

    Args:
        plan: the plan the episode followed (made over the trace's propositions).
        trace: bool ``[T + 1, P]`` labels of ``s_0 … s_T``.

    Returns:
        int ``[T + 1]``.
    """
    arrays = plan_arrays.stack([plan])
    letters = plan_arrays.letter_mask(jnp.asarray(trace, bool))

    def body(ptr, letter):
        ptr = plan_arrays.advance(arrays, ptr, letter[None])
        return ptr, ptr[0]

    _, ptrs = jax.lax.scan(body, jnp.zeros(1, jnp.int32), letters)
    return np.asarray(ptrs)


def _letters(trace: np.ndarray) -> list[int]:
    weights = 1 << np.arange(trace.shape[-1], dtype=np.int64)
    return [int(x) for x in (np.asarray(trace, bool) * weights).sum(-1)]


def automaton_states(formula: str, props: tuple[str, ...], trace: np.ndarray) -> tuple[str, ...]:
    """The states of the formula's automaton (its monitor's, ``planner.monitor_for``) after
    reading each label of ``trace`` (bool ``[T + 1, P]``), as text: ``{0,2}``, or one set
    per conjunct (``{1}·{0}``) for a conjunction judged conjunct by conjunct."""
    monitor = monitor_for(formula, props)
    parts = monitor.monitors if isinstance(monitor, ConjunctionMonitor) else [monitor]
    runs = []
    for m in parts:
        states, run = frozenset([m.automaton.init]), []
        for letter in _letters(trace):
            states = m.automaton.successors(states, letter)
            run.append("{" + ",".join(map(str, sorted(states))) + "}")
        runs.append(run)
    return tuple("·".join(step) for step in zip(*runs, strict=True))


def track(recording: Recording, episode: int) -> Track:
    """The :class:`Track` of one recorded episode (``episode < K``)."""
    r = recording.result
    trace = r.traces[episode]
    formula, props = r.formulas[episode], r.props
    j = monitor_for(formula, props).judge(trace)
    decided = int(j.verdict_step) if int(j.verdict) != 0 else -1
    steps = np.arange(len(trace))
    verdict = np.where((decided >= 0) & (steps >= decided), int(j.verdict), 0).astype(np.int8)
    plan = r.plans[episode]
    laid, n_prefix = plan_arrays._steps(plan)  # the layout the pointer indexes
    lines = tuple(("prefix" if k < n_prefix else "hold" if s.kind == "hold" else "cycle",
                   s.describe(props)) for k, s in enumerate(laid))
    pointers = None if recording.replanned else plan_pointers(plan, trace)
    settled = decided if decided >= 0 else int(j.success_step) if bool(j.success) else -1
    return Track(pointers, lines, automaton_states(formula, props, trace), verdict,
                 decided, settled)


def shown_steps(track: Track, total: int, tail: int) -> int:
    """How many steps of an episode of ``total`` steps are worth showing: up to ``tail``
    steps after its outcome was settled (``Track.settled``), else all."""
    if track.settled < 0:
        return total
    return min(total, track.settled + 1 + tail)

