"""``mjfuzzy sweep SPEC``: run (or resume) a model-mismatch sweep from a TOML file."""

from __future__ import annotations

import re
import sys
from pathlib import Path

from ..errors import ConfigError
from .options import allow_python_option, update_docs_option, wait_option
from .update_docs import docs_run

__all__ = ["add_command", "cmd_sweep"]


def add_command(sub) -> None:
    """Add ``sweep``: the spec, ``--out``, where it runs (``--workers`` or
    ``--scheduler``), ``--force``, ``--no-report``, ``--max-cells``, ``--update-docs``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    sp = sub.add_parser("sweep", help="run (or resume) a model-mismatch sweep from a TOML file")
    sp.add_argument("spec", help="sweep file (TOML; see sweeps/*.toml)")
    sp.add_argument("--out", help="sweep folder (default: out/sweep-SPECNAME); rerun the same "
                    "command to resume it")
    where = sp.add_mutually_exclusive_group()
    where.add_argument("--workers", metavar="N", help="run on a local Dask cluster of N "
                       "worker processes, 1 to 4 x the CPUs (default: in this process)")
    where.add_argument("--scheduler", help="run on an existing Dask cluster: its scheduler "
                       "address, e.g. tcp://10.0.0.5:8786 (checked first: it must accept a "
                       "connection within 5 s)")
    sp.add_argument("--force", action="store_true", help="discard a store that holds another "
                    "sweep, or cells the axes no longer reach (every cell is recomputed)")
    sp.add_argument("--no-report", action="store_true", help="skip the figures and report.md")
    sp.add_argument("--max-cells", type=int, help="refuse sweeps of more cells than N "
                    "(default 100000: a grid's cells multiply)")
    update_docs_option(sp, "also copy the report and figures to docs/sweep-NAME-* (run from "
                           "a checkout; pinned numerics)")
    allow_python_option(sp)
    sp.set_defaults(func=cmd_sweep)
    wait_option(sp)


def cmd_sweep(args) -> int:
    """Run the sweep's missing cells into its store, then (unless ``--no-report``) its
    report; with ``--update-docs``, copy the report into docs/.

    Parameters
    ----------
    args : argparse.Namespace
        ``sweep``'s options.

    Returns
    -------
    int
        0; 130 for a Ctrl-C once every cell was stored (the line says so).
    """
    # deferred: the sweep stack (xarray, zarr, dask), only when the command runs
    from ..loop.results import partition_text, status_counts
    from ..studies.sweep import resolve, run_sweep
    from ..studies.sweep.cell import STATUS_CODES
    from ..studies.sweep.cluster import check_dask_env, check_scheduler, check_workers
    from ..studies.sweep.run import check_cells, prepare_out, stored
    from ..studies.sweep.spec import check_limit

    if args.update_docs:  # (on to the pinned process first: it judges the spec itself)
        if args.no_report:
            raise ConfigError("--update-docs copies the report: drop --no-report")
        docs_run(args, f"docs/sweep-{Path(args.spec).stem}-*")
    check_limit(args.max_cells)  # the options first: each is one line, at once
    workers = check_workers(args.workers)
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    # a DASK_* setting (or config file) Dask cannot use: one line naming it
    check_dask_env(cluster=workers is not None or args.scheduler is not None)
    spec = resolve(args.spec, allow_python=args.allow_python, max_cells=args.max_cells)
    check_cells(spec, args.max_cells)
    out = Path(args.out) if args.out else Path("out") / f"sweep-{Path(args.spec).stem}"
    prepare_out(out)
    print(f"sweep {spec.name!r}: {spec.n_cells} cells x {spec.seeds} seeds over "
          f"{', '.join(spec.dims)} -> {out}", flush=True)
    try:
        ds = run_sweep(spec, out, workers=workers, scheduler=args.scheduler,
                       force=args.force, report=not args.no_report, max_cells=args.max_cells)
    except KeyboardInterrupt:
        if not stored[0]:
            raise  # the CLI's line: the cells stored so far are kept
        report = "" if args.no_report else (f"; its report may be incomplete: mjfuzzy "
                                             f"sweep-report {out}")
        sys.stderr.write(f"mjfuzzy sweep: interrupted after the sweep completed (all "
                         f"{spec.n_cells} cells stored in {out / 'results.zarr'}){report}\n")
        return 130
    status = ds["status"].values
    codes = {v: k for k, v in STATUS_CODES.items()}
    counts = status_counts(codes[int(c)] for c in status[status >= 0])
    print(f"{int((status >= 0).all(axis=-1).sum())} of {spec.n_cells} cells stored; "
          + (partition_text(counts) if status[status >= 0].size else "no episode ran"))
    print(f"store: {out / 'results.zarr'}")
    if not args.no_report:
        print(f"report: {out / 'report.md'}")
    if args.update_docs:
        _copy_report(spec.name, out)
    return 0


def _copy_report(name: str, out: Path) -> None:
    """``--update-docs``: the report and figures of ``out`` as ``docs/sweep-NAME-*`` (an
    earlier report's files removed; the report's figure links renamed to match)."""
    # deferred: the staged writes, only with --update-docs
    from ..output.staging import staged_file

    copied = []
    for old in Path("docs").glob(f"sweep-{name}-*"):  # an earlier report's
        old.unlink()
    for src in sorted(out.glob("*.png")) + [out / "report.md"]:
        dst = Path("docs") / f"sweep-{name}-{src.name}"
        text = src.read_bytes()
        if src.suffix == ".md":  # its figures under their docs/ names
            text = re.sub(rb"\]\((\w[^)]*\.png)\)",
                          lambda m: b"](sweep-" + name.encode() + b"-" + m[1] + b")",
                          text)
        with staged_file(dst) as tmp:
            tmp.write_bytes(text)
        copied.append(str(dst))
    print("updated " + ", ".join(copied))
