"""The ``gcrl-ltl`` command line.

Subcommands are listed in :data:`COMMANDS` as :class:`Command` entries that
name a ``"module:function"`` target. Only the target of the subcommand being
run is imported, so ``gcrl-ltl translate`` and ``gcrl-ltl plan`` start fast
and never import JAX. A target has the signature::

    def configure(parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]

It adds the subcommand's arguments to ``parser`` and returns the handler that
runs it (its return value is the exit status). A handler reports a user error
(bad formula, unknown proposition, ...) by raising :class:`CommandError`,
which prints one line on stderr and exits with status 2.

To add a subcommand, write ``configure`` in its own module and add one line
to :data:`COMMANDS`, as ``train``, ``eval`` and ``run`` do (:mod:`gcrl_ltl.agent_cli`).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gcrl_ltl import __version__

Handler = Callable[[argparse.Namespace], int]


class CommandError(Exception):
    """A user error: printed as one line on stderr, exit status 2."""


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
            "gcrl_ltl.cli:configure_translate"),
    Command("plan", "print the least-cost accepting lasso of a formula (uniform values)",
            "gcrl_ltl.cli:configure_plan"),
    Command("train", "train a goal-conditioned agent on an environment",
            "gcrl_ltl.agent_cli:configure_train"),
    Command("eval", "evaluate an agent on the paper's task suites",
            "gcrl_ltl.agent_cli:configure_eval"),
    Command("run", "run an agent on one LTL formula", "gcrl_ltl.agent_cli:configure_run"),
)


def _props(text: str | None) -> tuple[str, ...] | None:
    return None if text is None else tuple(p.strip() for p in text.split(",") if p.strip())


def planner_errors() -> tuple[type[Exception], ...]:
    """The planner's user errors (bad syntax, unknown proposition, unsatisfiable, ...)."""
    from planner.errors import LTLSyntaxError, PlanningError

    return (LTLSyntaxError, PlanningError)


def configure_translate(parser: argparse.ArgumentParser) -> Handler:
    """Arguments of ``gcrl-ltl translate``."""
    parser.add_argument("formula", help="LTL formula in Spot's syntax, e.g. 'GF(y & XF w) & G!r'")
    parser.add_argument("--props", help="comma-separated proposition order (default: sorted)")
    fmt = parser.add_mutually_exclusive_group()
    fmt.add_argument("--hoa", dest="format", action="store_const", const="hoa",
                     help="HOA v1 on stdout (the default)")
    fmt.add_argument("--dot", dest="format", action="store_const", const="dot",
                     help="Graphviz DOT on stdout")
    fmt.add_argument("--summary", dest="format", action="store_const", const="summary",
                     help="a short human-readable listing")
    parser.set_defaults(format="hoa")
    return run_translate


def run_translate(args: argparse.Namespace) -> int:
    """Print the automaton of ``args.formula``."""
    from planner.automata import to_dot, to_hoa, translate
    from planner.automata.cube import cube_to_string
    from planner.formulas import parse, to_string

    try:
        f = parse(args.formula)
        b = translate(f, _props(args.props))
    except planner_errors() as e:
        raise CommandError(str(e)) from None
    if args.format == "hoa":
        print(to_hoa(b, name=to_string(f)), end="")
    elif args.format == "dot":
        print(to_dot(b), end="")
    else:
        print(f"formula: {to_string(f)}")
        print(f"props: {', '.join(b.props) or '(none)'}")
        print(f"states: {b.n_states}, initial: {b.init}, "
              f"accepting: {', '.join(map(str, sorted(b.accepting))) or '(none)'}")
        for e in b.edges:
            print(f"  {e.src} -> {e.dst}  [{cube_to_string((e.pos, e.neg), b.props)}]")
    return 0


def configure_plan(parser: argparse.ArgumentParser) -> Handler:
    """Arguments of ``gcrl-ltl plan``."""
    parser.add_argument("formula", help="LTL formula in Spot's syntax")
    parser.add_argument("--props", help="comma-separated known propositions (default: "
                                        "the formula's, sorted)")
    parser.add_argument("--exclusive", action="store_true",
                        help="at most one proposition holds at a time (zones, rooms)")
    parser.add_argument("--omega", type=float, default=5.0,
                        help="weight of the cycle in the lasso cost (default: 5)")
    return run_plan


def run_plan(args: argparse.Namespace) -> int:
    """Print the least-cost lasso of ``args.formula`` under uniform values."""
    from planner.planning import planner_for

    try:
        p = planner_for(args.formula, _props(args.props), exclusive=args.exclusive,
                    omega=args.omega).plan()
    except planner_errors() as e:
        raise CommandError(str(e)) from None
    print(f"formula: {args.formula}")
    print(f"props: {', '.join(p.props) or '(none)'}")
    print(p.describe())
    return 0


def _chosen(argv: Sequence[str]) -> str | None:
    """The subcommand named on the command line (the first non-option word)."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv: Sequence[str] = ()) -> argparse.ArgumentParser:
    """The parser; only the subcommand named in ``argv`` gets its arguments (and import)."""
    parser = argparse.ArgumentParser(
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
        return 2


if __name__ == "__main__":  # `python -m gcrl_ltl.cli`: use the importable module's classes
    from gcrl_ltl.cli import main as _main

    sys.exit(_main())
