"""Training configurations: frozen dataclasses, one preset per environment.

A preset is declared by an environment's spec (``envs_mjx.spec(name).presets``)
as dotted overrides of the :class:`TrainConfig` defaults. Any field can be
overridden with dotted keys, from Python (``replace(cfg, **{"ppo.lr": 3e-4})``)
or from the command line (``apply_overrides(cfg, ["ppo.lr=3e-4",
"env.config.wrap=false"])``; values are parsed to the type of the field they
replace). ``env.config.<field>`` entries are passed to ``envs_mjx.make``.
"""

from __future__ import annotations

import ast
import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from gcrl_ltl.goal_values.goal_value_train import LOSSES, GoalValueConfig
from gcrl_ltl.goal_values.goals import GOAL_SPACES, has_achieved_goals
from gcrl_ltl.goal_values.next_labels import NextLabelConfig
from gcrl_ltl.rl.ppo import PPOConfig
from gcrl_ltl.training import validation as V
from gcrl_ltl.training.gcsl import GOAL_VALUE_FITS, GCSLConfig


@dataclass(frozen=True)
class EnvConfig:
    """Which environment, and how goal-conditioned episodes are made of it."""

    name: str = "letters"
    """``envs_mjx.make`` name."""
    config: Mapping[str, Any] = field(default_factory=dict)
    """Overrides of the env's config dataclass (passed to ``envs_mjx.make``)."""
    train_config: Mapping[str, Any] = field(default_factory=dict)
    """Further overrides for the training episodes only, on top of ``config`` (e.g. the
    Ant's ``start_rooms``: data that leave every room); the agent acts, and training's
    sanity evaluation runs, in the env of ``config`` alone (the checkpoint's
    ``env_config``)."""
    value_config: Mapping[str, Any] = field(default_factory=dict)
    """Further overrides for the episodes 𝒱 is fitted on after training (PPO's
    ``goal_value`` regression, GCSL's with ``gcsl.goal_value_fit=legs``), on top of
    ``config`` (e.g. the Ant's ``start_rooms``: legs that leave every room); neither the
    learner's episodes nor the agent use them."""
    episode_length: int = 75
    """Timeout of goal-reaching episodes (a truncation)."""
    goal_dim: int | None = None
    """Goal-vector size; None = the env's ``goal_dim`` (LetterWorld: 49)."""
    goal_seed: int = 0
    """Seed of the fixed random goal vectors."""
    goal_space: str = "random"
    """The goals' representation (``GoalEnv``'s ``goal_space``): ``"random"``, a fixed
    random vector per proposition (the paper's ZoneEnv and LetterWorld; ``goal_dim`` and
    ``goal_seed`` apply); ``"achieved"``, the env's own goal space, in which every state
    achieves a goal (the Ant: torso position; rooms at their centres), so that GCSL can
    relabel with later states (``gcsl.achieved_goals``)."""
    discrete: bool = True
    """Whether the env's actions are categorical."""
    primitives: str | None = None
    """Primitive-skill checkpoint (name in ``checkpoints/`` or path): when set, the
    env's actions are the 4 primitives of :mod:`gcrl_ltl.training.primitives` (ZoneEnv)."""
    primitive_temperature: float = 1.25
    """Action scale of the primitives in training (the reference's 1.25)."""
    goal_props: tuple[str, ...] = ()
    """Propositions that training episodes draw their goal from; empty = all. The values
    of the others are still learned from hindsight (e.g. rooms that can never hold)."""


@dataclass(frozen=True)
class EvalConfig:
    """Final evaluation of the trained agent (single-goal episodes from fresh resets)."""

    num_envs: int = 1024
    """Episodes (one per env) per evaluation."""
    seed: int = 2024
    """Seed of the evaluation layouts and goals."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything :func:`gcrl_ltl.training.train.train_goal_conditioned` needs."""

    env: EnvConfig = field(default_factory=EnvConfig)
    """The environment."""
    algorithm: str = "ppo"
    """How the goal-conditioned agent learns: ``"ppo"`` (goal-conditioned PPO with a Q
    head, Alg. 1; then the 𝒱 regression ``goal_value``) or ``"gcsl"`` (GCSL with the goal
    graph, Alg. 2, which trains 𝒱 with the policy)."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """Goal-conditioned PPO (+ Q head)."""
    gcsl: GCSLConfig = field(default_factory=GCSLConfig)
    """Goal-conditioned supervised learning (Alg. 2)."""
    goal_value: GoalValueConfig = field(default_factory=GoalValueConfig)
    """Regression of the goal-value function."""
    next_labels: NextLabelConfig = field(default_factory=NextLabelConfig)
    """The one-step label model of discrete envs (after 𝒱)."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """Final evaluation."""
    checkpoint_every: int = 100
    """PPO updates between training-state checkpoints (for ``resume``)."""


# ----------------------------------------------------------------------------- presets


def presets() -> dict[str, str]:
    """Every training preset's name and the environment that declares it (its spec)."""
    import envs_mjx

    out: dict[str, str] = {}
    for spec in envs_mjx.specs():
        for name in spec.presets:
            if name in out:
                raise ValueError(f"preset {name!r} is declared by {out[name]} and {spec.name}")
            out[name] = spec.name
    return out


