"""A sweep checked whole before its first cell runs: every distinct combination of the
axes that choose how a cell is built (controller, layout, initial estimates, input limit,
plant timestep) is built and run one step on one episode, so that a cell that cannot run
is refused up front, in one line naming the cell and the file key that causes it, with
nothing created; not after other cells have been stored.

The other axes (parameters, model fields, delay, noise, delta, the change step) take
values checked one by one when the file is read (:func:`~.spec.resolve`); they change
numbers, not whether a cell can be built.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging

from ...errors import ConfigError, MjfuzzyError
from ...loop.batch import make_batch_plant
from ...loop.lockstep import run_lockstep
from ...plants.mjlog import LOGGER
from .cell import build_cell

__all__ = ["check_whole", "STRUCTURAL_KINDS"]

#: The axis kinds whose values decide how a cell is built (and so whether it can be).
STRUCTURAL_KINDS = ("controller", "layout", "init", "u_max", "plant_dt")


def _combinations(spec):
    """``[{axis: value}]``: every distinct combination of the structural axes' values,
    the other axes at their first value (a random design: its distinct sampled
    combinations)."""
    structural = [a for a in spec.axes if a.kind in STRUCTURAL_KINDS]
    rest = {a.name: a.values[0] for a in spec.axes if a.kind not in STRUCTURAL_KINDS}
    if spec.design == "grid":
        combos = itertools.product(*(a.values for a in structural))
    else:
        combos = dict.fromkeys(zip(*(a.values for a in structural), strict=True))
    return [{**rest, **dict(zip((a.name for a in structural), c, strict=True))}
            for c in combos], [a.name for a in structural]


def check_whole(spec) -> int:
    """Build and step once every distinct combination of :func:`_combinations`; return
    how many were checked.

    Raises
    ------
    ConfigError
        The first combination that cannot run: ``sweep cell {...} cannot run: <why>
        (from [axes] NAME = VALUE)``, naming the axis values that differ from the first
        combination (which ran), or the sweep's base when that one fails too.
    """
    combos, names = _combinations(spec)
    meta = {a.name: {"kind": a.kind, "scale": a.scale} for a in spec.axes}
    base = spec.base
    passed = []
    level = LOGGER.level
    LOGGER.setLevel(logging.ERROR)
    try:
        for values in combos:
            try:
                episodes, proto = build_cell(base, meta, values,
                                             allow_python=True)  # spec resolved: consented
                # the one probing step meets every disturbance (its window moved to k = 0)
                one = [episodes[0].replace(disturbances=tuple(
                    dataclasses.replace(d, start=0) for d in episodes[0].disturbances))]
                run_lockstep(one, make_batch_plant(one, proto, nthread=1), steps=1,
                             monitor="off")
            except MjfuzzyError as exc:
                raise ConfigError(f"sweep cell {_show(values)} cannot run: {exc} "
                                  f"({_culprit(values, passed, names)})") from None
            passed.append(values)
    finally:
        LOGGER.setLevel(level)
    return len(combos)


def _culprit(values, passed, names) -> str:
    """The file keys that cause a failing combination: each structural axis whose value,
    put back to that of a combination that ran (and otherwise the same), makes it run;
    the sweep's base where no combination ran."""
    if not passed:
        return "from the sweep's base: its scenario and plant with the axes' first values"
    keys = [n for n in names if any(p[n] != values[n] and
                                    all(p[o] == values[o] for o in names if o != n)
                                    for p in passed)]
    if not keys:  # no single change explains it: every axis this one differs in
        keys = [n for n in names if values[n] != passed[0][n]]
    return "from " + (", ".join(f"[axes] {n} = {_value(values[n])}" for n in keys)
                      or "the sweep's base")


def _value(v) -> str:
    return repr(v) if isinstance(v, str) else f"{v:g}"


def _show(values) -> str:
    return "{" + ", ".join(f"{k}: {_value(v)}" for k, v in values.items()) + "}"
