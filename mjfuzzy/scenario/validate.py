"""The checks of single values, one set for the command line and the files.

A value given as an option (``--noise``) and the same value in a scenario or sweep file
(``noise``) go through the same function here, which names the flag or the key it is
given: the command line and the files refuse the same values with the same message. Each
raises a one-line :class:`~mjfuzzy.errors.ConfigError`.

The ranges that several places share are constants here: :data:`MAX_DT` (the longest
sampling period), the noise, dead zone and delay ranges are the functions' arguments at
each call.
"""

from __future__ import annotations

import math
import numbers

from ..errors import ConfigError

__all__ = ["MAX_DT", "check_dead_zone", "check_delay", "check_dt", "check_limits",
           "check_names", "check_noise", "check_schedule_steps", "check_u_max", "check_x0",
           "finite", "float_list", "one_of", "whole"]

#: The longest sampling period Te (s) a scenario may have: the T-S models are discrete in
#: time; beyond a second the Euler models and a plant's Te-step Jacobians mean nothing
#: (``dt = 1.2e29`` ran, into values of 1e90).
MAX_DT = 1.0


def _range(low, high, low_open: bool, high_open: bool) -> str:
    if low is not None and high is not None:
        return (f" in {'(' if low_open else '['}{low:g}, {high:g}"
                f"{')' if high_open else ']'}")
    if low is not None:
        return f" {'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f" {'<' if high_open else '<='} {high:g}"
    return ""


def finite(value, key: str, *, low=None, high=None, low_open: bool = False,
           high_open: bool = False, allow_inf: bool = False, unit: str = "") -> float:
    """A finite number (or +inf where ``allow_inf``) in a range, as a float.

    Parameters
    ----------
    value : object
        The value (a bool, a string, a list, NaN are refused).
    key : str
        The flag (``"--noise"``) or the file's key (``"noise"``) the message names.
    low, high : float, optional
        The bounds; ``low_open``/``high_open`` exclude them.
    allow_inf : bool
        +inf is a value (``u_max``: no limit).
    unit : str
        Appended to the range in the message (``" s"``).

    Returns
    -------
    float

    Raises
    ------
    ConfigError
        Not a number, NaN, infinite (unless allowed) or out of range.
    """
    what = "a number" if allow_inf else "a finite number"
    msg = f"{key} must be {what}{_range(low, high, low_open, high_open)}{unit}; got {value!r}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):  # (numpy's are Real)
        raise ConfigError(msg)
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not (allow_inf and v > 0)):
        raise ConfigError(msg)
    if low is not None and (v < low or (low_open and v == low)):
        raise ConfigError(msg)
    if high is not None and (v > high or (high_open and v == high)):
        raise ConfigError(msg)
    return v


def whole(value, key: str, *, low: int = 0, below: int | None = None,
          what: str = "") -> int:
    """A whole number ``>= low`` (and ``< below``), as an int; floats and bools refused.

    Parameters
    ----------
    value : object
    key : str
        The flag or key the message names.
    low : int
    below : int, optional
        An exclusive upper bound.
    what : str
        Appended to the message (why the upper bound).

    Raises
    ------
    ConfigError
    """
    bound = f" >= {low}" + (f" and < {below}" if below is not None else "")
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low \
            or (below is not None and value >= below):  # (numpy's integers are Integral)
        raise ConfigError(f"{key} must be a whole number{bound}{what}; got {value!r}")
    return int(value)


def check_dt(value, key: str) -> float:
    """The sampling period Te: a finite number in (0, :data:`MAX_DT`] s."""
    return finite(value, key, low=0, high=MAX_DT, low_open=True, unit=" s")


def check_delay(value, key: str, steps: int | None = None) -> int:
    """An input delay: whole control periods, ``>= 0`` and below the run's steps (a
    longer delay means no command ever reaches the plant)."""
    return whole(value, key, below=steps,
                 what=(f" (the run's {steps} steps: a longer delay means no command ever "
                       "reaches the plant)" if steps is not None else ""))


def one_of(value, key: str, choices) -> str:
    """A name among ``choices`` (a string; a list or a number is refused)."""
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(f"{key} must be one of {list(choices)}; got {value!r}")
    return value


def check_names(values, key: str, known) -> tuple:
    """A list of names, each among ``known`` (``headline``: the plant's parameters)."""
    if not isinstance(values, list):
        raise ConfigError(f"{key} must be a list of names; got {values!r}")
    for v in values:
        if not isinstance(v, str) or v not in known:
            raise ConfigError(f"{key} names {v!r}, not a parameter of the plant; known: "
                              f"{sorted(known)}")
    return tuple(values)


def float_list(values, key: str, n: int | None = None) -> tuple[float, ...]:
    """Finite numbers, ``n`` of them where given (``x0``; an option's text is split by
    :func:`mjfuzzy.cli.values.parse_floats` first)."""
    if not isinstance(values, (list, tuple)):
        raise ConfigError(f"{key} must be a list of numbers; got {values!r}")
    if n is not None and len(values) != n:
        raise ConfigError(f"{key} needs {n} values; got {len(values)}")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise ConfigError(f"{key} must be finite numbers; got {list(values)!r}")
    return tuple(float(v) for v in values)


def check_noise(value, key: str) -> float:
    """A measurement noise standard deviation: a finite number >= 0."""
    return finite(value, key, low=0)


def check_dead_zone(value, key: str) -> float:
    """The estimator's dead zone: a finite number >= 0."""
    return finite(value, key, low=0)


def check_u_max(value, key: str) -> float:
    """A symmetric input limit: a number > 0 (inf: no limit)."""
    return finite(value, key, low=0, low_open=True, allow_inf=True)


def check_limits(lo, hi, key: str) -> tuple[float, float]:
    """An input's limits ``LO < HI`` (either may be infinite, NaN refused)."""
    pair = []
    for v in (lo, hi):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or math.isnan(v):
            raise ConfigError(f"{key} needs numbers LO < HI (inf allowed); got {[lo, hi]!r}")
        pair.append(float(v))
    if not pair[0] < pair[1]:
        raise ConfigError(f"{key} needs LO < HI; got {[lo, hi]!r}")
    return pair[0], pair[1]


def check_x0(values, key: str, n: int) -> tuple[float, ...]:
    """An initial state: ``n`` finite numbers."""
    return float_list(values, key, n)


def check_schedule_steps(steps, key: str) -> None:
    """The steps of a schedule (``delta = { "0" = 1.5, "200" = 0.5 }``): whole numbers
    ``>= 0``, as :func:`mjfuzzy.cli.values.parse_delta` requires of ``--delta``'s
    (``--delta schedule steps must be >= 0; got -3 in ...``)."""
    for k in steps:
        if isinstance(k, bool) or not isinstance(k, numbers.Integral) or k < 0:
            raise ConfigError(f"{key} schedule steps must be >= 0; got {k!r}")
