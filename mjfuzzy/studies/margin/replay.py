"""One episode of a margin study, run again: ``mjfuzzy replay DIR --cell AXIS=VALUE
--controller NAME --seed S --out RUN`` on a margin folder. The value is one the study
evaluated (``margin.json`` lists them); the replay is held against ``episodes.npz``."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ...errors import ConfigError
from ...scenario.controller_choice import check_consent
from ..sweep.cell import EPISODE_VARS
from ..sweep.replay import replay_against
from .report import EPISODES, RECORD, read_margin

__all__ = ["replay_margin_episode", "is_margin"]


def is_margin(folder) -> bool:
    """Whether ``folder`` holds a margin study (its ``margin.json``)."""
    return (Path(folder) / RECORD).is_file()


def _read(folder):
    try:
        return read_margin(folder)
    except FileNotFoundError as exc:
        raise ConfigError(f"{folder} lacks {exc.filename}: a margin folder holds {RECORD} "
                          f"and {EPISODES}; rerun the margin study") from None
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"{folder}: its margin files are damaged ({type(exc).__name__}); "
                          "rerun the margin study") from None


def replay_margin_episode(folder, cell: dict, controller: str | None, seed: int,
                          allow_python: bool = False):
    """Run one evaluated episode of a margin study again.

    Parameters
    ----------
    folder : path
        The margin folder.
    cell : dict
        ``{axis: value}`` (one of the values the study ran for that controller).
    controller : str or None
        One of the study's (None: its only one).
    seed : int
        The episode's place among the value's episodes, from 0.
    allow_python : bool

    Returns
    -------
    trajectory : Trajectory
    record : dict
        As :func:`~mjfuzzy.studies.sweep.replay.replay_episode`'s.
    """
    record, arrays = _read(folder)
    spec = record["spec"]
    axis, names = spec["axis"], list(spec["controllers"])
    given = dict(cell)
    if "controller" in given:
        if controller is not None and controller != given["controller"]:
            raise ConfigError(f"--cell says controller={given['controller']!r} and "
                              f"--controller {controller!r}; give one")
        controller = given.pop("controller")
    if set(given) != {axis}:
        raise ConfigError(f"--cell: this margin study's axis is {axis!r}; give --cell "
                          f"{axis}=VALUE (one of the values margin.json lists)")
    if controller is None:
        if len(names) != 1:
            raise ConfigError(f"--controller: the study ran {names}; name one")
        controller = names[0]
    if controller not in names:
        raise ConfigError(f"--controller {controller!r}: the study ran {names}")
    for name in names:
        if name.startswith("python:"):
            check_consent(name, f"{folder}: margin.json", allow_python)
    c = names.index(controller)
    tried = arrays["value"][arrays["controller"] == c]
    v = float(given[axis])
    rows = np.nonzero((arrays["controller"] == c)
                      & np.isclose(arrays["value"], v, rtol=1e-12, atol=0.0))[0]
    if not rows.size:
        listed = ", ".join(repr(float(t)) for t in sorted(tried))
        raise ConfigError(f"--cell: {controller} was not run at {axis} = {v:g}; its values: "
                          f"{listed}")
    row = int(rows[0])
    n = int(spec["episodes"])
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < n:
        raise ConfigError(f"--seed is the episode's place among the value's, 0 to {n - 1}; "
                          f"got {seed!r}")
    value = float(arrays["value"][row])
    meta = {axis: {"kind": spec["kind"], "scale": spec["scale"]},
            "controller": {"kind": "controller", "scale": False}}
    values = {axis: value, "controller": controller}
    stored = {var: arrays[var][row, seed].item() for var in EPISODE_VARS}
    return replay_against(folder, spec["base"], meta, values, seed, stored)
