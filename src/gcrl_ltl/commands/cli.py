"""The ``gcrl-ltl`` command line.

Subcommands are listed in :data:`COMMANDS` as :class:`Command` entries that
name a ``"module:function"`` target. Only the target of the subcommand being
run is imported, so ``gcrl-ltl translate`` and ``gcrl-ltl plan`` start fast
and never import JAX. A target has the signature::

    def configure(parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]

It adds the subcommand's arguments to ``parser`` and returns the handler that
runs it (its return value is the exit status). Every error is one line on
stderr, never a traceback: a usage error (bad option value, bad formula,
unknown proposition, unknown ``--set`` key, ...) exits with status 2 — argparse's
own errors included — and is raised by a handler as :class:`CommandError`; a
failure of a valid command (a damaged checkpoint, a diverged training run) exits
with status 1 and is raised as :class:`CommandFailed`. ``--help`` shows every
option's default.

To add a subcommand, write ``configure`` in its own module and add one line
to :data:`COMMANDS`, as ``train``, ``eval`` and ``run`` do (:mod:`gcrl_ltl.commands.agent_cli`).
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gcrl_ltl import __version__

Handler = Callable[[argparse.Namespace], int]


class CommandError(Exception):
    """A usage error: printed as one line on stderr, exit status 2."""

    status = 2


class CommandFailed(CommandError):
    """A valid command that failed (damaged input file, diverged run): one line, status 1."""

    status = 1


class HelpFormatter(argparse.HelpFormatter):
    """Appends ``(default: X)`` to every option whose help does not state its default."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if ("default" in text or default is None or default is False
                or default is argparse.SUPPRESS or default == []
                or not (action.option_strings or action.nargs in ("?", "*"))):
            return text
        return f"{text} (default: %(default)s)".lstrip()


class ArgumentParser(argparse.ArgumentParser):
    """argparse with one-line errors (``PROG: error: MESSAGE (see PROG --help)``, status 2)
    and the defaults in ``--help``."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# ----------------------------------------------------------------------------- argument types


MAX_SEED = 2**32 - 1
"""Largest ``--seed`` (JAX and NumPy seeds are taken as 32-bit words)."""
FLOAT32_TINY = 1.1754944e-38
"""Smallest normal float32: the agent computes in float32, where less is 0."""


def integer(low: int, high: int | None = None) -> Callable[[str], int]:
    """argparse type: an integer ``>= low`` (and ``<= high``); ``3e6`` accepted."""
    allowed = f">= {low}" if high is None else f"in {low}..{high}"
    def parse(text: str) -> int:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if (not math.isfinite(value) or value != int(value) or value < low
                or (high is not None and value > high)):
            raise argparse.ArgumentTypeError(f"expected an integer {allowed}, got {text!r}")
        return int(value)
    return parse


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def fraction(text: str) -> float:
    """argparse type: a number in (0, 1] (at least the smallest normal float32)."""
    value = _number(text)
    if not FLOAT32_TINY <= value <= 1.0:  # also refuses nan
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}")
    return value


def non_negative(text: str) -> float:
    """argparse type: a finite number ``>= 0``."""
    value = _number(text)
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return value


def positive(text: str) -> float:
    """argparse type: a finite number ``> 0``."""
    value = _number(text)
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


@dataclass(frozen=True)
class Command:
    """A subcommand: its name, a one-line help and its ``"module:function"`` target."""

    name: str
    help: str
    target: str

    def load(self) -> Callable[[argparse.ArgumentParser], Handler]:
        """Import the target (only called for the subcommand being run)."""
        module, _, function = self.target.partition(":")
        return getattr(importlib.import_module(module), function)


COMMANDS: tuple[Command, ...] = (
    Command("translate", "translate an LTL formula into a Büchi automaton",
            "gcrl_ltl.commands.cli:configure_translate"),
    Command("plan", "print the least-cost accepting lasso of a formula (uniform values)",
            "gcrl_ltl.commands.cli:configure_plan"),
    Command("train", "train a goal-conditioned agent on an environment",
            "gcrl_ltl.commands.agent_cli:configure_train"),
    Command("eval", "evaluate an agent on the paper's task suites",
            "gcrl_ltl.commands.agent_cli:configure_eval"),
    Command("run", "run an agent on one LTL formula", "gcrl_ltl.commands.agent_cli:configure_run"),
    Command("config", "list every training setting --set accepts, with its default and "
                      "meaning", "gcrl_ltl.commands.config_cli:configure_config"),
)


def _props(text: str | None) -> tuple[str, ...] | None:
    return None if text is None else tuple(p.strip() for p in text.split(",") if p.strip())


def planner_errors() -> tuple[type[Exception], ...]:
    """The planner's user errors (bad syntax, unknown proposition, unsatisfiable, ...)."""
    from planner.errors import LTLSyntaxError, PlanningError

    return (LTLSyntaxError, PlanningError)


def configure_translate(parser: argparse.ArgumentParser) -> Handler:
    """Arguments of ``gcrl-ltl translate``."""
    parser.add_argument("formula", nargs="?",
                        help="LTL formula in Spot's syntax, e.g. 'GF(y & XF w) & G!r'; "
                             "'-' reads formulas from stdin, one per line")
    parser.add_argument("-F", "--file", metavar="FILE",
                        help="read formulas from FILE, one per line ('-': stdin; blank "
                             "lines and lines starting with # are skipped)")
    parser.add_argument("--props", help="comma-separated proposition order (default: sorted)")
    fmt = parser.add_mutually_exclusive_group()
    fmt.add_argument("--hoa", dest="format", action="store_const", const="hoa",
                     help="HOA v1 on stdout (the default; one automaton per formula)")
    fmt.add_argument("--dot", dest="format", action="store_const", const="dot",
                     help="Graphviz DOT on stdout")
    fmt.add_argument("--summary", dest="format", action="store_const", const="summary",
                     help="a short human-readable listing")
    parser.set_defaults(format="hoa")
    return run_translate