def get_preset(name: str, env_name: str | None = None) -> TrainConfig:
    """The preset ``name``: :class:`TrainConfig` defaults with the overrides the
    environment's spec declares for it (``envs_mjx.spec(env).presets[name]``).

    Args:
        name: a preset name (see :func:`presets`).
        env_name: the environment it is for; the preset must be one of its presets.

    Raises:
        ValueError: unknown preset, or a preset of another environment.
    """
    import envs_mjx

    known = presets()
    if name not in known:
        raise ValueError(f"unknown preset {name!r}; known: {', '.join(known)}")
    if env_name is not None and known[name] != env_name:
        theirs = [p for p, e in known.items() if e == env_name]
        raise ValueError(f"preset {name!r} is for {known[name]}, not {env_name}; presets of "
                         f"{env_name}: {', '.join(theirs) or '(none)'}")
    overrides = envs_mjx.spec(known[name]).presets[name]
    return replace(TrainConfig(), **{"env.name": known[name], **overrides})


def default_preset(env_name: str) -> str:
    """The first preset an environment declares."""
    import envs_mjx

    return envs_mjx.spec(env_name).default_preset


# ----------------------------------------------------------------------------- validation


def _rules() -> dict[str, V.Rule]:
    from gcrl_ltl.rl.nn import ACTIVATIONS

    pos, unit = V.positive(), V.unit_interval()
    rules: dict[str, V.Rule] = {
        "env.episode_length": pos, "env.primitive_temperature": pos,
        "env.goal_seed": V.at_least(0),
        "env.goal_dim": (lambda v: v is None or v >= 1, "must be none (the env's) or >= 1"),
        "env.goal_space": V.one_of(*GOAL_SPACES),
        "checkpoint_every": pos, "eval.num_envs": pos, "eval.seed": V.at_least(0),
    }
    for k in ("num_envs", "rollout_len", "total_steps", "epochs", "minibatches", "clip_eps",
              "lr", "adam_eps", "max_grad_norm"):
        rules[f"ppo.{k}"] = pos
    for k in ("ent_coef", "vf_coef", "q_coef", "seed"):
        rules[f"ppo.{k}"] = V.at_least(0)
    rules.update({
        "ppo.gamma": V.unit_interval(open_low=True), "ppo.gae_lambda": unit,
        "ppo.policy_hidden": V.widths(), "ppo.value_hidden": V.widths(),
        "ppo.q_hidden": V.widths(), "ppo.activation": V.one_of(*ACTIVATIONS),
        "ppo.lr_schedule": V.one_of("linear", "cosine", "constant"),
        "ppo.q_bootstrap": V.one_of("critic", "max_q"),
        "goal_value.hidden": V.widths(), "goal_value.j0_fraction": unit,
        "goal_value.rounds": V.at_least(0), "goal_value.seed": V.at_least(0),
        "goal_value.loss": V.one_of(*LOSSES), "goal_value.reach_within": V.at_least(0),
        "next_labels.hidden": V.widths(), "next_labels.seed": V.at_least(0),
        "next_labels.horizons": (lambda v: len(v) > 0 and all(int(h) > 0 for h in v)
                                 and list(v) == sorted(set(v)),
                                 "must be increasing positive step counts, e.g. 1,4,16"),
        "next_labels.keep_action": unit, "next_labels.toward_goals": unit,
    })
    for k in ("num_envs", "length", "every", "updates", "minibatch_size", "lr"):
        rules[f"next_labels.{k}"] = pos
    for k in ("lr", "num_envs", "length", "samples_per_round", "epochs", "minibatch_size",
              "max_grad_norm"):
        rules[f"goal_value.{k}"] = pos
    for k in ("num_envs", "horizon", "total_steps", "buffer_size", "epochs", "minibatch_size",
              "lr", "goal_value_lr", "goal_value_minibatch_size", "max_grad_norm"):
        rules[f"gcsl.{k}"] = pos
    rules.update({
        "algorithm": V.one_of("ppo", "gcsl"),
        "gcsl.gamma": V.unit_interval(open_low=True), "gcsl.graph_budget": unit,
        "gcsl.action_persistence": unit,
        "gcsl.j0_fraction": unit, "gcsl.censor_horizon": V.at_least(0),
        "gcsl.seed": V.at_least(0), "gcsl.activation": V.one_of(*ACTIVATIONS),
        "gcsl.max_hindsight": V.at_least(0), "gcsl.achieved_goals": unit,
        "gcsl.achieved_values": V.at_least(0), "gcsl.value_goals": V.at_least(0),
        "gcsl.goal_value_fit": V.one_of(*GOAL_VALUE_FITS),
        **{f"gcsl.{k}": V.widths() for k in ("policy_hidden", "value_hidden", "q_hidden",
                                              "goal_value_hidden")},
    })
    return rules


