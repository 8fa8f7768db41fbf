"""The nominal cell of a sweep: every axis at the base's own value (no mismatch).

It is the reference every comparison stands on: a controller that already fails there
(:func:`fails_nominal`) fails for a reason the sweep does not vary (friction, a contact, a
saturated start, a slow design), so its differences elsewhere measure that reason, not
the mismatch. :func:`with_nominal_cell` adds the nominal value to a grid axis that lacks
it; the report's first table is that cell per controller.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...errors import MjfuzzyError
from ...plants.fields import resolve_field
from ...scenario.disturbances import axis_nominal_value

__all__ = ["ANY", "axis_nominal", "is_nominal", "with_nominal_cell", "fails_nominal",
           "nominal_index", "CHOICE_KINDS"]

#: An axis that chooses rather than perturbs (which controller, layout, initial estimates):
#: every one of its values is nominal.
ANY = "any"
CHOICE_KINDS = ("controller", "layout", "init", "estimates")


def axis_nominal(axis, scenario, probe=None):
    """The value of ``axis`` (a :class:`~.spec.Axis`) with no mismatch, :data:`ANY` for a
    choice axis, or None where the base has no single own value (a delta schedule, a
    scenario with several changes for ``change_step``, a model field without a plant).

    ``probe`` (the spec's ``_Probe``) gives the base model and plant for model fields,
    input limits and the plant's Te.
    """
    kind = axis.kind
    if kind in CHOICE_KINDS:
        return ANY
    if kind == "disturbance":  # no push (0) for a size; the file's own start, freq, ...
        value = axis_nominal_value(axis.name, scenario.disturbances)
        return None if math.isnan(value) else value
    if axis.scale:
        return 1.0
    if kind == "param":
        return float(getattr(scenario.params, axis.name))
    if kind == "u_max":
        return math.inf if scenario.u_max is None else float(np.max(scenario.u_max))
    if kind == "delay":
        return int(scenario.delay)
    if kind == "noise":
        return float(scenario.noise_std)
    if kind == "delta":
        return float(scenario.delta) if isinstance(scenario.delta, (int, float)) else None
    if kind == "change_step":
        return int(next(iter(scenario.schedule))) if len(scenario.schedule) == 1 else None
    if probe is None:
        return None
    try:
        if kind == "field":
            model = probe.model()
            return float(resolve_field(model, axis.name).read(model))
        if kind == "plant_dt":
            return float(getattr(probe.plant_object(), "dt", scenario.dt))
    except MjfuzzyError:
        return None
    return None


def is_nominal(axis, value, nominal, limits=None) -> bool:
    """Whether ``value`` of ``axis`` is its nominal one. ``u_max`` compares what the
    command is clipped to: with ``limits`` (the plant's own ``(lo, hi)``), a value at or
    beyond the plant's own limit changes nothing and is nominal too."""
    if nominal is None:
        return False
    if nominal == ANY:
        return True
    if isinstance(value, str) or isinstance(nominal, str):
        return value == nominal
    v, w = float(value), float(nominal)
    if axis.kind == "u_max" and limits is not None:
        lo, hi = (np.asarray(a, float) for a in limits)
        v_hi, w_hi = np.minimum(hi, v), np.minimum(hi, w)
        v_lo, w_lo = np.maximum(lo, -v), np.maximum(lo, -w)
        return bool(np.array_equal(v_hi, w_hi) and np.array_equal(v_lo, w_lo))
    if math.isinf(v) or math.isinf(w):
        return v == w
    return math.isclose(v, w, rel_tol=1e-9, abs_tol=1e-12)


def with_nominal_cell(axes, scenario, probe, limits=None):
    """The grid's axes with each one's nominal value added where it lacks it, and what
    was added (``[(axis name, value)]``) and each axis's nominal value (``{name: value}``,
    JSON-ready: ``"any"``, a number, or None where unknown)."""
    out, added, nominal = [], [], {}
    for a in axes:
        nom = axis_nominal(a, scenario, probe)
        hits = [] if nom is None or nom == ANY else \
            [v for v in a.values if is_nominal(a, v, nom, limits)]
        nominal[a.name] = hits[0] if hits else nom
        if nom is None or nom == ANY or hits:
            out.append(a)
            continue
        values = sorted([*a.values, nom])
        out.append(dataclasses.replace(a, values=tuple(values)))
        added.append((a.name, nom))
    return out, added, nominal


def nominal_index(spec: dict, coords: dict):
    """The nominal cell's position along each axis of a grid ``spec`` (its ``describe()``,
    whose ``nominal`` names each axis's nominal value as it appears on the axis), with
    ``ANY`` axes as ``slice(None)``; None where it has none (a random design, a spec from
    before 0.7, an axis whose nominal value is unknown).

    ``coords``: ``{axis name: values}`` as stored.
    """
    nominal = spec.get("nominal")
    if spec.get("design", "grid") != "grid" or not nominal:
        return None
    index = {}
    for a in spec["axes"]:
        nom = nominal.get(a["name"])
        if nom is None:
            return None
        if nom == ANY and a["kind"] in CHOICE_KINDS:
            index[a["name"]] = slice(None)
            continue
        hits = [i for i, v in enumerate(coords[a["name"]]) if _same(_plain(v), nom)]
        if not hits:
            return None
        index[a["name"]] = hits[0]
    return index


def fails_nominal(settled_ci_high: float, diverged_fraction: float) -> bool:
    """The rule for a controller that fails without any mismatch: its settled fraction's
    Wilson 95% upper bound is below one half, or some episode diverged."""
    return bool((np.isfinite(settled_ci_high) and settled_ci_high < 0.5)
                or (np.isfinite(diverged_fraction) and diverged_fraction > 0))


def _same(v, w) -> bool:
    if isinstance(v, str) or isinstance(w, str):
        return v == w
    v, w = float(v), float(w)
    return v == w or math.isclose(v, w, rel_tol=1e-12, abs_tol=0.0)


def _plain(v):
    return np.asarray(v).item() if isinstance(v, np.generic | np.ndarray) else v
