"""Running a sweep: the cells not yet stored, in-process or on Dask, written as they finish.

* in-process (the default): one cell after another, each a lock-step batch of its seeds
  (MuJoCo's batch uses every core);
* ``workers=N``: a local Dask cluster (``dask.distributed.LocalCluster``, N processes of
  one thread each);
* ``scheduler=ADDRESS``: an existing Dask cluster (e.g. deployed with dask-jobqueue or
  dask-kubernetes; its workers need mjfuzzy installed, not the results folder).

Cells are independent and each is computed the same way whatever runs it, so the results
do not depend on the executor (the tests check it bit for bit). Only this process writes
the store.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import signal
import threading
from concurrent.futures import CancelledError
from pathlib import Path

from ...errors import ClusterError, ConfigError, MjfuzzyError
from ...loop.outputs import MARKER, check_dir, exclusive
from ...loop.progress import progress_bar
from ...loop.results import package_versions
from ...plants.mjlog import LOGGER
from .cell import run_cell
from .precheck import check_whole
from .report import cell_stats, write_report
from .spec import SweepSpec, resolve
from .store import STORE_NAME, SweepStore
from .tables import warn_failing

__all__ = ["run_sweep", "prepare_out", "axes_meta", "check_cells", "MAX_CELLS"]

log = logging.getLogger("mjfuzzy.sweep")


def axes_meta(spec: SweepSpec) -> dict:
    """``{axis: {"kind", "scale"}}``: what a worker needs to apply each axis."""
    return {a.name: {"kind": a.kind, "scale": a.scale} for a in spec.axes}


def prepare_out(out) -> Path:
    """Check the sweep folder (a new one, an empty one, or one mjfuzzy wrote); create
    nothing."""
    out = check_dir(Path(out), sweep=True)
    if out.exists() and any(out.iterdir()) and not (out / STORE_NAME).exists():
        if not (out / MARKER).exists():
            raise ConfigError(f"--out {out} holds no sweep; give a new or empty folder")
        if (out / "summary.json").exists() or (out / "trajectory.npz").exists():
            raise ConfigError(f"--out {out} holds a run's results (summary.json, "
                              "trajectory.npz), not a sweep; give a new or empty folder")
    return out


#: The most cells a sweep runs unless told otherwise (``max_cells``, ``--max-cells``): a
#: grid's cells multiply, and a store is created for all of them before the first runs.
MAX_CELLS = 100_000


def check_cells(spec, max_cells: int | None = None) -> None:
    """Refuse a sweep of more than ``max_cells`` (default :data:`MAX_CELLS`) cells, in one
    line with its size, before anything is created."""
    limit = MAX_CELLS if max_cells is None else max_cells
    if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
        raise ConfigError(f"--max-cells must be a whole number >= 1; got {limit!r}")
    if spec.n_cells > limit:
        shape = " x ".join(f"{d} {n}" for d, n in zip(spec.dims, spec.shape, strict=True))
        raise ConfigError(f"the sweep has {spec.n_cells:,} cells ({shape}) x {spec.seeds} "
                          f"seeds, more than the limit of {limit:,}; use fewer axis values, "
                          f"a random design ([design] kind = 'lhs', n = ...), or raise the "
                          f"limit with --max-cells {spec.n_cells}")


def run_sweep(spec, out, *, workers: int | None = None, scheduler: str | None = None,
              force: bool = False, progress: bool = True, report: bool = True,
              nthread: int = 0, max_cells: int | None = None, allow_python: bool = False):
    """Run (or resume) a sweep and return its Dataset.

    Parameters
    ----------
    spec : str, Path, dict or SweepSpec
        A sweep file, its table, or a resolved spec.
    out : str or Path
        The sweep's folder: ``results.zarr``, then ``report.md`` and the figures.
        Cells already stored there for this spec are not run again.
    workers : int, optional
        Run on a local Dask cluster of this many worker processes.
    scheduler : str, optional
        Address of a running Dask scheduler to run on (``tcp://host:8786``).
    force : bool
        Discard a store that holds another sweep instead of refusing.
    progress : bool
        A progress bar of cells done / total with an ETA.
    report : bool
        Write the report and the figures once every cell is stored.
    nthread : int
        MuJoCo threads per cell in-process (0: all CPUs).
    max_cells : int, optional
        Refuse more cells than this (default :data:`MAX_CELLS`).
    allow_python : bool
        Consent to the ``python:`` controllers a sweep file or table names (see
        :func:`~.spec.resolve`; a resolved spec was given it or needed none).

    Returns
    -------
    xarray.Dataset
        The store's variables plus the per-cell numbers (:func:`~.report.cell_stats`).

    Raises
    ------
    ConfigError
        A bad spec, folder or option, before anything is written.
    """
    spec = spec if isinstance(spec, SweepSpec) else resolve(spec, allow_python=allow_python)
    check_cells(spec, max_cells)
    if workers is not None and scheduler is not None:
        raise ConfigError("give --workers or --scheduler, not both")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1; got {workers}")
    out = prepare_out(out)
    check_whole(spec)  # every kind of cell built and stepped once: nothing created yet
    for axis, value in spec.added:  # (said once the sweep is known to run)
        log.warning("mjfuzzy sweep: [axes] %s lacks its nominal value %s (no mismatch); "
                    "added it, so that the report has its reference cell", axis,
                    f"{value:g}" if isinstance(value, float) else value)
    with _client(workers, scheduler) as client:  # reached (or started) before any write
        out.mkdir(parents=True, exist_ok=True)
        with exclusive(out, "sweep"):  # one writer per folder (--force included)
            (out / MARKER).write_text("written by mjfuzzy: a sweep folder; rerun to resume\n")
            ds = cell_stats(_run_cells(spec, out, client, force, progress, nthread))
            warn_failing(ds)
            if report:  # (the spec was resolved: with consent where it names python:)
                write_report(ds, out, allow_python=True)
    return ds


def _run_cells(spec, out, client, force, progress, nthread):
    """Open (or make) the store and run the cells it lacks; return its Dataset."""
    store = SweepStore.open(out / STORE_NAME, spec, force=force)
    try:
        done = store.done()
        if done and store.versions() != package_versions():
            log.warning("mjfuzzy sweep: %d cells in %s were stored by other package versions "
                        "(%s); they are kept, --force recomputes them", len(done), store.path,
                        store.versions())
        todo = [(index, values) for index, values in spec.cells() if index not in done]
        with progress_bar(spec.n_cells, "sweep", unit="cell", enabled=progress,
                          initial=len(done)) as bar:
            for index, result in _execute(spec, todo, client, nthread):
                store.write_cell(index, result)
                bar.update(1)
        return store.dataset()
    finally:
        store.close()


def _execute(spec, todo, client, nthread):
    """Yield ``(index, result)`` for every cell in ``todo`` as each finishes: in this
    process, or on the Dask ``client``'s cluster."""
    if not todo:
        return
    meta = axes_meta(spec)
    if client is None:
        for index, values in todo:
            yield index, _cell(spec.base, meta, values, nthread, index)
        return

    # deferred: dask.distributed: ~1 s to import, only for sweeps
    from dask.distributed import KilledWorker, as_completed
    from distributed.comm.core import CommClosedError

    futures = {client.submit(_cell, spec.base, meta, values, 1, index,
                             key=f"mjfuzzy-cell-{index}-{id(spec)}", pure=False): index
               for index, values in todo}
    try:
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    except MjfuzzyError:
        raise
    except (CommClosedError, asyncio.CancelledError, CancelledError, KilledWorker) as exc:
        # a lost scheduler (its connection closed, the futures cancelled), or a cell that
        # killed every worker it ran on (KilledWorker): the cells stored so far stay; a
        # rerun resumes. A cell's own error (a file missing on a remote worker) is raised
        # as itself.
        what = type(exc).__name__
        text = " ".join(str(exc).split())[:200]
        raise ClusterError(f"the Dask cluster failed ({what}: {text}); the cells stored so "
                           "far are kept: rerun the same command to resume") from None


def _cell(base, meta, values, nthread, index):
    """One cell; MuJoCo's warnings of diverging episodes are not printed (each one ends its
    episode as diverged, which the store records)."""

    level = LOGGER.level
    LOGGER.setLevel(logging.ERROR)
    try:
        return run_cell(base, meta, values, nthread)
    except MjfuzzyError as exc:
        raise type(exc)(f"cell {values}: {exc}") from None
    finally:
        LOGGER.setLevel(level)


@contextlib.contextmanager
def _client(workers, scheduler):
    """None (in-process), a client of a new LocalCluster of ``workers`` one-thread
    processes, or a client of the cluster at ``scheduler`` (left running)."""
    if workers is None and scheduler is None:
        yield None
        return
    try:
        # deferred: dask.distributed: ~1 s to import, only for sweeps
        from dask.distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - a dependency
        raise ConfigError("--workers/--scheduler need dask[distributed]: pip install "
                          "'dask[distributed]'") from None
    if scheduler is not None:
        # What --scheduler guarantees: the cells run on that cluster's workers; each stored
        # cell is written by this process as its result arrives, so a lost worker costs at
        # most its running cells (Dask reruns them elsewhere) and a lost scheduler ends the
        # sweep with one line, its stored cells kept for a rerun to resume.
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:  # ValueError: no URL
            raise ConfigError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") \
                from None
        with _quiet_dask(), client:  # a lost scheduler: one line (from _execute), not 40
            yield client
        return
    # The workers ignore SIGINT (an ignored signal stays ignored across the exec that
    # starts them): a Ctrl-C at the terminal reaches the whole process group, and only this
    # process should answer it, with one line. They still stop when the cluster closes.
    # (signals can be set only from the main thread; elsewhere the workers keep SIGINT.)
    # A worker the nanny restarts after a crash starts with SIGINT set again: a Ctrl-C
    # after such a restart may print that worker's traceback too.
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        # silence_logs reaches the worker processes: a worker whose heartbeat fails while
        # the cluster closes (after Ctrl-C, a lost scheduler) logs an ERROR traceback there
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.CRITICAL)
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    with _quiet_dask(), cluster, Client(cluster) as client:
        yield client


@contextlib.contextmanager
def _quiet_dask():
    """Silence distributed's loggers while a sweep holds a client: a lost scheduler, a
    killed worker or a Ctrl-C makes it log reconnect and cancelled-task tracebacks that
    say nothing the sweep's own one-line message does not (cell errors reach the sweep
    through the futures, not the logs). Restored afterwards."""
    names = [n for n in logging.root.manager.loggerDict  # children may set their own
             if n.split(".")[0] in ("distributed", "tornado", "asyncio")]
    names += ["distributed", "tornado", "asyncio"]
    levels = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for n, level in levels.items():
            logging.getLogger(n).setLevel(level)
