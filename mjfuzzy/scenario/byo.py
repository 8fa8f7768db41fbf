"""Bring your own MJCF: any model, mapped to a scenario's state and input by a plant spec.

The scenario keeps its rules, poles, delta and x0; its initial estimates become the
MJCF's own Te-step Jacobians at the rule operating points (eq. 6), so nothing about the
model needs to be known by hand.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ..errors import ConfigError
from ..plants.mjcf import PlantSpec
from ..plants.mujoco_plant import MujocoPlant
from .record import Scenario, plant_init

__all__ = ["mjcf_plant", "adapt_scenario", "SCHEDULE_MODES"]


def mjcf_plant(spec: PlantSpec, bounds=None, state_names=()) -> MujocoPlant:
    """A :class:`MujocoPlant` from a spec (parameters: the masses named in ``spec.masses``;
    ``state_names``: names of the positions, the velocities' follow)."""
    names = None
    if state_names:
        names = [f"q {s}" for s in state_names] + [f"qd {s}" for s in state_names]
    return MujocoPlant(spec, bounds=bounds, name=f"mjcf:{Path(spec.xml).name}",
                       state_names=names)


#: How a scenario's schedule reaches a foreign model: ``relative`` (default) scales the
#: model's own values by the scenario's ratio (the paper's m: 2 -> 4 kg doubles the
#: model's pole mass); ``absolute`` imposes the scenario's values (the paper's 4 kg on a
#: 0.1 kg pole: x40).
SCHEDULE_MODES = ("relative", "absolute")


def adapt_scenario(scenario: Scenario, plant: MujocoPlant, keep_schedule: bool = True,
                   schedule_mode: str = "relative", where: str = "cli"):
    """The scenario prepared for a foreign plant.

    Raises
    ------
    ConfigError
        The plant's state or input size does not match the scenario, the scenario's
        schedule changes a parameter the spec does not map to a body, or an unknown
        ``schedule_mode``. ``where`` (``"cli"`` or ``"sweep"``) picks the fix the message
        names: command-line flags or the sweep file's ``[plant]`` table.
    """
    n, m = scenario.rules.n_states, scenario.u_ops.shape[-1]
    if plant.n_states != n or plant.n_inputs != m:
        raise ConfigError(f"scenario {scenario.name!r} needs {n} states ({n // 2} joint(s)) and "
                          f"{m} input(s); the plant spec gives {plant.n_states} states "
                          f"({plant.n_states // 2} joint(s)) and {plant.n_inputs} input(s)")
    if schedule_mode not in SCHEDULE_MODES:
        raise ConfigError(f"--schedule-mode must be one of {list(SCHEDULE_MODES)}; got "
                          f"{schedule_mode!r}")
    schedule = scenario.schedule if keep_schedule else {}
    names = {f.name for f in dataclasses.fields(plant.params)}
    wanted = sorted({k for ch in schedule.values() for k in ch})
    missing = [k for k in wanted if k not in names]
    if missing:
        fix = ("add masses = { NAME = \"BODY\" } to the sweep's [plant] table (e.g. masses = "
               "{ m = \"pole_1\", M = \"cart\" }), or sweep a scenario file without a "
               "schedule" if where == "sweep" else
               "add --mass NAME=BODY (e.g. --mass m=pole_1,M=cart) or pass --no-schedule")
        raise ConfigError(f"scenario {scenario.name!r} schedules {missing}, which the plant spec "
                          f"does not map to bodies: {fix}")
    if schedule_mode == "relative":
        schedule = {k: {name: getattr(plant.params, name) * v / getattr(scenario.params, name)
                        for name, v in ch.items()} for k, ch in schedule.items()}
    adapted = plant_init(scenario.replace(params=plant.params, schedule=schedule, dt=plant.dt))
    if schedule and keep_schedule:
        text = ("the scenario's changes as ratios of the model's own masses (" +
                ", ".join(f"{name} x{v / getattr(plant.params, name):.3g}"
                          for ch in schedule.values() for name, v in ch.items()) + ")"
                if schedule_mode == "relative" else
                "the scenario's absolute values imposed on the model's bodies")
        adapted = dataclasses.replace(adapted, choices={**adapted.choices,
                                                        "schedule": text})
    return adapted
