"""A margin study resolved before anything runs: the axis (any numeric sweep axis), its
search range and spacing, the controllers, the episodes and the target, each checked in
one line.

The axis is searched in the units a sweep gives it: a scenario parameter or a model field
by a scale of its nominal value (1), a disturbance's whole force, torque or size by a
scale of the file's (nominal 0: no push), everything else (a delay, delta, the input
limit, noise, a disturbance's start or one channel) by its own value. A margin's cells
are a sweep's (:func:`~mjfuzzy.studies.sweep.spec.resolve` checks the range's ends and
adds the nominal value), so everything a sweep refuses is refused here the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...errors import ConfigError
from ...plants.fields import resolve_field
from ..sweep.build import cell_scenario
from ..sweep.spec import SweepSpec, resolve
from ..sweep.stats import wilson_interval
from .search import Line

__all__ = ["MarginSpec", "resolve_margin", "DEFAULT_RANGES", "episodes_for"]

#: The search range where the axis has a natural one (``--range`` gives any other):
#: ``(low, high)`` in the axis's search units; None where it needs ``--range``.
DEFAULT_RANGES = {"scale": (0.01, 100.0), "push": (0.0, 100.0), "delay": (0.0, 50.0),
                  "delta": (0.01, 1.99)}
#: Axes that choose rather than perturb: no breaking point along them.
_CHOICES = ("controller", "layout", "init", "estimates")
_INTEGER = ("delay", "change_step")


@dataclass(frozen=True)
class MarginSpec:
    """A resolved margin study.

    Attributes
    ----------
    sweep : SweepSpec
        The sweep whose cells the evaluations are (its ``base``; its axes: the margin's
        axis over the range's ends and the nominal value, and ``controller``).
    axis : str
    kind : str
        The sweep's kind of the axis (``param``, ``field``, ``disturbance``, ``delay``, ...).
    scale : bool
        Values are scales of the nominal model's (or the file's push).
    nominal, low, high : float
        The value with no mismatch, and the search range.
    controllers : tuple of str
    target : float
        A value passes when the settled fraction's Wilson 95% lower bound is >= this.
    tol : float
        The bisection's relative tolerance (:class:`~.search.Line`).
    """

    sweep: SweepSpec
    axis: str
    kind: str
    scale: bool
    nominal: float
    low: float
    high: float
    controllers: tuple
    target: float
    tol: float

    @property
    def episodes(self) -> int:
        return self.sweep.seeds

    @property
    def meta(self) -> dict:
        """``{axis: {"kind", "scale"}}`` for the sweep's cell builders."""
        return {self.axis: {"kind": self.kind, "scale": self.scale},
                "controller": {"kind": "controller", "scale": False}}

    def lines(self) -> dict:
        """``{"up": Line, "down": Line}``: the directions the range allows."""
        log = self.scale and self.kind in ("param", "field")
        out = {}
        for name, end in (("up", self.high), ("down", self.low)):
            if end != self.nominal:
                out[name] = Line(self.nominal, end, log=log, integer=self.kind in _INTEGER,
                                 tol=self.tol)
        return out

    def describe(self) -> dict:
        return {"axis": self.axis, "kind": self.kind, "scale": self.scale,
                "nominal": self.nominal, "range": [self.low, self.high],
                "controllers": list(self.controllers), "target": self.target,
                "tolerance": self.tol, "episodes": self.episodes,
                "base": self.sweep.base}


def episodes_for(target: float) -> int:
    """The fewest episodes whose Wilson 95% lower bound can reach ``target`` (all
    settled)."""
    n = 1
    while wilson_interval(n, n)[0] < target:
        n += 1
    return n


def _search_kind(axis: str) -> tuple[str, bool, str]:
    """``(kind, scale, range kind)`` from the axis's name alone (the sweep checks it)."""
    if axis.startswith("disturbances."):
        parts = axis.split(".")
        whole = len(parts) == 3 and parts[2] in ("force", "torque", "size")
        return "disturbance", whole, "push" if whole else "own"
    if ":" in axis:
        return "field", True, "scale"
    if axis in _CHOICES:
        raise ConfigError(f"--axis {axis!r} chooses rather than perturbs: a breaking point "
                          "needs a numeric axis (a parameter, a model field ATTR:NAME, "
                          "delay, noise, u_max, delta, plant_dt or a disturbance's size)")
    if axis in ("delay", "delta", "noise", "u_max", "plant_dt", "change_step"):
        return axis, False, axis if axis in DEFAULT_RANGES else "own"
    return "param", True, "scale"  # (a name the scenario lacks: the sweep says so)


