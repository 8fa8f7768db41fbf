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
from concurrent.futures import CancelledError
from pathlib import Path

from ...errors import ClusterError, ConfigError, MjfuzzyError
from ...loop.results import package_versions
from ...output.progress import progress_bar
from ...output.staging import LOCK, MARKER, check_dir, disk_error, exclusive
from ...plants.mjlog import LOGGER
from .cell import run_cell
from .cluster import check_workers, client
from .precheck import check_whole
from .report import cell_stats, write_report
from .spec import MAX_CELLS, SweepSpec, check_limit, resolve, too_many
from .store import STORE_NAME, SweepStore
from .tables import warn_failing

__all__ = ["run_sweep", "prepare_out", "axes_meta", "check_cells", "MAX_CELLS", "stored"]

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


def check_cells(spec, max_cells: int | None = None) -> None:
    """Refuse a sweep of more than ``max_cells`` (default :data:`MAX_CELLS`) cells, in one
    line with its size, before anything is created (:func:`~.spec.resolve` refuses an
    axis too long for the limit before it makes its values)."""
    limit = check_limit(max_cells)
    if spec.n_cells > limit:
        raise ConfigError(too_many(spec.n_cells, spec.dims, spec.shape, spec.seeds, limit))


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
        Run on a local Dask cluster of this many worker processes (1 to
        :data:`~.cluster.WORKERS_PER_CPU` x the CPUs).
    scheduler : str, optional
        Address of a running Dask scheduler to run on (``tcp://host:8786``), checked with
        a connect timeout first (:func:`~.cluster.check_scheduler`).
    force : bool
        Discard the store (and recompute every cell) where it holds another sweep, or
        cells the axes no longer reach, instead of refusing.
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
    check_limit(max_cells)
    if workers is not None and scheduler is not None:
        raise ConfigError("give --workers or --scheduler, not both")
    workers = check_workers(workers)
    if not isinstance(spec, SweepSpec):
        spec = resolve(spec, allow_python=allow_python, max_cells=max_cells)
    check_cells(spec, max_cells)
    out = prepare_out(out)
    check_whole(spec)  # every kind of cell built and stepped once: nothing created yet
    for axis, value in spec.added:  # (said once the sweep is known to run)
        log.warning("mjfuzzy sweep: [axes] %s lacks its nominal value %s (no mismatch); "
                    "added it, so that the report has its reference cell", axis,
                    f"{value:g}" if isinstance(value, float) else value)
    with client(workers, scheduler) as c:  # reached (or started) before any write
        with _whole_or_absent(out):
            with exclusive(out, "sweep"):  # one writer per folder (--force included)
                (out / MARKER).write_text("written by mjfuzzy: a sweep folder; rerun to "
                                          "resume\n")
                ds = cell_stats(_run_cells(spec, out, c, force, progress, nthread))
            stored[0] = True
            warn_failing(ds)
            if report:  # (the spec was resolved: with consent where it names python:)
                write_report(ds, out, allow_python=True)
    return ds


#: ``stored[0]``: the last :func:`run_sweep` of this process had stored every cell (its
#: report may not be written): the CLI's answer to a Ctrl-C after that says so.
stored = [False]


@contextlib.contextmanager
def _whole_or_absent(out: Path):
    """Create the sweep folder ``out`` (and its missing parents) for the block; on any
    error or Ctrl-C before a store exists there, remove what the block made (the marker,
    the lock file, the folders it created): no lone marker is left. A disk fault (no
    space, over quota) is one line naming the folder, the cells stored so far kept."""
    stored[0] = False
    made = []
    p = out.absolute()
    while not p.exists():
        made.append(p)
        p = p.parent
    empty = not made and not any(out.iterdir())
    try:
        out.mkdir(parents=True, exist_ok=True)
        yield
    except BaseException as exc:
        store = out / STORE_NAME
        if not store.exists() and (made or empty):
            for name in (MARKER, LOCK):
                with contextlib.suppress(OSError):
                    (out / name).unlink()
            for d in made:  # deepest first
                with contextlib.suppress(OSError):
                    d.rmdir()
        if isinstance(exc, MjfuzzyError):
            raise
        disk = disk_error(exc, out)
        if disk is None:
            raise
        kept = (f"; the cells stored in {store} are kept: free space and rerun the same "
                "command to resume" if store.exists() else "; nothing was left there")
        raise ConfigError(f"{disk}{kept}") from None


def _run_cells(spec, out, client, force, progress, nthread):
    """Open (or make) the store and run the cells it lacks; return its Dataset."""
    store = SweepStore.open(out / STORE_NAME, spec, force=force)
    try:
        done = store.done()  # (and the stored cells' status codes checked)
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
        key = str(getattr(exc, "task", "")) if isinstance(exc, KilledWorker) else ""
        culprit = [values for index, values in todo if f"mjfuzzy-cell-{index}-" in key]
        if culprit:  # one cell's process died on every worker that ran it
            raise ClusterError(f"the cell {culprit[0]} killed every Dask worker it ran on "
                               f"({what}: {text}); the cells stored so far are kept: fix what "
                               "ends the process (a user controller or a model that crashes "
                               "it), then rerun the same command to resume") from None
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
