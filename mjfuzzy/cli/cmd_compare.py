"""``mjfuzzy compare SCENARIO``: the same controller on the analytic and the MuJoCo plant."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ..errors import ConfigError
from .build import check_steps, scenario_from_args
from .options import out_dir_option, scenario_options, video_options, wait_option
from .videos import default_scene, patchable

__all__ = ["add_command", "cmd_compare"]


def add_command(sub) -> None:
    """Add ``compare``: the scenario and video options, ``--out``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    sp = sub.add_parser("compare", help="the same controller on the analytic and the MuJoCo "
                        "plant: overlay figures, difference table, both trajectories")
    scenario_options(sp)
    video_options(sp)
    out_dir_option(sp, "out/compare-SCENARIO")
    sp.set_defaults(func=cmd_compare)
    wait_option(sp)


def cmd_compare(args) -> int:
    """Run both plants, save the comparison and print its table.

    Parameters
    ----------
    args : argparse.Namespace
        ``compare``'s options.

    Returns
    -------
    int
        0.
    """
    # deferred: the outputs and the comparison (MuJoCo, matplotlib), only for this command
    from ..output.progress import progress_bar
    from ..output.staging import check_dir, staged_dir
    from ..studies.compare import compare

    check_steps(args)
    sc = scenario_from_args(args)
    if sc.plant_spec is not None:
        raise ConfigError(f"compare runs the paper's models (analytic against the bundled "
                          f"MJCF); scenario {sc.name!r} brings its own MJCF: use run")
    out = check_dir(Path(args.out or f"out/compare-{sc.name}"))
    video = None
    if args.video:
        path, opts, option, force = patchable()._prepare_video(
            args, Path(f"videos/compare-{sc.name}.mp4"), default_scene(sc.system),
            option="--video")
        video = (path, dataclasses.replace(opts, ghost=True), option, force)
    n = 2 * (sc.steps if args.steps is None else args.steps)
    with progress_bar(n, f"compare {sc.name}") as bar, staged_dir(out) as tmp:
        result = compare(sc, tmp, steps=args.steps, progress=lambda k: bar.update(k),
                         engine=args.engine)
    args.wrote = [f"{out}/"]
    print(result["markdown"])
    print(f"wrote {out}/ (comparison.md, comparison.json, overlay.png, analytic/, mujoco/)")
    if video is not None:  # the MuJoCo run, with the analytic run as its ghost
        trajs = result["trajectories"]
        patchable()._video_of(trajs["mujoco"], *video, ghost=trajs["analytic"])
    return 0
