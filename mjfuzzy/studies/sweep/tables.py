"""The tables of a sweep's report an engineer reads first: the nominal cell per controller
(the reference, with the controllers that already fail there flagged), each controller
over every cell, the baselines' parameters, and the paired comparisons under one
significance rule (the exact McNemar test and the interval that inverts it).
"""

from __future__ import annotations

import json
import logging
import math
import warnings

import numpy as np

from ...errors import MjfuzzyError
from ...scenario.controller_choice import names_only
from .build import base_scenario, nominal_scenario
from .cell import STATUS_CODES
from .nominal import fails_nominal, nominal_index
from .stats import ALPHA, bootstrap_median_interval, min_discordant, wilson_interval

__all__ = ["nominal_rows", "failing_controllers", "nominal_markdown", "controller_markdown",
           "baselines_markdown", "paired_markdown", "FAILS_TEXT", "warn_failing",
           "performance_markdown"]

log = logging.getLogger("mjfuzzy.sweep")

#: What a controller that fails in the nominal cell is flagged with, everywhere.
FAILS_TEXT = "fails without any mismatch: its comparisons measure something else"

_ROW_VARS = ("settled_fraction", "settled_ci_low", "settled_ci_high", "diverged_fraction",
             "limit_fraction", "median_settle_step", "settle_step_ci_low",
             "settle_step_ci_high", "median_iae", "median_effort", "median_saturated_fraction")


def _spec(ds) -> dict:
    return json.loads(ds.attrs["spec"])


def _controllers(ds, spec) -> list[str]:
    if "controller" in ds.dims:
        return [str(c) for c in ds["controller"].values]
    return [str(spec["base"].get("controller", "adaptive"))]


def nominal_rows(ds) -> list[dict] | None:
    """Per controller, the nominal cell's numbers (:data:`_ROW_VARS`) and ``fails`` (the
    rule of :func:`~.nominal.fails_nominal`); None where the sweep has no nominal cell or
    it is not stored yet."""
    spec = _spec(ds)
    dims = list(ds["status"].dims[:-1])
    if spec.get("design", "grid") != "grid":
        return None
    index = nominal_index(spec, {d: ds[d].values for d in dims})
    if index is None:
        return None
    rows = []
    for name in _controllers(ds, spec):
        at = dict(index)
        if "controller" in dims:
            at["controller"] = [str(c) for c in ds["controller"].values].index(name)
        pos = tuple(at[d] for d in dims)
        row = {"controller": name}
        for k in _ROW_VARS:
            row[k] = float(ds[k].values[pos]) if k in ds else math.nan
        if not np.isfinite(row["settled_fraction"]):
            return None  # not stored yet
        row["fails"] = fails_nominal(row["settled_ci_high"], row["diverged_fraction"])
        rows.append(row)
    return rows


def failing_controllers(ds) -> list[str]:
    """The controllers that fail in the nominal cell (empty without one)."""
    return [r["controller"] for r in nominal_rows(ds) or () if r["fails"]]


def warn_failing(ds) -> None:
    """One warning line on stderr per controller that fails in the nominal cell."""
    for r in nominal_rows(ds) or ():
        if r["fails"]:
            log.warning("mjfuzzy sweep: %s %s (nominal cell: settled %.2f [%.2f, %.2f], "
                        "diverged %.2f)", r["controller"], FAILS_TEXT, r["settled_fraction"],
                        r["settled_ci_low"], r["settled_ci_high"], r["diverged_fraction"])


def _fmt(v, spec=".2f") -> str:
    return "–" if v is None or not np.isfinite(v) else f"{v:{spec}}"


def _ci(lo, hi, spec=".2f") -> str:
    return "" if lo is None or not np.isfinite(lo) else f" [{lo:{spec}}, {hi:{spec}}]"


def _row_cells(r) -> str:
    return (f"{_fmt(r['settled_fraction'])}{_ci(r['settled_ci_low'], r['settled_ci_high'])} | "
            f"{_fmt(r['diverged_fraction'])} | {_fmt(r['limit_fraction'])} | "
            f"{_fmt(r['median_settle_step'], '.0f')}"
            f"{_ci(r['settle_step_ci_low'], r['settle_step_ci_high'], '.0f')} | "
            f"{_fmt(r['median_iae'], '.3g')} | {_fmt(r['median_effort'], '.3g')} | "
            f"{_fmt(r['median_saturated_fraction'])}")


