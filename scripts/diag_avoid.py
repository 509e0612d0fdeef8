"""Classify the failures of a LetterWorld task family (timeouts vs violations, loops).

    python scripts/diag_avoid.py [--family avoidance] [--episodes 300] [--seed 0]
        [--sigma 0.95] [--layouts test] [--timeout T] [--show 6] [--replay]
        [--only I [I ...]]

Runs the shipped LetterWorld agent (tracked execution) and, for every failed episode
(the monitor's verdict), prints whether it was violated (and on which letter, at which
step) or ran out of time, how many distinct cells its last 20 steps visited (2: a
two-cell loop), and for the first ``--show`` failures the grid with the path (visited
letters in upper case, '*' visited empty cells, '@' the start). With ``--replay`` the
batch runs again from the same layouts and starts (the same random stream: it checks
that the trajectories are identical) and every decision of those episodes (or of
``--only``) is printed: cell, plan step (reach / neg / avoid), whether the danger rule
fired, the action, Q per action and V of the target and dangers.
"""

from __future__ import annotations

import argparse
from collections import Counter

import jax.numpy as jnp
import numpy as np

from gcrl_ltl.acting.agent import _monitor
from gcrl_ltl.evaluation.suites import FAMILIES, family_success
from gcrl_ltl.evaluation.tables import load_on
from gcrl_ltl.evaluation.tasks import sample_tasks


def first_violation(monitor, trace: np.ndarray) -> int:
    """Index of the letter of ``trace`` [T + 1, P] after which the monitor rejects it."""
    return int(monitor.judge(trace).verdict_step)


def grid_text(letter_map: np.ndarray, path: np.ndarray, props) -> str:
    """The layout as text, visited cells in upper case / '*', the start as '@'."""
    rows = [[props[v] if v >= 0 else "." for v in row] for row in letter_map]
    for r, c in path[1:]:
        rows[r][c] = rows[r][c].upper() if rows[r][c] != "." else "*"
    rows[path[0][0]][path[0][1]] = "@"
    return "\n".join(" ".join(r) for r in rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--family", default="avoidance")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sigma", type=float, default=0.95)
    ap.add_argument("--layouts", default="test")
    ap.add_argument("--timeout", type=int)
    ap.add_argument("--show", type=int, default=6)
    ap.add_argument("--only", type=int, nargs="+", help="replay these episodes")
    ap.add_argument("--replay", action="store_true",
                    help="run the first --show failures again, printing every decision")
    args = ap.parse_args()

    agent = load_on("letters", args.layouts)
    fam = FAMILIES[args.family]
    timeout = args.timeout or fam.timeout
    formulas = sample_tasks(args.family, args.episodes, agent.props, args.seed)
    res = agent.run_tasks(formulas, seed=args.seed, timeout=timeout, sigma=args.sigma)
    ok, _ = family_success(fam, res)
    print(f"# {args.family}, {args.layouts} layouts, seed {args.seed}, {args.episodes} "
          f"episodes, timeout {timeout}, σ {args.sigma}: success {ok.mean():.3f}")
    kinds: Counter = Counter()
    shown = 0

    for i in np.flatnonzero(~ok):
        trace, pos = res.traces[i], res.positions[i].astype(int)
        tail = {tuple(p) for p in pos[-20:]}
        if res.verdicts[i] == -1:
            t = first_violation(_monitor(formulas[i], agent.props), trace)
            letters = [agent.props[k] for k in np.flatnonzero(trace[t])]
            kind = "violation"
            detail = f"on {letters} at step {t}"
        else:
            kind = "timeout" + (" (2-cell loop)" if len(tail) <= 2 else f" ({len(tail)} cells)")
            detail = ""
        kinds[kind] += 1
        print(f"episode {i}: {kind} {detail}  {formulas[i]}")
        if shown < args.show:
            shown += 1
            print(grid_text(res.layouts["letter_map"][i], pos, agent.props))
    print("# failures:", dict(kinds))
    if args.replay:
        show = args.only if args.only else np.flatnonzero(~ok)[: args.show]
        replay(agent, formulas, res, show, timeout, args.sigma, args.seed)


def names(mask: int, props) -> str:
    """The propositions of a bit mask as one string ('-' for none)."""
    return "".join(p for k, p in enumerate(props) if mask >> k & 1) or "-"


def replay(agent, formulas, res, show, timeout: int, sigma: float, seed: int) -> None:
    """Run the batch again from its layouts and starts (the same episodes and random
    stream), printing every decision of the episodes ``show``."""
    import jax

    from gcrl_ltl.acting import execution

    log = []
    original = execution.reach_avoid

    def recording(q, v, pos, neg, avoid, stay, sigma, *a, **kw):
        d = original(q, v, pos, neg, avoid, stay, sigma, *a, **kw)
        jax.debug.callback(lambda *x: log.append([np.asarray(y) for y in x]), q, v, pos, neg,
                           avoid, d.goal_action, d.avoiding, ordered=True)
        return d

    execution.reach_avoid = recording
    agent._segments.clear()
    try:
        state = jax.vmap(agent.env.make_state)(jnp.asarray(res.layouts["letter_map"]),
                                               jnp.asarray(res.positions[:, 0], jnp.int32))
        r = agent.run_tasks(formulas, seed=seed, timeout=timeout, sigma=sigma,
                            initial_state=state)
    finally:
        execution.reach_avoid = original
        agent._segments.clear()
    n = len(formulas)
    same = bool((r.positions == res.positions).all())
    print(f"## replay of {n} episodes: the same trajectories: {same}")
    for i in show:
        print_decisions(agent, formulas[i], res.layouts["letter_map"][i], r.positions[i],
                        log[i::n], r.verdicts[i])


def print_decisions(agent, formula, letter_map, positions, log, verdict) -> None:
    """One line per step: cell, letter, plan step, danger rule, action, Q and V."""
    props = agent.props
    print(f"## {formula}: verdict {verdict}")
    pos = positions.astype(int)
    for t, (q, v, p, n, av, act, avoiding) in enumerate(log):
        c = pos[t]
        here = letter_map[c[0], c[1]]
        tgt = [k for k in range(len(props)) if int(p) >> k & 1]
        dang = [k for k in range(len(props)) if int(av) >> k & 1]
        print(f"  t={t:2d} {tuple(int(x) for x in c)} {props[here] if here >= 0 else '.'} "
              f"reach {names(int(p), props)} neg {names(int(n), props)} "
              f"avoid {names(int(av), props)} {'AVOID' if avoiding else '     '} a={int(act)} "
              + " ".join(f"Q{props[k]}=" + "/".join(f"{x:.2f}" for x in q[k]) for k in tgt + dang)
              + " V " + " ".join(f"{props[k]}={v[k]:.2f}" for k in tgt + dang))


if __name__ == "__main__":
    main()
