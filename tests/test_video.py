"""Videos of recorded episodes: recording, captions, renderers, encoders, ``run --video``."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gcrl_ltl.commands.cli import main
from gcrl_ltl.rendering import recording, video
from planner.planning.search import Planner

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------ timing, paths
def test_timing_plays_in_real_time_below_the_frame_cap():
    assert video.timing(0.02) == (2, 25.0)  # ZoneEnv: every 2nd step of 0.02 s
    assert video.timing(0.05) == (1, 20.0)  # Ant-16rooms
    assert video.timing(None) == (1, video.GRID_FPS)  # LetterWorld


def test_video_path_is_checked(monkeypatch, tmp_path):
    with pytest.raises(video.VideoError, match=r"\.gif or \.mp4"):
        video.check_video_path(tmp_path / "x.avi")
    video.check_video_path(tmp_path / "x.GIF")
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # the extra is missing
    with pytest.raises(video.VideoError, match=r"'video' extra.*gcrl-ltl\[video\]"):
        video.check_video_path(tmp_path / "x.mp4")
    video.check_video_path(tmp_path / "x.gif")  # GIFs need only Pillow


def _frames(n, h=64, w=48):
    out = []
    for k in range(n):
        f = np.zeros((h, w, 3), np.uint8)
        f[:, : 4 * (k + 1)] = (255, 0, 0)
        out.append(f)
    return out


def test_gif_round_trip(tmp_path):
    from PIL import Image

    path = tmp_path / "sub" / "a.gif"
    assert video.write_video(iter(_frames(5)), path, fps=25) == 5
    with Image.open(path) as im:
        assert im.n_frames == 5 and im.size == (48, 64)
        assert im.info["duration"] == 40
        im.seek(4)
        red = np.asarray(im.convert("RGB"))[..., 0] > 128
        assert red[:, :20].all() and not red[:, 20:].any()


def test_mp4_round_trip(tmp_path):
    imageio = pytest.importorskip("imageio.v2")
    pytest.importorskip("imageio_ffmpeg")
    path = tmp_path / "a.mp4"
    assert video.write_video(iter(_frames(6)), path, fps=10) == 6
    frames = list(imageio.get_reader(path, format="FFMPEG").iter_data())
    assert len(frames) == 6 and frames[0].shape == (64, 48, 3)
    assert frames[5][:, :20, 0].mean() > 200 and frames[5][:, 28:, 0].mean() < 60


def test_no_frames_is_refused(tmp_path):
    with pytest.raises(video.VideoError, match="no frames"):
        video.write_video(iter([]), tmp_path / "a.gif", fps=4)


# ------------------------------------------------------------------ what happened when
def _plan_f_a_then_b():
    return Planner("F(a & F b)", ("a", "b"), exclusive=True).plan()


def test_plan_pointers_replay_the_agents_rule():
    plan = _plan_f_a_then_b()  # reach a, reach b, then hold
    trace = np.array([[0, 0], [1, 0], [0, 0], [0, 1], [0, 0]], bool)
    np.testing.assert_array_equal(recording.plan_pointers(plan, trace), [0, 1, 1, 2, 2])
    # b before a does not count: the pointer waits at "reach a"
    trace = np.array([[0, 1], [0, 0], [1, 0]], bool)
    np.testing.assert_array_equal(recording.plan_pointers(plan, trace), [0, 0, 1])


def test_automaton_states_follow_the_trace():
    trace = np.array([[0, 0], [1, 0], [0, 0], [0, 1]], bool)
    states = recording.automaton_states("F(a & F b)", ("a", "b"), trace)
    assert len(states) == 4
    assert states[0] == states[0].strip() and states[0].startswith("{")
    assert states[1] != states[0] and states[3] != states[1]  # after a, after b
    assert recording.automaton_states("F(a & F b)", ("a", "b"), trace[:1])[0] == states[0]


def _track(settled=-1, n=6):
    return recording.Track(np.zeros(n, int), (("prefix", "reach a"),), ("{0}",) * n,
                           np.zeros(n, np.int8), settled, settled)


def test_shown_steps_end_a_tail_after_the_outcome():
    assert recording.shown_steps(_track(settled=-1), 10, 3) == 10
    assert recording.shown_steps(_track(settled=2), 10, 3) == 6
    assert recording.shown_steps(_track(settled=8), 10, 3) == 10


def test_captions():
    lines = video.caption_lines(_track(), 3, 6, "F a", 0.02)
    assert lines[0] == "F a" and "t =   0.06 s" in lines[1] and "step 3/5" in lines[1]
    assert "undecided" in lines[1]
    assert lines[2] == "plan step 1/1 (prefix): reach a" and lines[3] == "automaton states {0}"
    replanned = dataclasses.replace(_track(), plan_step=None)
    assert "replanned" in video.caption_lines(replanned, 0, 6, "F a", None)[2]
    framed = video.with_caption(np.zeros((480, 480, 3), np.uint8), lines)
    assert framed.shape[1] == 480 and framed.shape[0] % 16 == 0 and framed.shape[0] > 480
    assert (framed[:480] == 0).all() and (framed[480:] < 128).any()  # text in the band


# ------------------------------------------------------------------ qpos through position
def test_recorded_states_are_found_for_every_position():
    """The recording position (unordered io_callback) inside a jitted, vmapped while_loop,
    as the rollouts call it, with the step counter and episode name the recording env
    keeps: every returned position finds its own state, also where a robot stands still
    and turns, and where two robots are pinned at the same spot at the same steps."""
    n, steps = 3, 6
    sink = {}
    position = recording._recording_position(lambda s: s.qpos[:2], sink)
    # episode 0 stands still and turns from step 3 on: positions repeat, states differ;
    # episodes 1 and 2 are pushed into the same corner from step 4 on, turning apart
    velocity = jnp.array([[1.0, 10.0, 0.5], [1.5, -3.0, 0.2], [-2.0, 4.0, 0.1]])
    corner = jnp.array([2.3, 2.3])

    def advance(q, t):
        q = jnp.where((jnp.arange(n)[:, None] == 0) & (t >= 3),
                      q + jnp.array([0.0, 0.0, 1.0]), q + velocity)
        pinned = (jnp.arange(n) >= 1) & (t >= 4)
        return q.at[:, :2].set(jnp.where(pinned[:, None], corner, q[:, :2]))

    @jax.jit
    def run(q):
        first = velocity[:, :2]  # each episode's first returned position, its name

        def body(c):
            q, xy, t = c
            q = advance(q, t)
            state = _QState(q, jnp.full(n, t + 1), first)
            xy = xy.at[t].set(jax.vmap(position)(state))
            jax.vmap(position)(state)  # read twice (as a rule may): the same state
            return q, xy, t + 1
        return jax.lax.while_loop(lambda c: c[2] < steps, body,
                                  (q, jnp.zeros((steps, n, 2)), 0))[1]

    xy = np.asarray(run(jnp.zeros((n, 3)))).transpose(1, 0, 2)  # [K, T, 2]
    qpos = recording._look_up(xy, sink)
    q = np.zeros((n, 3))
    for t in range(steps):
        q = np.asarray(advance(jnp.asarray(q), t))
        np.testing.assert_allclose(qpos[:, t], q, rtol=1e-6)
    assert len(set(map(bytes, xy[0, 2:].astype(np.float32)))) == 1  # it did stand still
    np.testing.assert_array_equal(xy[1, 4:], xy[2, 4:])             # they did meet
    assert not np.allclose(qpos[1, 4:, 2], qpos[2, 4:, 2])
    with pytest.raises(recording.RecordingError, match="do not match"):
        recording._look_up(xy + 1.0, sink)
    with pytest.raises(recording.RecordingError, match="start at the same position"):
        recording._look_up(xy[[1, 1]], sink)


@jax.tree_util.register_pytree_node_class
class _QState:
    """A minimal env state: ``pipeline_state.qpos``, the recording counter and episode."""

    def __init__(self, qpos, count, episode):
        self.qpos, self.count, self.episode = qpos, count, episode

    @property
    def pipeline_state(self):
        return self

    @property
    def info(self):
        return {recording.COUNT_KEY: self.count, recording.EPISODE_KEY: self.episode}

    def tree_flatten(self):
        return (self.qpos, self.count, self.episode), None

    @classmethod
    def tree_unflatten(cls, aux, children):
        return cls(*children)


# ------------------------------------------------------------------ LetterWorld end to end
@pytest.fixture(scope="module")
def letters_agent():
    from gcrl_ltl.acting.agent import LTLAgent

    return LTLAgent.load("letters")


def test_a_recording_knows_when_tracked_execution_replanned(letters_agent):
    # stepping on a, b or c adds obligations: tracked execution replans from the real
    # state, so the first plan's steps would be the wrong caption (the agent plans with
    # places, through plan_values, not the pairwise table alone)
    f = "((a | b | c) -> F(d & F(e & F f))) U (g & F h)"
    assert recording.record(letters_agent, f, episodes=16, seed=0).replanned
    assert not recording.record(letters_agent, "F(a & F b)", episodes=4, seed=0).replanned


def test_letters_recording_is_the_run_and_renders_as_a_grid(letters_agent, tmp_path):
    from PIL import Image

    rec = recording.record(letters_agent, "F(a & F b)", episodes=3, seed=1, timeout=12)
    run = letters_agent.run("F(a & F b)", episodes=3, seed=1, timeout=12)
    assert rec.qpos is None and rec.dt is None and rec.env_name == "letters"
    np.testing.assert_array_equal(rec.result.positions, run.positions)
    np.testing.assert_array_equal(rec.result.success, run.success)
    tr = recording.track(rec, 0)
    assert len(tr.states) == 13 and tr.verdict.shape == (13,)
    info = video.render_episode(rec, tmp_path / "l.gif", 0)
    assert info.renderer == "picture" and info.fps == video.GRID_FPS
    with Image.open(tmp_path / "l.gif") as im:
        assert im.n_frames == info.frames and 1 < info.frames <= 13
    with pytest.raises(video.VideoError, match="no physics"):
        video.render_episode(rec, tmp_path / "m.gif", 0, renderer="mujoco")


def test_run_video_refuses_a_bad_file_before_running(capsys, tmp_path):
    assert main(["run", "letters", "F a", "--video", str(tmp_path / "x.avi")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ".gif or .mp4" in err[0]


def test_run_plot_grid_and_gif(letters_agent, monkeypatch, capsys, tmp_path):
    monkeypatch.setattr("gcrl_ltl.commands.agent_cli._load_agent",
                        lambda name, **acting: letters_agent)
    png, gif = tmp_path / "grid.png", tmp_path / "run.gif"
    assert main(["run", "letters", "F(a & F b)", "--episodes", "3", "--timeout", "12",
                 "--plot", str(png), "--video", str(gif)]) == 0
    out = capsys.readouterr().out
    assert f"picture: {png}" in out and "video: " in out and "2-D picture" in out
    assert png.stat().st_size > 10_000 and gif.stat().st_size > 1_000


# ------------------------------------------------------------------ MuJoCo, every MJX env
_RENDER_EVERY_ENV = textwrap.dedent("""
    import json, sys
    import numpy as np
    from gcrl_ltl.rendering import video
    gl = video.prefer_headless_gl()
    import envs_mjx
    from gcrl_ltl.rendering.recording import physics_env
    out = {"gl": gl}
    for name in envs_mjx.names():
        env = envs_mjx.make(name)
        if physics_env(env) is None:
            continue
        spec = envs_mjx.spec(name)
        import jax
        state = jax.jit(env.reset)(jax.random.PRNGKey(0))
        layout = {k: np.asarray(v) for k, v in spec.layout(state).items()}
        try:
            frames = video.MujocoFrames(env, layout, tuple(env.propositions), size=96)
        except video.RendererUnavailable as e:
            out[name] = {"unavailable": str(e)}
            continue
        q0 = np.asarray(state.pipeline_state.qpos, float)
        q1 = q0.copy(); q1[:2] += 1.0
        xy = np.stack([q0[:2], q1[:2]])
        a, b = frames.frame(q0, xy[:1]), frames.frame(q1, xy)
        frames.close()
        out[name] = {"shape": list(a.shape), "std": float(a.std()),
                     "moved": float(np.abs(a.astype(int) - b).mean())}
    print(json.dumps(out))
