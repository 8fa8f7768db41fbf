"""The search along one direction of an axis: out from the nominal value on a doubling
grid until a value fails, then bisection between the last value that passed and the
first that failed, until they are within the tolerance.

Pure: it knows nothing of controllers or plants, only a pass/fail test of a value
(:func:`walk`'s ``passes``). It assumes what a breaking point assumes, that passing is
monotone along the direction; every evaluation is kept, so a non-monotone axis shows in
the record (a pass beyond the first fail is never looked for, so never claimed).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["Line", "walk", "PROBES"]

#: Values the bracketing tries, out to the end of the range: at the fractions 2^-6, 2^-5,
#: ..., 1 of the way from the nominal value (of log-distance on a log line).
PROBES = 7


@dataclass(frozen=True)
class Line:
    """One direction of an axis, as the search walks it.

    Attributes
    ----------
    nominal : float
        Where it starts (assumed to pass: the caller checks it first).
    end : float
        The end of the range in this direction (``!= nominal``).
    log : bool
        Values spaced by ratios (scale axes: masses, gears): the midpoint is geometric.
        Needs ``nominal`` and ``end`` > 0.
    integer : bool
        Whole values only (a delay): the search stops at neighbours.
    tol : float
        Stop once ``|first_fail - last_pass| <= tol * max(|first_fail|, |last_pass|)``
        (or 1e-6 of the range, for a line from 0).
    """

    nominal: float
    end: float
    log: bool = False
    integer: bool = False
    tol: float = 0.02

    def __post_init__(self):
        if self.end == self.nominal:
            raise ValueError("a direction needs an end other than its start")
        if self.log and not (self.nominal > 0 and self.end > 0):
            raise ValueError("a log line needs positive values")

    def at(self, t: float) -> float:
        """The value a fraction ``t`` (0 to 1) of the way from the nominal to the end."""
        if self.log:
            v = self.nominal * (self.end / self.nominal) ** t
        else:
            v = self.nominal + t * (self.end - self.nominal)
        return float(round(v)) if self.integer else float(v)

    def probes(self) -> list[float]:
        """The bracketing's values, nearest first (each once; never the nominal)."""
        out = []
        for j in range(PROBES):
            v = self.end if j == PROBES - 1 else self.at(2.0 ** (j - PROBES + 1))
            if v != self.nominal and v not in out:
                out.append(v)
        return out

    def mid(self, a: float, b: float) -> float:
        """The value halfway between ``a`` and ``b`` (geometric on a log line)."""
        m = math.sqrt(a * b) if self.log else 0.5 * (a + b)
        return float(math.floor(m) if b > a else math.ceil(m)) if self.integer else m

    def close(self, a: float, b: float) -> bool:
        """Whether ``a`` and ``b`` are within the tolerance (neighbours on an integer
        line)."""
        if self.integer:
            return abs(a - b) <= 1
        # relative, and six decades below the range (a line from 0 whose every value
        # fails would otherwise halve towards 0 for ever)
        return abs(a - b) <= max(self.tol * max(abs(a), abs(b)),
                                 1e-6 * abs(self.end - self.nominal))


def walk(line: Line, passes: Callable[[float], bool]) -> dict:
    """The breaking point along ``line``.

    Parameters
    ----------
    line : Line
    passes : callable
        ``passes(value) -> bool``; called once per value tried, nearest first.

    Returns
    -------
    dict
        ``{"last_pass": v, "first_fail": w}``: the last value that passed (the nominal
        if the first one tried failed) and the first that failed, within the tolerance;
        ``first_fail`` None where nothing in the range failed.
    """
    last = line.nominal
    for v in line.probes():
        if passes(v):
            last = v
            continue
        fail = v
        break
    else:
        return {"last_pass": last, "first_fail": None}
    while not line.close(last, fail):
        m = line.mid(last, fail)
        if m in (last, fail):
            break
        if passes(m):
            last = m
        else:
            fail = m
    return {"last_pass": last, "first_fail": fail}
