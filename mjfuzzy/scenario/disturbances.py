"""Disturbances: what acts on a run besides the controller, where, when and how.

A scenario carries any number of :class:`Disturbance` records (a scenario file's
``[[disturbances]]`` tables)::

    [[disturbances]]
    on = "body:pole"        # "body:NAME" (a force and torque at the body's centre of mass,
                            # world frame: MuJoCo's xfrc_applied), "joint:NAME" (a
                            # generalized force on the joint's dofs: qfrc_applied), "input"
                            # (added to the command before the plant, clipped like it) or
                            # "measurement" (added to y)
    shape = "impulse"       # impulse | step | sine | white | bias | drift
    start = 40              # the step k it starts at
    steps = 1               # how many Te steps it lasts (omitted: impulse 1, others to the end)
    force = [2.0, 0.0, 0.0] # body: N (and torque = [...] N m); joint, input, measurement: size

The profile over its window ``start <= k < start + steps``, with ``a`` its amplitude
(``force``/``torque`` or ``size``) and ``t = (k - start) Te``: impulse, step and bias hold
``a`` (an impulse of one step is a push of ``a Te`` N s); sine is ``a sin(2 pi freq t +
phase)``; white is ``a`` times a standard normal draw per channel and step, from a
generator seeded by the episode's seed and the disturbance's place in the file (the same
on every controller of a sweep: paired); drift is ``a`` per second, ``a (t + Te)``. Outside
the window it is zero. What a disturbance is applied to is resolved against the plant by
:mod:`mjfuzzy.loop.disturb`; this module needs no model.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["Disturbance", "SHAPES", "TARGETS", "AXIS_FIELDS", "check_disturbance", "profile",
           "describe", "axis_parts", "with_axis_value", "axis_nominal_value"]

#: The time profiles a disturbance may have.
SHAPES = ("impulse", "step", "sine", "white", "bias", "drift")
#: What a disturbance may act on: ``"body:NAME"``, ``"joint:NAME"``, or these two.
TARGETS = ("input", "measurement")
#: The fields a sweep axis may set (``"disturbances.I.FIELD"``).
AXIS_FIELDS = ("force", "torque", "size", "start", "steps", "freq", "phase")


@dataclass(frozen=True)
class Disturbance:
    """One disturbance.

    Attributes
    ----------
    on : str
        ``"body:NAME"``, ``"joint:NAME"``, ``"input"`` or ``"measurement"``.
    shape : str
        One of :data:`SHAPES`.
    start : int
        The first step k it acts at (>= 0).
    steps : int or None
        How many steps it acts (>= 1); None: an impulse 1, any other shape to the end.
    force, torque : tuple or None
        A body's: N and N m, world frame, 3 values each (either may be left out).
    size : tuple or None
        A joint's, an input's or a measurement's: one value per channel (the joint's
        dofs, the inputs, the states).
    freq : float
        A sine's frequency (Hz, > 0).
    phase : float
        A sine's phase (rad).
    """

    on: str
    shape: str
    start: int = 0
    steps: int | None = None
    force: tuple | None = None
    torque: tuple | None = None
    size: tuple | None = None
    freq: float = 0.0
    phase: float = 0.0

    @property
    def kind(self) -> str:
        """``"body"``, ``"joint"``, ``"input"`` or ``"measurement"``."""
        return self.on.split(":", 1)[0]

    @property
    def target(self) -> str | None:
        """The body's or joint's name; None for the input and the measurement."""
        return self.on.split(":", 1)[1] if ":" in self.on else None

    def amplitude(self) -> np.ndarray:
        """Its amplitude per channel: a body's 6 (force, then torque; a part left out is
        zeros), anyone else's ``size``."""
        if self.kind == "body":
            return np.concatenate([np.zeros(3) if v is None else np.asarray(v, float)
                                   for v in (self.force, self.torque)])
        return np.asarray(self.size, float)

    def window(self, total: int) -> tuple[int, int]:
        """``(first, end)``: the steps ``first <= k < end`` it acts in a run of ``total``."""
        steps = self.steps if self.steps is not None else (
            1 if self.shape == "impulse" else total - self.start)
        return self.start, min(total, self.start + max(steps, 0))