def _formula_lines(args: argparse.Namespace) -> list[tuple[str, str]]:
    """``(where, text)`` of the formulas to translate: the argument, or the lines
    of ``-F FILE`` / stdin (``where`` is ``FILE:LINE`` for messages)."""
    if args.file is not None and args.formula is not None:
        raise CommandError("give a formula or -F FILE, not both")
    source = args.file if args.file is not None else args.formula
    if source is None:
        raise CommandError("give a formula, '-' or -F FILE")
    if args.file is None and source != "-":
        return [("", source)]
    name = "<stdin>" if source == "-" else source
    try:
        text = sys.stdin.read() if source == "-" else _read(source)
    except OSError as e:
        raise CommandError(f"cannot read {source}: {e.strerror or e}") from None
    lines = [(f"{name}:{i}: ", line.strip()) for i, line in enumerate(text.splitlines(), 1)]
    lines = [(where, line) for where, line in lines if line and not line.startswith("#")]
    if not lines:
        raise CommandError(f"no formula in {name}")
    return lines


def _read(path: str) -> str:
    """The text of a file; one that is not UTF-8 text is a usage error."""
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read()
    except UnicodeDecodeError as e:
        raise CommandError(f"cannot read {path}: not UTF-8 text (byte {e.start})") from None


def run_translate(args: argparse.Namespace) -> int:
    """Print the automaton of each formula (of ``args.formula`` or of ``-F FILE``)."""
    from planner.automata import to_dot, to_hoa, translate
    from planner.automata.cube import cube_to_string
    from planner.errors import PlannerError
    from planner.formulas import parse, to_string

    done = []
    for where, text in _formula_lines(args):
        try:
            f = parse(text)
            done.append((f, translate(f, _props(args.props))))
        except PlannerError as e:
            raise CommandError(f"{where}{e}") from None
    for i, (f, b) in enumerate(done):
        if args.format == "hoa":
            print(to_hoa(b, name=to_string(f)), end="")
        elif args.format == "dot":
            print(to_dot(b), end="")
        else:
            if i:
                print()
            print(f"formula: {to_string(f)}")
            print(f"props: {', '.join(b.props) or '(none)'}")
            print(f"states: {b.n_states}, initial: {b.init}, "
                  f"accepting: {', '.join(map(str, sorted(b.accepting))) or '(none)'}")
            for e in b.edges:
                print(f"  {e.src} -> {e.dst}  [{cube_to_string((e.pos, e.neg), b.props)}]")
    return 0


def configure_plan(parser: argparse.ArgumentParser) -> Handler:
    """Arguments of ``gcrl-ltl plan``."""
    parser.add_argument("formula", nargs="?", help="LTL formula in Spot's syntax")
    parser.add_argument("--hoa", metavar="FILE",
                        help="plan on the automaton of FILE instead of a formula (HOA v1, "
                             "Büchi or generalised Büchi, e.g. Spot's output; '-': stdin)")
    parser.add_argument("--props", help="comma-separated known propositions (default: "
                                        "the formula's, sorted, or the automaton's)")
    parser.add_argument("--exclusive", action="store_true",
                        help="at most one proposition holds at a time (zones, rooms)")
    parser.add_argument("--omega", type=non_negative, default=5.0,
                        help="weight of the cycle in the lasso cost, a finite number >= 0 "
                             "(default: 5)")
    return run_plan


def run_plan(args: argparse.Namespace) -> int:
    """Print the least-cost lasso of ``args.formula`` (or of the ``--hoa`` automaton)
    under uniform values."""
    from planner.automata import from_hoa
    from planner.errors import PlannerError
    from planner.planning import planner_for

    if (args.formula is None) == (args.hoa is None):
        raise CommandError("give a formula or --hoa FILE (one of them)")
    try:
        if args.hoa is not None:
            try:
                text = sys.stdin.read() if args.hoa == "-" else _read(args.hoa)
            except OSError as e:
                raise CommandError(f"cannot read {args.hoa}: {e.strerror or e}") from None
            spec = from_hoa(text)
        else:
            spec = args.formula
        p = planner_for(spec, _props(args.props), exclusive=args.exclusive,
                        omega=args.omega).plan()
    except PlannerError as e:
        where = f"{args.hoa}: " if args.hoa is not None else ""
        raise CommandError(f"{where}{e}") from None
    print(f"formula: {args.formula}" if args.hoa is None else f"automaton: {args.hoa}")
    print(f"props: {', '.join(p.props) or '(none)'}")
    print(p.describe())
    return 0


def _chosen(argv: Sequence[str]) -> str | None:
    """The subcommand named on the command line (the first non-option word)."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv: Sequence[str] = ()) -> argparse.ArgumentParser:
    """The parser; only the subcommand named in ``argv`` gets its arguments (and import)."""
    parser = ArgumentParser(
        prog="gcrl-ltl",
        description="Instruct goal-conditioned RL agents with LTL formulas.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    chosen = _chosen(argv)
    for cmd in COMMANDS:
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help)
        if cmd.name == chosen:
            p.set_defaults(handler=cmd.load()(p))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gcrl-ltl`` console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except CommandError as e:
        print(f"gcrl-ltl {args.command}: error: {e}", file=sys.stderr)
        return e.status


if __name__ == "__main__":  # `python -m gcrl_ltl.commands.cli`: use the importable module's classes
    from gcrl_ltl.commands.cli import main as _main

    sys.exit(_main())
