"""Offscreen rendering under EGL (Mesa llvmpipe on a CPU-only machine)."""

import re
import subprocess
import sys

import numpy as np
import pytest

from mjfuzzy.errors import ConfigError, UnknownNameError
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.output.progress import DELAY_ENV
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.viz.scene import scene_path
from mjfuzzy.viz.video import (
    Renderer,
    VideoOptions,
    frame_steps,
    make_video,
    read_video,
    render_frames,
)

pytestmark = pytest.mark.render
SMALL = VideoOptions(fps=20, size=(160, 120))
BARE = VideoOptions(fps=20, size=(160, 120), overlay=False)  # no text: pixels = the model


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in ("pendulum", "arm"):
        sc = get_scenario(name)
        if name == "pendulum":
            sc = sc.replace(x0=(0.6, 0.0))
        out[name] = (simulate(sc, make_plant(sc, "mujoco"), steps=60),
                     simulate(sc, steps=60))
    return out


def _body_region(frames, top=30):
    """The frame without the text overlay band."""
    return np.asarray(frames)[:, top:].astype(float)


def test_frames_are_not_blank(runs):
    frames = np.asarray(list(render_frames(runs["pendulum"][0], SMALL)))
    # 60 steps of 10 ms = 0.6 s at 20 fps: frames at 0, 0.05, ..., 0.6 s -> 13
    assert frames.shape == (13, 120, 160, 3)
    assert frames.std() > 10  # more than a flat colour
    assert len(np.unique(frames[0].reshape(-1, 3), axis=0)) > 50


@pytest.mark.parametrize("name", ["pendulum", "arm"])
def test_the_model_visibly_moves(runs, name):
    tr = runs[name][0]
    frames = np.asarray(list(render_frames(tr, BARE)), float)
    moved = np.abs(frames[0] - frames[-1]).mean()
    # a run that stands still renders identical first and last frames
    still = tr.__class__({**tr.arrays, "qpos": np.repeat(tr.arrays["qpos"][:1],
                                                          tr.arrays["qpos"].shape[0], 0)},
                         tr.config)
    frozen = np.asarray(list(render_frames(still, BARE)), float)
    assert np.abs(frozen[0] - frozen[-1]).mean() == 0.0
    assert moved > 1.0, moved


def test_video_file_frame_count_size_and_fps(runs, tmp_path):
    tr = runs["arm"][0]
    path = make_video(tr, tmp_path / "arm.mp4", VideoOptions(fps=25, size=(320, 240)))
    video = read_video(path)
    # the whole run at 25 fps, both ends shown: floor(N Te 25) + 1 frames
    assert video.shape == (int(tr.n_steps * 0.01 * 25 + 1e-9) + 1, 240, 320, 3)
    assert video.metadata.fps == pytest.approx(25)
    gif = make_video(tr, tmp_path / "arm.gif", SMALL)
    assert read_video(gif).shape[1:3] == (120, 160)


def test_ghost_appears_only_when_asked(runs):
    mj, an = runs["pendulum"]
    plain = _body_region(list(render_frames(mj, SMALL)))
    not_asked = _body_region(list(render_frames(mj, SMALL, ghost=an)))
    asked = _body_region(list(render_frames(mj, VideoOptions(fps=20, size=(160, 120),
                                                             ghost=True), ghost=an)))
    np.testing.assert_array_equal(plain, not_asked)
    assert np.abs(asked - plain).mean() > 0.5


def test_rendering_is_deterministic(runs):
    tr = runs["arm"][0]
    a = np.asarray(list(render_frames(tr, SMALL)))
    b = np.asarray(list(render_frames(tr, SMALL)))
    np.testing.assert_array_equal(a, b)


def test_plot_panel_and_analytic_runs(runs):
    mj, an = runs["pendulum"]
    f = next(iter(render_frames(mj, VideoOptions(fps=20, size=(160, 120), plot=True))))
    assert f.shape[0] == 120 and f.shape[1] > 160
    # an analytic run renders too (the cart's position is rebuilt from eq. 28's model)
    frames = np.asarray(list(render_frames(an, SMALL)))
    assert frames.std() > 10


def test_renderer_bad_inputs():
    scene = scene_path(simulate(get_scenario("arm"), steps=2))
    with pytest.raises(UnknownNameError, match="cameras"):
        Renderer(scene, (160, 120), camera="nope")
    with pytest.raises(ConfigError, match="offscreen buffer"):
        Renderer(scene, (4000, 3000))
    with pytest.raises(ConfigError, match="fps"):
        VideoOptions(fps=0)


def _cli(*args, env=None):
    import os

    e = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "mjfuzzy.cli", *args], capture_output=True,
                          text=True, timeout=300, env=e)


