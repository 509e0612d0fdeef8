"""Trajectory figures, one drawing function per environment, written as PNG.

Figures are built on `matplotlib.figure.Figure` with the Agg canvas, so no
global pyplot state or display is involved. The shared helpers open a square
figure and save it; each environment adds its own `plot_<env>` function.
"""

from __future__ import annotations

import os
import string

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

START_STYLE = dict(marker="D", color="tab:orange", markersize=11, alpha=0.85, zorder=5)
"""The start marker (the paper's orange diamond)."""
END_STYLE = dict(marker="*", color="tab:red", markersize=14, alpha=0.85, zorder=5)
PATH_STYLE = dict(color="tab:blue", linewidth=2.0, alpha=0.8, zorder=4)


# ------------------------------------------------------------------ shared helpers
def new_axes(size_in: float = 5.0, title: str | None = None) -> tuple[Figure, Axes]:
    """A square figure with one equal-aspect axes and no ticks."""
    fig = Figure(figsize=(size_in, size_in))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title)
    return fig, ax


def draw_path(ax: Axes, xy: np.ndarray, breaks: np.ndarray | None = None) -> None:
    """Draws a trajectory with start and end markers.

    Args:
      ax: the axes.
      xy: float[T, 2] points in plot coordinates.
      breaks: bool[T - 1], True where the segment from point t to t + 1 must
        not be drawn (e.g. a wrap-around move).
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    if len(xy) == 0:
        return
    cut = np.flatnonzero(breaks) + 1 if breaks is not None else []
    for piece in np.split(xy, cut):
        ax.plot(piece[:, 0], piece[:, 1], **PATH_STYLE)
    ax.plot(*xy[0], **START_STYLE)
    ax.plot(*xy[-1], **END_STYLE)


def save(fig: Figure, path: str | os.PathLike, dpi: int = 120) -> str:
    """Writes the figure as PNG (creating the folder) and returns the path."""
    path = os.fspath(path)
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight", format="png")
    return path


# ----------------------------------------------------------------------- LetterWorld
def plot_letters(
    letter_map: np.ndarray,
    trajectory_xy: np.ndarray,
    path: str | os.PathLike,
    title: str | None = None,
) -> str:
    """Draws a LetterWorld layout, the start and the agent's trajectory.

    Row 0 is drawn at the top, as LetterWorld indexes cells. Moves that wrap
    around an edge are not drawn as lines across the grid.

    Args:
      letter_map: int[N, N] letter index per cell, -1 where empty
        (`state.info["letter_map"]`).
      trajectory_xy: int[T, 2] agent cells (row, col) over time, as stacked
        `state.info["agent"]`; the first is the start.
      path: PNG file to write.
      title: optional title (e.g. the formula).

    Returns:
      The path written.
    """
    letter_map = np.asarray(letter_map)
    n = letter_map.shape[0]
    fig, ax = new_axes(title=title)
    ax.set_xlim(-0.5, n - 0.5)
    ax.set_ylim(n - 0.5, -0.5)
    for k in range(n + 1):
        ax.axhline(k - 0.5, color="0.75", linewidth=0.8)
        ax.axvline(k - 0.5, color="0.75", linewidth=0.8)
    for row, col in zip(*np.nonzero(letter_map >= 0), strict=True):
        ax.text(col, row, string.ascii_lowercase[letter_map[row, col]], ha="center",
                va="center", fontsize=16, fontweight="bold", color="0.15", zorder=6)
    cells = np.asarray(trajectory_xy, int).reshape(-1, 2)
    jumps = np.abs(np.diff(cells, axis=0)).sum(axis=1) > 1 if len(cells) > 1 else None
    draw_path(ax, cells[:, ::-1], jumps)  # plot x = col, y = row
    return save(fig, path)


def draw_letters(layout: dict, positions: np.ndarray, path: str | os.PathLike,
                 title: str | None = None) -> str:
    """LetterWorld's picture of one episode (its spec's ``draw``): `plot_letters` of
    ``layout["letter_map"]`` and the agent cells ``positions`` int[T, 2]."""
    return plot_letters(layout["letter_map"], np.asarray(positions).astype(int), path, title)


# ----------------------------------------------------------------------- ZoneEnv
ZONE_COLOURS = {"j": "black", "r": "tab:red", "w": "lightgrey", "y": "gold"}
"""Fill colour of each ZoneEnv proposition's zones."""


