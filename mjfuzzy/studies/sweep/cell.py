"""One cell of a sweep: its episodes built from the base and the axis values, run as one
lock-step batch, reduced to per-episode metrics.

:func:`run_cell` takes and returns plain data (dicts, lists, numpy arrays), so a Dask
worker on another machine runs it from the sweep's resolved description alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...errors import ConfigError
from ...loop.batch import make_batch_plant, perturbed
from ...loop.lockstep import run_lockstep
from ...plants.fields import resolve_field, with_fields
from ...plants.mjcf import spec_from_dict
from ...scenario.byo import adapt_scenario, mjcf_plant
from ...scenario.nominal import with_nominal, with_weights
from ...scenario.registry import Scenario, get_scenario, make_plant, with_init
from ...scenario.settling import settle_from

__all__ = ["base_scenario", "proto_plant", "scaled_params", "build_cell", "run_cell",
           "episode_metrics", "cell_summary", "EPISODE_VARS", "CELL_VARS", "STATUS_CODES"]

#: ``status`` in the store: an episode's status (``loop.results.run_status``; -1: not run).
STATUS_CODES = {"settled": 0, "bounded": 1, "diverged": 2, "limit": 3}

#: Per-episode variables: name -> (dtype, fill value, meaning).
EPISODE_VARS = {
    "status": ("int8", -1, "0 settled, 1 bounded but not settled, 2 diverged, 3 a MuJoCo "
                           "joint reached its range; -1 not run"),
    "settle_step": ("int32", -1, "first k after which |x| stays in the settle band, held "
                                 "for the settle rule's samples (default: max|x_i| <= 2% of "
                                 "max|x_i(0)|, 10 samples; -1: never)"),
    "diverged_step": ("int32", -1, "k at which the run diverged (-1: it did not)"),
    "steps_taken": ("int32", -1, "steps simulated"),
    "final_norm_x": ("float64", np.nan, "|x| at the last finite step"),
    "rms_x": ("float64", np.nan, "sqrt(mean_k |x(k)|^2) over the finite steps"),
    "iae": ("float64", np.nan, "Te * sum_k sum_i |x_i(k)| (integral of absolute error)"),
    "max_abs_u": ("float64", np.nan, "max_k,j |u_j(k)| after clipping to the input limits"),
    "max_abs_u_cmd": ("float64", np.nan, "max_k,j |u_j(k)| the controller commanded, before "
                                         "any clipping"),
    "saturated_fraction": ("float64", np.nan, "fraction of steps at which some input was "
                                              "clipped to its limit"),
    "effort": ("float64", np.nan, "Te * sum_k |u(k)|^2 (control effort)"),
    "rms_e": ("float64", np.nan, "RMS of the estimator's prediction error e(k) (eq. 12)"),
    "cond22_fraction": ("float64", np.nan, "fraction of steps where eq. (22) holds "
                                           "(sum_i alpha_i max_j rho(G_ij) < 1)"),
    "placement_failures": ("int32", -1, "steps where some rule's gain could not be placed"),
}

#: Per-cell variables (over the cell's seeds).
CELL_VARS = {
    "settled_fraction": ("float64", np.nan, "fraction of the cell's episodes that settled"),
    "diverged_fraction": ("float64", np.nan, "fraction of the cell's episodes that diverged"),
    "limit_fraction": ("float64", np.nan, "fraction of the cell's episodes in which a MuJoCo "
                                          "joint reached its range"),
    "median_settle_step": ("float64", np.nan, "median settle step of the settled episodes"),
    "p90_settle_step": ("float64", np.nan, "90th percentile settle step of the settled ones"),
    "worst_final_norm_x": ("float64", np.nan, "largest final |x| over the cell's episodes"),
    "median_rms_x": ("float64", np.nan, "median over the cell's episodes of rms_x"),
    "median_saturated_fraction": ("float64", np.nan, "median over the cell's episodes of "
                                                     "saturated_fraction"),
    "median_iae": ("float64", np.nan, "median over the cell's episodes of iae"),
    "median_effort": ("float64", np.nan, "median over the cell's episodes of effort"),
}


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


def build_cell(base: dict, axes: dict, values: dict, *, allow_python: bool = False):
    """The cell's episodes and the plant they copy (``allow_python``: consent to the base
    scenario file's ``python:`` controller, as :func:`base_scenario` takes it).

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
    episodes : list of Scenario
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
    nominal = proto_plant(base, sc)
    sc = with_nominal(sc, nominal)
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
    episodes = perturbed(sc, base["seeds"], base["x0_spread"], seed=base["seed"])
    return episodes, proto


