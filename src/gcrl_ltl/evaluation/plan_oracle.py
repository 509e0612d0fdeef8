"""Shortest completions of choice tasks: exact on LetterWorld, a lower bound on ZoneEnv.

A :class:`ChoiceTask` is a conjunction of sequences of disjunctions, all
eventually, optionally with propositions to avoid forever:
``F((a | b) & F(c | d)) & F(e & F f) & G !x``. Any walk that satisfies it visits,
in some interleaving of the sequences, one instance (cell, zone) of a
proposition of each group in order; so its length is at least the cheapest
such sequence of *visit events* with the shortest distance between consecutive
events, and on a grid where shortest paths can be walked that bound is met.
:func:`completion_cost` finds it by Dijkstra over (progress of every
sequence, instance the agent is at); arriving at an instance advances every
sequence whose next group contains its proposition.

* LetterWorld (:func:`letters_optimum`): distances are breadth-first on the
  7×7 torus (``envs_mjx.letters``: a move off an edge enters on the opposite
  edge) through every cell but those of the propositions to avoid; a cell's
  letter holds when the agent stands on it, so the optimum is exact, in moves.
* ZoneEnv (:func:`zones_lower_bound`): a proposition holds within
  ``zone_radius`` = 0.25 m of a zone centre, so the path from the start to a
  zone is at least the centre distance less 0.25 m and between two zones the
  centre distance less 0.5 m; the length ``L`` of the cheapest event sequence is
  a lower bound on the path (dangers are ignored, which only lowers it). The
  robot starts at rest and its speed obeys ``m dv/dt ≤ F − c v`` (motor force
  at most ``F`` = 0.3 × 0.05 N along the heading, damping ``c`` = 0.01 N·s/m on
  each slide joint, mass ``m`` = 5.19 g: ``envs_mjx.zones``), so
  ``|v(t)| ≤ v∞ (1 − e^(−t/τ))`` with ``v∞ = F/c`` = 1.5 m/s and ``τ = m/c`` =
  0.52 s, and the distance covered by time ``t`` is at most
  ``v∞ (t − τ (1 − e^(−t/τ)))``. :func:`steps_for_distance` inverts that: the
  bound, in env steps of 0.02 s, is tighter than ``L / (1.5 m/s × 0.02 s)`` by
  about τ / 0.02 s = 26 steps.
"""

from __future__ import annotations

import heapq
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

ZONE_RADIUS = 0.25
"""ZoneEnv: a colour holds within this distance of its zone centre (metres)."""
TOP_SPEED = 1.5
"""ZoneEnv: terminal speed F / c of the Point robot (m/s)."""
TAU = 0.00518879 / 0.01
"""ZoneEnv: time constant m / c of the robot's speed (s)."""
ZONE_DT = 0.02
"""ZoneEnv: seconds per env step."""


@dataclass(frozen=True)
class ChoiceTask:
    """A conjunction of sequences of disjunctions (propositions by index), and dangers.

    Attributes:
        sequences: each a tuple of groups; a group is a tuple of proposition indices
            (a disjunction) to reach in order, after the previous group.
        avoid: propositions that must never hold.
    """

    sequences: tuple[tuple[tuple[int, ...], ...], ...]
    avoid: tuple[int, ...] = ()

    def formula(self, props: Sequence[str]) -> str:
        """The task in the planner's syntax: ``F((a | b) & F(c)) & G !d``."""
        def group(g):
            return props[g[0]] if len(g) == 1 else "(" + " | ".join(props[p] for p in g) + ")"

        parts = []
        for seq in self.sequences:
            text = f"F{group(seq[-1])}" if len(seq[-1]) > 1 else f"F {group(seq[-1])}"
            for g in reversed(seq[:-1]):
                text = f"F({group(g)} & {text})"
            parts.append(text)
        parts += [f"G !{props[p]}" for p in self.avoid]
        return " & ".join(parts)

    @property
    def targets(self) -> tuple[int, ...]:
        """Every proposition some group names, sorted."""
        return tuple(sorted({p for seq in self.sequences for g in seq for p in g}))


def completion_cost(task: ChoiceTask, props_of: Sequence[int], dist: np.ndarray,
                    start_prop: int = -1) -> float:
    """Cheapest sequence of visit events completing ``task`` (module docstring).

    Args:
        task: the task.
        props_of: the proposition of each instance ``1 .. K`` (point 0 is the start).
        dist: ``[K + 1, K + 1]`` distances between the points (``inf``: unreachable).
        start_prop: the proposition holding at the start (-1: none).

    Returns:
        The cost (``inf`` if the task cannot be completed).
    """
    seqs = task.sequences
    done = tuple(len(s) for s in seqs)

    def advance(progress: tuple[int, ...], prop: int) -> tuple[int, ...]:
        out = list(progress)
        changed = True
        while changed:
            changed = False
            for i, seq in enumerate(seqs):
                if out[i] < len(seq) and prop in seq[out[i]]:
                    out[i] += 1
                    changed = True
        return tuple(out)

    start = (advance(tuple(0 for _ in seqs), start_prop), 0)
    best = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        cost, (progress, at) = heapq.heappop(heap)
        if progress == done:
            return cost
        if cost > best.get((progress, at), math.inf):
            continue
        wanted = {p for i, seq in enumerate(seqs) if progress[i] < len(seq)
                  for p in seq[progress[i]]}
        for j, prop in enumerate(props_of, start=1):
            if prop not in wanted or not np.isfinite(dist[at, j]):
                continue
            key = (advance(progress, prop), j)
            c = cost + float(dist[at, j])
            if c < best.get(key, math.inf):
                best[key] = c
                heapq.heappush(heap, (c, key))
    return math.inf


