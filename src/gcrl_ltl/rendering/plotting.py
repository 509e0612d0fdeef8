"""Trajectory figures, one drawing function per environment, written as PNG.

Figures are built on `matplotlib.figure.Figure` with the Agg canvas, so no
global pyplot state or display is involved. Each environment has one drawing
function (named by its spec's ``draw``) with the signature

    draw(layout, positions[T, 2], path, title=None, *, ax=None)

that writes one episode's picture to ``path`` (PNG) and returns the path, or,
given ``ax``, draws into that axes and returns None (``path`` is then unused):
`plot_grid` lays out several episodes that way. Paths show the direction of
travel: the line is coloured by time (`TIME_CMAP`, dark at the start, light at
the end) with arrowheads along it, from the start (orange diamond) to the end
(red star).
"""

from __future__ import annotations

import importlib
import math
import os
import string
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

START_STYLE = dict(marker="D", color="tab:orange", markersize=11, alpha=0.85, zorder=5)
"""The start marker (the paper's orange diamond)."""
END_STYLE = dict(marker="*", color="tab:red", markersize=14, alpha=0.85, zorder=5)
TIME_CMAP = "viridis"
"""Colour map of a path over time (start: dark purple, end: yellow)."""
ARROWS = 6
"""Arrowheads drawn along a path, evenly spaced in time."""
SUCCESS_COLOUR, FAILURE_COLOUR = "tab:green", "tab:red"
"""Frame and title colour of a grid panel whose episode succeeded / did not."""


# ------------------------------------------------------------------ shared helpers
def new_axes(size_in: float = 5.0, title: str | None = None) -> tuple[Figure, Axes]:
    """A square figure with one equal-aspect axes and no ticks."""
    fig = Figure(figsize=(size_in, size_in))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    _bare(ax)
    if title:
        ax.set_title(title)
    return fig, ax


def _bare(ax: Axes) -> None:
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def _axes(ax: Axes | None, title: str | None, size_in: float = 5.0) -> tuple[Figure | None, Axes]:
    """A new figure's axes, or ``ax`` (no figure to save) made bare."""
    if ax is None:
        return new_axes(size_in, title)
    _bare(ax)
    if title:
        ax.set_title(title)
    return None, ax


def _done(fig: Figure | None, path: str | os.PathLike | None) -> str | None:
    if fig is None:
        return None
    if path is None:
        raise ValueError("a path to write is required when no axes is given")
    return save(fig, path)


def draw_path(ax: Axes, xy: np.ndarray, breaks: np.ndarray | None = None,
              arrows: int = ARROWS) -> None:
    """Draws a trajectory coloured by time, with arrowheads and start/end markers.

    Args:
      ax: the axes.
      xy: float[T, 2] points in plot coordinates.
      breaks: bool[T - 1], True where the segment from point t to t + 1 must
        not be drawn (e.g. a wrap-around move).
      arrows: arrowheads along the path (on drawn, non-zero segments).
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    if len(xy) == 0:
        return
    if len(xy) > 1:
        seg = np.stack([xy[:-1], xy[1:]], axis=1)  # [T - 1, 2, 2]
        keep = np.ones(len(seg), bool) if breaks is None else ~np.asarray(breaks, bool)
        times = np.linspace(0.0, 1.0, len(seg))
        lines = LineCollection(seg[keep], cmap=TIME_CMAP, linewidths=2.0, alpha=0.9, zorder=4)
        lines.set_array(times[keep])
        lines.set_clim(0.0, 1.0)
        ax.add_collection(lines)
        moving = keep & (np.abs(seg[:, 1] - seg[:, 0]).sum(-1) > 1e-9)
        cmap = lines.get_cmap()
        for k in _arrow_segments(moving, arrows):
            ax.annotate("", xy=seg[k, 1], xytext=seg[k, 0], zorder=5,
                        arrowprops=dict(arrowstyle="-|>", color=cmap(times[k]),
                                        mutation_scale=14, linewidth=0, shrinkA=0, shrinkB=0))
    ax.plot(*xy[0], **START_STYLE)
    ax.plot(*xy[-1], **END_STYLE)


def _arrow_segments(moving: np.ndarray, count: int) -> list[int]:
    """Indices of up to ``count`` segments among ``moving`` (bool[S]), spread over time."""
    idx = np.flatnonzero(moving)
    if len(idx) == 0 or count < 1:
        return []
    picks = np.linspace(0, len(idx) - 1, count + 2)[1:-1] if len(idx) > count else range(len(idx))
    return sorted({int(idx[int(round(p))]) for p in picks})


PICTURE_FORMATS = ("png", "pdf", "svg")
"""What ``--plot`` writes, chosen by the file's extension."""


