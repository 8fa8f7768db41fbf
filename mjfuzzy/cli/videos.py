"""Videos of a run: the render options, the checks made before anything simulates, the
scene a run is rendered in, and the rendering.

``run --video``, ``video``, ``compare --video`` and ``reproduce --video`` call
:func:`prepare_video` and :func:`video_of` through :func:`patchable`, that is as
``mjfuzzy.cli._prepare_video`` and ``mjfuzzy.cli._video_of``: replacing one there (as
tests/test_ownership.py does) reaches every command, as when the command line was one
module.
"""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["default_scene", "patchable", "prepare_video", "render_options", "scene_for",
           "video_of"]


def patchable():
    """The package :mod:`mjfuzzy.cli` as loaded, whose ``_prepare_video`` and ``_video_of``
    the commands call.

    Looked up when a command calls them (not imported: the package imports the
    commands), so a replacement of either on the package reaches every command.

    Returns
    -------
    module
        ``sys.modules["mjfuzzy.cli"]``.
    """
    return sys.modules[__package__]


def render_options(args):
    """The :class:`~mjfuzzy.viz.video.VideoOptions` of the video options.

    Parameters
    ----------
    args : argparse.Namespace
        The options of :func:`~mjfuzzy.cli.options.video_options` (and ``video``'s
        ``--ghost`` and ``--plot``, where the command has them).

    Returns
    -------
    VideoOptions
        Frame rate, size, camera, ghost, plot panel and quality.
    """
    # deferred: the video stack (MuJoCo renderer), only for a video
    from ..viz.video import VideoOptions, parse_size

    return VideoOptions(fps=args.fps, size=parse_size(args.size), camera=args.camera,
                        ghost=getattr(args, "ghost", False), plot=getattr(args, "plot", False),
                        quality=args.quality)


def prepare_video(args, path, scene, option="--out", gif=None):
    """Everything that can fail about a video, checked before any simulation.

    Parameters
    ----------
    args : argparse.Namespace
        The command's video options (and ``--force``).
    path : Path
        The video file asked for.
    scene : Path
        The MJCF scene it is rendered in.
    option : str
        The option an error about ``path`` names.
    gif : bool or None
        As :func:`mjfuzzy.viz.video.check_output` takes it.

    Returns
    -------
    tuple
        ``(path, options, option, force)``: :func:`video_of`'s arguments after the run.
    """
    # deferred: the video stack (MuJoCo renderer), only for a video
    from ..viz.video import check_output, check_renderer

    opts = render_options(args)
    path = check_output(path, option, gif=gif, force=getattr(args, "force", False))
    check_renderer(scene, opts)  # GL, camera, buffer size
    return path, opts, option, bool(getattr(args, "force", False))


def default_scene(system):
    """The bundled scene of a paper system (``"pendulum"``, ``"arm"``).

    Parameters
    ----------
    system : str
        The scenario's system.

    Returns
    -------
    Path
        Its MJCF scene.
    """
    # deferred: the video stack (MuJoCo renderer), only for a video
    from ..viz.video import bundled_scene

    return bundled_scene(system)


def scene_for(args, sc) -> Path:
    """The scene a video of this run is rendered in (your own MJCF, or the bundled one).

    Parameters
    ----------
    args : argparse.Namespace
        The plant options (``args.plant`` as :func:`mjfuzzy.cli.build.build` set it).
    sc : Scenario
        The scenario run.

    Returns
    -------
    Path
        The MJCF scene.
    """
    if args.plant == "mjcf":
        if sc.plant_spec is not None:
            return Path(sc.plant_spec.xml)
        if args.plant_spec:
            # deferred: the MJCF reader (MuJoCo), only for --plant-spec
            from ..plants.mjcf import parse_spec_file

            return Path(parse_spec_file(args.plant_spec).xml)
        if args.mjcf:
            return Path(args.mjcf)
    return default_scene(sc.system)


def video_of(tr, path, opts, option="--out", force=False, ghost=None):
    """Render a run into ``path`` and print where.

    Parameters
    ----------
    tr : Trajectory
        The run.
    path, opts, option, force
        What :func:`prepare_video` returned.
    ghost : Trajectory or None
        A second run drawn as a translucent copy.

    Returns
    -------
    Path
        The video written.
    """
    # deferred: the video stack (MuJoCo renderer, ffmpeg), only for a video
    from ..viz.video import make_video

    out = make_video(tr, path, opts, ghost=ghost, show_progress=True, option=option,
                     force=force)
    print(f"video: {out}")
    return out
