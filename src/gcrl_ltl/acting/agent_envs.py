"""How the LTL agent acts in an environment, built from its spec and a checkpoint.

An :class:`AgentEnv` bundles the environment the agent steps (the primitive-action
env when the checkpoint was trained over primitive skills), the settings of the
env's spec (``envs_mjx.spec(name).agent``: σ, exclusive propositions, how actions
are scored), what training fixed (γ and the episode length, read from the
checkpoint's metadata) and three small functions: the agent's position (for
pictures), how a reach-avoid :class:`~gcrl_ltl.acting.reach_avoid.Decision` becomes an
env step (discrete envs take the blocked goal action ``t``; envs over primitives
whose spec says so combine ``s + t`` when avoiding), and the layout of a batch
of states (for pictures). Nothing here names an environment.
"""

from __future__ import annotations

import importlib
import importlib.resources
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp

import envs_mjx
from envs_mjx.spec import EnvSpec
from gcrl_ltl.acting.reach_avoid import Decision
from gcrl_ltl.training.checkpoint import (
    CHECKPOINT_DIR,
    Checkpoint,
    CheckpointMismatchError,
    load_checkpoint,
    read_metadata,
)


@dataclass(frozen=True)
class AgentEnv:
    """An environment as the LTL agent sees it.

    Attributes:
        name: environment name (``envs_mjx.make`` name).
        env: the env the agent steps: ``reset``, ``step``, ``labels``, ``propositions``.
        sigma: default danger threshold σ (Fig. 5).
        gamma: discount of the reported discounted return (the training γ).
        timeout: default episode length (the training episode length).
        exclusive: at most one proposition holds at a time (planner option).
        position: ``state -> float[2]`` the agent's position.
        act: ``(state, Decision) -> state`` one env step for a decision.
        layout: batched ``state -> dict of arrays`` describing the layouts.
        draw: ``(layout, positions[T, 2], png_path, title) -> path`` draws one episode.
        omega: ω of the lasso cost.
        action_scores: what scores actions per goal in Fig. 5's argmax/argmin:
            ``"q"`` (the Q head, as the paper) or ``"policy"`` (``log π(a | s, g)``).
        avoid_temperature: randomness of the blocked action when avoiding
            (:func:`gcrl_ltl.acting.reach_avoid.reach_avoid`); 0 is Fig. 5's argmax.
        hold_approach: an agent over primitives brakes when fast and close on its way
            into a region it is to hold (:func:`gcrl_ltl.acting.holding.approach_brakes`);
            False: the behaviour before (braking only once inside).
        combines: the env takes Fig. 5's combined action ``s + t`` of two primitives
            when the danger rule fires (``Decision.combined``); a label model then
            shields Fig. 5's rule instead of replacing it (``reach_avoid(shield=)``).
        replan_every: default schedule of replanning (``LTLAgent.run_tasks``; 0: once).
        can_stay: the agent can remain inside a proposition's region (planner option,
            ``envs_mjx.spec.AgentSettings``).
        unstick: ``(window, distance, temperature)`` of the stall rule
            (``AgentSettings.unstick``; :func:`gcrl_ltl.acting.execution.stalled_in_place`;
            the actions' temperature while stalled), or None.
        brace: ``(min_up, max_height)`` of the brace rule (``AgentSettings.brace``;
            :func:`gcrl_ltl.acting.holding.tipping`), or None.
        posture: ``state -> float[2]``, the up axis' z and the height of the body
            (``EnvSpec.posture``), or None.
    """

    name: str
    env: Any
    sigma: float
    gamma: float
    timeout: int
    exclusive: bool
    position: Callable[[Any], jax.Array]
    act: Callable[[Any, Decision], Any]
    layout: Callable[[Any], dict[str, jax.Array]]
    draw: Callable[..., str]
    omega: float = 5.0
    action_scores: str = "q"
    avoid_temperature: float = 0.0
    hold_approach: bool = True
    combines: bool = False
    replan_every: int = 0
    can_stay: bool = True
    unstick: tuple[int, float, float] | None = None
    brace: tuple[float, float] | None = None
    posture: Callable[[Any], jax.Array] | None = None


def drawing(spec: EnvSpec) -> Callable[..., str]:
    """The env's picture function (its ``"module:function"`` is imported on first use)."""
    def draw(layout, positions, path, title=None) -> str:
        module, _, function = spec.draw.partition(":")
        return getattr(importlib.import_module(module), function)(layout, positions, path,
                                                                  title)
    return draw