""")


def test_mujoco_renderer_draws_every_mjx_env():
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}
    env.pop("MUJOCO_GL", None)
    done = subprocess.run([sys.executable, "-c", _RENDER_EVERY_ENV], capture_output=True,
                          text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    import envs_mjx

    names = [n for n in envs_mjx.names() if n != "letters"]
    assert set(names) <= set(out), out
    if all("unavailable" in out[n] for n in names):
        pytest.skip(f"no OpenGL context for MuJoCo here: {out[names[0]]['unavailable']}")
    assert out["gl"] == "egl"
    for n in names:
        assert out[n]["shape"] == [96, 96, 3] and out[n]["std"] > 5, (n, out[n])
        assert out[n]["moved"] > 0, (n, out[n])  # the robot moved, the picture changed


@pytest.mark.slow
def test_run_zones_video_mp4(tmp_path):
    """``gcrl-ltl run zones --video``: the recorded qpos are the judged rollout's, and the
    video is MuJoCo's (about a minute on a 2-core CPU, mostly compiling the rollout)."""
    imageio = pytest.importorskip("imageio.v2")
    script = textwrap.dedent(f"""
        import numpy as np
        from gcrl_ltl.rendering import video
        video.prefer_headless_gl()
        from gcrl_ltl.acting.agent import LTLAgent
        from gcrl_ltl.rendering.recording import record
        agent = LTLAgent.load("zones")
        rec = record(agent, "F r", episodes=2, seed=3, timeout=30)
        assert rec.qpos.shape == (2, 31, 3)
        np.testing.assert_allclose(rec.qpos[..., :2], rec.result.positions, atol=1e-6)
        info = video.render_episode(rec, {str(tmp_path / 'z.mp4')!r}, agent_env=agent.env)
        print(info.renderer, info.frames)
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env=env, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    renderer, frames = done.stdout.split()[-2:]
    reader = imageio.get_reader(tmp_path / "z.mp4", format="FFMPEG")
    assert renderer == "mujoco" and len(list(reader.iter_data())) == int(frames)