def learner(cfg: TrainConfig) -> PPOConfig | GCSLConfig:
    """The config section of the algorithm that trains the agent (γ, activation, seed)."""
    return cfg.gcsl if cfg.algorithm == "gcsl" else cfg.ppo


def validate(cfg: TrainConfig) -> TrainConfig:
    """Check every field's range before training starts (one-line :class:`ConfigError`).

    Besides the per-field ranges: a PPO batch must hold at least one minibatch, the
    𝒱 regression at least one minibatch per round, and ``env.config``,
    ``env.train_config`` and ``env.value_config`` may only name fields of the
    environment's config dataclass.
    """
    import envs_mjx

    V.check_dataclass(cfg, _rules())
    for name in ("achieved_goals", "achieved_values"):
        if getattr(cfg.gcsl, name) > 0 and cfg.env.goal_space != "achieved":
            raise V.ConfigError(f"gcsl.{name} = {getattr(cfg.gcsl, name)}: needs "
                                "env.goal_space=achieved (goals that later states achieve)")
    if cfg.env.goal_space == "achieved" and cfg.env.goal_dim is not None:
        raise V.ConfigError(f"env.goal_dim = {cfg.env.goal_dim}: the achieved-goal space has "
                            "the env's own size; leave env.goal_dim unset (none)")
    if cfg.algorithm == "gcsl" and cfg.gcsl.horizon > cfg.env.episode_length:
        raise V.ConfigError(f"gcsl.horizon = {cfg.gcsl.horizon}: must be at most "
                            f"env.episode_length = {cfg.env.episode_length}")
    p = cfg.ppo
    if p.minibatches > p.steps_per_update:
        raise V.ConfigError(f"ppo.minibatches = {p.minibatches}: must be at most "
                            f"ppo.num_envs * ppo.rollout_len = {p.steps_per_update}")
    g = cfg.goal_value
    if g.minibatch_size > g.samples_per_round:
        raise V.ConfigError(f"goal_value.minibatch_size = {g.minibatch_size}: must be at most "
                            f"goal_value.samples_per_round = {g.samples_per_round}")
    if g.length > cfg.env.episode_length:
        raise V.ConfigError(f"goal_value.length = {g.length}: must be at most "
                            f"env.episode_length = {cfg.env.episode_length}")
    learner_cfg = learner(cfg)
    if (g.init_from_critic and (cfg.algorithm == "ppo" or cfg.gcsl.goal_value_fit == "legs")
            and tuple(g.hidden) != tuple(learner_cfg.value_hidden)):
        raise V.ConfigError(f"goal_value.init_from_critic starts 𝒱 from the critic: "
                            f"goal_value.hidden = {tuple(g.hidden)} must be the critic's "
                            f"{cfg.algorithm}.value_hidden = {tuple(learner_cfg.value_hidden)}")
    if cfg.env.name not in envs_mjx.names():
        raise V.ConfigError(f"env.name = {cfg.env.name!r}: must be one of "
                            f"{', '.join(envs_mjx.names())}")
    if cfg.env.goal_space == "achieved" and not has_achieved_goals(
            envs_mjx.env_class(cfg.env.name)):
        raise V.ConfigError(f"env.goal_space = achieved: {cfg.env.name} has no achieved-goal "
                            "space (no achieved_goal/proposition_goals); use random")
    known = env_config_fields(cfg.env.name)
    for section in ("config", "train_config", "value_config"):
        unknown = sorted(set(getattr(cfg.env, section)) - set(known))
        if unknown:
            raise V.ConfigError(f"env.{section}.{unknown[0]}: {cfg.env.name} has no such "
                                f"setting; known: {', '.join(known)}")
    config_cls = env_config_class(cfg.env.name)
    if config_cls is not None and cfg.env.value_config:  # used only after training: check now
        try:
            config_cls(**{**cfg.env.config, **cfg.env.value_config})
        except (TypeError, ValueError) as e:
            raise V.ConfigError(f"env.value_config: {e}") from None
    return cfg