def agent_env(name: str, env_config: dict[str, Any] | None = None, *, gamma: float,
              timeout: int, primitives: str | None = None,
              trained_temperature: float = 1.0, primitives_near: str | Path | None = None,
              primitive_temperature: float | None = None,
              unstick: tuple[int, float] | tuple[int, float, float] | bool | None = None,
              brace: tuple[float, float] | bool | None = None, **overrides: Any) -> AgentEnv:
    """The agent's view of environment ``name`` (settings from its spec).

    Args:
        name: a registered environment.
        env_config: the env config the checkpoint was trained with.
        gamma: discount of the reported return (the checkpoint's training γ).
        timeout: default episode length (the checkpoint's).
        primitives: primitive-skill checkpoint (name or path) the agent acts through.
        primitives_near: folder where a primitives *name* is looked up first
            (:func:`resolve`; the agent checkpoint's own folder).
        trained_temperature: the primitives' action scale in training (the checkpoint's),
            which the agent acts with where its spec names none
            (``AgentSettings.acting_temperature``).
        primitive_temperature: act the primitives at this scale instead (> 0; only for
            an agent over primitives).
        unstick: the stall rule's ``(window, distance[, temperature])`` instead of the
            spec's (``AgentSettings.unstick``); False turns it off; None: the spec's.
        brace: the brace rule's ``(min_up, max_height)`` instead of the spec's
            (``AgentSettings.brace``; only for an env with a posture and primitives);
            False turns it off; None: the spec's.
        **overrides: env config fields to change (e.g. ``layout_pool_seed``). Envs
            with layout splits (``spec.layout_splits``) are evaluated on held-out
            layouts, ``layout_split="test"``, unless this names another split.
    """
    spec = envs_mjx.spec(name)
    settings = spec.agent
    if primitive_temperature is not None:
        if not primitives:
            raise ValueError(f"a primitive temperature was given, but the {name} agent acts "
                             "without primitive skills")
        if not primitive_temperature > 0:
            raise ValueError(f"the primitive temperature must be > 0: {primitive_temperature}")
    unstick = check_unstick(settings.unstick if unstick is None else unstick)
    brace = settings.brace if brace is None else check_brace(brace)
    if brace and not (spec.posture and primitives):
        raise ValueError(f"the brace rule needs a body that can tip and an agent over "
                         f"primitive skills; the {name} agent has "
                         + ("no primitives" if spec.posture else "no posture (EnvSpec.posture)"))
    if spec.layout_splits:
        overrides = {"layout_split": "test", **overrides}
    base = envs_mjx.make(name, **{**(env_config or {}), **overrides})
    if primitives:
        from gcrl_ltl.training.primitives import PrimitiveActionEnv

        env = PrimitiveActionEnv.from_checkpoint(
            base, resolve(primitives, primitives_near),
            settings.acting_temperature(float(trained_temperature))
            if primitive_temperature is None else float(primitive_temperature))
    else:
        env = base
    combines = bool(primitives) and settings.combine_when_avoiding
    act = _acting(env, combine=combines)
    return AgentEnv(name=name, env=env, sigma=settings.sigma, gamma=float(gamma),
                    timeout=int(timeout), exclusive=settings.exclusive,
                    position=spec.position, act=act, layout=spec.layout, draw=drawing(spec),
                    omega=settings.omega, action_scores=settings.action_scores,
                    avoid_temperature=settings.avoid_temperature, combines=combines,
                    replan_every=settings.replan_every, can_stay=settings.can_stay,
                    unstick=unstick, brace=brace, posture=spec.posture)


def check_unstick(unstick: tuple[int, float] | tuple[int, float, float] | bool | None
                  ) -> tuple[int, float, float] | None:
    """The stall rule's ``(window, distance, temperature)`` (a whole number of steps ≥ 1,
    metres > 0, a temperature > 0; without one,
    :data:`gcrl_ltl.acting.execution.STALL_TEMPERATURE`), or None for False or None (off).

    Raises:
        ValueError: anything else, in one line.
    """
    from gcrl_ltl.acting.execution import stall_rule

    if unstick is False or unstick is None:
        return None
    try:
        window, distance, temperature = stall_rule(unstick)
        ok = (len(unstick) in (2, 3) and int(window) == window and window >= 1
              and not isinstance(window, bool) and float(distance) > 0
              and float(temperature) > 0)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError("unstick must be (window, distance[, temperature]), a whole number "
                         "of steps >= 1, a distance > 0 and a temperature > 0, or False "
                         f"(off); got {unstick!r}")
    return int(window), float(distance), float(temperature)


