"""Offscreen videos of runs, rendered from saved trajectories.

Frames are drawn after simulating, from the trajectory's stored positions, so rendering
never changes the physics, and the same trajectory always gives the same frames. MuJoCo
renders offscreen through EGL by default (``MUJOCO_GL=egl``, set in ``mjfuzzy/__init__``
before MuJoCo is imported): a GPU where there is one, Mesa's llvmpipe where there is not.
On a software renderer shadows, reflections and multisampling cost most of a frame
(``python benchmarks/render.py``), so ``quality="auto"`` turns them off there.

A frame holds the model (seen by :func:`default_view`'s camera, chosen from the model's
geometry: from the side for motion in a vertical plane, following the system as before;
from above for motion in the horizontal plane; a three-quarter view of a 3-D arm; the
latter two framing the whole reach), optionally a translucent *ghost* of a
second trajectory (the analytic plant's run), a text overlay (k, t and the current
masses) and optionally a plot panel (x, x_hat and u with a moving cursor).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from ..output.progress import progress_bar
from ..output.staging import check_file, staged_file
from .encode import VIDEO_MARK, read_video, write_video, written_by_mjfuzzy
from .frames import check_renderer, render_frames, render_workers
from .options import VideoOptions, frame_steps, parse_size
from .renderer import GHOST_RGBA, Renderer, probe_gl
from .scene import bundled_scene, run_system, scene_model, trajectory_qpos
from .view import View, default_view, motion_plane

__all__ = ["VideoOptions", "Renderer", "render_frames", "write_video", "make_video",
           "check_output", "frame_steps", "scene_model", "read_video", "bundled_scene",
           "View", "default_view", "motion_plane", "check_renderer", "render_workers",
           "parse_size", "probe_gl", "run_system", "trajectory_qpos", "written_by_mjfuzzy",
           "VIDEO_MARK", "GHOST_RGBA"]


def check_output(path, option: str = "--out", gif: bool | None = None,
                 force: bool = False) -> Path:
    """Check that a video can be written at ``path``, before any simulation; create nothing.

    ``gif`` (the ``--gif`` flag): True demands a ``.gif`` path, so the flag is never
    silently ignored. An existing file that mjfuzzy did not write is refused unless
    ``force``.
    """
    path = Path(path)
    if path.suffix.lower() not in (".mp4", ".gif"):
        raise ConfigError(f"{option}: a video file must end in .mp4 or .gif; got {path}")
    if gif and path.suffix.lower() != ".gif":
        raise ConfigError(f"--gif writes a gif, but {option} is {path}; end it in .gif or "
                          "drop --gif")
    path = check_file(path, option)  # lengths, folders, permissions first
    if path.is_file() and not force and not written_by_mjfuzzy(path):
        raise ConfigError(f"{option} {path} exists and mjfuzzy did not write it; give another "
                          f"{option}, or --force to replace it")
    return path


def make_video(traj, path, options: VideoOptions = VideoOptions(), ghost=None,
               show_progress: bool = False, option: str = "--out", force: bool = False,
               workers: int = 0) -> Path:
    """Render a saved run and encode it to ``path`` (.mp4 or .gif).

    The file is encoded under a hidden staging name and renamed to ``path`` when complete:
    an error or Ctrl-C leaves no partial video under the final name. An existing file
    mjfuzzy did not write is replaced only with ``force``. ``workers``: the drawing
    processes (:func:`render_frames`; 0: :func:`render_workers`).
    """
    path = check_output(path, option, force=force)
    n = len(frame_steps(traj.n_steps, traj.config["dt"], options.fps))
    with progress_bar(n, f"rendering {path.name}", unit="frame",
                      enabled=show_progress) as bar, staged_file(path, option) as tmp:
        frames = render_frames(traj, options, ghost=ghost,
                               progress=lambda i, _: bar.update(i - bar.n), workers=workers)
        write_video(frames, tmp, options.fps)
    return path
