"""``gcrl-ltl config PRESET|ENV``: every key ``gcrl-ltl train --set`` accepts.

The keys, values, defaults and descriptions come from the config dataclasses
themselves (:func:`gcrl_ltl.training.config.settings`: the fields of
:class:`~gcrl_ltl.training.config.TrainConfig`, its sections and the environment's config
class, with their attribute docstrings), so this listing cannot drift from them.
"""

from __future__ import annotations

import argparse
import textwrap
from typing import Any

from gcrl_ltl.commands.cli import CommandError, Handler


def format_value(value: Any) -> str:
    """A value as ``--set`` writes it: ``256,128``, ``true``, ``none``, ``3e-4``."""
    if isinstance(value, bool):
        return str(value).lower()
    if value is None:
        return "none"
    if isinstance(value, tuple | list):
        return ",".join(map(str, value)) if value else "()"
    return str(value)


def describe(name: str, width: int = 88) -> str:
    """The listing of a preset (or of an environment's default preset)."""
    from gcrl_ltl.training import config as C

    known = C.presets()
    preset = name if name in known else None
    if preset is None:
        import envs_mjx

        if name not in envs_mjx.names():
            raise ValueError(f"{name!r} is neither a preset ({', '.join(known)}) nor an "
                             f"environment ({', '.join(envs_mjx.names())})")
        preset = C.default_preset(name)
    env = known[preset]
    cfg = C.get_preset(preset, env)
    lines = [f"# preset {preset} of {env}: gcrl-ltl train {env} --preset {preset} "
             f"--set KEY=VALUE ...",
             "# KEY = value in this preset  [default, where the preset changes it]"]
    for s in C.settings(cfg):
        if s.key == "env.name":
            continue  # chosen by the ENV argument of train
        changed = "" if s.value == s.default else f"  [default {format_value(s.default)}]"
        lines.append(f"{s.key} = {format_value(s.value)}{changed}")
        lines += textwrap.wrap(s.doc, width, initial_indent="    ", subsequent_indent="    ")
    return "\n".join(lines)


def configure_config(parser: argparse.ArgumentParser) -> Handler:
    """Arguments of ``gcrl-ltl config``."""
    import envs_mjx
    from gcrl_ltl.training.config import presets

    parser.add_argument("name", metavar="PRESET|ENV",
                        help=f"a preset ({', '.join(presets())}) or an environment "
                             f"({', '.join(envs_mjx.names())}: its default preset)")

    def handler(args: argparse.Namespace) -> int:
        try:
            print(describe(args.name))
        except ValueError as e:
            raise CommandError(str(e)) from None
        return 0

    return handler
