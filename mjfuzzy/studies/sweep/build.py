"""How a sweep's scenarios are built: the base scenario (for your own MJCF, adapted to its
state, input and masses), the plant every episode of a cell copies, the nominal models the
controller is given, and a cell's scenario from the base and its axis values
(:func:`cell_scenario`, the one way: the cells, the sweep's checks, its report and its time
responses share it)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ...errors import ConfigError
from ...plants.fields import resolve_field, with_fields
from ...plants.mjcf import spec_from_dict
from ...scenario.byo import adapt_scenario, mjcf_plant
from ...scenario.disturbances import with_axis_value
from ...scenario.nominal import with_nominal, with_weights
from ...scenario.registry import Scenario, get_scenario, make_plant, with_init
from ...scenario.settling import settle_from

__all__ = ["base_scenario", "proto_plant", "nominal_scenario", "scaled_params",
           "cell_scenario"]


def base_scenario(base: dict, layout: str | None = None, *,
                  allow_python: bool = False) -> Scenario:
    """The sweep's scenario (for your own MJCF: adapted to its state, input and masses);
    ``allow_python``: consent to its file's ``python:`` controller (see
    :func:`~mjfuzzy.scenario.reader.load_scenario_file`)."""
    sc = get_scenario(base["scenario"], layout or base.get("layout"),
                      allow_python=allow_python)
    if isinstance(base["plant"], dict):
        sc = adapt_scenario(sc, proto_plant(base, sc, params=False), where="sweep")
    return sc


def proto_plant(base: dict, scenario: Scenario, plant_dt: float | None = None,
                fields: dict | None = None, params: bool = True):
    """The plant every episode of a cell copies: the base's kind with the scenario's
    parameters (your own MJCF: its own masses if ``params`` is False), at ``plant_dt``
    (default: the scenario's Te), holding model ``fields``."""
    kind = base["plant"]
    if isinstance(kind, dict):
        spec = spec_from_dict(kind, ".", "[plant]", extra=("bounds", "xml_sha256"))
        if plant_dt is not None:
            spec = dataclasses.replace(spec, dt=plant_dt)
        bounds = kind.get("bounds")
        plant = mjcf_plant(spec, bounds=None if bounds is None else np.asarray(bounds, float))
        if params:
            plant.set_params(**{f.name: getattr(scenario.params, f.name)
                                for f in dataclasses.fields(plant.params)})
    else:
        at = scenario if plant_dt is None else dataclasses.replace(scenario, dt=plant_dt)
        plant = make_plant(at, kind)
    if fields:
        with_fields(plant, fields)
    return plant


def nominal_scenario(base: dict, scenario: Scenario):
    """``(scenario, plant)``: ``scenario`` with what the controller is given from the
    nominal plant (the base's, no axis applied: its local models, the LQR's origin model
    and Bryson's weights, :func:`~mjfuzzy.scenario.nominal.with_nominal`) and that plant."""
    plant = proto_plant(base, scenario)
    return with_nominal(scenario, plant), plant


def scaled_params(sc, name, v, scale):
    """The scenario's parameters and schedule with parameter ``name`` set to ``v`` (or
    scaled by it) everywhere: initially and in every scheduled change."""
    if scale and not v > 0:
        raise ConfigError(f"a scale must be > 0; got {v!r}")
    base = getattr(sc.params, name)
    params = dataclasses.replace(sc.params, **{name: base * v if scale else float(v)})
    schedule = {}
    for k, ch in sc.schedule.items():
        ch = dict(ch)
        if name in ch:
            ch[name] = ch[name] * v if scale else float(v)
            dataclasses.replace(params, **{name: ch[name]})  # checks the value
        schedule[k] = ch
    return params, schedule


def cell_scenario(base: dict, axes: dict, values: dict, *, allow_python: bool = False):
    """The scenario of a sweep's cell, before its seeds, and the plant its episodes copy:
    the one way a scenario is built from a sweep's base and a cell's axis values (the
    cells, the sweep's checks, its report and its time responses all build theirs here).
    ``allow_python``: consent to the base scenario file's ``python:`` controller, as
    :func:`base_scenario` takes it.

    Parameters
    ----------
    base : dict
        The sweep's base (:attr:`SweepSpec.base`).
    axes : dict
        ``{axis name: {"kind": ..., "scale": bool}}``.
    values : dict
        ``{axis name: value}`` of this cell.

    Returns
    -------
    scenario : Scenario
        The base's seed; :func:`~mjfuzzy.studies.sweep.cell.build_cell` perturbs it into
        the cell's episodes.
    proto : Plant
    """

    sc = base_scenario(base, values.get("layout"), allow_python=allow_python)
    init = values.get("init", "scenario")
    if init != "scenario":
        sc = with_init(sc, init)
    sc = sc.replace(controller=values.get("controller", base.get("controller", sc.controller)),
                    estimates=base.get("estimates", "nominal"))
    if "settle" in base:  # the sweep file's settle, over the scenario file's

        sc = sc.replace(settle=settle_from(base["settle"]))
    # What the controller is given comes from the nominal plant (the base's, before any
    # axis changes parameters or model fields), fixed here before the axes apply.
    given = sc.lqr_Q, sc.lqr_R  # (Bryson's rule is resolved once the cell's limits apply)
    sc, nominal = nominal_scenario(base, sc)
    fields, plant_dt = {}, None
    for name, v in values.items():
        kind, scale = axes[name]["kind"], axes[name]["scale"]
        if kind == "param":
            params, schedule = scaled_params(sc, name, v, scale)
            sc = sc.replace(params=params, schedule=schedule)
        elif kind == "field":
            fields[name] = ("scale", v) if scale else v
        elif kind == "change_step":
            (change,) = sc.schedule.values()
            sc = sc.replace(schedule={int(v): change})
        elif kind == "delay":
            sc = sc.replace(delay=int(v))
        elif kind == "noise":
            sc = sc.replace(noise_std=float(v))
        elif kind in ("delta", "u_max"):
            sc = sc.replace(**{kind: float(v)})
        elif kind == "plant_dt":
            plant_dt = float(v)
        elif kind == "disturbance":
            sc = sc.replace(disturbances=with_axis_value(sc.disturbances, name, v, scale))
        # "controller", "layout" and "init" were applied above
    if given != (sc.lqr_Q, sc.lqr_R):  # LQR's weights on the cell's input limits
        sc = with_weights(sc.replace(lqr_Q=given[0], lqr_R=given[1]), nominal)
    if any(isinstance(v, tuple) for v in fields.values()):
        model = proto_plant(base, sc, plant_dt).model
        fields = {t: (v[1] * resolve_field(model, t).read(model) if isinstance(v, tuple) else v)
                  for t, v in fields.items()}
    proto = proto_plant(base, sc, plant_dt, fields)
    if sc.seed != base["seed"]:
        sc = sc.replace(seed=base["seed"])
    return sc, proto