def resolve_margin(scenario: str, axis: str, controllers, *, plant=None, steps=None,
                   episodes: int = 64, x0_spread: float = 0.05, seed: int = 0,
                   value_range=None, target: float = 0.9, tol: float = 0.02,
                   allow_python: bool = False) -> MarginSpec:
    """Check a margin study whole, before any episode runs.

    Parameters
    ----------
    scenario : str
        A scenario name or file (as a sweep's ``scenario``).
    axis : str
        Any numeric sweep axis key (``m``, ``body_mass:pole``, ``actuator_gear:slide``,
        ``delay``, ``disturbances.0.force``, ...).
    controllers : sequence of str
    plant : str, optional
        ``analytic`` or ``mujoco`` (default: a scenario file's own MJCF, else the
        sweep's default).
    steps, episodes, x0_spread, seed
        As a sweep's ``steps``, ``seeds``, ``x0_spread`` and ``seed``: every value is run
        from the same starts (paired across controllers and values).
    value_range : (float, float), optional
        The search range in the axis's search units (see the module's docstring).
    target : float
        In (0, 1).
    tol : float
        In (0, 1).
    allow_python : bool

    Raises
    ------
    ConfigError
        The first problem, in one line.
    """
    if isinstance(target, bool) or not isinstance(target, (int, float)) \
            or not 0 < target < 1:
        raise ConfigError(f"--target is a settled fraction in (0, 1), e.g. 0.9; got "
                          f"{target!r}")
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0 < tol < 1:
        raise ConfigError(f"--tolerance is a relative width in (0, 1), e.g. 0.02; got {tol!r}")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"--episodes must be a whole number >= 1; got {episodes!r}")
    best = wilson_interval(episodes, episodes)[0]
    if best < target:
        raise ConfigError(f"with {episodes} episodes even all settled gives a Wilson 95% "
                          f"lower bound of {best:.3f} < the target {target:g}: no value could "
                          f"pass; give --episodes {episodes_for(target)} or more, or a lower "
                          "--target")
    names = [c.strip() for c in (controllers or []) if c and c.strip()]
    if not names:
        raise ConfigError("--controllers needs at least one name, e.g. adaptive,fixed")
    if len(set(names)) != len(names):
        raise ConfigError(f"--controllers names one twice: {names}")
    kind, scale, range_kind = _search_kind(axis)
    low, high = _range(axis, value_range, range_kind, scale)
    values = [low, high]
    raw = {"scenario": scenario, "seeds": episodes, "seed": seed, "x0_spread": x0_spread,
           "axes": {axis: {"scale": values} if scale else values, "controller": names}}
    if plant is not None:
        raw["plant"] = plant
    if steps is not None:
        raw["steps"] = steps
    sweep = resolve(raw, allow_python=allow_python, command="margin")
    kind = next(a.kind for a in sweep.axes if a.name == axis)
    nominal = (sweep.nominal or {}).get(axis)
    if not isinstance(nominal, (int, float)) or not math.isfinite(nominal):
        raise ConfigError(f"--axis {axis!r} has no single nominal value in this scenario "
                          f"(got {nominal!r}); a breaking point is a change from one")
    nominal = float(nominal)
    if scale and kind in ("param", "field"):
        _check_scalable(sweep, axis, kind, names[0])
    if not low <= nominal <= high:
        raise ConfigError(f"--range [{low:g}, {high:g}] must contain the axis's nominal "
                          f"value {nominal:g}")
    return MarginSpec(sweep, axis, kind, scale, nominal, low, high, tuple(names),
                      float(target), float(tol))


def _check_scalable(sweep, axis: str, kind: str, controller: str) -> None:
    """Refuse a scale axis whose nominal value is 0 (a field the model leaves at 0, e.g. a
    frictionloss): every scale of it is 0, and the study would find nothing."""
    meta = {axis: {"kind": kind, "scale": True},
            "controller": {"kind": "controller", "scale": False}}
    sc, proto = cell_scenario(sweep.base, meta, {axis: 1.0, "controller": controller},
                              allow_python=True)
    if kind == "param":
        value = float(getattr(sc.params, axis))
    else:
        value = float(resolve_field(proto.model, axis).read(proto.model))
    if value == 0:
        raise ConfigError(f"--axis {axis!r} is 0 in this model: margin searches a scale of "
                          "its value, and every scale of 0 is 0; give it a value in the "
                          "model, or sweep its absolute values (a sweep axis with values)")


def _range(axis: str, given, range_kind: str, scale: bool) -> tuple[float, float]:
    if given is None:
        if range_kind not in DEFAULT_RANGES:
            raise ConfigError(f"--axis {axis!r} has no natural search range; give --range "
                              "LOW,HIGH (its own values, containing the nominal one)")
        return DEFAULT_RANGES[range_kind]
    try:
        low, high = (float(v) for v in given)
    except (TypeError, ValueError):
        raise ConfigError(f"--range takes LOW,HIGH (two numbers); got {given!r}") from None
    if not (math.isfinite(low) and math.isfinite(high)) or low >= high:
        raise ConfigError(f"--range needs finite LOW < HIGH; got {low:g},{high:g}")
    if scale and range_kind == "scale" and low <= 0:
        raise ConfigError(f"--range of {axis!r} is a scale of its nominal value: LOW must be "
                          f"> 0 (a ratio); got {low:g}")
    return low, high
