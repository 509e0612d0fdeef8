"""Resident memory of a long ``run`` after each batch, and its growth per episode.

    python scripts/bench_eval_memory.py --episodes 20000 100000 200000

For each N: ``agent.run(formula, episodes=N, batch_size=B)`` in a fresh agent of the
same process, the RSS (``/proc/self/status`` VmRSS) after every batch, and the
least-squares slope of RSS against episodes over the full batches after ``--skip``
warm-up batches (bytes per episode; the per-episode results kept are 26 bytes). A
smaller last batch is left out of the slope: its new shapes compile the rollout once
more (a one-off step, not growth). A run whose batches release their traces, positions
and plans shows a slope near 26 whatever N.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np


def rss_bytes() -> int:
    """Current resident set size of this process (Linux ``VmRSS``)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def slope(episodes: np.ndarray, rss: np.ndarray) -> float:
    """Bytes per episode: least-squares slope of ``rss [K]`` against ``episodes [K]``."""
    if len(episodes) < 2:
        return float("nan")
    return float(np.polyfit(episodes.astype(np.float64), rss.astype(np.float64), 1)[0])


def measure(agent, formula: str, n: int, batch_size: int, seed: int = 0
            ) -> tuple[np.ndarray, np.ndarray, float]:
    """``(episodes done [K], rss after each batch [K], seconds)`` of one run."""
    done, rss = [], []
    run_batch = agent._run_batch

    def recording(formulas, *args, **kwargs):
        out = run_batch(formulas, *args, **kwargs)
        done.append((done[-1] if done else 0) + len(formulas))
        rss.append(rss_bytes())
        return out

    agent._run_batch = recording
    start = time.perf_counter()
    try:
        agent.run(formula, episodes=n, seed=seed, batch_size=batch_size, progress=False)
    finally:
        agent._run_batch = run_batch
    return np.array(done), np.array(rss), time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--agent", default="letters")
    ap.add_argument("--formula", default="F(a & F b)")
    ap.add_argument("--episodes", type=int, nargs="+", default=[20_000, 100_000, 200_000])
    ap.add_argument("--batch-size", type=int, default=4096)
    ap.add_argument("--skip", type=int, default=2, help="warm-up batches left out of the slope")
    ap.add_argument("--every", type=int, default=1, help="print every k-th batch")
    args = ap.parse_args()

    from gcrl_ltl.acting.agent import LTLAgent

    agent = LTLAgent.load(args.agent)
    for n in args.episodes:
        done, rss, seconds = measure(agent, args.formula, n, args.batch_size)
        for k in range(len(done)):
            if k % args.every == 0 or k == len(done) - 1:
                print(f"N={n} batch {k + 1}/{len(done)} episodes {done[k]} "
                      f"rss {rss[k] / 2**20:.1f} MiB", flush=True)
        full = np.diff(done, prepend=0) == args.batch_size
        keep = np.flatnonzero(full)[args.skip:]
        fit = slope(done[keep], rss[keep])
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**10
        print(f"N={n}: {len(done)} batches in {seconds:.1f} s, rss {rss[0] / 2**20:.1f} -> "
              f"{rss[-1] / 2**20:.1f} MiB, slope {fit:.1f} bytes/episode over {len(keep)} full "
              f"batches after {args.skip}, peak rss so far {peak:.1f} MiB", flush=True)


if __name__ == "__main__":
    main()
