"""Option values that are more than one number: comma-separated floats and delta schedules.

Both raise :class:`~mjfuzzy.errors.ConfigError` with a one-line message naming the option,
which :func:`mjfuzzy.cli.main` prints and exits 2 on.
"""

from __future__ import annotations

import math

from ..errors import ConfigError

__all__ = ["parse_delta", "parse_floats"]


def parse_floats(text: str, name: str) -> tuple[float, ...]:
    """``"0.3,0"`` -> ``(0.3, 0.0)``; NaN and infinities are refused.

    Parameters
    ----------
    text : str
        The option's value: numbers separated by commas (spaces ignored; an empty item,
        as in ``0.3,0,``, is refused).
    name : str
        The option, as the error message names it (``"--x0"``).

    Returns
    -------
    tuple of float
        The numbers, in order.

    Raises
    ------
    ConfigError
        An item is not a number, or a number is not finite.
    """
    items = text.replace(" ", "").split(",")
    if "" in items:  # "0.3,0," is not two numbers and a forgotten one
        raise ConfigError(f"{name} must be comma-separated numbers like 0.3,0, with no empty "
                          f"item (a comma too many?); got {text!r}")
    try:
        values = tuple(float(v) for v in items)
    except ValueError:
        raise ConfigError(f"{name} must be comma-separated numbers like 0.3,0; got {text!r}") \
            from None
    if not all(math.isfinite(v) for v in values):
        raise ConfigError(f"{name} must be finite numbers; got {text!r}")
    return values


def parse_delta(text: str):
    """``"1.0"`` -> 1.0; ``"1.5,200=0.5"`` -> ``{0: 1.5, 200: 0.5}`` (delta from k=200).

    Steps must be >= 0 and appear once; the values are checked (0 < delta < 2) by the
    estimator's schedule.

    Parameters
    ----------
    text : str
        ``--delta``'s value: one number, or ``STEP=VALUE`` items (the first may be a bare
        value, for step 0), comma-separated.

    Returns
    -------
    float or dict of int to float
        The constant gain, or the schedule ``{step: gain}``.

    Raises
    ------
    ConfigError
        The text is neither form, a step is negative, or a step appears twice.
    """
    parts = text.replace(" ", "").split(",")
    usage = f"--delta must be a number in (0, 2) or a schedule like '1.5,200=0.5'; got {text!r}"
    if "" in parts:  # "1.5,200=0.5," : an item left out
        raise ConfigError(usage)
    if len(parts) == 1 and "=" not in parts[0]:
        try:
            return float(parts[0])
        except ValueError:
            raise ConfigError(usage) from None
    table = {}
    for i, p in enumerate(parts):
        try:
            if "=" in p:
                k, v = p.split("=")
                k, v = int(k), float(v)
            elif i == 0:
                k, v = 0, float(p)
            else:
                raise ValueError
        except ValueError:
            raise ConfigError(usage) from None
        if k < 0:
            raise ConfigError(f"--delta schedule steps must be >= 0; got {k} in {text!r}")
        if k in table:
            raise ConfigError(f"--delta schedule gives step {k} twice in {text!r}; give each "
                              "step once")
        table[k] = v
    return table
