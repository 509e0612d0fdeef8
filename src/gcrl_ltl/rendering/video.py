"""Videos of recorded episodes (:mod:`gcrl_ltl.rendering.recording`), written as GIF or MP4.

Two renderers draw the frames, each with a caption band below: the formula,
the time, the LTL3 verdict known so far, the plan step being pursued and the
states of the formula's automaton.

* ``"mujoco"``: MuJoCo's own renderer (``mujoco.Renderer``, offscreen) sets
  every step's recorded ``qpos`` into the env's model and renders it from a
  fixed camera above the arena; what is not a body of the model is added to
  the scene from the episode's layout (ZoneEnv's zones: flat discs in their
  proposition's colour). Headless it needs an OpenGL context without a
  display: ``MUJOCO_GL=egl`` (Mesa's EGL renders on the CPU) or
  ``MUJOCO_GL=osmesa``. :func:`prefer_headless_gl` picks EGL when nothing was
  chosen; it must run before ``mujoco`` is imported (the CLI does this).
* ``"picture"``: the env's 2-D picture (its spec's ``draw``, :mod:`gcrl_ltl.rendering.plotting`)
  of the path so far, one per frame. The renderer of envs without physics
  (LetterWorld: the grid, the letters and the agent's path), and the fallback
  of ``renderer="auto"`` when MuJoCo cannot get an OpenGL context.

Encoding: ``.gif`` with Pillow (installed with matplotlib); ``.mp4`` (H.264)
with imageio and imageio-ffmpeg, the ``video`` extra (``pip install
'gcrl-ltl[video]'``).

Frames: envs with a clock (``dt``) play in real time at up to `MAX_FPS` frames
per second (ZoneEnv: every 2nd step of 0.02 s at 25 fps); LetterWorld at
`GRID_FPS` steps per second. An episode is shown until `TAIL_SECONDS` after
its outcome was settled (its LTL3 verdict became final, or it reached the
accepting stretch it kept to the end), else to its end.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcrl_ltl.rendering.recording import Recording, Track, physics_env, shown_steps, track

VIDEO_SUFFIXES = (".gif", ".mp4")
MAX_FPS = 30.0
"""Highest frame rate of a real-time video; steps are skipped to stay below it."""
GRID_FPS = 4.0
"""Steps per second of a video of an env without a clock (LetterWorld)."""
TAIL_SECONDS = 1.0
"""How long an episode is still shown after its verdict became final."""
SIZE = 480
"""Width and height of the rendered scene, in pixels (the caption band is added below)."""
CAPTION_LINES, CAPTION_FONT = 4, 14
_VERDICT = {1: "satisfied", 0: "undecided", -1: "violated"}
_OUTLINE = np.array([0.25, 0.25, 0.25, 1.0], np.float32)
_TRAIL_SEGMENTS = 400


def _time_cmap() -> Any:
    from matplotlib import colormaps

    from gcrl_ltl.rendering.plotting import TIME_CMAP

    return colormaps[TIME_CMAP]


class VideoError(ValueError):
    """A video cannot be written as asked (bad file name, missing extra)."""


class RendererUnavailable(RuntimeError):
    """MuJoCo's renderer could not be started (no OpenGL context)."""


# ------------------------------------------------------------------ checks, GL
def check_video_path(path: str | os.PathLike) -> None:
    """Refuses a file name that cannot be written as a video, before anything runs.

    Raises:
        VideoError: not ``.gif`` / ``.mp4``, or ``.mp4`` without the ``video`` extra.
    """
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix not in VIDEO_SUFFIXES:
        raise VideoError(f"a video is written as .gif or .mp4, got {os.fspath(path)!r}")
    if suffix == ".mp4":
        try:
            import imageio.v2  # noqa: F401
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise VideoError("writing .mp4 needs the 'video' extra: pip install "
                             "'gcrl-ltl[video]' (or write a .gif)") from None


def prefer_headless_gl() -> str:
    """Chooses EGL for MuJoCo's renderer when no OpenGL backend was chosen and there is no
    display; only effective before ``mujoco`` is imported. Returns ``MUJOCO_GL``'s value."""
    no_display = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if "mujoco" not in sys.modules and no_display and not os.environ.get("MUJOCO_GL"):
        os.environ["MUJOCO_GL"] = "egl"
    return os.environ.get("MUJOCO_GL", "")


