"""A sweep's summary: per-cell numbers, the figures and ``report.md``, from the store
alone (``mjfuzzy sweep-report DIR`` redraws them), except the time responses, whose
few episodes are simulated again (:mod:`.responses`)."""

from __future__ import annotations

import json
import math
import re
import warnings
from pathlib import Path

import numpy as np

from ...errors import ConfigError, MjfuzzyError
from ...output.staging import _probe, staged_file
from ...scenario.controller_choice import names_only
from ...scenario.disturbances import axis_nominal_value
from ...viz.responses import time_response_plot
from ...viz.survival import survival_plot
from ...viz.sweep_figures import heatmap, line_plot, paired_heatmap, scatter_plot, tick_labels
from ..pages import provenance
from .build import base_scenario
from .cell import CELL_VARS, STATUS_CODES
from .integrity import check_status, check_store
from .responses import check_python_consent, response_panels
from .stats import INTERVAL_VARS, cell_intervals, paired_difference, seeds_needed
from .store import STORE_NAME
from .survival import survival_panels
from .tables import (
    baselines_markdown,
    controller_markdown,
    failing_controllers,
    nominal_markdown,
    paired_markdown,
    performance_markdown,
)

__all__ = ["cell_stats", "paired_stats", "write_report", "sweep_report", "open_sweep",
           "saturated_cells",
           "worst_cells", "PAIRED_VARS"]

#: With a ``controller`` axis: each controller against the reference (``adaptive``, else
#: the axis's first value) on the same episodes (same x0 and noise seeds).
PAIRED_VARS = {
    "paired_settled_diff": "settled fraction of this controller minus the reference's, on "
                           "the same episodes (0 for the reference)",
    "paired_ci_low": "lower end of the exact conditional 95% interval of that paired "
                     "difference (inverts the McNemar test: excludes 0 iff p < 0.05)",
    "paired_ci_high": "upper end of the exact conditional 95% interval of that paired "
                      "difference",
    "paired_p_value": "exact McNemar p-value of that paired difference (1 for the reference)",
    "paired_discordant": "episodes where exactly one of the two settled (the test's N)",
    "paired_seeds_needed": "seeds with which the observed split would reach p < 0.05 "
                           "(NaN: none would, no difference seen)",
    "paired_newcombe_low": "lower end of Newcombe's 95% interval (unconditional; before "
                           "0.7 it was paired_ci_low)",
    "paired_newcombe_high": "upper end of Newcombe's 95% interval",
}


#: The per-cell numbers drawn as heatmaps (the arm never settles: its story is in the
#: diverged fraction and the RMS state).
HEATMAPS = ("settled_fraction", "median_settle_step", "diverged_fraction", "median_rms_x")


def cell_stats(ds):
    """``ds`` with the per-cell variables of :data:`~.cell.CELL_VARS` (NaN for cells not
    stored), reduced over ``seed`` from ``status``, ``settle_step`` and ``final_norm_x``."""
    status = ds["status"].values
    settled = status == STATUS_CODES["settled"]
    run = status >= 0
    done = run.all(axis=-1)
    settle = np.where(settled, ds["settle_step"].values.astype(float), np.nan)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # cells with no settled episode
        out = {"settled_fraction": settled.mean(axis=-1),
               "diverged_fraction": (status == STATUS_CODES["diverged"]).mean(axis=-1),
               "limit_fraction": (status == STATUS_CODES["limit"]).mean(axis=-1),
               "median_settle_step": np.nanmedian(settle, axis=-1),
               "p90_settle_step": np.nanpercentile(settle, 90, axis=-1),
               "worst_final_norm_x": np.nanmax(ds["final_norm_x"].values, axis=-1),
               "median_rms_x": np.nanmedian(ds["rms_x"].values, axis=-1)}
        for var in ("saturated_fraction", "iae", "effort"):  # (older stores lack some)
            if var in ds:
                out[f"median_{var}"] = np.nanmedian(ds[var].values, axis=-1)
    dims = ds["status"].dims[:-1]
    ds = ds.copy()
    for k, v in out.items():
        ds[k] = (dims, np.where(done, v, np.nan), {"long_name": CELL_VARS[k][2]})
    ds = _intervals(ds, done)
    if "controller" in dims:
        ds = paired_stats(ds)
    return ds


