"""The poles ``mjfuzzy init`` writes: the fastest of its pole family whose first command from
x0 the actuators can give.

The family is a continuous-time bandwidth f sampled at Te,
``z_k = exp(-2 pi f (1 + 0.05 k) Te)`` (:func:`bandwidth_poles`). At the default of 1 Hz
a model with weak actuators (Gymnasium's inverted double pendulum: ctrlrange +-1 at gear
500) commands hundreds of times its limit at k = 0, saturates from the start and fails,
whatever the controller. :func:`fitting_bandwidth` searches f (in log, a grid then a
bisection) between :data:`SLOWEST` and the default for the fastest whose first command of
the fixed PDC on
the nominal plant's local model at the origin, ``u = u_hold - K x0``, stays within the
input limits.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError, MjfuzzyError
from ..scenario.nominal import limit_ratios
from ..ts.placement import PolePlacer

__all__ = ["bandwidth_poles", "first_command_ratio", "fitting_bandwidth", "DEFAULT_HZ",
           "SLOWEST"]

#: The family's default bandwidth (Hz).
DEFAULT_HZ = 1.0
#: The slowest bandwidth the search tries (Hz).
SLOWEST = 0.01
#: Points of the geometric grid from the default down to the slowest.
GRID = 21


def bandwidth_poles(n: int, hz: float, te: float) -> list[float]:
    """``n`` distinct real discrete-time poles for a continuous bandwidth ``hz``:
    ``exp(-2 pi hz (1 + 0.05 j) Te)``, j = 0..n-1."""
    if not (math.isfinite(hz) and hz > 0):
        raise ConfigError(f"--bandwidth must be a frequency > 0 Hz; got {hz}")
    poles = [math.exp(-2 * math.pi * hz * (1 + 0.05 * j) * te) for j in range(n)]
    if poles[-1] < 1e-6:
        raise ConfigError(f"--bandwidth {hz:g} Hz is too fast for Te = {te:g} s (poles near "
                          "0); give a lower bandwidth or a shorter Te")
    return poles


def first_command_ratio(A, B, x0, poles, lo, hi, u_hold=None) -> float:
    """The first command ``u = u_hold - K x0`` of the gain that places ``poles`` on (A, B),
    as a multiple of the input limits (max over the inputs of u_j / hi_j or u_j / lo_j;
    inf where the placement fails)."""
    m = B.shape[-1]
    K, ok = PolePlacer(np.asarray([poles]), m).gains(A[None], B[None])
    if not ok.all():
        return math.inf
    u = -K[0] @ np.asarray(x0, float)
    if u_hold is not None:
        u = u + u_hold
    return float(np.max(limit_ratios(u, lo, hi), initial=0.0))


def fitting_bandwidth(A, B, x0, te, lo, hi, u_hold=None) -> tuple[float, str]:
    """The fastest bandwidth between :data:`SLOWEST` and :data:`DEFAULT_HZ` whose first
    command fits the limits (the fastest fitting point of a :data:`GRID`-point geometric
    grid, then 40 bisection steps in log f up to the next point; rounded down to 3
    significant digits), and a comment that says what was chosen and why."""
    n = A.shape[-1]

    def ratio(hz):
        try:
            return first_command_ratio(A, B, x0, bandwidth_poles(n, hz, te), lo, hi, u_hold)
        except MjfuzzyError:
            return math.inf

    at_default = ratio(DEFAULT_HZ)
    if at_default <= 1:
        return DEFAULT_HZ, (f"{DEFAULT_HZ:g} Hz, the default: the fixed gain's first command "
                            f"from x0 is {at_default:.2g} x the input limits")
    # down a geometric grid to the fastest point that fits (very slow poles can fail to
    # place, so the ratio is not monotone there), then bisect up to the next point
    grid = np.geomspace(DEFAULT_HZ, SLOWEST, GRID)
    fits = next((i for i, hz in enumerate(grid) if ratio(hz) <= 1), None)
    if fits is None:
        return DEFAULT_HZ, (f"{DEFAULT_HZ:g} Hz, the default, although its first command "
                            f"from x0 is {at_default:.3g} x the input limits: no bandwidth "
                            f"down to {SLOWEST:g} Hz fits them; give a smaller x0 or "
                            "stronger actuators")
    slow, fast = math.log(grid[fits]), math.log(grid[fits - 1])
    for _ in range(40):
        mid = 0.5 * (slow + fast)
        if ratio(math.exp(mid)) <= 1:
            slow = mid
        else:
            fast = mid
    hz = math.exp(slow)
    digits = 3 - math.ceil(math.log10(hz))
    hz = math.floor(hz * 10 ** digits) / 10 ** digits
    return hz, (f"{hz:g} Hz: the fastest of the family whose fixed gain's first command "
                f"from x0 fits the input limits ({ratio(hz):.3g} x them; the default "
                f"{DEFAULT_HZ:g} Hz would command {at_default:.3g} x)")