# ------------------------------------------------------------------ renderers
class MujocoFrames:
    """Frames of an MJX env from MuJoCo's offscreen renderer.

    Args:
        sim: the env with ``mj_model`` (:func:`gcrl_ltl.rendering.recording.physics_env`).
        layout: the episode's layout arrays; ``"zones"`` float ``[Z, 2]`` are drawn
            as discs coloured by ``propositions`` (zone i: ``propositions[i // (Z / P)]``).
        propositions: the env's propositions.
        size: width and height in pixels.

    Raises:
        RendererUnavailable: no OpenGL context (message says what to set).
    """

    name = "mujoco"

    def __init__(self, sim: Any, layout: dict, propositions: tuple[str, ...],
                 size: int = SIZE) -> None:
        import copy

        import mujoco

        self._mujoco = mujoco
        self.model = copy.copy(sim.mj_model)  # visual settings change; the env's stays as is
        self.data = mujoco.MjData(self.model)
        vis = self.model.vis
        vis.global_.offwidth = max(vis.global_.offwidth, size)
        vis.global_.offheight = max(vis.global_.offheight, size)
        vis.headlight.ambient[:] = 0.45
        vis.headlight.diffuse[:] = 0.55
        try:
            self.renderer = mujoco.Renderer(self.model, size, size)
        except Exception as e:  # noqa: BLE001 - any GL failure means: use another renderer
            gl = os.environ.get("MUJOCO_GL") or "glfw (default)"
            raise RendererUnavailable(
                f"MuJoCo's renderer has no OpenGL context (MUJOCO_GL={gl}: "
                f"{str(e).splitlines()[0] if str(e) else type(e).__name__}); set MUJOCO_GL=egl "
                "or osmesa before mujoco is imported") from None
        self.camera = _overview_camera(mujoco, self.model)
        radius = float(getattr(getattr(sim, "config", None), "zone_radius", 0.25))
        self._discs = _zone_discs(layout, propositions, radius)

    def frame(self, qpos: np.ndarray, xy_so_far: np.ndarray) -> np.ndarray:
        """uint8 ``[H, W, 3]`` of the model at ``qpos`` (float ``[nq]``), with the zones and
        the path so far (``xy_so_far`` float ``[t + 1, 2]``, a line coloured by time)."""
        mujoco = self._mujoco
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        self.renderer.update_scene(self.data, self.camera)
        scene = self.renderer.scene
        eye = np.eye(3).ravel()
        for centre, rgba, radius in self._discs:
            for r, z, colour in ((radius + 0.025, 0.001, _OUTLINE), (radius, 0.002, rgba)):
                if scene.ngeom >= scene.maxgeom:
                    break
                mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_CYLINDER,
                                    np.array([r, z, 0.0]), np.array([*centre, z]), eye, colour)
                scene.ngeom += 1
        xy = np.asarray(xy_so_far, float).reshape(-1, 2)
        step = max(1, len(xy) // _TRAIL_SEGMENTS)
        xy = np.concatenate([xy[::step], xy[-1:]])
        cmap = _time_cmap()
        for k in range(len(xy) - 1):
            if scene.ngeom >= scene.maxgeom:
                break
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), eye,
                                np.array(cmap(k / max(len(xy) - 2, 1)), np.float32))
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, 3.0,
                                 np.array([*xy[k], 0.01]), np.array([*xy[k + 1], 0.01]))
            scene.ngeom += 1
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def _overview_camera(mujoco: Any, model: Any) -> Any:
    """A free camera above the static geoms (walls, obstacles), tilted 20° from vertical."""
    static = [g for g in range(model.ngeom)
              if model.geom_bodyid[g] == 0 and model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE]
    if static:
        half = [model.geom_size[g, :2] if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
                else np.full(2, model.geom_rbound[g]) for g in static]
        lo = np.min([model.geom_pos[g, :2] - h for g, h in zip(static, half, strict=True)], 0)
        hi = np.max([model.geom_pos[g, :2] + h for g, h in zip(static, half, strict=True)], 0)
    else:
        lo, hi = model.stat.center[:2] - 2.5, model.stat.center[:2] + 2.5
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (*((lo + hi) / 2), 0.0)
    half = float(np.max(hi - lo)) / 2
    cam.distance = 1.2 * half / math.tan(math.radians(model.vis.global_.fovy / 2))
    cam.elevation, cam.azimuth = -70.0, 90.0
    return cam


