"""``mjfuzzy replay DIR --cell AXIS=VALUE,... --seed S --out RUN``: one stored episode of a
sweep as a run folder (arrays, summary, figures, optionally a video), held against the
store's numbers."""

from __future__ import annotations

import json
from pathlib import Path

from .options import allow_python_option, video_options, wait_option

__all__ = ["add_command", "cmd_replay"]


def add_command(sub) -> None:
    """Add ``replay``: the sweep folder, ``--cell``, ``--controller``, ``--seed``,
    ``--out``, ``--no-figures``, the video options.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    sp = sub.add_parser("replay", help="run one stored episode of a sweep or a margin study "
                        "again, as a run folder (its numbers held against the stored ones)")
    sp.add_argument("dir", help="sweep folder (holding results.zarr) or margin folder "
                    "(holding margin.json)")
    sp.add_argument("--cell", required=True, help="the cell: AXIS=VALUE for every axis, "
                    "comma-separated (e.g. m=2.0,delay=1), as report.md lists them")
    sp.add_argument("--controller", help="the controller (the value of a controller axis; "
                    "default: the sweep's)")
    sp.add_argument("--seed", type=int, required=True, help="the episode's place among the "
                    "cell's seeds, from 0")
    sp.add_argument("--out", required=True, help="the run folder to write")
    sp.add_argument("--no-figures", action="store_true", help="arrays and summary only")
    allow_python_option(sp)
    video_options(sp)
    sp.set_defaults(func=cmd_replay)
    wait_option(sp)


def cmd_replay(args) -> int:
    """Replay the episode, write the run folder and say whether it equals the store.

    Parameters
    ----------
    args : argparse.Namespace
        ``replay``'s options.

    Returns
    -------
    int
        0 when every stored number of the episode equals the replay's; 1 when some differ
        (the folder is written either way: ``replay.json`` says which).
    """
    # deferred: the sweep stack (xarray, zarr) and the figures, only when the command runs
    from ..output.staging import check_dir, staged_dir
    from ..studies.margin.replay import is_margin, replay_margin_episode
    from ..studies.sweep.cluster import check_dask_env
    from ..studies.sweep.replay import parse_cell, replay_episode
    from ..viz.figures import paper_figures

    check_dask_env(cluster=False)  # a Dask config file xarray cannot read: one line
    out = check_dir(Path(args.out))
    cell = parse_cell(args.cell)
    if is_margin(args.dir):  # a margin study's folder: one of its evaluated episodes
        tr, record = replay_margin_episode(args.dir, cell, args.controller, args.seed,
                                           allow_python=args.allow_python)
    else:
        tr, record = replay_episode(args.dir, cell, args.controller, args.seed,
                                    allow_python=args.allow_python)
    with staged_dir(out) as tmp:
        tr.save(tmp)
        (tmp / "replay.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
        if not args.no_figures:
            paper_figures(tr, tmp)
    m = tr.metrics()
    same = "equal to the store's" if record["matches"] else "DIFFERENT from the store's: " + \
        ", ".join(k for k, c in record["numbers"].items() if not c["equal"])
    print(f"replayed {record['cell']} seed {args.seed}: {m['status']}; its "
          f"{len(record['numbers'])} numbers {same}; wrote {out}/")
    if args.video:
        # deferred: the video stack (MuJoCo renderer), only for a video
        from ..viz.scene import scene_path
        from .videos import prepare_video, video_of

        video_of(tr, *prepare_video(args, out / "episode.mp4", scene_path(tr)))
    return 0 if record["matches"] else 1
