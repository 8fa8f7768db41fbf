"""One closed-loop run of the paper's Fig. 1: :func:`simulate`, a batch of one episode of
the lock-step loop (:mod:`mjfuzzy.loop.lockstep`), on any plant object. The checks and
configuration every run shares are in :mod:`mjfuzzy.loop.run_config` (and importable
from here, as before).
"""

from __future__ import annotations

from ..errors import ConfigError
from ..plants.batch import SingleBatch
from ..scenario.registry import Scenario, make_plant
from .lockstep import run_lockstep
from .results import Trajectory
from .run_config import check_start, run_bounds, scenario_config

__all__ = ["simulate", "scenario_config", "check_start", "run_bounds"]


def simulate(scenario: Scenario, plant=None, *, steps: int | None = None, placer=None,
             progress=None, monitor: str = "full", engine: str = "auto") -> Trajectory:
    """Run the adaptive T-S closed loop for ``steps`` periods.

    Parameters
    ----------
    scenario : Scenario
    plant : Plant, optional
        Default: the scenario's analytic plant.
    steps : int, optional
        Default: ``scenario.steps``.
    placer : object with ``gains(A, B) -> (K, ok)``, optional
        Default: :class:`~mjfuzzy.ts.placement.PolePlacer` on the scenario's poles
        (the benchmark swaps in python-control's ``place``). It is called with a leading
        episode dimension of 1.
    progress : callable, optional
        ``progress(k, steps)`` called every 100 steps and at the end.
    monitor : {"full", "summary", "off"}
        The stability monitor's per-step arrays, only its numbers in the metrics, or
        nothing.
    engine : {"auto", "numpy", "numba"}
        The loop's math as numpy calls (``numpy``, the reference), compiled by numba
        (``numba``, :mod:`mjfuzzy.loop.compiled`; equal to the reference to round-off,
        4-5x faster), or ``auto`` (default): ``numba`` where the run has a compiled
        version, else ``numpy`` (:func:`~mjfuzzy.loop.lockstep.resolve_engine`).
        ``config["engine"]`` records the one that ran.

    Returns
    -------
    Trajectory
        Status ``"diverged"`` (with the step) if the state became non-finite or left the
        plant's bounds; everything up to that step is kept.
    """
    plant = make_plant(scenario) if plant is None else plant
    steps = scenario.steps if steps is None else int(steps)
    if steps < 1:
        raise ConfigError(f"steps must be >= 1; got {steps}")
    batch = run_lockstep([scenario], SingleBatch(plant), steps=steps, placer=placer,
                         progress=progress, monitor=monitor, engine=engine)
    return batch.episode(0)
