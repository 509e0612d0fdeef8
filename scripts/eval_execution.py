"""Executing plans robustly (issue 9): tracked execution next to the behaviour before.

    python scripts/eval_execution.py [--env letters zones] [--episodes 1000]
                                     [--zone-episodes 100] [--seed 0] [--families F ...]
                                     [--executions plan before tracked]
                                     [--first-step critic|goal_value] [--sigma S]

Every task kind runs on the same layouts and formulas with each of ``--executions``:
``tracked`` (follow the automaton, replan when it leaves the plan, avoid costly
letters, hold inside a plan's hold region, replan on the env's schedule; the default
of ``LTLAgent.run_tasks``), ``before`` (tracked and planned once, with the acting rules
added since turned off: :data:`BEFORE`, for agents over primitives) and ``plan`` (the
behaviour before tracking, ``execution="plan"``, planned once). Columns: success rate; mean steps of
the successful episodes, and of the episodes all executions solve (``both``);
for ω-tasks the accepting visits per episode (rounds), and for ``FG a`` the
exits from the held zone after first entering it and the final stretch inside
it (steps at the end of the episode spent inside without a break).

LetterWorld: ``((p | q | r) -> F(s & F(t & F u))) U (v & F w)`` over 8 distinct
random letters per episode, and every family of the ``paper`` suite. ZoneEnv:
``FG a``, ``GF a & GF b`` and ``GF a & GF b & GF c`` (1000 steps), and the three
finite Table 1 families.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import numpy as np

from gcrl_ltl.acting.agent import LTLAgent
from gcrl_ltl.evaluation.suites import family_success
from gcrl_ltl.evaluation.tasks import FAMILIES, pattern_sampler, sample_tasks

IMPLICATION = "(({p} | {q} | {r}) -> F({s} & F({t} & F {u}))) U ({v} & F {w})"
EXECUTIONS = ("plan", "before", "tracked")
BEFORE = {"hold_approach": False}
"""``AgentEnv`` settings of the ``before`` execution: no braking on the way into a hold
region (:func:`gcrl_ltl.acting.holding.approach_brakes`)."""


def variant(agent: LTLAgent, first_step: str | None = None, sigma: float | None = None,
            **settings) -> LTLAgent:
    """``agent`` (same networks) with other ``AgentEnv`` settings, σ, or values of the
    first plan step (``"critic"`` or ``"goal_value"``, see ``GoalValueSpec``)."""
    spec = agent.goal_value_spec
    if first_step is not None:
        spec = dataclasses.replace(spec, first_step=first_step)
    if sigma is not None:
        settings["sigma"] = sigma
    return agent.derived(setup=dataclasses.replace(agent.setup, **settings),
                         goal_value_spec=spec)


def implication_tasks(n: int, props: tuple[str, ...], seed: int) -> list[str]:
    """``n`` implication-inside-until tasks over distinct random letters."""
    rng = np.random.default_rng(seed)
    return [pattern_sampler(rng, props, IMPLICATION) for _ in range(n)]


def gf3_tasks(n: int, props: tuple[str, ...]) -> list[str]:
    """``n`` tasks ``GF a & GF b & GF c``: each of the four choices of three of the first
    four propositions, in each of their cyclic orders' first position, in turn."""
    out = []
    for i in range(n):
        three = [p for k, p in enumerate(props[:4]) if k != i % 4]
        r = (i // 4) % 3
        out.append(" & ".join(f"GF {p}" for p in three[r:] + three[:r]))
    return out


def held_zone_stats(traces: np.ndarray, goal: np.ndarray) -> tuple[float, float]:
    """Mean exits from the held proposition after first entering it, and mean final
    stretch inside it (``traces`` bool ``[N, T + 1, P]``, ``goal`` int ``[N]``)."""
    inside = traces[np.arange(len(goal)), :, goal]  # [N, T + 1]
    exits, final = [], []
    for x in inside:
        first = int(np.argmax(x)) if x.any() else len(x)
        exits.append(int(np.sum(x[first:-1] & ~x[first + 1:])))
        out = np.flatnonzero(~x)
        final.append(len(x) - 1 - int(out[-1]) if out.size else len(x))
    return float(np.mean(exits)), float(np.mean(final))


def row(env: str, task: str, execution: str, n: int, success: np.ndarray, steps: np.ndarray,
        both: np.ndarray, extra: str = "", seconds: float = 0.0) -> str:
    ok = steps[success]
    mean = f"{ok.mean():8.1f}" if ok.size else f"{'-':>8}"
    mean_both = f"{steps[both].mean():8.1f}" if both.any() else f"{'-':>8}"
    return (f"{env:<8} {task:<34} {execution:<8} {n:>6d} {success.mean():>8.3f} {mean} "
            f"{mean_both} {extra:<28} {seconds:>7.1f}")


HEADER = (f"{'env':<8} {'task':<34} {'exec':<8} {'eps':>6} {'success':>8} {'steps':>8} "
          f"{'both':>8} {'ω: rounds / exits / final':<28} {'seconds':>7}")


def compare(agents: dict[str, LTLAgent], env: str, task: str, formulas: list[str],
            seed: int, timeout: int | None, family=None, omega: str | None = None) -> None:
    """Run every execution (``agents``: name -> the agent running it) on the same
    episodes and print a row for each."""
    results, seconds = {}, {}
    for execution, agent in agents.items():
        start = time.perf_counter()
        results[execution] = agent.run_tasks(
            formulas, seed=seed, timeout=timeout, progress=False,
            execution="plan" if execution == "plan" else "tracked",
            replan_every=None if execution == "tracked" else 0)
        seconds[execution] = time.perf_counter() - start
    success = {e: (family_success(family, r)[0] if family is not None else r.success)
               for e, r in results.items()}
    both = np.logical_and.reduce(list(success.values()))
    for execution, r in results.items():
        extra = ""
        if omega == "rounds":
            extra = f"{r.accepting_visits.mean():.2f} rounds"
        elif omega == "hold":
            props = next(iter(agents.values())).props
            goal = np.array([props.index(f.split("(")[-1].rstrip(")")) for f in formulas])
            exits, final = held_zone_stats(r.traces, goal)
            extra = f"{exits:.2f} exits / {final:.0f} final"
        print(row(env, task, execution, len(formulas), success[execution], r.steps, both,
                  extra, seconds[execution]), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", nargs="+", default=["letters", "zones"],
                        choices=["letters", "zones"])
    parser.add_argument("--episodes", type=int, default=1000, help="LetterWorld episodes")
    parser.add_argument("--zone-episodes", type=int, default=100, help="ZoneEnv episodes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--families", nargs="*", help="only these task kinds (names below)")
    parser.add_argument("--executions", nargs="+", default=list(EXECUTIONS),
                        choices=EXECUTIONS)
    parser.add_argument("--first-step", choices=("critic", "goal_value"),
                        help="values of the first plan step (default: the checkpoint's)")
    parser.add_argument("--sigma", type=float, help="danger threshold (default: the agent's)")
    args = parser.parse_args()
    if args.episodes < 1 or args.zone_episodes < 1:
        parser.error("--episodes and --zone-episodes must be >= 1")
    print(f"# seed {args.seed}, device {jax.devices()[0]}, episodes: letters "
          f"{args.episodes}, zones {args.zone_episodes}; first step "
          f"{args.first_step or 'as the checkpoint'}, σ {args.sigma or 'the agent default'}")
    print(HEADER)
    wanted = set(args.families or [])

    def chosen(name: str) -> bool:
        return not wanted or name in wanted

    def executions(agent: LTLAgent) -> dict[str, LTLAgent]:
        agent = variant(agent, args.first_step, args.sigma)
        return {e: variant(agent, **BEFORE) if e == "before" else agent
                for e in args.executions}

    if "letters" in args.env:
        agent = LTLAgent.load("letters")
        agents = executions(agent)
        n = args.episodes
        if chosen("implication_until"):
            compare(agents, "letters", "implication_until",
                    implication_tasks(n, agent.props, args.seed), args.seed, 75)
        for fam in ("partially_ordered", "depth_15", "conjunctions_12", "avoidance"):
            if chosen(fam):
                compare(agents, "letters", fam, sample_tasks(fam, n, agent.props, args.seed),
                        args.seed, FAMILIES[fam].timeout, FAMILIES[fam])
    if "zones" in args.env:
        agent = LTLAgent.load("zones")
        agents = executions(agent)
        n, props = args.zone_episodes, agent.props
        if chosen("fg"):
            compare(agents, "zones", "FG a", [f"F(G({props[i % 4]}))" for i in range(n)],
                    args.seed, 1000, omega="hold")
        if chosen("gf"):
            pairs = [(props[i % 4], props[(i + 1 + i // 4) % 4]) for i in range(n)]
            gf = [f"GF {p} & GF {q}" for p, q in pairs if p != q]
            compare(agents, "zones", "GF a & GF b", gf, args.seed, 1000, omega="rounds")
        if chosen("gf3"):
            compare(agents, "zones", "GF a & GF b & GF c", gf3_tasks(n, props), args.seed, 1000,
                    omega="rounds")
        for fam in ("zones_avoidance", "zones_avoid_more", "zones_chaining"):
            if chosen(fam):
                compare(agents, "zones", fam, sample_tasks(fam, n, props, args.seed), args.seed,
                        FAMILIES[fam].timeout, FAMILIES[fam])


if __name__ == "__main__":
    main()
