"""A sweep's axes: each ``[axes]`` entry read into an :class:`Axis` (a parameter of the
scenario, a model field, or one of the fixed axes: delay, noise, delta, u_max, plant_dt,
change_step, layout, init, controller), every value checked on the base scenario before
anything runs, and the random designs (Latin hypercube, Sobol) sampled."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ...errors import ConfigError, MjfuzzyError
from ...plants.fields import check_field_value, resolve_field
from ...scenario.controller_choice import check_controller
from ...scenario.disturbances import axis_parts, with_axis_value
from ...scenario.keys import SWEEP as _SECTIONS
from ...scenario.registry import get_scenario, with_init
from ...scenario.validate import check_delay, check_dt, check_noise, check_u_max
from .build import proto_plant, scaled_params

__all__ = ["Axis", "AXIS_KINDS"]

# The keys of the axes' tables: sections of mjfuzzy.scenario.keys.SWEEP.
_SCALE_KEYS = set(_SECTIONS["axes.scale"].names)
#: The forms of an axis given as a table (the ``axes.values`` section): grids, random designs.
GRID_FORMS, RANDOM_FORMS = ("linspace", "logspace"), ("range", "logrange")

#: Axes that are not physical parameters or model fields: name -> what a value means (the
#: fixed keys of the ``axes`` section of :data:`mjfuzzy.scenario.keys.SWEEP`).
AXIS_KINDS = {k.name: k.description for k in _SECTIONS["axes"].keys}
_INTEGER = {"delay", "change_step"}
_TEXT = {"layout", "init", "controller"}


@dataclass(frozen=True)
class Axis:
    """One swept quantity.

    Attributes
    ----------
    name : str
        As written in the file (a parameter, a model field ``ATTR:NAME`` or one of
        :data:`AXIS_KINDS`); the Dataset's dimension or coordinate of that name.
    kind : str
        ``"param"``, ``"field"`` or the name itself for the others.
    values : tuple
        Grid: the axis's values. Random designs: one per sample.
    scale : bool
        Values multiply the scenario's (or the model's) value.
    """

    name: str
    kind: str
    values: tuple
    scale: bool = False

    def describe(self) -> dict:
        return {"name": self.name, "kind": self.kind, "scale": self.scale,
                "values": list(self.values)}


class Probe:
    """What the axis checks need: the scenario and, for model fields, one compiled plant."""

    def __init__(self, scenario, plant, base):
        self.scenario, self.plant, self.base = scenario, plant, base
        self._model = None

    def plant_object(self):
        """The base plant (the nominal one: no axis applied)."""
        if getattr(self, "_plant", None) is None:
            self._plant = proto_plant(self.base, self.scenario)
        return self._plant

    def limits(self):
        """The base plant's own input limits ``(lo, hi)`` (an MJCF's ctrlrange)."""
        try:
            return self.plant_object().input_limits()
        except (MjfuzzyError, AttributeError):
            return None

    def model(self):
        if self.plant == "analytic":
            raise ConfigError("model fields need a MuJoCo plant: set plant = 'mujoco' or "
                              "your own MJCF table")
        if self._model is None:
                self._model = proto_plant(self.base, self.scenario).model
        return self._model


def read_axis(name, value, design, probe) -> Axis:
    """One [axes] entry, its values checked one by one."""
    sc = probe.scenario
    params = {f.name for f in dataclasses.fields(sc.params)}
    if name.startswith("disturbances."):
        kind = "disturbance"
        axis_parts(name, sc.disturbances)  # the name's form, against the scenario's
    elif ":" in name:
        kind = "field"
    elif name in params:
        kind = "param"
    elif name in AXIS_KINDS:
        kind = name
    else:
        raise ConfigError(f"unknown axis {name!r}: give a parameter of scenario {sc.name!r} "
                          f"{sorted(params)}, a model field ATTR:NAME (e.g. body_mass:pole) or "
                          f"one of {sorted(AXIS_KINDS)}")
    scale = isinstance(value, dict) and "scale" in value
    if scale:
        if kind not in ("param", "field", "disturbance"):
            raise ConfigError(f"axis {name!r}: 'scale' applies to parameters, model fields "
                              "and disturbances' vectors only; give the values")
        if set(value) != _SCALE_KEYS:
            raise ConfigError(f"axis {name!r}: a scale table holds only 'scale'; got "
                              f"{sorted(value)}")
        value = value["scale"]
    values = _values(name, value, design, text=kind in _TEXT)
    ref = None
    if kind == "field":
        try:
            ref = resolve_field(probe.model(), name)
        except MjfuzzyError as exc:
            raise ConfigError(f"axis {name!r}: {exc}") from None
    for v in values:
        _check_value(name, kind, v, scale, probe, ref)
    return Axis(name, kind, tuple(values), scale)


def _values(name, value, design, text: bool):
    """A list, ``{linspace = [lo, hi, n]}``, ``{logspace = [lo, hi, n]}`` (grids) or
    ``{range = [lo, hi]}`` / ``{logrange = [lo, hi]}`` (random designs: the bounds)."""
    grid = design == "grid"
    if isinstance(value, list):
        if not value:
            raise ConfigError(f"axis {name!r} is empty; give at least one value")
        if not grid and not text:
            raise ConfigError(f"axis {name!r}: a {design} design samples ranges; give "
                              "{ range = [lo, hi] } or { logrange = [lo, hi] }")
        kinds = {type(v) for v in value}
        if text and kinds != {str}:
            raise ConfigError(f"axis {name!r} takes names (strings); got {value!r}")
        if not text and not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                for v in value):
            raise ConfigError(f"axis {name!r} takes numbers; got {value!r}")
        if len(set(value)) != len(value):
            raise ConfigError(f"axis {name!r} repeats a value: {value!r}; give each once")
        return list(value)
    if isinstance(value, dict) and len(value) == 1 and not text:
        (form, args), = value.items()
        if form in GRID_FORMS:
            if not grid:
                raise ConfigError(f"axis {name!r}: a {design} design samples ranges; give "
                                  "{ range = [lo, hi] } instead of " + form)
            lo, hi, n = _bounds(name, form, args, 3)
            if not (isinstance(n, int) and not isinstance(n, bool)) or n < 1:
                raise ConfigError(f"axis {name!r}: {form} needs n >= 1 points; got {n!r}")
            if n > 1 and hi == lo:
                raise ConfigError(f"axis {name!r}: {form} from {lo} to {hi} repeats one value")
            out = np.linspace(lo, hi, n) if form == "linspace" else np.geomspace(lo, hi, n)
            return [float(v) for v in out]
        if form in RANDOM_FORMS:
            if grid:
                raise ConfigError(f"axis {name!r}: a range is for lhs/sobol designs; on a grid "
                                  "give a list, { linspace = [lo, hi, n] } or { logspace = ... }")
            lo, hi = _bounds(name, form, args, 2)
            if hi == lo:
                raise ConfigError(f"axis {name!r}: {form} [{lo}, {hi}] is empty")
            return [form, lo, hi]
    raise ConfigError(f"axis {name!r} needs a list of values, {{ linspace = [lo, hi, n] }}, "
                      f"{{ logspace = [lo, hi, n] }} or (lhs/sobol) {{ range = [lo, hi] }} "
                      f"or {{ logrange = [lo, hi] }}; got {value!r}")


def _bounds(name, form, args, size):
    if not isinstance(args, list) or len(args) != size or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in args):
        what = "[lo, hi, n]" if size == 3 else "[lo, hi]"
        raise ConfigError(f"axis {name!r}: {form} needs {what}; got {args!r}")
    lo, hi = float(args[0]), float(args[1])
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ConfigError(f"axis {name!r}: {form} bounds must be finite; got {args!r}")
    if hi < lo:
        raise ConfigError(f"axis {name!r}: {form} is reversed ({lo} > {hi}); give [lo, hi] "
                          "with lo <= hi")
    if form.startswith("log") and lo <= 0:
        raise ConfigError(f"axis {name!r}: {form} needs lo > 0; got {lo}")
    return (lo, hi, args[2]) if size == 3 else (lo, hi)


def _check_value(name, kind, v, scale, probe, ref):
    """One value of an axis (random designs: both bounds), without simulating."""
    sc = probe.scenario
    if isinstance(v, str) and kind not in _TEXT:
        return  # the "range"/"logrange" tag of a random design
    try:
        if kind == "param":
            scaled_params(sc, name, v, scale)
        elif kind == "field":
            base_value = ref.read(probe.model())
            check_field_value(ref, v * base_value if scale else v)
        elif kind in _INTEGER:
            if not math.isfinite(v) or float(v) != int(v) or v < 0:
                raise ConfigError(f"needs whole numbers >= 0; got {v!r}")
            if kind == "delay":
                check_delay(int(v), "delay", probe.base["steps"])
            if kind == "change_step":
                if len(sc.schedule) != 1:
                    raise ConfigError(f"scenario {sc.name!r} has {len(sc.schedule)} change "
                                      "steps; change_step moves exactly one")
                if v >= probe.base["steps"]:
                    raise ConfigError(f"{v} is past the run's {probe.base['steps']} steps")
        elif kind in ("u_max", "plant_dt"):
            if not (v > 0):
                raise ConfigError(f"needs values > 0; got {v!r}")
            (check_u_max if kind == "u_max" else check_dt)(v, kind)
            if kind == "plant_dt":
                        proto_plant(probe.base, sc, plant_dt=float(v))
        elif kind == "noise":
            check_noise(v, "noise")
        elif kind == "disturbance":
            for d in with_axis_value(sc.disturbances, name, v, scale):
                if d.start >= probe.base["steps"]:
                    raise ConfigError(f"starts at k = {d.start}, past the run's "
                                      f"{probe.base['steps']} steps")
        elif kind == "delta":
            if not (0 < v < 2):
                raise ConfigError(f"needs 0 < delta < 2 (eq. 15); got {v!r}")
        elif kind == "layout":
            get_scenario(sc.name, v)
        elif kind == "init":
            if v == "scenario":
                return
            if probe.plant not in ("analytic", "mujoco") and v != "plant":
                raise ConfigError("your own MJCF starts from its own local models; only "
                                  "'plant' applies")
            with_init(sc, v)
        elif kind == "controller":
            check_controller(v)
    except MjfuzzyError as exc:
        raise ConfigError(f"axis {name!r}, value {v!r}: {exc}") from None


def sample_design(axes, kind, n, seed):
    """A random design's n cells: one point per cell from ``scipy.stats.qmc``."""
    # deferred: scipy's submodules: ~0.1-0.3 s each to import, only on this path
    from scipy.stats import qmc

    d = len(axes)
    sampler = qmc.LatinHypercube(d, seed=seed) if kind == "lhs" else qmc.Sobol(d, seed=seed)
    U = sampler.random(n)
    out = []
    for j, a in enumerate(axes):
        u = U[:, j]
        if a.kind in _TEXT:
            vals = [a.values[min(int(x * len(a.values)), len(a.values) - 1)] for x in u]
        else:
            form, lo, hi = a.values
            if a.kind in _INTEGER:
                vals = [int(min(math.floor(lo + x * (hi - lo + 1)), hi)) for x in u]
            elif form == "logrange":
                vals = [float(math.exp(math.log(lo) + x * (math.log(hi) - math.log(lo))))
                        for x in u]
            else:
                vals = [float(lo + x * (hi - lo)) for x in u]
        out.append(dataclasses.replace(a, values=tuple(vals)))
    return out
