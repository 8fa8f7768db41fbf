"""``mjfuzzy video SCENARIO``: simulate a scenario and render it offscreen (mp4 or gif)."""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from .build import build, check_steps, simulate_run, status_line
from .options import plant_options, scenario_options, video_options, wait_option
from .videos import patchable, scene_for

__all__ = ["add_command", "cmd_video"]


def add_command(sub) -> None:
    """Add ``video``: the scenario and plant options (default plant: mujoco), the video
    options, ``--out``, ``--gif``, ``--ghost``, ``--plot``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    sp = sub.add_parser("video", help="simulate a scenario and render it offscreen to "
                        "videos/ (mp4 or gif)")
    scenario_options(sp)
    plant_options(sp, default="mujoco")
    video_options(sp, flag=False)
    sp.add_argument("--out", help="video file, .mp4 or .gif (default: "
                    "videos/SCENARIO-PLANT.mp4)")
    sp.add_argument("--gif", action="store_true", help="write a gif instead of an mp4")
    sp.add_argument("--ghost", action="store_true", help="draw the analytic plant's run as a "
                    "translucent second copy")
    sp.add_argument("--plot", action="store_true", help="add a live plot panel (x, x_hat, u)")
    sp.set_defaults(func=cmd_video)
    wait_option(sp)


def cmd_video(args) -> int:
    """Run the scenario and render it (with ``--ghost``, the analytic run beside it).

    Parameters
    ----------
    args : argparse.Namespace
        ``video``'s options.

    Returns
    -------
    int
        0.
    """
    check_steps(args)
    if args.ghost and args.plant not in ("mujoco", None):
        raise ConfigError("--ghost draws the paper's analytic model beside the bundled MuJoCo "
                          "model; use it with --plant mujoco (a foreign MJCF has no analytic "
                          "twin)")
    sc, plant = build(args)
    if args.ghost and sc.system not in ("pendulum", "arm"):
        raise ConfigError(f"--ghost draws the paper's analytic model; scenario {sc.name!r} has "
                          "none")
    suffix = ".gif" if args.gif else ".mp4"
    path = Path(args.out or f"videos/{sc.name}-{args.plant}{suffix}")
    video = patchable()._prepare_video(args, path, scene_for(args, sc), gif=args.gif)
    tr = simulate_run(sc, plant, args.steps, f"{sc.name} on {plant.name}", engine=args.engine)
    ghost = None
    if args.ghost:
        # deferred: the plants (MuJoCo), only for --ghost
        from ..scenario.registry import make_plant

        ghost = simulate_run(sc, make_plant(sc, "analytic"), args.steps,
                             f"{sc.name} on analytic")
    print(status_line(sc, plant, tr.metrics()))
    patchable()._video_of(tr, *video, ghost=ghost)
    return 0
