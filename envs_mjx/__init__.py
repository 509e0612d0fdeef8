"""Vectorisable environments: LetterWorld (plain JAX) and the MuJoCo-MJX envs.

An environment is one module plus one line in `_REGISTRY`: the module defines
the `brax.envs.base.Env` class and, at its end, `SPEC`, an
`envs_mjx.spec.EnvSpec` that declares everything the rest of the project needs
to know about it (training presets, the LTL agent's settings, its primitive
skills, how to draw it, its task families and evaluation suites). Nothing else
names an environment.

Importing this package is cheap: an environment's module (and with it Brax and
MuJoCo) is imported only when the environment is asked for.

    import envs_mjx
    env = envs_mjx.make("letters", wrap=False)
    envs_mjx.spec("zones").agent.sigma

`make` also registers the class with `brax.envs.register_environment`, so that
`brax.envs.get_environment(name, **overrides)` works afterwards;
`register_all()` registers every environment at once.
"""

from __future__ import annotations

import importlib
from typing import Any

from envs_mjx import _quiet
from envs_mjx.spec import EnvSpec

_quiet.install()

# name -> "module:Class"; each class takes `(config=None, **overrides)` and its module
# defines `SPEC`.
_REGISTRY: dict[str, str] = {
    "letters": "envs_mjx.letters:LetterWorld",
    "zones": "envs_mjx.zones:ZoneEnv",
    "ant16rooms": "envs_mjx.ant16rooms:Ant16Rooms",
}


def names() -> tuple[str, ...]:
    """Names of the registered environments."""
    return tuple(_REGISTRY)


def _check(name: str) -> tuple[str, str]:
    if name not in _REGISTRY:
        raise ValueError(f"unknown environment {name!r}; known: {', '.join(_REGISTRY)}")
    module_name, class_name = _REGISTRY[name].split(":")
    return module_name, class_name


def spec(name: str) -> EnvSpec:
    """The `EnvSpec` of an environment (imports its module).

    Raises:
      ValueError: unknown name.
    """
    module_name, _ = _check(name)
    return importlib.import_module(module_name).SPEC


def specs() -> tuple[EnvSpec, ...]:
    """Every registered environment's spec, in registry order."""
    return tuple(spec(name) for name in _REGISTRY)


def env_class(name: str) -> type:
    """Imports and returns an environment class, registering it with Brax.

    Args:
      name: a name from `names()`.

    Raises:
      ValueError: unknown name.
    """
    module_name, class_name = _check(name)
    cls = getattr(importlib.import_module(module_name), class_name)
    from brax import envs as brax_envs

    brax_envs.register_environment(name, cls)
    return cls


def make(name: str, **overrides: Any):
    """Builds an environment by name.

    Args:
      name: a name from `names()`.
      **overrides: fields of the environment's config dataclass.

    Returns:
      The `brax.envs.base.Env` instance.
    """
    return env_class(name)(**overrides)


def register_all() -> None:
    """Registers every environment with `brax.envs.register_environment`."""
    for name in _REGISTRY:
        env_class(name)
