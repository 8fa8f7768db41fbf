"""Lanes: a MuJoCo batch on the compiled engine with 64 episodes or more per thread
(LANE_ROWS, LANE_BLOCK) runs its loop in lanes, each thread its share of the episodes'
whole loop -- physics on a one-thread batch of its own, controller, estimator, monitor --
so that no CPU waits at a barrier between the physics and the rest, as it does with
mujoco.batch's threads stepping all episodes and the loop's kernels between their calls."""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

import numpy as np

from ..plants.batch import MujocoBatch
from ..ts.kernels import cpu_threads
from .compiled import warm
from .fused import bind, fused_steps

if TYPE_CHECKING:  # (the run's class, for the annotations only)
    from .run_setup import Run

__all__ = ["LANE_ROWS", "LANE_BLOCK", "lane_count", "laned_steps"]


#: A MuJoCo batch on the compiled engine runs in lanes where each gets this many episodes
#: or more (:func:`lane_count`); below it, mujoco.batch's own threads.
LANE_ROWS = 32
#: Lanes are dealt episodes in blocks of this many, so that two lanes seldom write to one
#: cache line of the loop's arrays (one byte per episode and step in some): dealt one by
#: one, the arm's 1024-episode batch ran at 1.63x its physics alone, in blocks of 16 at
#: 1.32x with the monitor off but 1.67x with the summary, in blocks of 64 at 1.23x and
#: 1.35x (300 steps, setup included); and a sweep's neighbouring cells, which tend to
#: diverge together, are spread over the lanes.
LANE_BLOCK = 64


def lane_count(run: Run) -> int:
    """How many lanes a run's loop takes: one per thread of its MuJoCo batch (and CPU),
    each with LANE_ROWS episodes and one block (LANE_BLOCK) or more; 1 (no lanes) for any
    other plant."""
    if type(run.bplant) is not MujocoBatch:
        return 1
    threads = min(run.bplant.batch.nthread, cpu_threads())
    return max(1, min(threads, int(run.active.sum()) // max(LANE_ROWS, LANE_BLOCK)))


class _Lane:
    """One lane of a batch's loop: its episodes (``rows``, its blocks of the batch's), its
    plant (a :class:`~mjfuzzy.plants.batch.MujocoLane`), its controller's work arrays, the
    steps it has finished and those its monitor has computed."""

    def __init__(self, rows, plant, fc):
        self.rows, self.plant, self.fc = rows, plant, fc
        self.k = 0
        self.monitored = 0


class _Lanes:
    """What a run's lanes share: a lock (for the rare steps that touch shared Python
    state: parameter changes, the numpy placer, progress), a stop flag (an error or
    Ctrl-C in any lane stops them all) and the progress made by the slowest lane."""

    def __init__(self, lanes, progress, T):
        self.lanes, self.progress, self.T = lanes, progress, T
        self.lock, self.stop = threading.Lock(), threading.Event()
        self.reported = 0

    def advance(self, lane, k) -> None:
        """Lane ``lane`` finished step ``k`` (T: it has ended): ``progress`` of the
        slowest lane every 100 steps, as one loop reports them."""
        lane.k = k
        if self.progress is not None:
            with self.lock:
                low = min(other.k for other in self.lanes)
                step = low - low % 100
                if step > self.reported:
                    self.reported = step
                    self.progress(step, self.T)


def laned_steps(run: Run, progress, pipe, count: int) -> None:
    """The compiled loop of a MuJoCo batch in ``count`` lanes run side by side, one per
    thread (this one and count - 1 started here): each lane runs its episodes' whole loop
    (:func:`fused_steps`) on a one-thread batch of its own, so a CPU never waits for
    another between the physics and the controller, and the monitor runs in each lane on
    its own episodes instead of taking a CPU from the physics. Episodes are independent,
    so the results equal one loop's bit for bit (tests/test_lanes.py), but for one text:
    MuJoCo's warning messages do not name their simulation, so an episode's
    ``plant_error`` carries those of its batch call, which in lanes is its lane's. The
    lanes' episodes are dealt in blocks of LANE_BLOCK."""
    bplant = run.bplant
    plants = bplant.lanes(count, LANE_BLOCK)
    running = np.nonzero(run.active)[0]
    lanes = [_Lane(running[np.isin(running, p.rows)], p, run.fused.lane(len(p.rows)))
             for p in plants]
    shared = _Lanes(lanes, progress, run.T)
    bind(run, lanes[0].fc)
    warm(lanes[0].fc, run.Y, pipe)  # compiled (or loaded) once, here, with Ctrl-C held
    errors = [None] * count

    def go(i):
        try:
            with np.errstate(over="raise", invalid="raise", divide="raise"):  # (per thread)
                fused_steps(run, None, pipe, lanes[i], shared)
        except BaseException as exc:  # noqa: BLE001 (raised on the caller's thread below)
            errors[i] = exc
            shared.stop.set()

    threads = [threading.Thread(target=go, args=(i,), name=f"mjfuzzy-lane-{i}", daemon=True)
               for i in range(1, count)]
    for t in threads:
        t.start()
    go(0)
    for t in threads:
        while t.is_alive():
            try:
                t.join()
            except BaseException as exc:  # Ctrl-C while waiting: stop the lanes, then raise
                errors[0] = errors[0] or exc
                shared.stop.set()
    bplant.join(plants)
    for exc in errors:
        if exc is not None:
            raise exc