def env_config_class(env_name: str) -> type | None:
    """The config dataclass of an environment (the ``config`` argument of its class),
    whose fields ``env.config.<field>`` may set; None if it has none."""
    import inspect
    import typing

    import envs_mjx

    cls = envs_mjx.env_class(env_name)
    hint = typing.get_type_hints(cls.__init__).get("config")
    config_cls = next((a for a in typing.get_args(hint) if dataclasses.is_dataclass(a)), hint)
    if not (inspect.isclass(config_cls) and dataclasses.is_dataclass(config_cls)):
        return None
    return config_cls


def env_config_fields(env_name: str) -> tuple[str, ...]:
    """The settings ``env.config.<field>`` may name: the env config dataclass's fields."""
    config_cls = env_config_class(env_name)
    return () if config_cls is None else tuple(f.name for f in dataclasses.fields(config_cls))


# ----------------------------------------------------------------------------- introspection


@dataclass(frozen=True)
class Setting:
    """One key that ``--set KEY=VALUE`` accepts.

    Attributes:
        key: dotted name, e.g. ``"ppo.lr"`` or ``"env.config.wrap"``.
        value: its value in the preset.
        default: its value in the dataclass defaults (:class:`TrainConfig`, or the
            env's config class for ``env.config.*``).
        doc: the field's docstring (the string literal after it), whitespace-joined.
    """

    key: str
    value: Any
    default: Any
    doc: str


def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass and its bases (the string literal
    written right after each field), whitespace-joined; ``{}`` without source."""
    import ast as syntax
    import inspect
    import textwrap

    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = syntax.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], syntax.ClassDef) else []
        for node, after in zip(body, body[1:], strict=False):
            if (isinstance(node, syntax.AnnAssign) and isinstance(node.target, syntax.Name)
                    and isinstance(after, syntax.Expr) and isinstance(after.value, syntax.Constant)
                    and isinstance(after.value.value, str)):
                docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def settings(cfg: TrainConfig) -> list[Setting]:
    """Every key ``--set`` accepts for ``cfg`` (a preset), in declaration order: the
    leaf fields of :class:`TrainConfig` and its sections, and ``env.config.<field>``
    for each field of ``cfg.env.name``'s config dataclass."""
    out: list[Setting] = []

    def walk(node: Any, default: Any, prefix: str) -> None:
        docs = field_docs(type(node))
        for f in dataclasses.fields(node):
            key, value, base = f"{prefix}{f.name}", getattr(node, f.name), getattr(default, f.name)
            if dataclasses.is_dataclass(value):
                walk(value, base, f"{key}.")
            elif key == "env.config":
                out.extend(_env_settings(cfg.env.name, value, key))
            elif key in ("env.train_config", "env.value_config"):  # on top of env.config
                out.extend(_env_settings(cfg.env.name, {**cfg.env.config, **value}, key))
            else:
                out.append(Setting(key, value, base, docs.get(f.name, "")))

    walk(cfg, TrainConfig(), "")
    return out


def _env_settings(env_name: str, overrides: Mapping[str, Any], prefix: str) -> list[Setting]:
    config_cls = env_config_class(env_name)
    if config_cls is None:
        return []
    docs, defaults = field_docs(config_cls), config_cls()
    return [Setting(f"{prefix}.{f.name}", overrides.get(f.name, getattr(defaults, f.name)),
                    getattr(defaults, f.name), docs.get(f.name, ""))
            for f in dataclasses.fields(config_cls)]


# ----------------------------------------------------------------------------- overrides


