"""The frames of a saved run, each drawn alone from its step, in this process or in
forked drawing processes (each with its own OpenGL context; the frames come back in order
and equal this process's bit for bit)."""

from __future__ import annotations

import multiprocessing
import os
import signal

import numpy as np

from ..errors import RenderError
from ..plants.gl import GL_HINT
from ..ts.kernels import cpu_threads
from .options import VideoOptions, frame_steps
from .overlay import PlotPanel, TextOverlay, overlay_lines
from .renderer import GL_STATE, Renderer
from .scene import params_history, scene_model, trajectory_qpos

__all__ = ["Frames", "render_frames", "render_workers", "check_renderer"]


class Frames:
    """The frames of a saved run, each drawn alone from its step (:meth:`frame`): the
    renderer's state carries nothing from one frame to the next, so any process can draw
    any of them."""

    def __init__(self, traj, options: VideoOptions, ghost=None,
                 renderer: Renderer | None = None):
        self.own = renderer is None
        self.r = r = renderer or Renderer(scene_model(traj), options.size, options.quality,
                                          options.camera)
        try:
            self.traj = traj
            self.qpos = trajectory_qpos(traj, r.model.nq)
            self.gq = trajectory_qpos(ghost, r.model.nq) \
                if (ghost is not None and options.ghost) else None
            self.hist = params_history(traj)
            self.panel = PlotPanel(traj, options.size[1]) if options.plot else None
            self.text = TextOverlay(options.size[1]) if options.overlay else None
            self.steps = frame_steps(traj.n_steps, traj.config["dt"], options.fps)
        except BaseException:
            self.close()
            raise

    def frame(self, i: int) -> np.ndarray:
        """Frame ``i`` (H, W', 3) uint8, a fresh array."""
        k = self.steps[i]
        g = None if self.gq is None else self.gq[min(k, self.gq.shape[0] - 1)]
        frame = self.r.frame(self.qpos[k], g)
        if self.text is not None:
            frame = self.text.draw(frame, overlay_lines(self.traj, int(k), self.hist))
        if self.panel is not None:
            side = self.panel.at(int(k))
            if side.shape[0] != frame.shape[0]:
                side = side[: frame.shape[0]]
                pad = frame.shape[0] - side.shape[0]
                if pad > 0:
                    side = np.pad(side, ((0, pad), (0, 0), (0, 0)), constant_values=255)
            frame = np.concatenate([frame, side], axis=1)
        return frame

    def close(self) -> None:
        if self.own:
            self.r.close()


def render_frames(traj, options: VideoOptions = VideoOptions(), ghost=None, progress=None,
                  renderer: Renderer | None = None, workers: int = 1):
    """Frames of a saved run (generator of (H, W, 3) uint8 arrays).

    Parameters
    ----------
    traj : Trajectory
    options : VideoOptions
    ghost : Trajectory, optional
        Drawn translucent when ``options.ghost`` (same scene, e.g. the analytic run).
    progress : callable, optional
        ``progress(i, n_frames)``.
    renderer : Renderer, optional
        Reuse an existing renderer (same scene and size).
    workers : int
        Processes that draw the frames (each with its own OpenGL context; the frames
        come back in order and equal this process's bit for bit); 0: as many as
        :func:`render_workers` finds useful. 1 (and with ``renderer``): this process.
    """
    n = len(frame_steps(traj.n_steps, traj.config["dt"], options.fps))
    workers = render_workers(n) if workers == 0 else workers
    if renderer is None and workers > 1:
        yield from _frames_in_processes(traj, options, ghost, progress, workers, n)
        return
    frames = Frames(traj, options, ghost, renderer)
    try:
        for i in range(n):
            frame = frames.frame(i)
            if progress is not None:
                progress(i + 1, n)
            yield frame
    finally:
        frames.close()


#: Frames a drawing process hands back at a time (640x480: 7 MB).
CHUNK = 8
#: The most drawing processes :func:`render_workers` picks.
MAX_WORKERS = 4
_drawer: dict = {}  # a drawing process's Frames and what it draws


def render_workers(n_frames: int) -> int:
    """Processes worth drawing ``n_frames`` in: one per CPU (at most MAX_WORKERS) where
    processes can be forked, MuJoCo renders offscreen through EGL or OSMesa, there are
    two chunks of frames per process or more, and this process has made no OpenGL
    context yet (a fork would copy its half-initialized driver); else 1. A software
    renderer (llvmpipe) draws a frame on one CPU here: two processes draw the arm's
    10 s video in about half the time (``python benchmarks/render.py``)."""
    if GL_STATE["used"] or "fork" not in multiprocessing.get_all_start_methods() \
            or os.environ.get("MUJOCO_GL", "egl").lower() not in ("egl", "osmesa") \
            or multiprocessing.current_process().daemon:
        return 1
    return max(1, min(cpu_threads(), MAX_WORKERS, n_frames // (2 * CHUNK)))


def check_renderer(scene, options: VideoOptions) -> None:
    """What a :class:`Renderer` checks before a run (an OpenGL context, the camera, the
    offscreen buffer's size), raising its error; where frames will be drawn in forked
    processes (:func:`render_workers`), checked in a forked child, so that this process
    makes no OpenGL context."""
    if render_workers(MAX_WORKERS * 2 * CHUNK) <= 1:
        Renderer(scene, options.size, options.quality, options.camera).close()
        return
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)

    def probe():
        try:
            Renderer(scene, options.size, options.quality, options.camera).close()
            send.send(None)
        except BaseException as exc:  # noqa: BLE001 - raised in the parent
            send.send(exc)

    child = ctx.Process(target=probe, name="mjfuzzy-gl-check", daemon=True)
    child.start()
    try:
        error = receive.recv()
    except EOFError:  # the child died in the driver
        error = RenderError(f"the OpenGL check crashed (exit code {child.exitcode}); "
                            f"{GL_HINT}")
    finally:
        child.join()
    if error is not None:
        raise error


def _start_drawer(traj, options, ghost, threads) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C: the parent ends the pool
    if threads is not None:  # (read when the driver starts: this process's first context)
        os.environ["LP_NUM_THREADS"] = str(threads)
    _drawer.update(traj=traj, options=options, ghost=ghost)


def _draw(span) -> np.ndarray:
    """Frames span[0] <= i < span[1], in a drawing process (its renderer made at its
    first chunk, so that an error reaches the parent as this call's)."""
    if "frames" not in _drawer:
        _drawer["frames"] = Frames(_drawer["traj"], _drawer["options"], _drawer["ghost"])
    frames = _drawer["frames"]
    return np.stack([frames.frame(i) for i in range(*span)])


def _frames_in_processes(traj, options, ghost, progress, workers, n):
    """:func:`render_frames` drawn by ``workers`` forked processes, in order. The run
    reaches them through the fork, not pickled."""
    spans = [(i, min(i + CHUNK, n)) for i in range(0, n, CHUNK)]
    # llvmpipe's own threads split each frame over every CPU; with a process per CPU
    # each draws on one (unless the user set LP_NUM_THREADS)
    threads = max(1, cpu_threads() // workers) if "LP_NUM_THREADS" not in os.environ \
        else None
    pool = multiprocessing.get_context("fork").Pool(
        workers, initializer=_start_drawer, initargs=(traj, options, ghost, threads))
    try:
        done = 0
        for block in pool.imap(_draw, spans):
            for frame in block:
                done += 1
                if progress is not None:
                    progress(done, n)
                yield frame
        pool.close()
        pool.join()
    finally:
        pool.terminate()