_HEAD = ("| controller | settled [95% CI] | diverged | limit | median settle step [95% CI] "
         "| median IAE | median effort | median saturated |")


def nominal_markdown(ds) -> list[str]:
    """``## The nominal cell``: the reference, per controller, flags included."""
    spec = _spec(ds)
    lines = ["## The nominal cell (no mismatch)", ""]
    if spec.get("design", "grid") != "grid":
        return lines + ["A random design has no nominal cell; run a grid sweep with the "
                        "base's own values for the reference.", ""]
    rows = nominal_rows(ds)
    if rows is None:
        why = ("some axis has no single value of the base's own (a delta schedule, several "
               "scheduled changes)" if spec.get("nominal") else "the store predates 0.7 "
               "(rerun the sweep)")
        return lines + [f"No nominal cell: {why}, or it is not stored yet.", ""]
    shown = ", ".join(f"{k} = {_value(v)}" for k, v in spec["nominal"].items()
                      if v != "any")
    added = spec.get("nominal_added") or []
    lines += [f"Every axis at the base's own value ({shown}): the reference every comparison "
              "stands on. IAE = Te sum |x_i| (integral of absolute error), effort = Te sum "
              "|u|^2, both medians over the cell's episodes; saturated: the median "
              "episode's fraction of steps with some input at its limit.", ""]
    if added:
        lines += ["The grid lacked it: the sweep added " + ", ".join(
            f"`{a}` = {_value(v)}" for a, v in added) + ".", ""]
    lines += [_HEAD, "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['controller']} | {_row_cells(r)} |")
    for r in rows:
        if r["fails"]:
            why = (f"{r['diverged_fraction']:.0%} of its episodes diverge"
                   if r["diverged_fraction"] > 0 else
                   f"its settled fraction's 95% upper bound is {r['settled_ci_high']:.2f}, "
                   "below one half")
            lines += ["", f"**{r['controller']} {FAILS_TEXT}** ({why} with no mismatch: "
                      "friction, a contact, a saturated start or a slow design, not the "
                      "swept mismatch; `mjfuzzy check` names the first three)."]
    return lines + [""]


