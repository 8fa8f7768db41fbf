"""mjfuzzy: a MuJoCo-backed validation harness for indirect adaptive T-S fuzzy control.

The paper's method (Takagi-Sugeno model, normalized gradient estimator, per-rule pole
placement, PDC law, stability monitor) on the paper's analytic plants and on MJCF plants
simulated by MuJoCo.

The names below, imported from the package root, are the stable surface: they keep their
names and meaning from one version to the next (a change is a major version and a line in
the changelog). Every other module path is internal and may move::

    from mjfuzzy import get_scenario, make_plant, simulate

    sc = get_scenario("pendulum")
    tr = simulate(sc, make_plant(sc, "mujoco"))

They are imported when first used, so ``import mjfuzzy`` (and the command line) stays
fast.
"""

import importlib as _importlib
import os as _os
from typing import TYPE_CHECKING

from ._version import __version__

# Offscreen rendering: EGL works with and without a GPU (Mesa llvmpipe on a CPU-only
# machine). MuJoCo reads MUJOCO_GL when it is first imported, so this must run before
# any mujoco import; a value the user set is kept.
_os.environ.setdefault("MUJOCO_GL", "egl")

#: The stable surface: name -> the internal module that defines it.
API = {
    # what an experiment is
    "Scenario": "mjfuzzy.scenario.record",
    "get_scenario": "mjfuzzy.scenario.registry",
    "make_plant": "mjfuzzy.scenario.registry",
    "with_init": "mjfuzzy.scenario.registry",
    "load_scenario_file": "mjfuzzy.scenario.reader",
    "mjcf_plant": "mjfuzzy.scenario.byo",
    "PendulumParams": "mjfuzzy.plants.pendulum",
    "ArmParams": "mjfuzzy.plants.arm",
    # running it
    "simulate": "mjfuzzy.loop.simulate",
    "simulate_batch": "mjfuzzy.loop.batch",
    "perturbed": "mjfuzzy.loop.batch",
    "Trajectory": "mjfuzzy.loop.results",
    "BatchTrajectory": "mjfuzzy.loop.results",
    "Controller": "mjfuzzy.loop.controllers",
    "ControlContext": "mjfuzzy.loop.controllers",
    # sweeps
    "run_sweep": "mjfuzzy.studies.sweep.run",
    "open_sweep": "mjfuzzy.studies.sweep.report",
}

__all__ = ["__version__", "Scenario", "get_scenario", "make_plant", "with_init",
           "load_scenario_file", "mjcf_plant", "PendulumParams", "ArmParams", "simulate",
           "simulate_batch", "perturbed", "Trajectory", "BatchTrajectory", "Controller",
           "ControlContext", "run_sweep", "open_sweep"]  # (spelled out for linters: == API)

if TYPE_CHECKING:  # for type checkers and editors; at run time, __getattr__ below
    from .loop.batch import perturbed, simulate_batch
    from .loop.controllers import ControlContext, Controller
    from .loop.results import BatchTrajectory, Trajectory
    from .loop.simulate import simulate
    from .plants.arm import ArmParams
    from .plants.pendulum import PendulumParams
    from .scenario.byo import mjcf_plant
    from .scenario.reader import load_scenario_file
    from .scenario.record import Scenario
    from .scenario.registry import get_scenario, make_plant, with_init
    from .studies.sweep.report import open_sweep
    from .studies.sweep.run import run_sweep


def __getattr__(name: str):
    """A name of :data:`API`, imported from its module on first use (PEP 562)."""
    module = API.get(name)
    if module is None:
        raise AttributeError(f"module 'mjfuzzy' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module), name)
    globals()[name] = value  # the next use finds it here
    return value


def __dir__():
    return sorted(set(globals()) | set(API))
