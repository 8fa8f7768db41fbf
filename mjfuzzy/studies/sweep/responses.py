"""The time responses behind a sweep's numbers: every controller from the same start (each
cell's first episode) in the nominal cell and in the worst cell, simulated again from the
sweep's description (the store keeps per-episode numbers, not trajectories).

A cell's episode is computed the same way alone as in its batch (the lanes and batches
are bit-identical to single runs), so these are the stored episodes' own trajectories.
"""

from __future__ import annotations

import json
import logging

import numpy as np

from ...errors import MjfuzzyError
from ...loop.batch import make_batch_plant
from ...loop.lockstep import run_lockstep
from ...plants.mjlog import LOGGER
from ...scenario.controller_choice import check_consent, names_only
from .build import base_scenario
from .cell import build_cell
from .nominal import nominal_index

__all__ = ["response_cells", "response_panels", "check_python_consent"]


def check_python_consent(ds, where: str, allow_python: bool = False) -> None:
    """Refuse to simulate a store's ``python:`` controllers (a coordinate ``controller``,
    the base's, its scenario file's) without consent, importing nothing: the response
    panels run them again, and a store may come from elsewhere.

    Raises
    ------
    ConfigError
        One line naming ``where`` (the store), the key, the name and ``--allow-python``.
    """
    spec = json.loads(ds.attrs["spec"])
    base = spec["base"]
    named = [("controller", base.get("controller"))]
    if "controller" in ds.dims:
        named += [("[axes] controller", str(c)) for c in ds["controller"].values]
    try:
        with names_only():  # its file's own, read as a name
            named.append(("[controller] name of its scenario file",
                          base_scenario(base).controller))
    except MjfuzzyError:
        pass  # the panels skip a scenario that does not load
    for key, name in named:
        check_consent(name, f"{where}: {key}", allow_python)


def response_cells(ds) -> list[tuple[str, dict]]:
    """``[(title, {axis: value} without the controller)]``: the nominal cell (where the
    sweep has one) and the worst other cell (lowest settled fraction over its controllers;
    ties: the largest worst final |x|)."""
    spec = json.loads(ds.attrs["spec"])
    dims = list(ds["status"].dims[:-1])
    others = [d for d in dims if d != "controller"]
    frac = ds["settled_fraction"]
    worst_x = ds["worst_final_norm_x"]
    if "controller" in dims:
        frac, worst_x = frac.mean("controller"), worst_x.max("controller")
    out = []
    nominal = None
    if spec.get("design", "grid") == "grid":
        index = nominal_index(spec, {d: ds[d].values for d in dims})
        if index is not None:
            nominal = tuple(index[d] for d in others)
            out.append(("nominal cell", _values(ds, spec, others, nominal)))
    F, W = np.asarray(frac.values, float), np.asarray(worst_x.values, float)
    best = None
    for idx in np.ndindex(F.shape):
        if not np.isfinite(F[idx]) or idx == nominal:
            continue
        key = (F[idx], -np.nan_to_num(W[idx], nan=np.inf))
        if best is None or key < best[0]:
            best = (key, idx)
    if best is not None:
        out.append(("worst cell", _values(ds, spec, others, best[1])))
    return out


def _values(ds, spec, others, idx) -> dict:
    if spec.get("design", "grid") == "grid":
        return {d: _plain(ds[d].values[i]) for d, i in zip(others, idx, strict=True)}
    return {a["name"]: _plain(ds[a["name"]].values[idx[0]]) for a in spec["axes"]
            if a["name"] != "controller"}


def _plain(v):
    v = np.asarray(v).item()
    return float(v) if isinstance(v, float) else v


def response_panels(ds, allow_python: bool = False) -> list[dict]:
    """The panels of :func:`mjfuzzy.viz.responses.time_response_plot`: per cell of
    :func:`response_cells`, every controller's first episode (x, u, status);
    ``allow_python``: consent to the store's ``python:`` controllers (else a cell that
    would import one is skipped, nothing imported)."""
    spec = json.loads(ds.attrs["spec"])
    base = spec["base"]
    meta = {a["name"]: {"kind": a["kind"], "scale": a["scale"]} for a in spec["axes"]}
    names = ([str(c) for c in ds["controller"].values] if "controller" in ds.dims
             else [None])
    panels = []
    level = LOGGER.level
    LOGGER.setLevel(logging.ERROR)  # a diverging episode's MuJoCo warnings: in the status
    try:
        for title, values in response_cells(ds):
            runs, band, dt = [], None, None
            for name in names:
                cell = dict(values) if name is None else {**values, "controller": name}
                try:
                    episodes, proto = build_cell(base, meta, cell,
                                                 allow_python=allow_python)
                    check_consent(episodes[0].controller, "the store", allow_python)
                    one = episodes[:1]
                    bt = run_lockstep(one, make_batch_plant(one, proto, nthread=1),
                                      steps=base["steps"], monitor="off")
                except MjfuzzyError:
                    continue
                tr = bt.episode(0)
                m = tr.metrics()
                band = m.get("settle_tolerance", band)
                dt = float(tr.config["dt"])
                runs.append({"controller": name or str(episodes[0].controller),
                             "x": np.asarray(tr.x), "u": np.asarray(tr.u),
                             "status": m["status"]})
            if runs:
                shown = ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
                                  for k, v in values.items())
                panels.append({"title": f"{title}: {shown}" if shown else title, "dt": dt,
                               "band": band, "runs": runs})
    finally:
        LOGGER.setLevel(level)
    return panels