def _vector(value, where: str, size: int | None = None) -> tuple:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, (list, tuple)) or not value \
            or any(isinstance(v, bool) or not isinstance(v, (int, float, np.floating,
                                                              np.integer)) for v in value):
        raise ConfigError(f"{where} must be a list of numbers; got {value!r}")
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
        raise ConfigError(f"{where} must be finite; got {list(out)}")
    if size is not None and len(out) != size:
        raise ConfigError(f"{where} needs {size} values; got {len(out)}")
    return out


def check_disturbance(d: Disturbance, where: str, allow_zero: bool = False) -> Disturbance:
    """``d`` with its values checked and normalized (tuples of floats), before any model
    is known: the target's form, the shape, the window, the amplitudes (a body's force and
    torque 3 values each; not all zeros, unless ``allow_zero``: a sweep's cell at scale 0),
    a sine's frequency, a white disturbance's sizes (standard deviations: >= 0).

    Raises
    ------
    ConfigError
        The first problem, naming ``where`` (e.g. ``"[[disturbances]] 1"``).
    """
    on = d.on
    kind = on.split(":", 1)[0] if isinstance(on, str) else None
    if not isinstance(on, str) or not (on in TARGETS or (
            kind in ("body", "joint") and on.split(":", 1)[1].strip())):
        raise ConfigError(f"{where} on must be \"body:NAME\", \"joint:NAME\", \"input\" or "
                          f"\"measurement\"; got {on!r}")
    if d.shape not in SHAPES:
        raise ConfigError(f"{where} shape must be one of {list(SHAPES)}; got {d.shape!r}")
    for name, v, low in (("start", d.start, 0), ("steps", d.steps, 1)):
        if v is None and name == "steps":
            continue
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
            raise ConfigError(f"{where} {name} must be a whole number >= {low}; got {v!r}")
    force = torque = size = None
    if kind == "body":
        if d.size is not None:
            raise ConfigError(f"{where}: a body takes force and torque (N, N m), not size")
        force = None if d.force is None else _vector(d.force, f"{where} force", 3)
        torque = None if d.torque is None else _vector(d.torque, f"{where} torque", 3)
        if force is None and torque is None:
            raise ConfigError(f"{where}: a body disturbance needs force = [fx, fy, fz] (N) "
                              "or torque = [tx, ty, tz] (N m)")
        amp = (force or (0.0,)) + (torque or (0.0,))
    else:
        if d.force is not None or d.torque is not None:
            raise ConfigError(f"{where}: {on!r} takes size (one value per channel), not "
                              "force or torque (those are a body's)")
        if d.size is None:
            raise ConfigError(f"{where}: {on!r} needs size = [...] (one value per channel)")
        size = _vector(d.size, f"{where} size")
        amp = size
    if d.shape == "white" and any(v < 0 for v in amp):
        raise ConfigError(f"{where}: a white disturbance's sizes are standard deviations, "
                          f">= 0; got {list(amp)}")
    if not any(amp) and not allow_zero:
        raise ConfigError(f"{where}: every channel's size is 0, so it never acts; give a "
                          "nonzero size or leave the disturbance out")
    freq, phase = float(d.freq), float(d.phase)
    if d.shape == "sine" and not (math.isfinite(freq) and freq > 0):
        raise ConfigError(f"{where}: a sine needs freq > 0 (Hz); got {d.freq!r}")
    if not math.isfinite(phase):
        raise ConfigError(f"{where} phase must be finite; got {d.phase!r}")
    return Disturbance(on.strip(), d.shape, int(d.start),
                       None if d.steps is None else int(d.steps), force, torque, size, freq,
                       phase)


def profile(d: Disturbance, total: int, dt: float, rng=None) -> np.ndarray:
    """``(total, channels)``: the disturbance at every step k of a run of ``total``
    steps at period ``dt`` (zero outside its window; see the module's table). ``rng``: a
    white disturbance's generator (``numpy.random.Generator``), drawn once per step of the
    window, in order."""
    a = d.amplitude()
    out = np.zeros((total, a.size))
    first, end = d.window(total)
    if end <= first:
        return out
    t = (np.arange(first, end) - first) * dt
    if d.shape in ("impulse", "step", "bias"):
        shape = np.ones((t.size, 1))
    elif d.shape == "sine":
        shape = np.sin(2 * np.pi * d.freq * t + d.phase)[:, None]
    elif d.shape == "drift":
        shape = (t + dt)[:, None]
    else:  # white
        if rng is None:
            raise ConfigError("a white disturbance needs its episode's generator")
        shape = rng.standard_normal((t.size, a.size))
    out[first:end] = shape * a
    return out


