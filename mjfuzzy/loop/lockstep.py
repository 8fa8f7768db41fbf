"""The closed loop of the paper's Fig. 1 for E episodes in lock-step.

At each step k (Te apart), for every episode still running:

1. scheduled parameter changes take effect on its plant row;
2. alpha(k) from the measured state (eq. 5);
3. K_i(k) placed from the current estimates (a failed placement keeps the previous K_i
   and records an event);
4. u(k) = -sum alpha_i K_i y(k) (eq. 8), saturated at the episode's actuator limit
   (``u_cmd`` keeps the command before the clipping);
5. the plant rows advance one period to x(k+1) under the command of step k - delay
   (the episode's input delay; zero before the first delayed command arrives);
6. the estimator predicts x_hat(k+1), forms e(k) and updates the estimates (eqs. 12-15).

The math is the package's own, called once per step on all running episodes (the core
functions broadcast over a leading episode dimension), so one episode
(:func:`~mjfuzzy.loop.simulate.simulate`) and a batch
(:func:`~mjfuzzy.loop.batch.simulate_batch`) run the same code. An episode that diverges
(non-finite, beyond its bounds, a numerical overflow, a MuJoCo warning) stops changing;
the others go on. The stability monitor (eqs. 10, 18-25) runs beside the loop on the
compiled engine (a background thread, on the steps already taken) and after it on numpy;
it never changes the loop.

On the compiled engine a MuJoCo batch of 64 episodes or more per thread (LANE_ROWS,
LANE_BLOCK) runs in lanes (:mod:`mjfuzzy.loop.lanes`): each thread runs its share of the
episodes' whole loop -- physics on a one-thread batch of its own, controller, estimator,
monitor -- so no CPU waits at a barrier between the physics and the rest, as it does
with mujoco.batch's threads stepping all episodes and the loop's kernels between their
calls.

The controller (:mod:`mjfuzzy.loop.controllers`) is the paper's adaptive law by default;
``fixed`` skips step 6's update, ``oracle`` replaces the estimates by the true plant's own
local models (at the start and at each scheduled change), and the others (``lqr``, a
user's class) replace steps 2-4 and 6: their rule weights, estimates, gains, predictions
and errors are NaN, their eps and delta 0.
"""

from __future__ import annotations

import contextlib

import numpy as np

from ..scenario.registry import Scenario
from .compiled import MonitorPipe
from .engines import ENGINES, MONITORS, compiled_reason, resolve_engine
from .events import record_event
from .fused import fused_steps
from .lanes import lane_count, laned_steps
from .layout import array_bytes, available_memory, check_size
from .results import BatchTrajectory
from .run_setup import Run

__all__ = ["run_lockstep", "MONITORS", "ENGINES", "compiled_reason", "resolve_engine",
           "record_event", "array_bytes", "available_memory", "check_size"]


def run_lockstep(scenarios: list[Scenario], bplant, *, steps: int, placer=None,
                 progress=None, monitor: str = "full", engine: str = "auto") -> BatchTrajectory:
    """Run ``len(scenarios)`` episodes on the batch plant ``bplant`` for ``steps`` periods.

    Each step is the paper's Fig. 1 in four phases, on every episode still running: the
    controller (eqs. 5, 7, 8) from the current estimates, the plant for one period, the
    estimator (eqs. 11-15), and the bookkeeping (events, stops, the arrays). The setup
    (checks, initial estimates, arrays) is :class:`~mjfuzzy.loop.run_setup.Run`; the
    phases are its methods on the numpy engine (the reference,
    :mod:`mjfuzzy.loop.numpy_steps`) and :func:`~mjfuzzy.loop.fused.fused_steps` on the
    compiled one.

    Parameters
    ----------
    scenarios : list of Scenario
        One per episode (same rule base, poles and Te; anything else may differ).
    bplant : batch plant (see :mod:`mjfuzzy.plants.batch`)
    steps : int
    placer : object with ``gains(A, B) -> (K, ok)`` over a leading episode dimension
    progress : callable, optional
        ``progress(k, steps)`` every 100 steps and at the end.
    monitor : {"full", "summary", "off"}
    engine : {"auto", "numpy", "numba"}
        :data:`ENGINES`; ``config["engine"]`` says which ran.

    Returns
    -------
    BatchTrajectory
    """
    run = Run(scenarios, bplant, steps, placer, monitor, engine)
    lam = None  # the compiled engine's monitor eigenvalues, computed during the loop
    # Numerical overflow anywhere in a step (e.g. from x0 = (0, 1e308)) ends that
    # episode as diverged, instead of spreading inf/NaN through its arrays.
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        if run.fused is not None:
            lam = _fused_loop(run, progress)
        else:
            for k in range(run.T):
                if k in run.change_steps:
                    run.changes(k)
                step = run.control(k)  # Fig. 1: the controller
                if step is None:
                    break
                run.plant(k, step)  # Fig. 1: the plant, one period
                run.estimate(k, step)  # Fig. 1: the estimator
                if not run.record(k, step):  # the bookkeeping
                    break
                if progress is not None and (k + 1) % 100 == 0:
                    progress(k + 1, steps)
    if progress is not None:
        progress(int(run.taken.max()), steps)
    return run.results(lam)


def _fused_loop(run: Run, progress):
    """The compiled engine's loop (its controller and its monitor's pipeline open
    around it); returns the monitor's eigenvalues computed during the loop."""
    lam = None
    lanes = lane_count(run)
    with contextlib.ExitStack() as stack:
        stack.enter_context(run.fused)
        pipe = None
        if run.monitored:
            pipe = stack.enter_context(MonitorPipe(run.S, run.T,
                                                   summary=run.monitor == "summary",
                                                   background=lanes == 1))
        if lanes > 1:
            laned_steps(run, progress, pipe, lanes)
        else:
            fused_steps(run, progress, pipe)
        if pipe is not None:
            lam = pipe.result(run.T)
    return lam  # (the full monitor's time-first arrays are freed before the results)
