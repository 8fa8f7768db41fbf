"""Fully specified scenarios, the shipped ones by name, and the plants that run them.

A :class:`Scenario` is everything a closed-loop run needs except the plant object: the
physical parameters and their schedule, Te, the rule base, the poles of each rule, the
initial estimates, delta, the initial state and the run length. Scenarios are read from
TOML files (:mod:`mjfuzzy.scenario.reader`); the paper's examples are the shipped
``scenarios/pendulum.toml`` and ``scenarios/arm.toml``. Where the paper is silent
(membership functions, initial states, delta for the pendulum) the file makes the choice,
documents it in ``choices``, and every run saves it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ..errors import ConfigError, UnknownNameError
from ..plants import ParamSchedule
from ..plants.mujoco_models import arm_plant, cartpole_plant
from .byo import mjcf_plant
from .reader import load_scenario_file, shipped_scenarios
from .record import (
    INIT_CHOICES,
    PLANT_CLASSES,
    Scenario,
    analytic_init,
    analytic_plant,
    plant_init,
    record_init_choice,
)

__all__ = ["Scenario", "PLANT_CLASSES", "get_scenario", "scenario_names",
           "paper_pendulum_matrices", "make_plant", "PLANT_KINDS", "PAPER_PLANTS",
           "register_plant_kind", "with_init", "INIT_CHOICES"]


def scenario_names() -> list[str]:
    """Names of the shipped scenario files (``scenarios/NAME.toml``), the paper's first."""
    return list(shipped_scenarios())


def paper_pendulum_matrices() -> tuple[np.ndarray, np.ndarray]:
    """The paper's printed A_i, B_i of the pendulum (from ``scenarios/pendulum.toml``)."""
    sc = get_scenario("pendulum")
    return sc.A0, sc.B0


#: Plant kinds: ``kind -> factory(scenario) -> Plant``.
PLANT_KINDS: dict[str, Callable] = {"analytic": analytic_plant}


def register_plant_kind(kind: str, factory: Callable) -> None:
    """Make ``--plant KIND`` build plants with ``factory(scenario)``."""
    PLANT_KINDS[kind] = factory


def with_init(scenario: Scenario, init: str) -> Scenario:
    """The scenario with initial estimates from ``init`` (see :data:`INIT_CHOICES`).

    ``"scenario"`` keeps its default; ``"paper"`` the printed matrices (pendulum only);
    ``"analytic"`` the Euler model's Jacobians at the rule operating points; ``"plant"``
    whatever plant runs it (its own linearization, eq. 6).
    """
    if init == "scenario":
        return scenario
    if init in ("paper", "analytic") and scenario.system not in PLANT_CLASSES:
        raise ConfigError(f"init {init!r} (--init, or a sweep's init axis) describes the paper's "
                          "own model; an MJCF plant starts from the file's [init] or its own "
                          "local models ('plant')")
    if init == "paper":
        if scenario.system != "pendulum":
            raise ConfigError("the paper prints initial A_i, B_i only for the pendulum; use "
                              "init 'analytic' or 'plant' (--init, or a sweep's init axis) "
                              "for the arm")
        A_paper, B_paper = paper_pendulum_matrices()
        return record_init_choice(scenario.replace(A0=A_paper, B0=B_paper,
                                             D0=None, init="paper"),
                            "the paper's printed A_i, B_i (--init paper)")
    if init == "analytic":
        return analytic_init(scenario)
    if init == "plant":
        return plant_init(scenario)
    raise ConfigError(f"init (--init, or a sweep's init axis) must be one of "
                      f"{list(INIT_CHOICES)}; got {init!r}")


def _mujoco(scenario: Scenario):

    if scenario.system not in PLANT_CLASSES:
        raise ConfigError(f"--plant mujoco runs the bundled models of the paper's examples; "
                          f"scenario {scenario.name!r} brings its own MJCF (--plant mjcf)")
    make = {"pendulum": cartpole_plant, "arm": arm_plant}[scenario.system]
    return make(scenario.params, dt=scenario.dt)


PLANT_KINDS["mujoco"] = _mujoco


def _file_mjcf(scenario: Scenario):
    if scenario.plant_spec is None:
        raise ConfigError(f"scenario {scenario.name!r} has no MJCF plant of its own; give "
                          "--mjcf/--plant-spec, or --plant analytic or mujoco")
    spec = dataclasses.replace(scenario.plant_spec, dt=scenario.dt)
    plant = mjcf_plant(spec, state_names=scenario.state_names)
    # the scenario's masses (the model's own, unless changed): a scenario given other
    # parameters runs with them, as on every other plant kind
    values = {f.name: getattr(scenario.params, f.name)
              for f in dataclasses.fields(plant.params)}
    if values != {f.name: getattr(plant.params, f.name) for f in dataclasses.fields(plant.params)}:
        plant.set_params(**values)
    return plant


PLANT_KINDS["mjcf"] = _file_mjcf

#: The plants of the paper's own examples: its Euler models and their bundled MJCF twins.
PAPER_PLANTS = ("analytic", "mujoco")


def get_scenario(name: str, layout: str | None = None, *,
                 allow_python: bool = False) -> Scenario:
    """A shipped scenario by name, or any scenario file by path (``*.toml``), optionally
    with a rule layout; ``allow_python``: consent to a file's ``python:`` controller
    (see :func:`~mjfuzzy.scenario.reader.load_scenario_file`).

    Raises
    ------
    UnknownNameError
        Unknown scenario or layout.
    """
    if name.lower().endswith(".xml"):  # a model where a scenario file was meant
        raise ConfigError(f"{name} is an MJCF model, not a scenario file; write one for it "
                          f"with: mjfuzzy init {name} --out NAME.toml")
    if name.endswith(".toml") or "/" in name:
        return load_scenario_file(name, layout, allow_python=allow_python)
    shipped = shipped_scenarios()
    if name not in shipped:
        raise UnknownNameError(f"unknown scenario {name!r}; known: {list(shipped)} "
                               "(see 'mjfuzzy list'), or give the path of a scenario file "
                               "(.toml)")
    return load_scenario_file(shipped[name], layout)


def make_plant(scenario: Scenario, kind: str = "analytic"):
    """Build the plant of ``kind`` for ``scenario``."""
    if kind not in PLANT_KINDS:
        raise UnknownNameError(f"unknown plant kind {kind!r}; known: {sorted(PLANT_KINDS)}")
    plant = PLANT_KINDS[kind](scenario)
    ParamSchedule(scenario.schedule).validate(plant.params)
    return plant
