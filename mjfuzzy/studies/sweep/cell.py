"""One cell of a sweep: its episodes built from the base and the axis values, run as one
lock-step batch, reduced to per-episode metrics.

:func:`run_cell` takes and returns plain data (dicts, lists, numpy arrays), so a Dask
worker on another machine runs it from the sweep's resolved description alone.
"""

from __future__ import annotations

import numpy as np

from ...loop.batch import make_batch_plant, perturbed
from ...loop.lockstep import run_lockstep
from .build import cell_scenario

__all__ = ["build_cell", "run_cell", "episode_metrics", "cell_summary", "EPISODE_VARS",
           "CELL_VARS", "STATUS_CODES", "ADDED_0_7"]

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
    # 0.7.0: the run's metrics (loop/performance.py); stores made before lack them
    "ise": ("float64", np.nan, "Te * sum_k sum_i x_i(k)^2 (integral of squared error)"),
    "itae": ("float64", np.nan, "Te * sum_k (k Te) sum_i |x_i(k)| (time-weighted IAE)"),
    "overshoot": ("float64", np.nan, "the largest over the states of max_k(-sign(x_i(0)) "
                                     "x_i(k)) / |x_i(0)| (states that start at 0 left out; "
                                     "NaN: all do)"),
    "settle_time": ("float64", np.nan, "settle_step * Te in s (NaN: never settled)"),
    "tv_u": ("float64", np.nan, "sum_k sum_j |u_j(k+1) - u_j(k)| (total variation of the "
                                "clipped command)"),
    "saturated_time": ("float64", np.nan, "Te times the steps at which some input was "
                                          "clipped, in s"),
    "time_to_failure": ("float64", np.nan, "the time the run diverged at, in s, or its "
                                           "length if it did not (right-censored: status "
                                           "says which)"),
}

#: The variables added in 0.7.0: a store made before lacks them (:mod:`.store` reruns
#: its cells when the sweep resumes; ``sweep-report`` shows them as not stored).
ADDED_0_7 = ("ise", "itae", "overshoot", "settle_time", "tv_u", "saturated_time",
             "time_to_failure")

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


def build_cell(base: dict, axes: dict, values: dict, *, allow_python: bool = False):
    """The cell's episodes and the plant they copy: the cell's scenario
    (:func:`~mjfuzzy.studies.sweep.build.cell_scenario`) perturbed into the base's seeds
    (x0 within x0_spread, each its own noise seed). The parameters are
    :func:`~mjfuzzy.studies.sweep.build.cell_scenario`'s.

    Returns
    -------
    episodes : list of Scenario
    proto : Plant
    """
    sc, proto = cell_scenario(base, axes, values, allow_python=allow_python)
    episodes = perturbed(sc, base["seeds"], base["x0_spread"], seed=base["seed"])
    return episodes, proto


def episode_metrics(traj) -> dict:
    """The per-episode numbers of :data:`EPISODE_VARS` from a Trajectory."""
    m = traj.metrics()
    x, e = traj.arrays["x"], traj.arrays["e"]
    xf = x[np.isfinite(x).all(axis=-1)]
    with np.errstate(over="ignore", invalid="ignore"):
        rms_x = float(np.sqrt(np.mean(np.sum(xf ** 2, axis=-1)))) if xf.size else np.nan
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
        "iae": m["iae"],  # (the run's metrics: loop/performance.py)
        "max_abs_u": m["max_abs_u"],
        "max_abs_u_cmd": m["max_abs_u_cmd"],
        "saturated_fraction": m["saturated_fraction"],
        "effort": m["effort"],
        "rms_e": rms_e,
        "cond22_fraction": np.nan if cond is None else cond,
        "placement_failures": int(np.sum(~traj.arrays["placed"].all(axis=-1))),
        "ise": m["ise"], "itae": m["itae"],
        "overshoot": max((v for v in m["overshoot"] if v is not None), default=np.nan),
        "settle_time": np.nan if m["settle_time"] is None else m["settle_time"],
        "tv_u": m["tv_u"],
        "saturated_time": np.nan if m["saturated_time"] is None else m["saturated_time"],
        "time_to_failure": m["time_to_failure"],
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