def replace(cfg: Any, **updates: Any) -> Any:
    """``dataclasses.replace`` with dotted keys into nested configs and mappings.

    Example: ``replace(cfg, **{"ppo.lr": 3e-4, "env.config.wrap": False})``.

    Raises:
        KeyError: a key names no field.
    """
    nested: dict[str, dict[str, Any]] = {}
    direct: dict[str, Any] = {}
    for key, value in updates.items():
        head, _, rest = key.partition(".")
        (nested.setdefault(head, {}).__setitem__(rest, value) if rest
         else direct.__setitem__(head, value))
    for head, sub in nested.items():
        current = _get(cfg, head)
        if dataclasses.is_dataclass(current):
            direct[head] = replace(current, **sub)
        elif isinstance(current, Mapping):
            merged = dict(current)
            for k, v in sub.items():
                if "." in k:
                    raise KeyError(f"{head}.{k}: mappings take one level of keys")
                merged[k] = v
            direct[head] = merged
        else:
            raise KeyError(f"{head!r} is not a config section")
    if dataclasses.is_dataclass(cfg):
        names = {f.name for f in dataclasses.fields(cfg)}
        unknown = set(direct) - names
        if unknown:
            raise KeyError(f"{type(cfg).__name__} has no field(s) {sorted(unknown)}")
        return dataclasses.replace(cfg, **direct)
    return {**cfg, **direct}


def _get(cfg: Any, name: str) -> Any:
    if dataclasses.is_dataclass(cfg):
        if name not in {f.name for f in dataclasses.fields(cfg)}:
            raise KeyError(f"{type(cfg).__name__} has no field {name!r}")
        return getattr(cfg, name)
    return cfg.get(name, {})


def parse_value(text: str, like: Any) -> Any:
    """Parse ``text`` to the type of ``like`` (the value it replaces).

    bool: ``true/false/1/0/yes/no``; int: also ``3e6``; tuple: ``128,128`` or ``(128, 128)``
    (of ints, or of names such as ``room_0_1,room_0_2``);
    str: as is; anything else (None, a new mapping entry): a Python literal, else the string.
    """
    if isinstance(like, bool):
        low = text.strip().lower()
        if low not in ("true", "false", "1", "0", "yes", "no"):
            raise ValueError(f"expected a boolean, got {text!r}")
        return low in ("true", "1", "yes")
    if isinstance(like, int):
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"expected an integer, got {text!r}") from None
        if not math.isfinite(value) or value != int(value):
            raise ValueError(f"expected an integer, got {text!r}")
        return int(value)
    if isinstance(like, float):
        try:
            return float(text)
        except ValueError:
            raise ValueError(f"expected a number, got {text!r}") from None
    if isinstance(like, tuple) and like and isinstance(like[0], tuple):
        try:  # pairs, e.g. ``(0,0),(1,1)``
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            raise ValueError(f"expected a tuple of tuples such as (0,0),(1,1), got {text!r}"
                             ) from None
        if isinstance(value, (tuple, list)) and not any(isinstance(x, (tuple, list))
                                                        for x in value):
            value = (value,)  # one pair, as ``(0, 0)`` prints
        return tuple(tuple(x) if isinstance(x, (tuple, list)) else x for x in value)
    if isinstance(like, tuple):
        body = text.strip().strip("()[]")
        items = [x.strip().strip("'\"") for x in body.split(",") if x.strip()]
        if like and all(isinstance(x, str) for x in like) or not all(
                x.lstrip("-").isdigit() for x in items):
            return tuple(items)
        return tuple(int(x) for x in items)
    if isinstance(like, str):
        return text
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        low = text.strip().lower()
        return {"true": True, "false": False, "none": None}.get(low, text)


def apply_overrides(cfg: TrainConfig, overrides: Iterable[str]) -> TrainConfig:
    """Apply ``key=value`` strings (dotted keys), parsing each value like the field it sets."""
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep:
            raise ValueError(f"override {item!r} is not key=value")
        node: Any = cfg
        for part in key.split(".")[:-1]:
            node = _get(node, part)
        last = key.split(".")[-1]
        like = node.get(last) if isinstance(node, Mapping) else _get(node, last)
        if text.strip().lower() == "none" and _admits_none(node, last):
            cfg = replace(cfg, **{key: None})
            continue
        cfg = replace(cfg, **{key: parse_value(text, like)})
    return cfg


def _admits_none(node: Any, name: str) -> bool:
    """Whether dataclass ``node``'s field ``name`` is declared ``X | None`` (``--set
    env.goal_dim=none`` unsets a preset's value)."""
    import types
    import typing

    if not dataclasses.is_dataclass(node):
        return False
    hint = typing.get_type_hints(type(node)).get(name)
    return (typing.get_origin(hint) in (typing.Union, types.UnionType)
            and type(None) in typing.get_args(hint))


def to_dict(cfg: Any) -> dict[str, Any]:
    """JSON-friendly nested dict (tuples become lists)."""
    return dataclasses.asdict(cfg, dict_factory=lambda kv: {k: _plain(v) for k, v in kv})


def _plain(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    if isinstance(v, Mapping):
        return {k: _plain(x) for k, x in v.items()}
    return v
