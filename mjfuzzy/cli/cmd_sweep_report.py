"""``mjfuzzy sweep-report DIR``: redraw a sweep's figures and report.md from its store."""

from __future__ import annotations

from .options import allow_python_option, wait_option

__all__ = ["add_command", "cmd_sweep_report"]


def add_command(sub) -> None:
    """Add ``sweep-report``: the sweep folder, ``--wait``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    sp = sub.add_parser("sweep-report", help="redraw a sweep's figures and report.md from its "
                        "store")
    sp.add_argument("dir", help="sweep folder (holding results.zarr)")
    allow_python_option(sp)
    sp.set_defaults(func=cmd_sweep_report)
    wait_option(sp)


def cmd_sweep_report(args) -> int:
    """Redraw the report and print the files written.

    Parameters
    ----------
    args : argparse.Namespace
        ``sweep-report``'s options.

    Returns
    -------
    int
        0.
    """
    # deferred: the sweep stack (xarray, zarr, matplotlib), only when the command runs
    from ..studies.sweep import sweep_report
    from ..studies.sweep.cluster import check_dask_env

    check_dask_env(cluster=False)  # a Dask config file xarray cannot read: one line
    files = sweep_report(args.dir, allow_python=args.allow_python)
    print("wrote " + ", ".join(str(f) for f in files))
    return 0