def _intervals(ds, done):
    """The cells' Wilson and bootstrap intervals (:data:`~.stats.INTERVAL_VARS`); each
    cell's bootstrap seeded by the sweep's seed and the cell's key, so a redraw of the
    report gives the same numbers."""
    spec = json.loads(ds.attrs["spec"])
    seed = int(spec["base"].get("seed", 0))
    status, settle = _codes(ds["status"].values), _codes(ds["settle_step"].values)
    keys = ds["cell_key"].values
    out = {k: np.full(status.shape[:-1], np.nan) for k in INTERVAL_VARS}
    for index in np.ndindex(status.shape[:-1]):
        if done[index]:
            ci = cell_intervals(status[index], settle[index], [seed, int(keys[index])])
            for k, v in ci.items():
                out[k][index] = v
    dims = ds["status"].dims[:-1]
    for k, v in out.items():
        ds[k] = (dims, v, {"long_name": INTERVAL_VARS[k][2]})
    return ds


def _codes(values) -> np.ndarray:
    """Integer codes as stored (-1: none), also from a plain ``xarray.open_zarr``, which
    masks them to NaN floats."""
    values = np.asarray(values)
    if values.dtype.kind == "f":
        values = np.where(np.isfinite(values), values, -1)
    return values.astype(np.int64)


def paired_stats(ds):
    """``ds`` with :data:`PAIRED_VARS` over its cells: each controller's settled outcome
    against the reference controller's in the cell with the same other axis values,
    episode by episode (seed i of both had the same x0 and noise)."""
    names = [str(v) for v in ds["controller"].values]
    ref = names.index("adaptive") if "adaptive" in names else 0
    dims = list(ds["status"].dims[:-1])
    c_axis = dims.index("controller")
    status = _codes(ds["status"].values)
    settled = status == STATUS_CODES["settled"]
    run = (status >= 0).all(axis=-1)
    out = {k: np.full(settled.shape[:-1], np.nan) for k in PAIRED_VARS}
    for index in np.ndindex(settled.shape[:-1]):
        ref_index = index[:c_axis] + (ref,) + index[c_axis + 1:]
        if not (run[index] and run[ref_index]):
            continue
        d = paired_difference(settled[ref_index], settled[index])
        need = seeds_needed(d["b"], d["c"], d["n"])
        for k, v in (("paired_settled_diff", d["diff"]), ("paired_ci_low", d["exact_low"]),
                     ("paired_ci_high", d["exact_high"]), ("paired_p_value", d["p_value"]),
                     ("paired_discordant", d["b"] + d["c"]),
                     ("paired_seeds_needed", np.nan if need is None else need),
                     ("paired_newcombe_low", d["ci_low"]),
                     ("paired_newcombe_high", d["ci_high"])):
            out[k][index] = v
    ds = ds.copy()
    for k, v in out.items():
        ds[k] = (tuple(dims), v, {"long_name": PAIRED_VARS[k]})
    ds.attrs["paired_reference"] = names[ref]
    return ds


def open_sweep(folder):
    """The Dataset of a sweep folder, with the per-cell numbers."""
    path = Path(folder) / STORE_NAME
    if not path.is_dir():
        raise ConfigError(f"{folder} holds no sweep ({STORE_NAME} not found); run "
                          "'mjfuzzy sweep SPEC --out DIR' first")
    import xarray as xr  # deferred: xarray: ~0.5 s to import, only for sweeps

    check_store(path)  # its attributes and chunk files: a damaged store is one line
    try:
        with xr.open_zarr(str(path), mask_and_scale=False) as ds:
            ds = ds.load()
    except Exception as exc:  # noqa: BLE001 - any unreadable store is the same error
        text = " ".join(str(exc).split())[:200]
        raise ConfigError(f"cannot read the sweep store {path} ({type(exc).__name__}: "
                          f"{text}); restore it from a copy, or rerun the sweep with --force "
                          "to recompute every cell") from None
    check_status(ds["status"].values, ds["cell_key"].values, path)
    return cell_stats(ds)


