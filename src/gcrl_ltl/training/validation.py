"""Checks of user-given values at the boundary, before anything heavy starts.

Every failure is a :class:`ConfigError` whose message is one line naming the
option, the value and what is allowed (``ppo.gamma = 2.0: must be in (0, 1]``),
so the CLI can print it as is.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any


class ConfigError(ValueError):
    """A configuration value or option is out of its allowed range (one-line message)."""


Rule = tuple[Callable[[Any], bool], str]
"""``(predicate, what is allowed)``."""


def positive() -> Rule:
    return (lambda v: v > 0, "must be > 0")


def at_least(lo: float) -> Rule:
    return (lambda v: v >= lo, f"must be >= {lo}")


def unit_interval(open_low: bool = False) -> Rule:
    if open_low:
        return (lambda v: 0 < v <= 1, "must be in (0, 1]")
    return (lambda v: 0 <= v <= 1, "must be in [0, 1]")


def one_of(*choices: str) -> Rule:
    return (lambda v: v in choices, f"must be one of {', '.join(choices)}")


def widths() -> Rule:
    return (lambda v: len(v) > 0 and all(int(w) > 0 for w in v),
            "must be one or more positive widths, e.g. 256,256")


def check_value(name: str, value: Any, rule: Rule) -> None:
    """Raise :class:`ConfigError` unless ``rule`` accepts ``value`` (finite numbers only)."""
    ok, allowed = rule
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{name} = {value}: must be a finite number")
    try:
        accepted = bool(ok(value))
    except (TypeError, ValueError):
        accepted = False
    if not accepted:
        raise ConfigError(f"{name} = {value!r}: {allowed}")


def check_dataclass(cfg: Any, rules: Mapping[str, Rule], prefix: str = "") -> None:
    """Check every field of a (nested) config dataclass.

    Float fields must be finite everywhere; ``rules`` maps dotted field names
    (``"ppo.gamma"``) to the rule they must obey.
    """
    for f in dataclasses.fields(cfg):
        name = f"{prefix}{f.name}"
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            check_dataclass(value, rules, f"{name}.")
            continue
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{name} = {value}: must be a finite number")
        if name in rules:
            check_value(name, value, rules[name])


def check_writable_dir(name: str, directory: str | os.PathLike) -> Path:
    """The directory (created if missing) must accept new files; returns it."""
    path = Path(directory)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"{name} = {str(path)!r}: cannot write there ({e.strerror})") from None
    return path


def check_writable_file(name: str, file: str | os.PathLike) -> Path:
    """The file's folder must accept new files (checked before a long run writes it)."""
    path = Path(file)
    check_writable_dir(name, path.parent if str(path.parent) else ".")
    if path.is_dir():
        raise ConfigError(f"{name} = {str(path)!r}: is a directory, expected a file name")
    return path
