"""One stored episode of a sweep, run again: ``mjfuzzy replay DIR --cell AXIS=VALUE,...
--controller NAME --seed S --out RUN``.

The cell is found by its axis values among the store's (every axis given; a value as the
sweep file wrote it), the episode by its place in the cell's seeds (its noise seed is the
sweep's seed plus it). It is built the way its cell was
(:func:`~mjfuzzy.studies.sweep.build.cell_scenario`, then the seeds) and run alone on a
batch of one, which steps it as its cell's batch did; its numbers are then held against
the store's, all of them, exactly, and the answer is part of what the run folder records
(``replay.json``).
"""

from __future__ import annotations

import json
import math

import numpy as np

from ...errors import ConfigError
from ...loop.batch import make_batch_plant
from ...loop.lockstep import run_lockstep
from .cell import EPISODE_VARS, build_cell, episode_metrics
from .report import open_sweep
from .responses import check_python_consent
from .spec import cell_key

__all__ = ["parse_cell", "find_cell", "replay_episode", "replay_against", "run_episode",
           "compare_numbers"]


def parse_cell(text: str) -> dict:
    """``"m=2.0,controller=lqr"`` -> ``{"m": 2.0, "controller": "lqr"}`` (numbers where
    they read as numbers)."""
    out = {}
    for part in (p.strip() for p in str(text).split(",")):
        if not part:
            continue
        name, sep, value = part.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise ConfigError(f"--cell takes AXIS=VALUE[,AXIS=VALUE...]; got {part!r}")
        value = value.strip()
        try:
            out[name.strip()] = float(value)
        except ValueError:
            out[name.strip()] = value
    return out


def _same(given, stored) -> bool:
    if isinstance(stored, str) or isinstance(given, str):
        return str(given) == str(stored)
    return math.isclose(float(given), float(stored), rel_tol=1e-12, abs_tol=1e-15)


def find_cell(spec: dict, given: dict) -> tuple[tuple, dict]:
    """The store index and the exact axis values of the cell ``given`` names.

    Raises
    ------
    ConfigError
        An axis the sweep lacks, an axis left out, or a value that is not one of the
        axis's (the message lists them).
    """
    axes = spec["axes"]
    names = [a["name"] for a in axes]
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise ConfigError(f"--cell: the sweep has no axis {unknown[0]!r}; its axes: {names}")
    missing = [n for n in names if n not in given]
    if missing:
        raise ConfigError(f"--cell: give every axis; missing {missing} (axes: {names})")
    values = {}
    if spec["design"] == "grid":
        index = []
        for a in axes:
            hits = [i for i, v in enumerate(a["values"]) if _same(given[a["name"]], v)]
            if not hits:
                raise ConfigError(f"--cell: {a['name']} = {given[a['name']]!r} is not one of "
                                  f"the sweep's values {a['values']}")
            index.append(hits[0])
            values[a["name"]] = a["values"][hits[0]]
        return tuple(index), values
    for s in range(len(axes[0]["values"])):  # a random design: the sample with them all
        if all(_same(given[a["name"]], a["values"][s]) for a in axes):
            return (s,), {a["name"]: a["values"][s] for a in axes}
    raise ConfigError(f"--cell: no sample of the sweep's {spec['design']} design has "
                      f"{given}; its samples' values are in the store's coordinates")


def replay_episode(folder, cell: dict, controller: str | None, seed: int,
                   allow_python: bool = False):
    """Run one stored episode again.

    Parameters
    ----------
    folder : path
        The sweep folder (its ``results.zarr``).
    cell : dict
        Its axis values (:func:`parse_cell`); ``controller`` fills a ``controller`` axis.
    controller : str or None
        The controller: on a sweep without a controller axis, the one it ran (None: that).
    seed : int
        The episode's place among the cell's seeds, from 0.
    allow_python : bool
        Consent to the store's ``python:`` controllers.

    Returns
    -------
    trajectory : Trajectory
    record : dict
        What ``replay.json`` holds: the store, the cell, the seed, and the store's numbers
        against the replay's (``matches``: every one equal).

    Raises
    ------
    ConfigError
        A cell, controller or seed the store does not hold, or a cell not stored yet.
    """
    ds = open_sweep(folder)
    spec = json.loads(ds.attrs["spec"])
    base = spec["base"]
    given = dict(cell)
    names = [a["name"] for a in spec["axes"]]
    if "controller" in names:
        if controller is not None:
            if "controller" in given and given["controller"] != controller:
                raise ConfigError(f"--cell says controller={given['controller']!r} and "
                                  f"--controller {controller!r}; give one")
            given["controller"] = controller
    elif controller is not None and controller != base["controller"]:
        raise ConfigError(f"this sweep ran only {base['controller']!r} (it has no controller "
                          f"axis); drop --controller or give {base['controller']!r}")
    index, values = find_cell(spec, given)
    seeds = int(base["seeds"])
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < seeds:
        raise ConfigError(f"--seed is the episode's place in the cell, 0 to {seeds - 1}; "
                          f"got {seed!r}")
    stored_key = int(ds["cell_key"].values[index])
    if stored_key == 0:
        raise ConfigError(f"the cell {values} is not stored yet (the sweep did not reach it); "
                          "resume the sweep first")
    if stored_key != cell_key(base, values):
        raise ConfigError(f"the cell {values} was stored by another version of mjfuzzy (its "
                          "key differs): this one would not rebuild it; rerun the sweep")
    check_python_consent(ds, f"{folder}", allow_python)
    meta = {a["name"]: {"kind": a["kind"], "scale": a["scale"]} for a in spec["axes"]}
    # (a store made before 0.7.0 lacks its newer variables: those are not compared)
    stored = {var: ds[var].values[index + (seed,)].item() for var in EPISODE_VARS
              if var in ds}
    return replay_against(folder, base, meta, values, seed, stored)


def replay_against(folder, base: dict, meta: dict, values: dict, seed: int, stored: dict):
    """Run episode ``seed`` of the cell ``values`` again (:func:`run_episode`) and hold
    its numbers against ``stored`` (``{variable: value}``): ``(trajectory, record)``,
    the record as ``replay.json`` holds it (a sweep's store or a margin study's)."""
    tr, one = run_episode(base, meta, values, seed)
    compared = compare_numbers(stored, episode_metrics(tr))
    record = {"store": str(folder), "cell": values, "seed": seed,
              "noise_seed": one.seed, "x0": list(one.x0),
              "matches": all(c["equal"] for c in compared.values()), "numbers": compared}
    return tr, record


def run_episode(base: dict, meta: dict, values: dict, seed: int):
    """Episode ``seed`` of the cell ``values``, built as its cell was and run alone on a
    batch of one (which steps it as its cell's batch did): ``(trajectory, its scenario)``."""
    episodes, proto = build_cell(base, meta, values, allow_python=True)  # consent checked
    one = [episodes[seed]]
    bt = run_lockstep(one, make_batch_plant(one, proto, nthread=1), steps=base["steps"],
                      monitor="summary")
    return bt.episode(0), one[0]


def compare_numbers(stored: dict, got: dict) -> dict:
    """``{variable: {"store", "replay", "equal"}}``: each stored number against the
    replay's, exactly (NaN equals NaN)."""
    out = {}
    for var, s in stored.items():
        g = got[var]
        same = (s == g) or (isinstance(s, float) and isinstance(g, float) and np.isnan(s)
                            and np.isnan(g))
        out[var] = {"store": s, "replay": g, "equal": bool(same)}
    return out