def _cell_dims(ds) -> list[str]:
    return list(ds["status"].dims[:-1])


def _axes(ds) -> list[str]:
    spec = json.loads(ds.attrs["spec"])
    return [a["name"] for a in spec["axes"]]


def _fname(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def saturated_cells(ds, share: float = 0.5) -> list[dict]:
    """The cells whose median episode is saturated at more than ``share`` of its steps
    (the controller cannot give what its law asks most of the time: a verdict on it is
    about the actuator), each ``{axis: value, ..., "median_saturated_fraction", "nominal"}``;
    ``nominal``: every axis at the scenario's own value (:func:`nominal_values`)."""
    if "median_saturated_fraction" not in ds:
        return []
    spec = json.loads(ds.attrs["spec"])
    own = nominal_values(spec)
    dims = _cell_dims(ds)
    sat = ds["median_saturated_fraction"].values
    rows = []
    for index in np.ndindex(sat.shape):
        if not (np.isfinite(sat[index]) and sat[index] > share):
            continue
        cell = _cell_axes(ds, dims, index)
        cell["median_saturated_fraction"] = float(sat[index])
        cell["nominal"] = own is not None and all(
            own[a] is _ANY or cell[a] == own[a] for a in _axes(ds))
        rows.append(cell)
    return rows


#: An axis whose every value is the scenario as it is (which controller, which layout):
#: not a mismatch, so any of its values is nominal.
_ANY = object()


def nominal_values(spec: dict) -> dict | None:
    """Each axis's value with no mismatch: 1 for a scale axis, the scenario's own parameter,
    input limit (inf where it has none), delay or noise, any value of an axis that chooses
    rather than perturbs (controller, layout, init, estimates); None where the scenario
    cannot be read (then no cell is called nominal). An axis with no known own value (an
    absolute model field, Te, the change step, delta) matches none of its values."""
    try:
        with names_only():  # a store's scenario file runs none of its code here
            sc = base_scenario(spec["base"])
    except MjfuzzyError:
        return None
    own = {"u_max": math.inf if sc.u_max is None else float(sc.u_max),
           "delay": sc.delay, "noise": sc.noise_std}
    out = {}
    for a in spec["axes"]:
        name, kind = a["name"], a["kind"]
        if kind == "disturbance":  # no push for a size; the file's own start, freq, ...
            value = axis_nominal_value(name, sc.disturbances)
            out[name] = None if math.isnan(value) else value
        elif a.get("scale"):
            out[name] = 1.0
        elif kind == "param":
            out[name] = getattr(sc.params, name)
        elif kind in own:
            out[name] = own[kind]
        elif kind in ("controller", "layout", "init", "estimates"):
            out[name] = _ANY
        else:
            out[name] = None
    return out


def worst_cells(ds, n: int = 8) -> list[dict]:
    """The ``n`` cells with the lowest settled fraction (ties: the largest worst final
    |x|), each ``{axis: value, ...numbers}``."""
    dims = _cell_dims(ds)
    frac = ds["settled_fraction"].values
    rows = []
    for index in np.ndindex(frac.shape):
        if not np.isfinite(frac[index]):
            continue
        cell = _cell_axes(ds, dims, index)
        cell.update({k: _scalar(ds[k].values[index]) for k in (*CELL_VARS, *INTERVAL_VARS)
                     if k in ds})
        status = ds["status"].values[index]  # the first episode that did not settle
        cell["replay_seed"] = int(next(iter(np.nonzero((status != 0) & (status >= 0))[0]),
                                       0))
        rows.append(cell)
    with np.errstate(invalid="ignore"):
        rows.sort(key=lambda r: (r["settled_fraction"], -np.nan_to_num(r["worst_final_norm_x"],
                                                                       nan=np.inf)))
    return rows[:n]


def _cell_axes(ds, dims, index) -> dict:
    """``{axis: value}`` of the cell at ``index`` (a sampled design's axes vary along its
    one cell dimension)."""
    return {a: _scalar(ds[a].values[index[dims.index(a)]] if a in dims else
                       ds[a].values[index[0]]) for a in _axes(ds)}


def _scalar(v):
    v = np.asarray(v).item()
    return float(v) if isinstance(v, float) else v


def write_report(ds, out, *, allow_python: bool = False) -> list[Path]:
    """Figures and ``report.md`` of a sweep into folder ``out``; returns the files
    (``allow_python``: consent to the store's ``python:`` controllers, which the time
    responses run again; without it such a store is refused before anything is written
    or imported).
    """

    out = Path(out)
    check_python_consent(ds, str(out / STORE_NAME), allow_python)
    spec = json.loads(ds.attrs["spec"])
    axes = _axes(ds)
    grid = spec["design"] == "grid"
    files = []

    def fig(name, draw):
        with staged_file(out / name) as tmp:
            draw(tmp)
        files.append(out / name)
    big = [a for a in axes if ds.sizes.get(a, 0) > 1] if grid else axes
    if len(big) >= 2:
        x, y = big[0], big[1]
        facet = big[2] if len(big) > 2 else None
        for var in HEATMAPS:
            if grid:
                fig(f"heatmap_{var}.png", lambda p, v=var: heatmap(ds, v, x, y, p, facet))
            else:
                fig(f"scatter_{var}.png", lambda p, v=var: scatter_plot(ds, v, x, y, p))
    if grid:
        for a in big:
            fig(f"line_{_fname(a)}.png", lambda p, a=a: line_plot(ds, a, p))
    failing = failing_controllers(ds)
    if "paired_settled_diff" in ds and ds.sizes.get("controller", 0) > 1:
        fig("paired_settled_diff.png", lambda p: paired_heatmap(ds, p, failing=failing))
    panels = response_panels(ds, allow_python)
    if panels:
        fig("time_response.png", lambda p: time_response_plot(
            panels, p, "every controller from the same start (each cell's first episode)"))
    survival = survival_panels(ds)
    if survival:
        fig("survival.png", lambda p: survival_plot(survival, p))
    for stale in out.glob("*.png"):  # figures of an earlier report (other axes)
        if stale not in files and re.match(r"(heatmap|line|scatter|paired|time|survival)[_.]",
                                           stale.name):
            stale.unlink()
    text = _markdown(ds, spec, [f.name for f in files])
    with staged_file(out / "report.md") as tmp:
        tmp.write_text(text)
    files.append(out / "report.md")
    return files


def _markdown(ds, spec, figures) -> str:
    base = spec["base"]
    status = ds["status"].values
    stored = int((status >= 0).all(axis=-1).sum())
    n_cells = int(np.prod(status.shape[:-1]))
    ran = status[status >= 0]
    axes = _axes(ds)
    lines = [f"# Sweep {spec['name']!r}", ""]
    if spec.get("description"):
        lines += [spec["description"], ""]
    lines += [provenance(), ""]
    plant = base["plant"] if isinstance(base["plant"], str) else f"mjcf:{base['plant']['xml']}"
    lines += [f"Scenario **{base['scenario']}** (layout {base['layout']}) on the **{plant}** "
              f"plant, {base['steps']} steps, {base['seeds']} seeds per cell (x0 spread "
              f"±{base['x0_spread']:g}, base seed {base['seed']}); design "
              f"{spec['design']}.", "",
              "| axis | kind | values |", "|---|---|---|"]
    for a in spec["axes"]:
        vals = a["values"]
        shown = ", ".join(_labels(vals[:8])) + (" ..." if len(vals) > 8 else "")
        kind = a["kind"] + (" (scale of the scenario's value)" if a["scale"] else "")
        lines.append(f"| `{a['name']}` | {kind} | {shown} |")
    lines += ["", f"Cells stored: {stored} of {n_cells}; episodes: {ran.size} "
              f"({np.mean(ran == 0):.1%} settled, {np.mean(ran == 1):.1%} bounded but not "
              f"settled, {np.mean(ran == 2):.1%} diverged, {np.mean(ran == 3):.1%} at a "
              f"joint's range: each episode has one of the four, together all {ran.size})."
              if ran.size else
              f"Cells stored: {stored} of {n_cells}.", ""]
    lines += nominal_markdown(ds) + baselines_markdown(ds) + controller_markdown(ds) \
        + performance_markdown(ds)
    worst = worst_cells(ds)
    if worst:
        lines += ["## Worst cells", "", "Lowest settled fraction first (ties: largest worst "
                  "final |x|). Fractions of the cell's episodes settled, diverged and at a "
                  "joint's range (limit); the rest of its episodes, to 1, were bounded but "
                  "not settled; brackets: Wilson 95% intervals of the fractions, a "
                  "seeded bootstrap 95% interval of the median settle step.", "",
                  "| " + " | ".join(axes) + " | settled | diverged | limit | median settle "
                  "| worst final abs(x) | median IAE | median effort |",
                  "|" + "---|" * (len(axes) + 7)]
        for r in worst:
            lines.append("| " + " | ".join(_labels([r[a]])[0] for a in axes)
                         + f" | {_frac(r, 'settled')} | {_frac(r, 'diverged')} | "
                         f"{_frac(r, 'limit')} | "
                         f"{_num(r['median_settle_step'])}{_ci(r, 'settle_step', '.0f')} | "
                         f"{r['worst_final_norm_x']:.3g} | {_g(r.get('median_iae'))} | "
                         f"{_g(r.get('median_effort'))} |")
        lines += ["", "The first episode that did not settle in each of the three worst cells, "
                  "again as a run folder (figures, arrays; `--video` for a video), its numbers "
                  "held against the store's (DIR: this sweep's folder):", ""]
        for r in worst[:3]:
            cell = ",".join(f"{a}={r[a]!r}" if isinstance(r[a], float) else f"{a}={r[a]}"
                            for a in axes)
            lines.append(f"    mjfuzzy replay DIR --cell {cell} --seed {r['replay_seed']} "
                         "--out out/replay")
    saturated = saturated_cells(ds)
    if saturated:
        lines += ["", "## Saturated controllers", "", "Cells whose median episode has some input "
                  "at its limit in more than half of its steps: the law asks for more than "
                  "the actuators give, so what these cells say is about the actuator, not the "
                  "law (`mjfuzzy check` predicts the first command; `mjfuzzy init` picks poles "
                  "whose first command fits).", "",
                  "| " + " | ".join(axes) + " | median saturated | |",
                  "|" + "---|" * (len(axes) + 2)]
        for r in saturated:
            lines.append("| " + " | ".join(_labels([r[a]])[0] for a in axes)
                         + f" | {r['median_saturated_fraction']:.2f} | "
                         + ("**the nominal cell**: saturated with no mismatch" if r["nominal"]
                            else "") + " |")
    if "paired_settled_diff" in ds and ds.sizes.get("controller", 0) > 1:
        lines += paired_markdown(ds, _labels)
    if figures:
        lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    lines += ["", "Read the numbers with `xarray.open_zarr('results.zarr')`; redraw this "
              "report with `mjfuzzy sweep-report DIR`.", ""]
    return "\n".join(lines)


def _frac(r, name) -> str:
    return f"{r[name + '_fraction']:.2f}" + _ci(r, name, ".2f")


def _ci(r, name, fmt) -> str:
    lo, hi = r.get(f"{name}_ci_low"), r.get(f"{name}_ci_high")
    if lo is None or not np.isfinite(lo):
        return ""
    return f" [{lo:{fmt}}, {hi:{fmt}}]"


def _labels(values) -> list[str]:

    return tick_labels(values, digits=4)


def _g(v) -> str:
    return "–" if v is None or not np.isfinite(v) else f"{v:.3g}"


def _num(v) -> str:
    return "–" if v is None or not np.isfinite(v) else f"{v:.0f}"


def sweep_report(folder, *, allow_python: bool = False) -> list[Path]:
    """Redraw a sweep folder's figures and report from its store (into that folder);
    ``allow_python``: consent to the store's ``python:`` controllers (see
    :func:`write_report`)."""

    ds = open_sweep(folder)
    # the report goes beside the store: a read-only folder is one line, up front
    _probe(Path(folder), Path(folder) / "report.md", "", fix="sweep-report writes beside "
           "the sweep's store; make the folder writable, or copy it somewhere writable and "
           "report there")
    return write_report(ds, folder, allow_python=allow_python)
