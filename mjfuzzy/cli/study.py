"""What the study commands (``beyond``, ``robots``) share: their parser and their run.

A study is a fixed set of runs summarized in one markdown page, ``OUT/NAME.md`` (and
``docs/NAME.md`` with ``--update-docs``).
"""

from __future__ import annotations

import json
from pathlib import Path

from .options import out_dir_option, update_docs_option, wait_option
from .update_docs import docs_run

__all__ = ["add_study_parser", "run_study"]


def add_study_parser(sub, name: str, func, text: str) -> None:
    """Add a study command: ``--out`` (default ``out/NAME``), ``--update-docs``, ``--wait``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    name : str
        The command, and the page it writes (``NAME.md``).
    func : callable
        The function that runs it, ``func(args) -> int``.
    text : str
        Its one-line help.
    """
    sp = sub.add_parser(name, help=text)
    out_dir_option(sp, f"out/{name}", default=f"out/{name}")
    update_docs_option(sp, f"also write docs/{name}.md (run from a checkout; pinned "
                           "numerics)")
    sp.set_defaults(func=func)
    wait_option(sp)


def run_study(args, name: str, n_runs: int, runs, markdown, show: bool = False,
              figures=None) -> int:
    """A study command: ``runs(progress)`` -> ``markdown(result)`` into ``OUT/NAME.md``
    (and ``docs/NAME.md`` with ``--update-docs``, on the pinned path), and
    ``figures(result)`` into ``OUT/NAME.json``.

    Parameters
    ----------
    args : argparse.Namespace
        The options of :func:`add_study_parser`.
    name : str
        The study, as its page and progress bar name it.
    n_runs : int
        The runs ``runs`` makes (the progress bar's length).
    runs : callable
        ``runs(progress=callback) -> result``, calling ``callback()`` once per run.
    markdown : callable
        ``markdown(result) -> str``: the page.
    show : bool
        Also print the page.
    figures : callable or None
        ``figures(result) -> dict``: the exact values behind the page (JSON).

    Returns
    -------
    int
        0, the exit status.
    """
    # deferred: the output folders and the progress bar (tqdm), only when a study runs
    from ..output.progress import progress_bar
    from ..output.staging import check_dir, staged_dir, staged_file

    out = check_dir(Path(args.out))
    if args.update_docs:
        docs_run(args, f"docs/{name}.md")
    with progress_bar(n_runs, name, unit="run") as bar:
        result = runs(progress=lambda: bar.update(1))
    text = markdown(result)
    with staged_dir(out) as tmp:
        (tmp / f"{name}.md").write_text(text)
        if figures is not None:
            (tmp / f"{name}.json").write_text(json.dumps(figures(result), indent=1) + "\n")
    if show:
        print(text)
    print(f"wrote {out / f'{name}.md'}")
    if args.update_docs:
        with staged_file(Path(f"docs/{name}.md")) as tmp:
            tmp.write_text(text)
        print(f"updated docs/{name}.md")
    return 0