def plot_zones(
    zones: np.ndarray,
    trajectory_xy: np.ndarray,
    path: str | os.PathLike,
    title: str | None = None,
    propositions: tuple[str, ...] = ("j", "r", "w", "y"),
    zone_radius: float = 0.25,
    arena: float = 2.4,
) -> str:
    """Draws a ZoneEnv layout from above, the start and the robot's trajectory (Fig. 9-13).

    Args:
      zones: float[8, 2] zone centres; zone i has colour `propositions[i // 2]`
        (`state.info["zones"]`).
      trajectory_xy: float[T, 2] robot positions (x, y) over time; the first is the start.
      path: PNG file to write.
      title: optional title (e.g. the formula).
      propositions: the colour of each pair of zones.
      zone_radius: radius of the zone discs.
      arena: position of the walls' inner faces.

    Returns:
      The path written.
    """
    from matplotlib.patches import Circle, Rectangle

    fig, ax = new_axes(title=title)
    ax.add_patch(Rectangle((-arena, -arena), 2 * arena, 2 * arena, fill=False,
                           linewidth=3, edgecolor="dimgrey"))
    per = max(len(zones) // len(propositions), 1)
    for i, (x, y) in enumerate(np.asarray(zones, float)):
        prop = propositions[min(i // per, len(propositions) - 1)]
        ax.add_patch(Circle((x, y), zone_radius, facecolor=ZONE_COLOURS.get(prop, "tab:green"),
                            edgecolor="dimgrey", zorder=2))
        ax.text(x, y, prop, ha="center", va="center", zorder=3,
                color="white" if prop == "j" else "black")
    draw_path(ax, trajectory_xy)
    margin = arena * 1.05
    ax.set_xlim(-margin, margin)
    ax.set_ylim(-margin, margin)
    return save(fig, path)


def draw_zones(layout: dict, positions: np.ndarray, path: str | os.PathLike,
               title: str | None = None) -> str:
    """ZoneEnv's picture of one episode (its spec's ``draw``): `plot_zones` of
    ``layout["zones"]`` and the robot positions float[T, 2]."""
    return plot_zones(layout["zones"], positions, path, title)


# ----------------------------------------------------------------------- Ant-16rooms
def plot_ant16rooms(
    layout: dict | None,
    positions: np.ndarray,
    path: str | os.PathLike,
    title: str | None = None,
    label_radius: float = 1.0,
) -> str:
    """Draws the 16-room maze from above, the room centres and the ant's path (Fig. 14).

    Args:
      layout: ``{"walls": float[W, 4], "obstacles": float[K, 4], "rooms": float[16, 2]}``,
        rectangles as (cx, cy, hx, hy) and room centres (x, y) in `PROPOSITIONS` order
        (`envs_mjx.ant16rooms.maze_layout()`; None or empty draws that maze).
      positions: float[T, 2] torso positions (x, y) over time; the first is the start.
      path: PNG file to write.
      title: optional title (e.g. the formula).
      label_radius: radius of the discs around the room centres where a room's
        proposition holds.

    Returns:
      The path written.
    """
    from matplotlib.patches import Circle, Rectangle

    if not layout:
        from envs_mjx.ant16rooms import maze_layout

        layout = maze_layout()
    fig, ax = new_axes(size_in=6.0, title=title)
    for key, colour in (("walls", "dimgrey"), ("obstacles", "black")):
        for cx, cy, hx, hy in np.asarray(layout[key], float).reshape(-1, 4):
            ax.add_patch(Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, facecolor=colour,
                                   edgecolor=colour, linewidth=0, zorder=2))
    rooms = np.asarray(layout["rooms"], float).reshape(-1, 2)
    side = int(round(np.sqrt(len(rooms))))
    for i, (x, y) in enumerate(rooms):
        ax.add_patch(Circle((x, y), label_radius, facecolor="none", edgecolor="tab:green",
                            linestyle="--", linewidth=1.0, zorder=3))
        ax.text(x, y, f"({i // side},{i % side})", ha="center", va="center", fontsize=7,
                color="tab:green", zorder=3)
    draw_path(ax, np.asarray(positions, float).reshape(-1, 2))
    boxes = np.asarray(layout["walls"], float).reshape(-1, 4)
    lo = (boxes[:, :2] - boxes[:, 2:]).min(0)
    hi = (boxes[:, :2] + boxes[:, 2:]).max(0)
    ax.set_xlim(lo[0] - 0.5, hi[0] + 0.5)
    ax.set_ylim(lo[1] - 0.5, hi[1] + 0.5)
    return save(fig, path)