def picture_format(path: str | os.PathLike) -> str:
    """The format of a picture path by its extension (:data:`PICTURE_FORMATS`).

    Raises:
        ValueError: another extension (one line naming the accepted ones).
    """
    ext = os.path.splitext(os.fspath(path))[1].lower().lstrip(".")
    if ext not in PICTURE_FORMATS:
        raise ValueError(f"{os.fspath(path)!r}: a picture is written as "
                         f"{', '.join('.' + f for f in PICTURE_FORMATS)}, by its extension")
    return ext


def save(fig: Figure, path: str | os.PathLike, dpi: int = 120) -> str:
    """Writes the figure in the format of its extension (:func:`picture_format`; creating
    the folder) and returns the path."""
    path = os.fspath(path)
    fmt = picture_format(path)
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight", format=fmt)
    return path


# ----------------------------------------------------------------------- grids
class Panel(NamedTuple):
    """One episode of a grid: what the env's drawing function takes, and its outcome.

    Attributes:
      layout: the episode's layout arrays (`RunResult.layouts` of one episode).
      positions: float[T, 2] the positions to draw.
      caption: the panel's title (e.g. "episode 3: success after 41 steps").
      success: whether the episode succeeded (green frame) or not (red frame).
    """

    layout: dict
    positions: np.ndarray
    caption: str
    success: bool


def drawer(spec_draw: str) -> Callable[..., Any]:
    """The drawing function named by an env spec's ``draw`` (``"module:function"``)."""
    module, _, function = spec_draw.partition(":")
    return getattr(importlib.import_module(module), function)


def plot_grid(draw: Callable[..., Any], panels: Sequence[Panel], path: str | os.PathLike,
              title: str | None = None, cols: int | None = None,
              panel_in: float = 3.2) -> str:
    """Draws several episodes side by side, each framed by its outcome.

    Args:
      draw: the env's drawing function (module docstring), called with ``ax=``.
      panels: the episodes, in reading order.
      path: PNG file to write.
      title: the figure's title (e.g. the formula); a line saying how to read
        the panels is added below it.
      cols: panels per row (default: about the square root of their number).
      panel_in: size of one panel, in inches.

    Returns:
      The path written.
    """
    if not panels:
        raise ValueError("no episodes to draw")
    n = len(panels)
    cols = cols or math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(cols * panel_in, rows * panel_in + 0.8))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, panel in zip(axes.flat, panels, strict=False):
        draw(panel.layout, panel.positions, None, None, ax=ax)
        colour = SUCCESS_COLOUR if panel.success else FAILURE_COLOUR
        ax.set_title(panel.caption, color=colour, fontsize=9)
        for spine in ax.spines.values():
            spine.set_visible(True)
            spine.set_edgecolor(colour)
            spine.set_linewidth(3.0)
    for ax in axes.flat[n:]:
        ax.set_axis_off()
    legend = ("green frame: success, red: none; path coloured by time "
              "(dark → light, arrows), ◆ start, ★ end")
    fig.suptitle(f"{title}\n{legend}" if title else legend, fontsize=10)
    return save(fig, path)