@pytest.mark.timing  # waits on another process or the clock (.ci/run: beside busy ones)
@pytest.mark.parametrize("delay", ["inf", "0"])
def test_cli_video(tmp_path, delay):
    """The video command's output, and its progress bar forced off and on (the bar's
    threshold from MJFUZZY_PROGRESS_DELAY, not from how fast this machine draws)."""
    out = tmp_path / "p.mp4"
    r = _cli("video", "pendulum", "--steps", "40", "--size", "160x120", "--ghost", "--plot",
             "--out", str(out), env={DELAY_ENV: delay})
    assert r.returncode == 0, r.stderr
    assert read_video(out).shape[0] == 13  # 0.4 s at 30 fps: 0, 1/30, ..., 12/30 s
    if delay == "inf":
        assert r.stderr == ""  # nothing but the bar ever writes to stderr here
    else:
        # the runs' bars (the MuJoCo run and its Euler ghost), then the frames'
        lines = r.stderr.splitlines()
        assert all(re.match(r"[\w .-]+: +\d+%\|", line) for line in lines), lines
        assert any(line.startswith("pendulum on pendulum-mujoco: 100%") for line in lines)
        assert lines[-1].startswith("rendering p.mp4: 100%") and "13/13" in lines[-1]


@pytest.mark.parametrize("args,env,msg", [
    (["video", "arm", "--out", "/proc/nope/v.mp4"], None, "cannot write /proc/nope/v.mp4"),
    (["video", "arm", "--camera", "nope"], None, "no camera named 'nope'"),
    (["video", "arm", "--size", "4000x3000"], None, "offscreen buffer"),
    (["video", "arm", "--size", "big"], None, "WIDTHxHEIGHT"),
    (["video", "arm", "--out", "v.avi"], None, ".mp4 or .gif"),
    (["video", "arm"], {"MUJOCO_GL": "osmesa"}, "libosmesa6"),
    (["video", "arm"], {"MUJOCO_GL": "bogus"}, "MUJOCO_GL=osmesa"),
])
def test_cli_video_bad_input(args, env, msg, tmp_path):
    r = _cli(*args, env=env)
    assert r.returncode == 2, r.stderr
    assert msg in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_video_flag_on_run_and_compare(tmp_path):
    import os

    env = dict(os.environ, PYTHONPATH=os.getcwd())
    for args in (["run", "pendulum", "--plant", "mujoco", "--steps", "30", "--no-figures",
                  "--video", "--size", "160x120"],
                 ["compare", "arm", "--steps", "30", "--video", "--size", "160x120"]):
        r = subprocess.run([sys.executable, "-m", "mjfuzzy.cli", *args], capture_output=True,
                           text=True, timeout=300, cwd=tmp_path, env=env)
        assert r.returncode == 0, r.stderr
    for name in ("pendulum-mujoco.mp4", "compare-arm.mp4"):
        v = read_video(tmp_path / "videos" / name)
        assert v.shape[1:3] == (120, 160) and v.shape[0] == 10  # 0.3 s at 30 fps


def test_frame_steps_sample_real_time():
    # 1 s of 10 ms steps at 25 fps: a frame every 40 ms = every 4 steps, both ends shown
    np.testing.assert_array_equal(frame_steps(100, 0.01, 25), np.arange(0, 101, 4))
    # 0.35 s at 10 fps: frames at 0, 0.1, 0.2, 0.3 s (the last 50 ms has no frame)
    np.testing.assert_array_equal(frame_steps(35, 0.01, 10), [0, 10, 20, 30])


@pytest.mark.render
def test_video_is_the_same_from_two_processes_and_as_a_gif(tmp_path):
    outs = []
    for name in ("a.mp4", "b.mp4", "c.gif"):
        out = tmp_path / name
        args = ["video", "arm", "--steps", "30", "--size", "160x120", "--out", str(out)]
        r = _cli(*args, *(["--gif"] if name.endswith(".gif") else []))
        assert r.returncode == 0, r.stderr
        outs.append(read_video(out))
    a, b, gif = outs
    assert a.shape == b.shape == (10, 120, 160, 3)
    np.testing.assert_array_equal(a, b)  # two processes, the same frames
    assert gif.shape == (10, 120, 160, 3)
    # the gif carries the same picture (a 256-colour palette: close, not equal)
    assert np.abs(gif.astype(float) - a.astype(float)).mean() < 8.0