def check_brace(brace: tuple[float, float] | bool) -> tuple[float, float] | None:
    """The brace rule's ``(min_up, max_height)`` (the up axis' z in [−1, 1], a height
    > 0), or None for False (off).

    Raises:
        ValueError: anything else, in one line.
    """
    if brace is False:
        return None
    try:
        min_up, max_height = (float(x) for x in brace)
        ok = -1.0 <= min_up <= 1.0 and max_height > 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError("brace must be (min_up, max_height), an up-axis z in [-1, 1] and "
                         f"a height > 0, or False (off); got {brace!r}")
    return min_up, max_height


def _parse_rule(text: str, check: Callable[[Any], Any], types: tuple[type, ...],
                required: int, form: str, example: str) -> Any:
    """``"off"`` → False, ``"A,B[,C]"`` → ``check((types[0](A), types[1](B), ...))``: the
    command lines' form of an acting rule (``required`` to ``len(types)`` numbers).

    Raises:
        ValueError: not of either form, or refused by ``check``.
    """
    if text.strip().lower() == "off":
        return False
    parts = text.split(",")
    if required <= len(parts) <= len(types):
        try:
            return check(tuple(kind(part) for kind, part in zip(types, parts, strict=False)))
        except ValueError:
            pass
    raise ValueError(f"expected {form} (e.g. {example}) or off, got {text!r}")


def parse_unstick(text: str) -> tuple[int, float, float] | bool:
    """``"off"`` → False, ``"100,0.5"`` → ``(100, 0.5, STALL_TEMPERATURE)``,
    ``"100,0.5,1"`` → ``(100, 0.5, 1.0)`` (the command lines' form of
    :func:`check_unstick`'s argument).

    Raises:
        ValueError: not of either form.
    """
    return _parse_rule(text, check_unstick, (int, float, float), 2,
                       "WINDOW,DISTANCE[,TEMPERATURE]", "100,0.5")


def parse_brace(text: str) -> tuple[float, float] | bool:
    """``"off"`` → False, ``"0.9,0.75"`` → ``(0.9, 0.75)`` (the command lines' form of
    :func:`check_brace`'s argument).

    Raises:
        ValueError: not of either form.
    """
    return _parse_rule(text, check_brace, (float, float), 2, "MIN_UP,MAX_HEIGHT", "0.9,0.75")


RULE_PARSERS: dict[str, Callable[[str], Any]] = {"unstick": parse_unstick,
                                                 "brace": parse_brace}
"""The acting rules that command lines set (``--unstick``, ``--brace``; the keywords of
:func:`agent_env`), each with the parser of its option's text."""


def ended_stays(state: Any, next_state: Any) -> Any:
    """``next_state``, or ``state`` itself where the env has ended the episode
    (``state.done``: the Ant fell, or the physics gave NaNs): an episode is over once its
    env says so, and the agent's rollout must not step it on (one episode; vmap it)."""
    ended = state.done > 0
    return jax.tree.map(lambda old, new: jnp.where(ended, old, new), state, next_state)


def _acting(env: Any, combine: bool) -> Callable[[Any, Decision], Any]:
    """``(state, Decision) -> state``: the goal action ``t``, or Fig. 5's ``s + t``; an
    ended episode stays as it ended (:func:`ended_stays`)."""
    if not combine:
        return lambda s, d: ended_stays(s, env.step(s, d.goal_action))

    def act(state, d: Decision):
        single = env.primitive_actions(state.obs)[d.goal_action]
        both = env.combined_action(state.obs, d.safe_action, d.goal_action)
        return ended_stays(state, env.step_continuous(state, jnp.where(d.combined, both,
                                                                       single)))

    return act