def _zone_discs(layout: dict, propositions: tuple[str, ...],
                radius: float) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """(centre float[2], rgba float32[4], radius) of every zone of the layout."""
    from matplotlib.colors import to_rgba

    from gcrl_ltl.rendering.plotting import ZONE_COLOURS

    zones = np.asarray(layout.get("zones", np.zeros((0, 2))), float).reshape(-1, 2)
    per = max(len(zones) // max(len(propositions), 1), 1)
    discs = []
    for i, (x, y) in enumerate(zones):
        prop = propositions[min(i // per, len(propositions) - 1)]
        rgba = np.array(to_rgba(ZONE_COLOURS.get(prop, "tab:green")), np.float32)
        discs.append((np.array([x, y]), rgba, radius))
    return discs


class PictureFrames:
    """Frames from the env's 2-D picture of the path so far (its spec's ``draw``).

    Args:
        draw: the env's drawing function (:mod:`gcrl_ltl.rendering.plotting`, called with ``ax=``).
        layout: the episode's layout arrays.
        size: width and height in pixels.
    """

    name = "picture"

    def __init__(self, draw: Callable[..., Any], layout: dict, size: int = SIZE) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.draw, self.layout = draw, layout
        self.fig = Figure(figsize=(size / 100, size / 100), dpi=100)
        self.canvas = FigureCanvasAgg(self.fig)

    def frame(self, qpos: np.ndarray | None, xy_so_far: np.ndarray) -> np.ndarray:
        """uint8 ``[H, W, 3]`` of the path ``xy_so_far`` float ``[t + 1, 2]``."""
        del qpos
        self.fig.clear()
        ax = self.fig.add_axes((0.02, 0.02, 0.96, 0.96))
        self.draw(self.layout, xy_so_far, None, None, ax=ax)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        self.fig.clear()


# ------------------------------------------------------------------ captions
def caption_lines(tr: Track, t: int, total: int, formula: str, dt: float | None) -> list[str]:
    """The caption of step ``t`` of an episode of ``total`` steps."""
    clock = f"t = {t * dt:6.2f} s, " if dt else ""
    verdict = _VERDICT[int(tr.verdict[t])]
    lines = [formula, f"{clock}step {t}/{total - 1}   verdict so far: {verdict}"]
    if tr.plan_step is None:
        lines.append("plan: replanned during the episode (steps not shown)")
    else:
        k = int(tr.plan_step[t])
        part, text = tr.plan_steps[k]
        lines.append(f"plan step {k + 1}/{len(tr.plan_steps)} ({part}): {text}")
    lines.append(f"automaton states {tr.states[t]}")
    return lines


def with_caption(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """``frame`` (uint8 ``[H, W, 3]``) with a white band of caption lines below it."""
    from PIL import Image, ImageDraw, ImageFont

    h, w = frame.shape[:2]
    line_h = CAPTION_FONT + 4
    band = CAPTION_LINES * line_h + 8
    band += (-(h + band)) % 16  # H.264 wants sizes in multiples of 16
    image = Image.new("RGB", (w, h + band), "white")
    image.paste(Image.fromarray(frame), (0, 0))
    pen = ImageDraw.Draw(image)
    try:
        font = ImageFont.load_default(size=CAPTION_FONT)
    except TypeError:  # Pillow < 10.1
        font = ImageFont.load_default()
    for i, text in enumerate(lines[:CAPTION_LINES]):
        pen.text((6, h + 4 + i * line_h), _fit(pen, text, font, w - 12), fill="black",
                 font=font)
    return np.asarray(image)


def _fit(pen: Any, text: str, font: Any, width: int) -> str:
    if pen.textlength(text, font=font) <= width:
        return text
    while text and pen.textlength(text + "…", font=font) > width:
        text = text[:-1]
    return text + "…"


# ------------------------------------------------------------------ encoding
def write_video(frames: Iterable[np.ndarray], path: str | os.PathLike, fps: float) -> int:
    """Writes uint8 ``[H, W, 3]`` frames (all of one size) as GIF or MP4 by the suffix.

    Returns:
        The number of frames written.

    Raises:
        VideoError: as :func:`check_video_path`; no frames.
    """
    path = os.fspath(path)
    check_video_path(path)
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    if path.lower().endswith(".gif"):
        from PIL import Image

        images = [Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=255)
                  for f in frames]
        if not images:
            raise VideoError("no frames to write")
        images[0].save(path, save_all=True, append_images=images[1:], loop=0,
                       duration=max(int(round(1000 / fps)), 20), disposal=1)
        return len(images)
    import imageio.v2 as imageio

    count = 0
    with warnings.catch_warnings():  # ffmpeg is started by fork + exec: no deadlock
        warnings.filterwarnings("ignore", r"os\.fork\(\) was called", RuntimeWarning)
        with imageio.get_writer(path, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                                pixelformat="yuv420p", macro_block_size=16,
                                ffmpeg_log_level="error") as writer:
            for f in frames:
                writer.append_data(f)
                count += 1
    if count == 0:
        raise VideoError("no frames to write")
    return count


# ------------------------------------------------------------------ one episode
@dataclass(frozen=True)
class VideoInfo:
    """What :func:`render_episode` wrote.

    Attributes:
        path: the file.
        renderer: ``"mujoco"`` or ``"picture"``.
        gl: MuJoCo's OpenGL backend (``MUJOCO_GL``) for ``"mujoco"``, else "".
        frames: frames written.
        fps: frames per second.
        steps: env steps shown (every ``stride``-th is a frame).
        note: why the fallback renderer was used, else "".
    """

    path: str
    renderer: str
    gl: str
    frames: int
    fps: float
    steps: int
    note: str = ""

    @property
    def seconds(self) -> float:
        return self.frames / self.fps

    def describe(self) -> str:
        how = f"MuJoCo renderer, MUJOCO_GL={self.gl}" if self.renderer == "mujoco" else (
            "the env's 2-D picture per frame")
        text = (f"{self.path} ({how}; {self.frames} frames at {self.fps:g} fps = "
                f"{self.seconds:.1f} s, {self.steps} env steps)")
        return f"{text}; {self.note}" if self.note else text


def timing(dt: float | None) -> tuple[int, float]:
    """``(stride, fps)``: every ``stride``-th env step is a frame, played at ``fps``."""
    if not dt:
        return 1, GRID_FPS
    rate = 1.0 / dt
    stride = max(1, math.ceil(rate / MAX_FPS - 1e-9))
    return stride, rate / stride


def render_episode(recording: Recording, path: str | os.PathLike, episode: int = 0, *,
                   renderer: str = "auto", size: int = SIZE, agent_env: Any = None) -> VideoInfo:
    """Renders one recorded episode as a captioned video.

    Args:
        recording: from :func:`gcrl_ltl.rendering.recording.record`.
        path: ``.gif`` or ``.mp4`` file to write.
        episode: which recorded episode (``< K``).
        renderer: ``"mujoco"``, ``"picture"`` or ``"auto"`` (MuJoCo for envs with
            physics, falling back to the picture when there is no OpenGL context).
        size: scene width and height in pixels.
        agent_env: the env the recording was made in (for its model; default a
            fresh one of ``recording.env_name``).

    Returns:
        What was written (:class:`VideoInfo`).

    Raises:
        VideoError: bad path or renderer, or missing extra.
        RendererUnavailable: ``renderer="mujoco"`` without an OpenGL context.
    """
    import envs_mjx
    from gcrl_ltl.rendering.plotting import drawer

    if renderer not in ("auto", "mujoco", "picture"):
        raise VideoError(f"renderer must be auto, mujoco or picture, got {renderer!r}")
    check_video_path(path)
    r = recording.result
    if not 0 <= episode < len(r.traces):
        raise VideoError(f"episode {episode} was not recorded (0..{len(r.traces) - 1})")
    spec = envs_mjx.spec(recording.env_name)
    layout = {k: np.asarray(v[episode]) for k, v in r.layouts.items()}
    frames_of, note = None, ""
    if renderer != "picture" and recording.qpos is not None:
        sim = physics_env(agent_env) if agent_env is not None else envs_mjx.make(spec.name)
        try:
            frames_of = MujocoFrames(sim, layout, tuple(r.props), size)
        except RendererUnavailable as e:
            if renderer == "mujoco":
                raise
            note = f"fallback: {e}"
    elif renderer == "mujoco":
        raise VideoError(f"{spec.name} has no physics to render with MuJoCo; use the picture")
    if frames_of is None:
        frames_of = PictureFrames(drawer(spec.draw), layout, size)
    tr = track(recording, episode)
    total = len(r.traces[episode])
    stride, fps = timing(recording.dt)
    tail = int(round(TAIL_SECONDS * (1 / recording.dt if recording.dt else GRID_FPS)))
    shown = shown_steps(tr, total, tail)
    times = list(range(0, shown, stride))
    if times[-1] != shown - 1:
        times.append(shown - 1)

    def frames() -> Iterator[np.ndarray]:
        for t in times:
            qpos = None if recording.qpos is None else recording.qpos[episode, t]
            image = frames_of.frame(qpos, r.positions[episode, : t + 1])
            yield with_caption(image, caption_lines(tr, t, total, r.formulas[episode],
                                                    recording.dt))

    try:
        count = write_video(frames(), path, fps)
    finally:
        frames_of.close()
    gl = os.environ.get("MUJOCO_GL", "") if frames_of.name == "mujoco" else ""
    return VideoInfo(os.fspath(path), frames_of.name, gl, count, fps, shown, note)