def test_each_decoded_frame_shows_its_own_step_and_time(runs, tmp_path):
    """Decoded from the file, frame i shows step k_i = frame_steps(...)[i]: its pose and
    its overlay ("k = ..., t = ... s") are closer to frame i rendered directly than the
    neighbouring steps' are (catches: a frame drawing k - 1 or k + 1, a stale overlay, the
    overlay's time off by a step). H.264 is lossy, so closeness, not equality."""
    from mjfuzzy.viz.overlay import TextOverlay as _TextOverlay
    from mjfuzzy.viz.overlay import overlay_lines as _overlay_lines
    from mjfuzzy.viz.scene import params_history, scene_model, trajectory_qpos

    tr = runs["pendulum"][0]
    opts = VideoOptions(fps=25, size=(320, 240))
    video = read_video(make_video(tr, tmp_path / "p.mp4", opts)).astype(float)
    steps = frame_steps(tr.n_steps, 0.01, 25)  # every 4 steps
    assert video.shape[0] == len(steps)
    r = Renderer(scene_model(tr), opts.size, opts.quality)
    text, hist = _TextOverlay(240), params_history(tr)
    qpos = trajectory_qpos(tr, r.model.nq)
    band = slice(0, 60)  # the overlay's rows

    def drawn(k, text_k=None):
        lines = _overlay_lines(tr, int(k if text_k is None else text_k), hist)
        return text.draw(r.frame(qpos[k]), lines).astype(float)
    try:
        for i, k in enumerate(steps[1:-1], 1):
            own = np.abs(video[i] - drawn(k)).mean()
            for other in (k - 2, k + 2):  # another pose (the text too)
                assert own < np.abs(video[i] - drawn(other)).mean(), (i, k, other)
            # the same pose with another step's text: the overlay band tells them apart
            here = np.abs(video[i][band] - drawn(k)[band]).mean()
            assert here < np.abs(video[i][band] - drawn(k, k + 1)[band]).mean(), (i, k)
    finally:
        r.close()
    assert _overlay_lines(tr, 8, hist)[1] == "k =    8   t =  0.08 s"
    # without the overlay, the pose alone: frame i is closest to step k_i, not k_i +- 1
    # (a pendulum falling from 0.6 rad moves visibly in one 10 ms step at 320x240)
    bare = VideoOptions(fps=25, size=(320, 240), overlay=False)
    video = read_video(make_video(tr, tmp_path / "bare.mp4", bare)).astype(float)
    r = Renderer(scene_model(tr), bare.size, bare.quality)
    try:
        for i, k in enumerate(steps[1:-1], 1):
            d = [np.abs(video[i] - r.frame(qpos[kk]).astype(float)).mean()
                 for kk in (k - 1, k, k + 1)]
            assert d[1] < min(d[0], d[2]), (i, k, d)
    finally:
        r.close()


def test_the_writer_thread_keeps_frame_order_and_reports_a_dead_encoder():
    # catches: frames reordered or dropped between the renderer and ffmpeg, and a
    # producer that blocks for ever once ffmpeg has gone (Ctrl-C reaches it first)
    from mjfuzzy.viz.encode import WRITE_AHEAD
    from mjfuzzy.viz.encode import write_behind as _write_behind

    class Sink:
        def __init__(self, fail_at=None):
            self.got, self.fail_at = [], fail_at

        def add_image(self, f):
            if self.fail_at is not None and len(self.got) == self.fail_at:
                raise BrokenPipeError("ffmpeg went away")
            self.got.append(int(f[0, 0]))

    frames = [np.full((2, 2), i) for i in range(3 * WRITE_AHEAD)]
    ok = Sink()
    _write_behind(ok, iter(frames))
    assert ok.got == list(range(3 * WRITE_AHEAD))
    pulled = []

    def produce():
        for f in frames:
            pulled.append(1)
            yield f
    with pytest.raises(BrokenPipeError, match="went away"):
        _write_behind(Sink(fail_at=2), produce())
    assert len(pulled) < len(frames)  # it stopped rendering soon after the failure


DRAW_IN_PROCESSES = """
import sys, numpy as np
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.viz import video
from mjfuzzy.viz.renderer import GL_STATE
sc = get_scenario("arm")
mj, an = simulate(sc, make_plant(sc, "mujoco"), steps=60), simulate(sc, steps=60)
opts = video.VideoOptions(fps=50, size=(160, 120), ghost=True, plot=True)
frames = np.asarray(list(video.render_frames(mj, opts, ghost=an, workers=3)))
assert not GL_STATE["used"]  # the drawers made the contexts, not this process
np.save(sys.argv[1], frames)
"""


def test_frames_drawn_in_processes_equal_one_processs(tmp_path):
    # a fresh process (no OpenGL context yet) draws with three forked drawers, every part
    # of a frame on: the ghost, the overlay, the plot panel; this process draws alone
    out = tmp_path / "frames.npy"
    subprocess.run([sys.executable, "-c", DRAW_IN_PROCESSES, str(out)], check=True,
                   capture_output=True, text=True)
    sc = get_scenario("arm")
    mj, an = simulate(sc, make_plant(sc, "mujoco"), steps=60), simulate(sc, steps=60)
    opts = VideoOptions(fps=50, size=(160, 120), ghost=True, plot=True)
    alone = np.asarray(list(render_frames(mj, opts, ghost=an, workers=1)))
    drawn = np.load(out)
    assert drawn.shape == alone.shape and drawn.shape[0] == 31  # 0.6 s at 50 fps, both ends
    np.testing.assert_array_equal(drawn, alone)  # order and content, bit for bit
    assert len({f.tobytes() for f in alone}) > 20  # the frames differ from each other


def test_a_process_that_made_a_gl_context_draws_alone():
    from mjfuzzy.viz import video

    video.probe_gl()  # a fork would copy its half-initialized driver
    assert video.render_workers(1000) == 1