# ----------------------------------------------------------------------- LetterWorld
def plot_letters(
    letter_map: np.ndarray,
    trajectory_xy: np.ndarray,
    path: str | os.PathLike | None,
    title: str | None = None,
    *,
    ax: Axes | None = None,
) -> str | None:
    """Draws a LetterWorld layout, the start and the agent's trajectory.

    Row 0 is drawn at the top, as LetterWorld indexes cells. Moves that wrap
    around an edge are not drawn as lines across the grid.

    Args:
      letter_map: int[N, N] letter index per cell, -1 where empty
        (`state.info["letter_map"]`).
      trajectory_xy: int[T, 2] agent cells (row, col) over time, as stacked
        `state.info["agent"]`; the first is the start.
      path: PNG file to write (unused with ``ax``).
      title: optional title (e.g. the formula).
      ax: draw into this axes instead of a new figure.

    Returns:
      The path written (None with ``ax``).
    """
    letter_map = np.asarray(letter_map)
    n = letter_map.shape[0]
    fig, ax = _axes(ax, title)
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
    return _done(fig, path)


def draw_letters(layout: dict, positions: np.ndarray, path: str | os.PathLike | None,
                 title: str | None = None, *, ax: Axes | None = None) -> str | None:
    """LetterWorld's picture of one episode (its spec's ``draw``): `plot_letters` of
    ``layout["letter_map"]`` and the agent cells ``positions`` int[T, 2]."""
    return plot_letters(layout["letter_map"], np.asarray(positions).astype(int), path, title,
                        ax=ax)


# ----------------------------------------------------------------------- ZoneEnv
ZONE_COLOURS = {"j": "black", "r": "tab:red", "w": "lightgrey", "y": "gold"}
"""Fill colour of each ZoneEnv proposition's zones."""


def plot_zones(
    zones: np.ndarray,
    trajectory_xy: np.ndarray,
    path: str | os.PathLike | None,
    title: str | None = None,
    propositions: tuple[str, ...] = ("j", "r", "w", "y"),
    zone_radius: float = 0.25,
    arena: float = 2.4,
    *,
    ax: Axes | None = None,
) -> str | None:
    """Draws a ZoneEnv layout from above, the start and the robot's trajectory (Fig. 9-13).

    Args:
      zones: float[8, 2] zone centres; zone i has colour `propositions[i // 2]`
        (`state.info["zones"]`).
      trajectory_xy: float[T, 2] robot positions (x, y) over time; the first is the start.
      path: PNG file to write (unused with ``ax``).
      title: optional title (e.g. the formula).
      propositions: the colour of each pair of zones.
      zone_radius: radius of the zone discs.
      arena: position of the walls' inner faces.
      ax: draw into this axes instead of a new figure.

    Returns:
      The path written (None with ``ax``).
    """
    from matplotlib.patches import Circle, Rectangle

    fig, ax = _axes(ax, title)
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
    return _done(fig, path)


def draw_zones(layout: dict, positions: np.ndarray, path: str | os.PathLike | None,
               title: str | None = None, *, ax: Axes | None = None) -> str | None:
    """ZoneEnv's picture of one episode (its spec's ``draw``): `plot_zones` of
    ``layout["zones"]`` and the robot positions float[T, 2]."""
    return plot_zones(layout["zones"], positions, path, title, ax=ax)


# ----------------------------------------------------------------------- Ant-16rooms
def plot_ant16rooms(
    layout: dict | None,
    positions: np.ndarray,
    path: str | os.PathLike | None,
    title: str | None = None,
    label_radius: float = 1.0,
    *,
    ax: Axes | None = None,
) -> str | None:
    """Draws the 16-room maze from above, the room centres and the ant's path (Fig. 14).

    Args:
      layout: ``{"walls": float[W, 4], "obstacles": float[K, 4], "rooms": float[16, 2]}``,
        rectangles as (cx, cy, hx, hy) and room centres (x, y) in `PROPOSITIONS` order
        (`envs_mjx.ant16rooms.maze_layout()`; None or empty draws that maze).
      positions: float[T, 2] torso positions (x, y) over time; the first is the start.
      path: PNG file to write (unused with ``ax``).
      title: optional title (e.g. the formula).
      label_radius: radius of the discs around the room centres where a room's
        proposition holds.
      ax: draw into this axes instead of a new figure.

    Returns:
      The path written (None with ``ax``).
    """
    from matplotlib.patches import Circle, Rectangle

    if not layout:
        from envs_mjx.ant16rooms import maze_layout

        layout = maze_layout()
    fig, ax = _axes(ax, title, size_in=6.0)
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
    return _done(fig, path)
