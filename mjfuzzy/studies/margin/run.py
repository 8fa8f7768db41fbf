"""A margin study run: per controller, the nominal value, then each direction walked
(:func:`~.search.walk`), every value a sweep cell of ``episodes`` batched episodes from the
same starts; a value passes when the settled fraction's Wilson 95% lower bound is at or
above the target.

The record (``margin.json``) holds every evaluation; ``episodes.npz`` holds each
evaluation's per-episode numbers (a sweep store's variables), which ``mjfuzzy replay``
holds a replayed episode against.
"""

from __future__ import annotations

import time

import numpy as np

from ...loop.results import package_versions
from ...output.progress import progress_bar
from ..sweep.cell import EPISODE_VARS, STATUS_CODES, run_cell
from ..sweep.stats import wilson_interval
from .linear import predict
from .search import walk
from .setup import MarginSpec

__all__ = ["run_margin", "Evaluations"]

#: What margin.json shows of each evaluation.
_SHOWN = ("value", "settled", "episodes", "settled_ci", "passes", "diverged", "saturated")


class Evaluations:
    """Every value run, once per controller and value: its cell's per-episode numbers
    (:data:`~mjfuzzy.studies.sweep.cell.EPISODE_VARS`) and its verdict."""

    def __init__(self, ms: MarginSpec, nthread: int = 0, bar=None):
        self.ms, self.nthread, self.bar = ms, nthread, bar
        self.rows: list[dict] = []  # {"controller", "value", "settled", "episodes", ...}
        self.episodes: list[dict] = []  # per row: {variable: array (episodes,)}
        self._seen: dict = {}

    def values(self, controller: str, value: float) -> dict:
        """The cell's values (as its sweep would name them)."""
        return {self.ms.axis: value, "controller": controller}

    def run(self, controller: str, value: float) -> dict:
        """The verdict at ``value`` (run once; the same row after)."""
        key = (controller, float(value))
        if key in self._seen:
            return self.rows[self._seen[key]]
        ms = self.ms
        out = run_cell(ms.sweep.base, ms.meta, self.values(controller, value), self.nthread)
        status = out["status"]
        k, n = int(np.sum(status == STATUS_CODES["settled"])), int(status.size)
        low, high = wilson_interval(k, n)
        row = {"controller": controller, "value": float(value), "settled": k, "episodes": n,
               "settled_ci": [low, high], "passes": bool(low >= ms.target),
               "diverged": int(np.sum(status == STATUS_CODES["diverged"])),
               "saturated": float(np.median(out["saturated_fraction"]))}
        self._seen[key] = len(self.rows)
        self.rows.append(row)
        self.episodes.append({v: np.asarray(out[v]) for v in EPISODE_VARS})
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f"{controller} at {value:.4g}: {k}/{n}", refresh=False)
        return row

    def arrays(self) -> dict:
        """``episodes.npz``'s arrays: ``controller`` (the names' order in the record),
        ``value`` (rows,), and each variable (rows, episodes)."""
        names = list(self.ms.controllers)
        out = {"controller": np.array([names.index(r["controller"]) for r in self.rows],
                                      np.int32),
               "value": np.array([r["value"] for r in self.rows], float)}
        for v, (dtype, _, _) in EPISODE_VARS.items():
            out[v] = np.stack([e[v] for e in self.episodes]).astype(dtype)
        return out


def _direction(evals: Evaluations, controller: str, line, nominal_row: dict) -> dict:
    """One direction walked for ``controller``: its breaking point and its evaluations."""
    start = len(evals.rows)
    if nominal_row["passes"]:
        found = walk(line, lambda v: evals.run(controller, v)["passes"])
    else:  # it fails with no mismatch: no change from the nominal value passes
        found = {"last_pass": None, "first_fail": line.nominal}
    mine = [r for r in evals.rows[start:] if r["controller"] == controller]
    return {**found, "episodes": sum(r["episodes"] for r in mine),
            "evaluations": [{k: r[k] for k in _SHOWN} for r in mine]}


def run_margin(ms: MarginSpec, *, progress: bool = True, nthread: int = 0) -> tuple:
    """Run the study.

    Parameters
    ----------
    ms : MarginSpec
    progress : bool
        A progress bar of the values run.
    nthread : int
        Threads for a cell's MuJoCo lanes (0: the default).

    Returns
    -------
    record : dict
        What ``margin.json`` holds: ``{"axis", "nominal", "target", "controllers": {NAME:
        {"nominal": ..., "up"|"down": {"last_pass", "first_fail", "episodes",
        "evaluations"}}}, "linear": ..., "spec", "provenance"}``.
    evaluations : Evaluations
    """
    t0 = time.perf_counter()
    lines = ms.lines()
    with progress_bar(None, f"margin {ms.axis}", unit="value", enabled=progress) as bar:
        evals = Evaluations(ms, nthread, bar)
        controllers = {}
        for c in ms.controllers:
            nom = evals.run(c, ms.nominal)
            entry = {"nominal": {k: nom[k] for k in _SHOWN}}
            for name, line in lines.items():
                entry[name] = _direction(evals, c, line, nom)
            entry["episodes"] = sum(r["episodes"] for r in evals.rows if r["controller"] == c)
            controllers[c] = entry
    linear = {c: predict(ms, c, lines) for c in ms.controllers if c in ("fixed", "lqr")}
    record = {"axis": ms.axis, "kind": ms.kind, "scale": ms.scale, "nominal": ms.nominal,
              "target": ms.target, "tolerance": ms.tol, "range": [ms.low, ms.high],
              "episodes_per_value": ms.episodes, "controllers": controllers,
              "linear": linear, "spec": ms.describe(),
              "provenance": {"versions": package_versions(),
                             "wall_s": round(time.perf_counter() - t0, 3)}}
    return record, evals