def resolve(name_or_path: str, near: str | Path | None = None) -> Path:
    """A checkpoint name (``letters``) or a path, to the ``.npz`` path.

    A path is taken as it is; a name is looked up in ``near`` first (the folder of the
    checkpoint that names it, e.g. the primitives an agent was trained over, which
    ``gcrl-ltl train ENV --skills`` writes next to it), then among the shipped ones,
    and an environment's name that no checkpoint has stands for the shipped agent its
    spec names (``EnvSpec.shipped_agent``: ``ant16rooms`` → ``ant16rooms_upright``).
    """
    p = Path(name_or_path)
    local = [Path(near) / f"{name_or_path}.npz"] if near is not None and p.name == str(p) else []
    as_npz = [p.with_suffix(".npz")] if p.name else []  # "" and "." have no name
    candidates = [p, *as_npz, *local, CHECKPOINT_DIR / f"{name_or_path}.npz"]
    for c in candidates:
        if c.suffix == ".npz" and c.exists():
            return c
    stand_in = (envs_mjx.spec(name_or_path).shipped_agent
                if p.name == str(p) and name_or_path in envs_mjx.names() else None)
    if stand_in is not None and (CHECKPOINT_DIR / f"{stand_in}.npz").exists():
        return CHECKPOINT_DIR / f"{stand_in}.npz"
    shipped = sorted(x.stem for x in CHECKPOINT_DIR.glob("*.npz")
                     if read_metadata(x).get("kind") == "agent")
    where = f" in {near}" if local else ""
    raise FileNotFoundError(
        f"no checkpoint {name_or_path!r}{where}; shipped: {', '.join(shipped) or '(none)'} "
        f"(in {CHECKPOINT_DIR})")


def load(name_or_path: str, **overrides: Any) -> tuple[Checkpoint, AgentEnv]:
    """Load a checkpoint and build the env it was trained for.

    ``overrides``: env config fields to change, and ``primitive_temperature``
    (:func:`agent_env`).

    Raises:
        FileNotFoundError: no such checkpoint.
        ValueError: a primitive temperature for an agent without primitives, or not > 0.
        CheckpointMismatchError: the env (after ``overrides``) does not fit the networks.
    """
    path = resolve(name_or_path)
    ckpt = load_checkpoint(path)
    meta = ckpt.metadata
    env_name = meta.get("env_name")
    if env_name not in envs_mjx.names():
        raise ValueError(f"checkpoint {path} is for env {env_name!r}; the agent knows "
                         f"{', '.join(envs_mjx.names())}")
    config = meta.get("config", {})
    setup = agent_env(env_name, meta.get("env_config"), gamma=training_gamma(config),
                      timeout=int(meta["episode_length"]),
                      primitives=config.get("env", {}).get("primitives"),
                      trained_temperature=config.get("env", {}).get("primitive_temperature", 1.0),
                      primitives_near=path.parent, **overrides)
    _check_fit(meta, setup.env, path)
    _check_shapes(meta, ckpt.params, path)
    return ckpt, setup


def training_gamma(config: dict[str, Any]) -> float:
    """The discount a checkpoint was trained with (its learning algorithm's ``gamma``)."""
    algorithm = config.get("algorithm", "ppo")
    return float(config[algorithm]["gamma"])


def _check_shapes(meta: dict[str, Any], params: dict[str, Any], path: Path) -> None:
    """Every network's layer shapes must be the widths its metadata records."""
    for net, widths in meta.get("networks", {}).items():
        layers = params.get(net)
        if layers is None:
            raise CheckpointMismatchError(f"checkpoint {path}: network {net!r} is missing")
        shapes = [tuple(layer["w"].shape) for layer in layers]
        expected = list(zip(widths[:-1], widths[1:], strict=True))
        if shapes != expected:
            raise CheckpointMismatchError(
                f"checkpoint {path}: network {net!r} has layers {shapes}, its metadata says "
                f"{expected}")


def _check_fit(meta: dict[str, Any], env: Any, path: Path) -> None:
    """The agent feeds the networks ``concat(env obs, goal vector)``: sizes must match."""
    expected = {"base_observation_size": int(env.observation_size),
                "action_size": int(env.action_size),
                "propositions": list(env.propositions)}
    problems = [f"{k}: checkpoint has {meta[k]!r}, env has {v!r}"
                for k, v in expected.items() if k in meta and meta[k] != v]
    if problems:
        raise CheckpointMismatchError(f"checkpoint {path} does not fit this env:\n  "
                                      + "\n  ".join(problems))
