"""``gcrl-ltl train | eval | run``: the subcommands that need JAX.

Imported only when one of them runs (see :mod:`gcrl_ltl.commands.cli`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from gcrl_ltl.commands import run_report
from gcrl_ltl.commands.cli import (
    MAX_SEED,
    CommandError,
    CommandFailed,
    Handler,
    fraction,
    integer,
    planner_errors,
    positive,
)

MAX_EPISODES = 10**8
"""Largest ``--episodes``: the per-episode results of a run (~50 bytes each) stay in
memory, the rest is done in batches."""
MAX_TIMEOUT = 10**6
"""Largest ``--timeout`` (env steps per episode)."""
STEPS_PER_BATCH = 4096 * 1001
"""Env steps (episodes x steps) one batch of ``gcrl-ltl run`` holds at most: the traces
and positions of the batch it keeps (~20 bytes a step) stay under 100 MB."""

_AGENT_HELP = "a shipped checkpoint name (the environment's name) or a .npz path"


def _writable(option: str, path: str) -> None:
    from gcrl_ltl.training.validation import ConfigError, check_writable_file

    try:
        check_writable_file(option, path)
    except ConfigError as e:
        raise CommandError(str(e)) from None


def _load_agent(name: str, **acting: Any):
    """The agent of a checkpoint, with the acting settings given (``primitive_temperature``,
    ``unstick``, ``brace`` of :meth:`LTLAgent.load`; :func:`_acting`); a missing one, a
    temperature for an agent without primitives or a brace for an env without a posture
    is a usage error (exit 2), a damaged or inconsistent file a failure (exit 1). Turns
    on the persistent compilation cache (:mod:`gcrl_ltl.training.compile_cache`) for the
    rollout that follows."""
    from gcrl_ltl.acting import agent_envs
    from gcrl_ltl.acting.agent import LTLAgent
    from gcrl_ltl.training import compile_cache
    from gcrl_ltl.training.checkpoint import CheckpointMismatchError

    compile_cache.enable()

    try:
        path = agent_envs.resolve(name)
        if path.stem != Path(name).stem:  # an env's name stood for its shipped agent
            print(f"agent: {path.stem}, the shipped agent of {name}")
        return LTLAgent.load(str(path), **acting)
    except CheckpointMismatchError as e:
        raise CommandFailed(str(e)) from None
    except (FileNotFoundError, ValueError) as e:
        raise CommandError(str(e)) from None


def _common_run_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=integer(0, MAX_SEED), default=0,
                        help="seed of layouts and tasks (default: 0)")
    parser.add_argument("--sigma", type=fraction,
                        help="danger threshold σ in (0, 1] (default: the env's)")
    parser.add_argument("--replan-every", type=integer(0), metavar="H",
                        help="replan every episode from its current state every H steps "
                             "(0: plan once; default: the env's AgentSettings.replan_every)")
    parser.add_argument("--random-path", action="store_true",
                        help="follow a random accepting lasso (ablation)")
    parser.add_argument("--primitive-temperature", type=positive, metavar="T",
                        help="agents over primitive skills (ZoneEnv, the Ant): act them at "
                             "action scale T (default: the agent's own)")
    parser.add_argument("--unstick", type=_rule("unstick"), metavar="W,D[,T]|off",
                        help="draw actions from softmax(score / T) where the agent moved less "
                             "than D in the last W steps on its way to a target (T: default "
                             "100, nearly uniform; 1 draws from the policy); off: never "
                             "(default: the env's AgentSettings.unstick)")
    parser.add_argument("--brace", type=_rule("brace"), metavar="UP,Z|off",
                        help="send zero torques while the body tips (its up axis' z below "
                             "UP) or rises (height above Z); off: never (default: the "
                             "env's AgentSettings.brace)")


def _acting(args: argparse.Namespace) -> dict[str, Any]:
    """The acting settings given on the command line (``--primitive-temperature``,
    ``--unstick``, ``--brace``), as :meth:`LTLAgent.load`'s keywords."""
    given = {"primitive_temperature": args.primitive_temperature,
             "unstick": args.unstick, "brace": args.brace}
    return {k: v for k, v in given.items() if v is not None}