def describe(d: Disturbance) -> dict:
    """The JSON form a run's configuration records."""
    out = {"on": d.on, "shape": d.shape, "start": d.start, "steps": d.steps}
    for name in ("force", "torque", "size"):
        if getattr(d, name) is not None:
            out[name] = list(getattr(d, name))
    if d.shape == "sine":
        out.update(freq=d.freq, phase=d.phase)
    return out


def axis_parts(name: str, disturbances) -> tuple[int, str, int | None]:
    """``(index, field, channel)`` of a sweep axis ``"disturbances.I.FIELD"`` (a whole
    field) or ``"disturbances.I.FIELD.J"`` (its J-th channel), checked against the
    scenario's ``disturbances``.

    Raises
    ------
    ConfigError
        A name of another form, an index the scenario lacks, a field the disturbance does
        not take (a body's force and torque, anyone else's size) or a channel past its end.
    """
    parts = name.split(".")
    form = "'disturbances.I.FIELD' or 'disturbances.I.FIELD.J'"
    if len(parts) not in (3, 4) or parts[0] != "disturbances" or not parts[1].isdigit() \
            or parts[2] not in AXIS_FIELDS or (len(parts) == 4 and not parts[3].isdigit()):
        raise ConfigError(f"axis {name!r}: a disturbance's axis is {form}, FIELD one of "
                          f"{list(AXIS_FIELDS)}, I counted from 0 in the file's order")
    i, field = int(parts[1]), parts[2]
    if i >= len(disturbances):
        raise ConfigError(f"axis {name!r}: the scenario has {len(disturbances)} "
                          f"disturbance(s) ([[disturbances]] tables, counted from 0)")
    d = disturbances[i]
    vector = ("force", "torque") if d.kind == "body" else ("size",)
    if field in ("force", "torque", "size") and field not in vector:
        raise ConfigError(f"axis {name!r}: disturbance {i} ({d.on}) takes "
                          f"{' and '.join(vector)}, not {field}")
    channel = int(parts[3]) if len(parts) == 4 else None
    if channel is not None:
        width = 3 if field in ("force", "torque") else len(d.size)
        if field not in vector or channel >= width:
            raise ConfigError(f"axis {name!r}: channel {channel} of {field}, which has "
                              f"{width if field in vector else 0} (counted from 0)")
    return i, field, channel


def _base_vector(d: Disturbance, field: str) -> tuple:
    v = getattr(d, field)
    return (0.0, 0.0, 0.0) if v is None else v


def axis_nominal_value(name: str, disturbances) -> float:
    """A disturbance axis's value with no mismatch, its sweep's nominal cell: 0 for a size
    (a whole vector's scale, or one channel: no push at all), the scenario's own value
    for a start, a length, a frequency or a phase (NaN: a length the file leaves open)."""
    i, field, channel = axis_parts(name, disturbances)
    d = disturbances[i]
    if field in ("force", "torque", "size"):
        return 0.0
    if field == "steps":
        return float(d.steps) if d.steps is not None else math.nan
    return float(getattr(d, field))


def with_axis_value(disturbances, name: str, value, scale: bool) -> tuple:
    """``disturbances`` with the axis ``name`` at ``value``: a whole vector field scaled by
    it (``scale`` must be set), a channel or a scalar field set to it; the changed
    disturbance checked again (a scale of 0 leaves it acting on nothing: allowed)."""
    i, field, channel = axis_parts(name, disturbances)
    d = disturbances[i]
    v = float(value)
    if field in ("force", "torque", "size") and channel is None:
        if not scale:
            raise ConfigError(f"axis {name!r} scales the file's {field}: give "
                              f"{{ scale = [...] }}, or one channel: '{name}.0' = [...]")
        new = {field: tuple(v * x for x in _base_vector(d, field))}
    elif scale:
        raise ConfigError(f"axis {name!r}: 'scale' applies to a whole force, torque or size")
    elif channel is not None:
        vec = list(_base_vector(d, field))
        vec[channel] = v
        new = {field: tuple(vec)}
    elif field in ("start", "steps"):
        if not math.isfinite(v) or v != int(v):
            raise ConfigError(f"axis {name!r} takes whole numbers; got {value!r}")
        new = {field: int(v)}
    else:
        new = {field: v}
    changed = dataclasses.replace(d, **new)
    out = list(disturbances)
    out[i] = check_disturbance(changed, f"axis {name!r}, value {value!r}", allow_zero=True)
    return tuple(out)
