"""``mjfuzzy reproduce``: both paper examples, all figures and a report."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from .options import out_dir_option, update_docs_option, video_options, wait_option
from .update_docs import docs_run
from .videos import default_scene, patchable

__all__ = ["DOC_FIGURES", "add_command", "cmd_reproduce"]

#: reproduce's figures that ``--update-docs`` copies into docs/ (shown by the README).
DOC_FIGURES = {"pendulum-paper-analytic/fig03_x1.png": "pendulum_fig03_x1.png",
               "arm-pairs-analytic/fig08_x3.png": "arm_fig08_x3.png"}


def add_command(sub) -> None:
    """Add ``reproduce``: ``--out``, ``--update-docs`` and the video options.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    sp = sub.add_parser("reproduce", help="both paper examples, all figures and a report")
    out_dir_option(sp, "out/reproduce", default="out/reproduce")
    update_docs_option(sp, "also copy findings.md to docs/findings.md and into the README "
                           "(run from a checkout)")
    video_options(sp)
    sp.set_defaults(func=cmd_reproduce)
    wait_option(sp)


def cmd_reproduce(args) -> int:
    """Reproduce both examples into ``--out``; with ``--update-docs``, publish the findings.

    Parameters
    ----------
    args : argparse.Namespace
        ``reproduce``'s options.

    Returns
    -------
    int
        0.
    """
    # deferred: the output folders and the reproduction (MuJoCo, matplotlib), only here
    from ..output.staging import check_dir, staged_dir
    from ..studies.reproduce import reproduce

    out = check_dir(Path(args.out))
    if args.update_docs:
        # deferred: the findings page, only with --update-docs
        from ..studies.findings import readme_block

        docs_run(args, "README.md and docs/findings.md")
        readme_block(Path("README.md").read_text())  # the markers are there
    vopts = None
    if args.video:
        for name in ("pendulum", "arm"):
            _, vopts, _, _ = patchable()._prepare_video(
                args, Path(f"videos/{name}-mujoco.mp4"), default_scene(name), option="--video")
        vopts = dataclasses.replace(vopts, ghost=True)
    with staged_dir(out) as tmp:
        report = reproduce(tmp, log=lambda s: print(s, flush=True),
                           video=None if vopts is None else (Path("videos"), vopts),
                           progress=True)
    print(f"report: {out / report.name}")
    if args.update_docs:
        # deferred: the staged writes and the findings page, only with --update-docs
        from ..output.staging import staged_file
        from ..studies.findings import findings_body, replace_readme_block

        text = (out / "findings.md").read_text()
        with staged_file(Path("docs/findings.md")) as tmp:
            tmp.write_text(text)
        replace_readme_block("README.md", findings_body(text))
        for src, dst in DOC_FIGURES.items():  # the figures the README shows
            with staged_file(Path("docs") / dst) as tmp:
                tmp.write_bytes((out / src).read_bytes())
        print("updated docs/findings.md, the README's findings and "
              + ", ".join(f"docs/{d}" for d in DOC_FIGURES.values()))
    return 0
