"""Bring your own MJCF: any model, mapped to a scenario's state and input by a plant spec.

The scenario keeps its rules, poles, delta and x0; its initial estimates become the
MJCF's own Te-step Jacobians at the rule operating points (eq. 6), so nothing about the
model needs to be known by hand.
"""

from __future__ import annotations

import dataclasses

from ..errors import ConfigError
from ..plants.mjcf import PlantSpec
from ..plants.mujoco_plant import MujocoPlant
from .scenarios import Scenario, with_init

__all__ = ["mjcf_plant", "adapt_scenario"]


def mjcf_plant(spec: PlantSpec, bounds=None) -> MujocoPlant:
    """A :class:`MujocoPlant` from a spec (parameters: the masses named in ``spec.masses``)."""
    return MujocoPlant(spec, bounds=bounds, name=f"mjcf:{spec.xml}")


def adapt_scenario(scenario: Scenario, plant: MujocoPlant, keep_schedule: bool = True):
    """The scenario prepared for a foreign plant.

    Raises
    ------
    ConfigError
        The plant's state or input size does not match the scenario, or the scenario's
        schedule changes a parameter the spec does not map to a body.
    """
    n, m = scenario.rules.n_states, scenario.u_ops.shape[-1]
    if plant.n_states != n or plant.n_inputs != m:
        raise ConfigError(f"scenario {scenario.name!r} needs {n} states ({n // 2} joint(s)) and "
                          f"{m} input(s); the plant spec gives {plant.n_states} states "
                          f"({plant.n_states // 2} joint(s)) and {plant.n_inputs} input(s)")
    schedule = scenario.schedule if keep_schedule else {}
    names = {f.name for f in dataclasses.fields(plant.params)}
    wanted = sorted({k for ch in schedule.values() for k in ch})
    missing = [k for k in wanted if k not in names]
    if missing:
        raise ConfigError(f"scenario {scenario.name!r} schedules {missing}, which the plant spec "
                          "does not map to bodies: add --mass NAME=BODY (e.g. --mass "
                          "m=pole_1,M=cart) or pass --no-schedule")
    return with_init(scenario.replace(params=plant.params, schedule=schedule, dt=plant.dt),
                     "plant")