def episode_metrics(traj) -> dict:
    """The per-episode numbers of :data:`EPISODE_VARS` from a Trajectory."""
    m = traj.metrics()
    x, u, e = traj.arrays["x"], traj.arrays["u"], traj.arrays["e"]
    dt = traj.config["dt"]
    xf = x[np.isfinite(x).all(axis=-1)]
    with np.errstate(over="ignore", invalid="ignore"):
        rms_x = float(np.sqrt(np.mean(np.sum(xf ** 2, axis=-1)))) if xf.size else np.nan
        iae = float(dt * np.sum(np.abs(xf)))
        effort = float(dt * np.sum(u[np.isfinite(u).all(axis=-1)] ** 2))
        ef = e[np.isfinite(e).all(axis=-1)]
        rms_e = float(np.sqrt(np.mean(ef ** 2))) if ef.size else np.nan
    cond = m["cond22_rho_fraction"]
    return {
        "status": STATUS_CODES[m["status"]],
        "settle_step": -1 if m["settle_step"] is None else m["settle_step"],
        "diverged_step": -1 if m["diverged_step"] is None else m["diverged_step"],
        "steps_taken": m["steps"],
        "final_norm_x": m["final_norm_x"],
        "rms_x": rms_x,
        "iae": iae,
        "max_abs_u": m["max_abs_u"],
        "max_abs_u_cmd": m["max_abs_u_cmd"],
        "saturated_fraction": m["saturated_fraction"],
        "effort": effort,
        "rms_e": rms_e,
        "cond22_fraction": np.nan if cond is None else cond,
        "placement_failures": int(np.sum(~traj.arrays["placed"].all(axis=-1))),
    }


def run_cell(base: dict, axes: dict, values: dict, nthread: int = 0) -> dict:
    """Run one cell: ``{variable: array (seeds,)}`` for :data:`EPISODE_VARS` and a scalar
    for each of :data:`CELL_VARS`."""

    # a cell of a resolved sweep: resolve refused its files' python: controllers unless
    # given consent
    episodes, proto = build_cell(base, axes, values, allow_python=True)
    bplant = make_batch_plant(episodes, proto, nthread=nthread)
    bt = run_lockstep(episodes, bplant, steps=base["steps"], monitor="summary")
    rows = [episode_metrics(bt.episode(i)) for i in range(bt.n_episodes)]
    out = {k: np.array([r[k] for r in rows], dtype=dt)
           for k, (dt, _, _) in EPISODE_VARS.items()}
    out.update(cell_summary(out["status"], out["settle_step"], out["final_norm_x"],
                            out["rms_x"], out["saturated_fraction"], out["iae"],
                            out["effort"]))
    return out


def cell_summary(status, settle, final, rms_x, saturated, iae=None, effort=None) -> dict:
    """:data:`CELL_VARS` from a cell's per-episode status, settle steps, final |x|, RMS
    |x|, saturated fractions, IAE and effort (NaN medians where not given)."""
    settled = settle[status == STATUS_CODES["settled"]]
    return {"settled_fraction": float(np.mean(status == STATUS_CODES["settled"])),
            "diverged_fraction": float(np.mean(status == STATUS_CODES["diverged"])),
            "limit_fraction": float(np.mean(status == STATUS_CODES["limit"])),
            "median_settle_step": float(np.median(settled)) if settled.size else np.nan,
            "p90_settle_step": float(np.percentile(settled, 90)) if settled.size else np.nan,
            "worst_final_norm_x": float(np.max(final)),
            "median_rms_x": float(np.median(rms_x)),
            "median_saturated_fraction": float(np.median(saturated)),
            "median_iae": np.nan if iae is None else float(np.median(iae)),
            "median_effort": np.nan if effort is None else float(np.median(effort))}
