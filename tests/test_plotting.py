"""Pictures of episodes: direction of travel, drawing into given axes, the grid of episodes."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.text import Annotation
from PIL import Image

from gcrl_ltl.rendering import plotting

LETTERS = {"letter_map": np.where(np.eye(7, dtype=bool), 0, -1)}


def _axes():
    fig = Figure()
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def test_path_is_coloured_by_time_with_arrows_and_breaks():
    ax = _axes()
    xy = np.stack([np.arange(20.0), np.zeros(20)], 1)
    breaks = np.zeros(19, bool)
    breaks[5] = True
    plotting.draw_path(ax, xy, breaks, arrows=4)
    (lines,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    times = lines.get_array()
    assert len(times) == 18 and np.all(np.diff(times) > 0)  # the broken segment is gone
    arrows = [t for t in ax.texts if isinstance(t, Annotation)]
    assert len(arrows) == 4
    for a in arrows:  # each arrow points along the travel (+x)
        assert a.xy[0] > a.xyann[0]


def test_drawing_into_given_axes():
    ax = _axes()
    assert plotting.draw_letters(LETTERS, np.array([(0, 0), (0, 1)]), None, ax=ax) is None
    assert ax.get_xlim() == (-0.5, 6.5)
    with pytest.raises(ValueError, match="path"):
        plotting.draw_zones({"zones": np.zeros((8, 2))}, np.zeros((3, 2)), None)


def _count(path, rgb):
    pixels = np.asarray(Image.open(path).convert("RGB")).reshape(-1, 3).astype(int)
    return int((np.abs(pixels - rgb).sum(1) < 30).sum())


GREEN, RED = (44, 160, 44), (214, 39, 40)  # tab:green, tab:red


@pytest.mark.parametrize("outcomes", [(True, False, True), (False, False, False)])
def test_grid_frames_each_episode_by_its_outcome(tmp_path, outcomes):
    path = tmp_path / "grid.png"
    cells = np.array([(0, 0), (0, 1), (1, 1)])
    panels = [plotting.Panel(LETTERS, cells, f"episode {i}", ok)
              for i, ok in enumerate(outcomes)]
    assert plotting.plot_grid(plotting.draw_letters, panels, path, "F a") == str(path)
    green, red = _count(path, GREEN), _count(path, RED)
    successes = sum(outcomes)
    if successes:
        assert green > 1000 * successes
    else:
        assert green < 50
    assert red > 1000 * (len(outcomes) - successes)
    with Image.open(path) as im:  # 2 x 2 panels for 3 episodes: wider than one panel
        assert im.size[0] > 500 and im.size[1] > 500


def test_grid_refuses_nothing(tmp_path):
    with pytest.raises(ValueError, match="no episodes"):
        plotting.plot_grid(plotting.draw_letters, [], tmp_path / "g.png")


@pytest.mark.parametrize("ext, magic", [("png", b"\x89PNG"), ("pdf", b"%PDF"), ("svg", b"<?xml")])
def test_the_picture_format_follows_the_extension(tmp_path, ext, magic):
    cells = np.array([(0, 0), (0, 1)])
    path = tmp_path / f"grid.{ext}"
    plotting.plot_grid(plotting.draw_letters, [plotting.Panel(LETTERS, cells, "e", True)], path)
    assert path.read_bytes().startswith(magic)
    with pytest.raises(ValueError, match="written as .png, .pdf, .svg"):
        plotting.picture_format(tmp_path / "grid.txt")