def _rule(name: str) -> Callable[[str], Any]:
    """An argparse type of acting rule ``name``'s pair, parsed by
    ``agent_envs.RULE_PARSERS[name]`` (imported when the option is read)."""
    def parse(text: str) -> Any:
        from gcrl_ltl.acting import agent_envs

        try:
            return agent_envs.RULE_PARSERS[name](text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    return parse


def _batch_size(agent, args: argparse.Namespace) -> int:
    """Episodes per batch: 4096, fewer for long episodes (:data:`STEPS_PER_BATCH`)."""
    steps = (args.timeout or agent.setup.timeout) + 1
    return max(1, min(4096, STEPS_PER_BATCH // steps))


def _run_kwargs(args: argparse.Namespace) -> dict:
    return {"sigma": args.sigma, "replan_every": args.replan_every,
            "random_path": args.random_path}


def configure_train(parser: argparse.ArgumentParser) -> Handler:
    """Arguments of ``gcrl-ltl train``."""
    import envs_mjx
    from gcrl_ltl.training.config import presets

    by_env = {n: [p for p, e in presets().items() if e == n] for n in envs_mjx.names()}
    parser.add_argument("env", nargs="?", choices=envs_mjx.names(), metavar="ENV",
                        help="environment (required): " + "; ".join(
                            f"{n} (presets {', '.join(p)})" for n, p in by_env.items()))
    parser.add_argument("--preset", default=None,
                        help="config preset: " + "; ".join(
                            f"{', '.join(p)} for {n}" for n, p in by_env.items())
                        + " (default: the env's first)")
    parser.add_argument("--set", dest="overrides", action="extend", nargs="+", default=[],
                        metavar="KEY=VALUE",
                        help="override config fields, e.g. --set ppo.lr=3e-4 ppo.epochs=4 "
                             "(several after one --set, or --set repeated); "
                             "'gcrl-ltl config PRESET' lists every key with its default")
    parser.add_argument("--out", default="runs",
                        help="output directory; never checkpoints/ unless named (default: runs)")
    parser.add_argument("--name", default=None, help="checkpoint name (default: ENV)")
    parser.add_argument("--resume", action="store_true", help="continue from the last save")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bars: a plain line a minute instead (for logs)")
    parser.add_argument("--logdir", help="write TensorBoard scalars of every update there")
    parser.add_argument("--max-seconds", type=positive, default=None, metavar="S",
                        help="time box: after S seconds of updates the agent trained so far "
                             "is finished and saved, its sidecar says where it stopped "
                             "(default: no limit)")
    parser.add_argument("--skills", action="store_true",
                        help="train the env's primitive skills (its SkillSpec) instead of the "
                             "agent; --set takes ppo.FIELD=VALUE; writes <out>/<skills name>")

    def handler(args: argparse.Namespace) -> int:
        from gcrl_ltl.training.checkpoint import CorruptCheckpointError
        from gcrl_ltl.training.train import LINES, TrainingDivergedError, train_goal_conditioned

        if args.env is None:  # optional only to say why it is missing
            raise CommandError(_missing_env(args.overrides))
        if args.skills:
            return _train_skills(args)

        _check_overrides(args.env, args.preset, args.overrides, Path(args.out))
        try:
            path = train_goal_conditioned(args.env, args.preset, args.overrides,
                                          Path(args.out), resume=args.resume,
                                          progress=LINES if args.no_progress else True,
                                          name=args.name,
                                          logdir=args.logdir, max_seconds=args.max_seconds)
        except CorruptCheckpointError as e:  # the training state to resume from
            raise CommandFailed(str(e)) from None
        except KeyError as e:
            raise CommandError(str(e.args[0]) if e.args else str(e)) from None
        except ValueError as e:
            raise CommandError(str(e)) from None
        except TrainingDivergedError as e:
            print(f"gcrl-ltl train: {e}", file=sys.stderr)
            return 1
        print(f"checkpoint: {path}")
        if path.suffix == ".npz":
            from gcrl_ltl.training.checkpoint import read_metadata

            evaluation = read_metadata(path).get("evaluation")
            if evaluation:
                print(f"evaluation: {evaluation}")
        return 0

    return handler


def _missing_env(overrides: list[str]) -> str:
    """The one line for a ``gcrl-ltl train`` without ENV: ``--set`` takes every word after
    it, so an ENV written after ``--set`` is read as a setting."""
    import envs_mjx

    taken = [o for o in overrides if o in envs_mjx.names()]
    if taken:
        return (f"ENV {taken[0]!r} was read as a --set item: write it before --set "
                f"(gcrl-ltl train {taken[0]} --set KEY=VALUE ...)")
    return "the following arguments are required: ENV"


def _check_overrides(env: str, preset: str | None, overrides: list[str],
                     out: Path | None = None) -> None:
    """Each ``--set KEY=VALUE`` must name a key of :func:`gcrl_ltl.training.config.settings` and
    parse as that field's type; the whole configuration must then validate. One line
    naming the item otherwise (checked before the trainer builds anything)."""
    import difflib

    from gcrl_ltl.training import config as C

    try:
        cfg = C.get_preset(preset or C.default_preset(env), env)
    except ValueError as e:
        raise CommandError(str(e)) from None
    known = {s.key: s for s in C.settings(cfg)}
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep:
            raise CommandError(f"--set {item!r}: expected KEY=VALUE")
        if key == "env.name" and text != env:
            raise CommandError(f"--set {item}: the environment is chosen by the ENV argument "
                               f"({env}), not by --set")
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise CommandError(f"--set {key}: no such setting{hint} ('gcrl-ltl config "
                               f"{preset or env}' lists them)")
        try:
            if key.startswith(("env.config.", "env.train_config.", "env.value_config.")):
                # typed like the env's own default
                item = f"{key}={C.parse_value(text, known[key].default)!r}"
            cfg = C.apply_overrides(cfg, [item])
        except (ValueError, TypeError, KeyError) as e:
            raise CommandError(f"--set {item}: {e}") from None
    try:
        C.validate(cfg)
    except ValueError as e:
        raise CommandError(str(e)) from None
    from gcrl_ltl.training.train import check_primitives
    from gcrl_ltl.training.validation import ConfigError

    try:  # the skills the agent acts through must exist already
        check_primitives(cfg.env, out)
    except ConfigError as e:
        raise CommandError(str(e)) from None


def _train_skills(args: argparse.Namespace) -> int:
    """``gcrl-ltl train ENV --skills``: the primitives of :mod:`gcrl_ltl.training.primitives`."""
    import envs_mjx
    from gcrl_ltl.training.primitives import main as skills_main
    from gcrl_ltl.training.validation import ConfigError, check_writable_dir

    skills = envs_mjx.spec(args.env).skills
    if skills is None:
        raise CommandError(f"{args.env} has no primitive skills (its spec declares none)")
    sets = []
    for item in args.overrides:
        key, sep, value = item.partition("=")
        if not sep or not key.startswith("ppo."):
            raise CommandError(f"--skills takes --set ppo.FIELD=VALUE, got {item!r}")
        sets.append(f"{key[4:]}={value}")
    _check_skill_overrides(skills, args.overrides)
    try:
        out = check_writable_dir("--out", args.out) / (args.name or skills.checkpoint)
    except ConfigError as e:
        raise CommandError(str(e)) from None
    skills_main(["--env", args.env, "--out", str(out), *(["--set", *sets] if sets else []),
                 *(["--max-seconds", f"{args.max_seconds:g}"] if args.max_seconds else [])])
    return 0


def _check_skill_overrides(skills, overrides: list[str]) -> None:
    """``--skills --set ppo.FIELD=VALUE``: checked with the agent's PPO rules (one line)."""
    import dataclasses

    from gcrl_ltl.training import config as C
    from gcrl_ltl.training.primitives import skill_ppo_config

    cfg = dataclasses.replace(C.TrainConfig(), ppo=skill_ppo_config(skills))
    try:
        C.validate(C.apply_overrides(cfg, overrides))
    except KeyError as e:
        raise CommandError(f"--set: {e.args[0] if e.args else e}") from None
    except (ValueError, TypeError) as e:
        raise CommandError(str(e)) from None


def _suites() -> str:
    """The suites of every env, for ``--help``: ``paper, avoidance (letters); ...``."""
    import envs_mjx
    from gcrl_ltl.evaluation.suites import suites

    return "; ".join(f"{', '.join(suites(n)) or '(none)'} for {n}" for n in envs_mjx.names())


def configure_eval(parser: argparse.ArgumentParser) -> Handler:
    """Arguments of ``gcrl-ltl eval``."""
    parser.add_argument("agent", help=_AGENT_HELP)
    parser.add_argument("--suite", default="paper", help=f"a suite ({_suites()}) or a task "
                        "family of the agent's env (default: paper)")
    parser.add_argument("--episodes", type=integer(1, MAX_EPISODES), default=1000,
                        help="episodes per family (default: 1000)")
    _common_run_args(parser)

    def handler(args: argparse.Namespace) -> int:
        from gcrl_ltl.evaluation.suites import run_table, suite_families

        agent = _load_agent(args.agent, **_acting(args))
        try:
            families = suite_families(agent.setup.name, args.suite)
        except ValueError as e:
            raise CommandError(str(e)) from e
        run_table(agent, families, args.episodes, args.seed, **_run_kwargs(args))
        return 0

    return handler


def configure_run(parser: argparse.ArgumentParser) -> Handler:
    """Arguments of ``gcrl-ltl run``."""
    parser.add_argument("agent", help=_AGENT_HELP)
    parser.add_argument("formula", help="LTL formula over the env's propositions")
    parser.add_argument("--episodes", type=integer(1, MAX_EPISODES), default=1,
                        help="episodes, run in batches of bounded memory (default: 1)")
    parser.add_argument("--timeout", type=integer(1, MAX_TIMEOUT),
                        help="env steps per episode (default: the agent's)")
    parser.add_argument("--plot", metavar="FILE",
                        help="draw the episode's path (direction of travel, outcome) into a "
                             f".png, .pdf or .svg; with several episodes a grid of the first "
                             f"{_PLOT_MAX}")
    parser.add_argument("--video", metavar="FILE",
                        help="video of the first episode, .mp4 (needs the 'video' extra) or "
                             ".gif: MuJoCo's renderer (headless: MUJOCO_GL=egl, the "
                             "default here, or osmesa), the env's picture for LetterWorld")
    parser.add_argument("--video-renderer", choices=("auto", "mujoco", "picture"),
                        default="auto",
                        help="auto: MuJoCo where the env has physics, else (or without "
                             "OpenGL) the env's 2-D picture per frame (default: auto)")
    _common_run_args(parser)

    def handler(args: argparse.Namespace) -> int:
        if args.plot is not None:  # '' too: refused, not ignored
            _check_plot(args.plot)
        if args.video is not None:
            _check_video(args.video)
        agent = _load_agent(args.agent, **_acting(args))
        try:
            if args.video:
                from gcrl_ltl.rendering.recording import RecordingError, record

                try:
                    recording = record(agent, args.formula, episodes=args.episodes,
                                       seed=args.seed, timeout=args.timeout,
                                       **_run_kwargs(args))
                except RecordingError as e:
                    print(f"gcrl-ltl run: {e}", file=sys.stderr)
                    return 1
                result = recording.result
            else:
                result = agent.run(args.formula, episodes=args.episodes, seed=args.seed,
                                   timeout=args.timeout, batch_size=_batch_size(agent, args),
                                   **_run_kwargs(args))
        except planner_errors() as e:
            raise CommandError(str(e)) from e
        print(result.plans[0].describe())
        print("\n".join([*run_report.danger_rule(result.plans[0], agent.blocks_exactly,
                                                      agent.setup.combines),
                         *run_report.report(result, args.seed)]))
        if args.plot:
            print(f"picture: {_plot(agent, result, args.plot, args.formula)}")
        if args.video:
            return _write_video(recording, args.video, args.video_renderer, agent)
        return 0

    return handler


_PLOT_MAX = 16
"""Episodes drawn by ``gcrl-ltl run --plot`` at most (the first ones)."""


def _plot(agent, result, path: str, formula: str) -> str:
    """``--plot``: one episode's picture, or a grid of the first `_PLOT_MAX` episodes,
    each path drawn until its success."""
    import envs_mjx
    from gcrl_ltl.rendering import plotting

    draw = plotting.drawer(envs_mjx.spec(agent.setup.name).draw)
    panels = []
    for i in range(min(len(result.positions), _PLOT_MAX)):
        success, steps, ended = bool(result.success[i]), int(result.steps[i]), int(result.ended[i])
        end = steps + 1 if success else ended + 1 if ended >= 0 else len(result.positions[i])
        verdict = run_report.VERDICTS[int(result.verdicts[i])]
        caption = (f"episode {i}: success after {steps} steps" if success
                   else f"episode {i}: no success ({verdict}; ended by the env at step {ended})"
                   if ended >= 0 else f"episode {i}: no success ({verdict})")
        layout = {k: v[i] for k, v in result.layouts.items()}
        panels.append(plotting.Panel(layout, result.positions[i, :end], caption, success))
    if len(panels) == 1:
        return draw(panels[0].layout, panels[0].positions, path,
                    f"{formula}\n{panels[0].caption}")
    return plotting.plot_grid(draw, panels, path, f"{formula}   (paths until success)")


def _check_plot(path: str) -> None:
    """Refuses a bad ``--plot`` file before anything runs (one line, exit 2)."""
    from gcrl_ltl.rendering.plotting import picture_format

    _writable("--plot", path)
    try:
        picture_format(path)
    except ValueError as e:
        raise CommandError(f"--plot {e}") from None


def _check_video(path: str) -> None:
    """Refuses a bad ``--video`` file before anything runs (one line, exit 2)."""
    from gcrl_ltl.rendering import video

    _writable("--video", path)
    try:
        video.check_video_path(path)
    except video.VideoError as e:
        raise CommandError(str(e)) from None
    video.prefer_headless_gl()  # before MuJoCo is imported


def _write_video(recording, path: str, renderer: str, agent) -> int:
    """``--video``: render the first recorded episode; a renderer failure exits 1."""
    from gcrl_ltl.rendering import video

    try:
        info = video.render_episode(recording, path, 0, renderer=renderer,
                                    agent_env=agent.env)
    except video.VideoError as e:
        raise CommandError(str(e)) from None
    except video.RendererUnavailable as e:
        print(f"gcrl-ltl run: {e}", file=sys.stderr)
        return 1
    print(f"video: {info.describe()}")
    return 0