def _value(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def controller_markdown(ds) -> list[str]:
    """``## Per controller``: every cell's episodes pooled, per controller."""
    spec = _spec(ds)
    status = _codes(ds["status"].values)
    settle = _codes(ds["settle_step"].values)
    dims = list(ds["status"].dims)
    names = _controllers(ds, spec)
    lines = ["## Per controller, over every cell", "",
             "All stored episodes of each controller pooled over the cells: settled fraction "
             "with its Wilson 95% interval, the median settle step of the settled ones with "
             "a seeded bootstrap 95% interval, medians of IAE, effort and the saturated "
             "fraction.", "", _HEAD, "|---|---|---|---|---|---|---|---|"]
    seed = int(spec["base"].get("seed", 0))
    for i, name in enumerate(names):
        if "controller" in dims:
            take = [slice(None)] * len(dims)
            take[dims.index("controller")] = i
            take = tuple(take)
        else:
            take = (Ellipsis,)
        st, ss = status[take].ravel(), settle[take].ravel()
        run = st >= 0
        if not run.any():
            continue
        k, n = int(np.sum(st == 0)), int(np.sum(run))
        lo, hi = wilson_interval(k, n)
        steps = ss[(st == 0) & (ss >= 0)].astype(float)
        slo, shi = bootstrap_median_interval(steps, [seed, i, 7])

        def med(var, take=take, run=run):
            if var not in ds:
                return math.nan
            v = np.asarray(ds[var].values[take], float).ravel()[run]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                return float(np.nanmedian(v)) if v.size else math.nan
        r = {"settled_fraction": k / n, "settled_ci_low": lo, "settled_ci_high": hi,
             "diverged_fraction": float(np.mean(st[run] == 2)),
             "limit_fraction": float(np.mean(st[run] == 3)),
             "median_settle_step": float(np.median(steps)) if steps.size else math.nan,
             "settle_step_ci_low": slo, "settle_step_ci_high": shi,
             "median_iae": med("iae"), "median_effort": med("effort"),
             "median_saturated_fraction": med("saturated_fraction")}
        lines.append(f"| {name} | {_row_cells(r)} |")
    return lines + [""]


#: The performance table's columns: (variable, heading, which episodes, format).
_PERFORMANCE = (("ise", "ISE", "all", ".3g"), ("iae", "IAE", "all", ".3g"),
                ("itae", "ITAE", "all", ".3g"), ("overshoot", "overshoot", "all", ".2f"),
                ("settle_time", "settle time (s)", "settled", ".3g"),
                ("effort", "effort", "all", ".3g"), ("tv_u", "TV(u)", "all", ".3g"),
                ("saturated_time", "time saturated (s)", "all", ".3g"),
                ("time_to_failure", "time to failure (s)", "failed", ".3g"))


def performance_markdown(ds) -> list[str]:
    """``## Performance, per controller``: medians over every stored episode of each
    controller of the run metrics (``loop/performance.py``); settle time over the settled
    episodes, time to failure over the failed (diverged) ones."""
    spec = _spec(ds)
    status = _codes(ds["status"].values)
    dims = list(ds["status"].dims)
    names = _controllers(ds, spec)
    head = " | ".join(h for _, h, _, _ in _PERFORMANCE)
    lines = ["## Performance, per controller", "",
             "Medians over every stored episode of each controller, pooled over the cells: "
             "ISE = Te sum |x|^2, IAE = Te sum |x_i|, ITAE = Te sum t |x_i|, overshoot = the "
             "largest swing past the origin as a share of the state's start (the largest "
             "over the states), effort = Te sum |u|^2, TV(u) = sum |u(k+1) - u(k)| (u after "
             "the clip to the limits); settle time over the settled episodes, time to "
             "failure over the diverged ones (n: how many).", "",
             f"| controller | {head} |", "|---|" + "---|" * len(_PERFORMANCE)]
    lacking = [v for v, _, _, _ in _PERFORMANCE if v not in ds]
    for i, name in enumerate(names):
        take = (Ellipsis,)
        if "controller" in dims:
            take = [slice(None)] * len(dims)
            take[dims.index("controller")] = i
            take = tuple(take)
        st = status[take].ravel()
        if not (st >= 0).any():
            continue
        which = {"all": st >= 0, "settled": st == STATUS_CODES["settled"],
                 "failed": st == STATUS_CODES["diverged"]}
        cells = []
        for var, _, among, spec_ in _PERFORMANCE:
            if var not in ds:
                cells.append("-")
                continue
            v = np.asarray(ds[var].values[take], float).ravel()[which[among]]
            v = v[np.isfinite(v)]
            text = _fmt(float(np.median(v)), spec_) if v.size else "-"
            cells.append(text if among == "all" else f"{text} (n {v.size})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    if lacking:
        lines += ["", f"Not stored: {', '.join(lacking)} (a store made before mjfuzzy 0.7.0; "
                  "rerun the sweep to add them)."]
    return lines + [""]


def baselines_markdown(ds) -> list[str]:
    """``## The controllers``: what each one is, with the parameters it ran with."""
    spec = _spec(ds)
    names = _controllers(ds, spec)
    text = {"adaptive": "the paper's law: estimates updated by eqs. (12)-(15), gains placed "
                        "every step, PDC u = -sum alpha_i K_i x (eq. 8)",
            "fixed": "the same PDC on the initial (nominal) local models, never updated",
            "oracle": "the same PDC on the true plant's own local models, at once after "
                      "every change"}
    lines = ["## The controllers", ""]
    poles = None
    lqr = None
    try:
        sc, plant = _nominal_scenario(spec)
        poles = "; ".join("(" + ", ".join(_pole(p) for p in row) + ")" for row in sc.poles)
        if "lqr" in names:
            lqr = sc
    except (MjfuzzyError, np.linalg.LinAlgError, ValueError) as exc:
        lines.append(f"(the base scenario does not load here: {exc})")
    for name in names:
        if name in text:
            extra = f"; poles per rule {poles}" if poles else ""
            lines.append(f"* **{name}**: {text[name]}{extra}.")
        elif name == "lqr":
            weights = ""
            if lqr is not None:
                how = lqr.choices.get("Q, R", "from the scenario file")
                weights = (f"; Q = {_matrix(lqr.lqr_Q)}, R = {_matrix(lqr.lqr_R)} ({how}; "
                           "a cell with an input-limit axis uses its own limit)")
            lines.append("* **lqr**: discrete LQR on the nominal model at the origin, u = "
                         "u_eq - K x (u_eq holds the origin on the affine model, 0 on the "
                         f"linear one){weights}.")
        else:
            lines.append(f"* **{name}**: a user's controller.")
    return lines + [""]


def _nominal_scenario(spec):
    """The base scenario with its nominal models and resolved weights (no axis applied)."""
    with names_only():  # a store's scenario file runs none of its code here
        sc = base_scenario(spec["base"])
    return nominal_scenario(spec["base"], sc)


def _pole(p) -> str:
    p = complex(p)
    return f"{p.real:.4g}" if p.imag == 0 else f"{p.real:.4g}{p.imag:+.4g}j"


def _matrix(a) -> str:
    a = np.asarray(a, float)
    if np.count_nonzero(a - np.diag(np.diag(a))) == 0:
        return "diag(" + ", ".join(f"{v:.4g}" for v in np.diag(a)) + ")"
    return "[" + "; ".join(", ".join(f"{v:.4g}" for v in row) for row in a) + "]"


def paired_markdown(ds, labels) -> list[str]:
    """The controllers against the reference, cell by cell, under one significance rule."""
    ref = ds.attrs["paired_reference"]
    dims = list(ds["status"].dims[:-1])
    others = [d for d in dims if d != "controller"]
    seeds = int(ds.sizes["seed"])
    need = min_discordant(ALPHA)
    lines = ["", "## Controllers on the same episodes", "",
             f"Each controller against **{ref}** in the cell with the same other values: the "
             "episodes share x0 and noise, so the settled outcomes pair up. Difference of "
             "settled fraction (this controller minus the reference), the exact McNemar "
             "p-value, and the interval that inverts the same test (exact, conditional on "
             "the discordant pairs: it excludes 0 exactly when p < 0.05); * marks p < 0.05. "
             f"The test needs at least {need} discordant pairs (episodes where exactly one "
             f"of the two settled, all one way) to reach p < 0.05 at all; *seeds for p < "
             "0.05* is how many seeds the observed split would need.", ""]
    if seeds < need:
        lines += [f"**With {seeds} seeds no cell can reach p < 0.05**: rerun with seeds >= "
                  f"{need} (more where the split is not one-sided).", ""]
    lines += ["| " + " | ".join(others + ["controller"]) + " | settled [95% CI] | "
              "difference [95% CI] | McNemar p | discordant | seeds for p < 0.05 | median "
              "settle [95% CI] | median IAE | median effort |",
              "|" + "---|" * (len(others) + 9)]
    c_axis = dims.index("controller")
    for index in np.ndindex(ds["status"].shape[:-1]):
        if not np.isfinite(ds["settled_fraction"].values[index]):
            continue
        r = {k: float(ds[k].values[index]) for k in ds.data_vars
             if ds[k].dims == tuple(dims) and ds[k].dtype.kind == "f"}
        name = str(ds["controller"].values[index[c_axis]])
        vals = [labels([np.asarray(ds[d].values[index[dims.index(d)]]).item()])[0]
                for d in others]
        diff = r.get("paired_settled_diff", math.nan)
        if name == ref or not np.isfinite(diff):
            shown, p, disc, more = ("(reference)" if name == ref else "–"), "", "", ""
        else:
            star = " *" if r["paired_p_value"] < ALPHA else ""
            shown = (f"{diff:+.2f} [{r['paired_ci_low']:+.2f}, "
                     f"{r['paired_ci_high']:+.2f}]{star}")
            p = f"{r['paired_p_value']:.3g}"
            n_disc = int(r["paired_discordant"])
            disc = f"{n_disc}" + (" (too few)" if n_disc < need else "")
            more = "–" if not np.isfinite(r["paired_seeds_needed"]) else \
                f"{int(r['paired_seeds_needed'])}"
        lines.append("| " + " | ".join(vals + [name]) + " | "
                     f"{_fmt(r['settled_fraction'])}"
                     f"{_ci(r.get('settled_ci_low'), r.get('settled_ci_high'))} | {shown} | "
                     f"{p} | {disc} | {more} | {_fmt(r['median_settle_step'], '.0f')}"
                     f"{_ci(r.get('settle_step_ci_low'), r.get('settle_step_ci_high'), '.0f')}"
                     f" | {_fmt(r.get('median_iae'), '.3g')} | "
                     f"{_fmt(r.get('median_effort'), '.3g')} |")
    return lines


def _codes(values) -> np.ndarray:
    values = np.asarray(values)
    if values.dtype.kind == "f":
        values = np.where(np.isfinite(values), values, -1)
    return values.astype(np.int64)