# ----------------------------------------------------------------------------- LetterWorld


def grid_distances(blocked: np.ndarray, sources: Sequence[tuple[int, int]],
                   wrap: bool = True) -> np.ndarray:
    """Breadth-first move counts on a grid from each source to every cell.

    Args:
        blocked: bool ``[n, n]``, cells that may not be entered (a source may be one).
        sources: ``S`` cells ``(row, col)``.
        wrap: torus (LetterWorld's default); else moves into an edge are void.

    Returns:
        float ``[S, n, n]`` (``inf`` where unreachable).
    """
    n = blocked.shape[0]
    out = np.full((len(sources), n, n), np.inf)
    for s, (r0, c0) in enumerate(sources):
        out[s, r0, c0] = 0
        queue = deque([(r0, c0)])
        while queue:
            r, c = queue.popleft()
            for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                rr, cc = r + dr, c + dc
                if wrap:
                    rr, cc = rr % n, cc % n
                elif not (0 <= rr < n and 0 <= cc < n):
                    continue
                if not blocked[rr, cc] and out[s, rr, cc] == np.inf:
                    out[s, rr, cc] = out[s, r, c] + 1
                    queue.append((rr, cc))
    return out


def letters_optimum(letter_map: np.ndarray, agent: Sequence[int], task: ChoiceTask,
                    wrap: bool = True) -> float:
    """Fewest moves that complete ``task`` on a LetterWorld layout (exact).

    Args:
        letter_map: int ``[n, n]`` letter index per cell, -1 where empty.
        agent: the agent's cell ``(row, col)``.
        task: the task (proposition ``i`` is letter ``i``).
        wrap: the grid is a torus.

    Returns:
        The number of moves (``inf`` if impossible; 0 if the start completes it).
    """
    letter_map = np.asarray(letter_map)
    cells = [tuple(int(x) for x in rc) for p in task.targets
             for rc in np.argwhere(letter_map == p)]
    props_of = [int(letter_map[r, c]) for r, c in cells]
    points = [tuple(int(x) for x in agent), *cells]
    blocked = np.isin(letter_map, list(task.avoid)) if task.avoid else np.zeros_like(
        letter_map, bool)
    d = grid_distances(blocked, points, wrap)
    dist = np.array([[d[i, r, c] for r, c in points] for i in range(len(points))])
    return completion_cost(task, props_of, dist, int(letter_map[points[0]]))


# ----------------------------------------------------------------------------- ZoneEnv


def steps_for_distance(length: float, top_speed: float = TOP_SPEED, tau: float = TAU,
                       dt: float = ZONE_DT) -> float:
    """Fewest env steps in which a robot starting at rest can cover ``length`` metres.

    Solves ``v∞ (t − τ (1 − e^(−t/τ))) = length`` for ``t`` (Newton, the left side
    is convex and increasing) and returns ``t / dt``.
    """
    if length <= 0:
        return 0.0
    t = length / top_speed + tau
    for _ in range(50):
        f = top_speed * (t - tau * (1.0 - math.exp(-t / tau))) - length
        t -= f / (top_speed * (1.0 - math.exp(-t / tau)))
    return t / dt


def zones_path_bound(zones: np.ndarray, robot: Sequence[float], task: ChoiceTask,
                     radius: float = ZONE_RADIUS, copies: int = 2) -> float:
    """Lower bound (metres) on the path that completes ``task`` (module docstring).

    Args:
        zones: ``[Z, 2]`` zone centres; zone ``i`` has colour ``i // copies``.
        robot: the start ``(x, y)`` (outside every zone).
        task: the task (proposition ``i`` is colour ``i``).
        radius: zone radius.
        copies: zones per colour.
    """
    zones = np.asarray(zones, np.float64)
    per = copies
    idx = [i for i in range(len(zones)) if i // per in task.targets]
    pts = np.concatenate([np.asarray(robot, np.float64)[None], zones[idx]])
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    shrink = np.full(d.shape, 2 * radius)
    shrink[0, :] = shrink[:, 0] = radius
    dist = np.maximum(d - shrink, 0.0)
    np.fill_diagonal(dist, 0.0)
    return completion_cost(task, [i // per for i in idx], dist)


def zones_lower_bound(zones: np.ndarray, robot: Sequence[float], task: ChoiceTask) -> float:
    """Lower bound on the env steps that complete ``task`` on a ZoneEnv layout."""
    return steps_for_distance(zones_path_bound(zones, robot, task))
