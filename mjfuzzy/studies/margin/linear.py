"""The breaking point the linear closed loop predicts, for the laws that are linear at
the origin (``fixed``: the PDC gains placed once on the nominal models; ``lqr``).

At a value v of the axis the true plant's Te-step map is linearized at the origin (its
own Jacobians, ``plant.linearize``: A(v), B(v), with the parameters in force after the
scenario's last scheduled change); the law is ``u = -K x`` with K the
controller's gain at the origin (``fixed``: sum_i alpha_i(0) K_i from
:class:`~mjfuzzy.ts.placement.PolePlacer` on the nominal models, eq. 8; ``lqr``: the
nominal model's discrete LQR). The loop is stable while the spectral radius
rho(A(v) - B(v) K) < 1: ``rho_one`` is where it crosses 1 (e.g. a gear scale s multiplies
B: rho(A - s B K) = 1). From small starts a run of N steps settles (the settle rule's
band ``tol`` times max |x_i(0)|, held ``hold`` samples) only if its slowest mode has
decayed into the band by step N - hold: ``settle`` is where the linear loop's own
response from x0 (:func:`settle_excess`: powers of A - B K) no longer stays in the band
over the run's last ``hold`` samples, the
breaking point a margin's settled criterion should find once the run is long against
that mode; it tends to ``rho_one`` as N grows (slowly where rho changes slowly along the
axis).

Predicted only where the law is linear at the origin: the linear model (an affine law has
a feedforward), no input delay, an axis that changes the plant (a parameter or a model
field); elsewhere the entry says why not.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...errors import MjfuzzyError
from ...loop.controllers import lqr_gain
from ...scenario.settling import Settle
from ...scenario.weights import resolved_weights
from ...ts.pdc import pdc_control
from ...ts.placement import PolePlacer
from ..sweep.build import cell_scenario

__all__ = ["predict", "origin_gain", "spectral_radius", "final_params",
           "settle_excess"]


def origin_gain(scenario, controller: str) -> np.ndarray:
    """K (m, n) of ``controller``'s law ``u = -K x`` at the origin."""
    n, m = len(scenario.x0), np.asarray(scenario.B0).shape[-1]
    if controller == "lqr":
        A, B = (np.asarray(a, float) for a in scenario.nominal_origin)
        return lqr_gain(A, B, *resolved_weights(scenario, n, m))
    K, _ = PolePlacer(scenario.poles, m).gains(scenario.A0, scenario.B0)
    alpha, _ = scenario.rules.alpha(np.zeros(n))
    # eq. (8) is linear in x: its columns at the unit vectors are -K
    return -np.stack([pdc_control(alpha, K, e) for e in np.eye(n)], axis=-1)


def final_params(scenario):
    """The plant's parameters once every scheduled change has applied (the paper's mass
    change at k = 20 or 30): the plant most of a run steps."""
    params = scenario.params
    for k in sorted(scenario.schedule):
        params = dataclasses.replace(params, **scenario.schedule[k])
    return params


def spectral_radius(M) -> float:
    """max |eig(M)| (M: the closed loop A - B K)."""
    return float(np.max(np.abs(np.linalg.eigvals(np.asarray(M, float)))))


def _why_not(ms, controller: str, scenario) -> str | None:
    """Why ``controller`` has no linear prediction along the axis (``scenario``: the
    nominal cell's), or None."""
    if controller not in ("fixed", "lqr"):
        return "only the laws linear at the origin (fixed, lqr) are predicted"
    if ms.kind not in ("param", "field"):
        return "the axis does not change the plant's linear model"
    if scenario.model != "linear":
        return "the affine model's law has a feedforward (not linear at the origin)"
    if scenario.delay:
        return "an input delay (the loop's linear model would need its states)"
    return None


def predict(ms, controller: str, lines: dict) -> dict:
    """``{"predicted", "rho_nominal", "up"|"down": {"rho_one", "settle"}}`` for
    ``controller`` along the directions ``lines`` (:meth:`.setup.MarginSpec.lines`), or
    ``{"predicted": False, "why": ...}``. A crossing is None where rho stays on one side
    over the whole range; found to a relative 1e-5 (bisection)."""
    base = ms.sweep.base
    sc, _ = cell_scenario(base, ms.meta, {ms.axis: ms.nominal, "controller": controller},
                          allow_python=True)  # the nominal cell: its model, delay, settle
    why = _why_not(ms, controller, sc)
    if why is not None:
        return {"predicted": False, "why": why}
    cache: dict = {}

    def loop(v: float):
        if v not in cache:
            sc, plant = cell_scenario(base, ms.meta, {ms.axis: v, "controller": controller},
                                      allow_python=True)
            K = cache.setdefault("K", origin_gain(sc, controller))
            n, m = K.shape[1], K.shape[0]
            A, B = plant.linearize(np.zeros((1, n)), np.zeros((1, m)), final_params(sc))
            cache[v] = A[0] - B[0] @ K
        return cache[v]

    try:
        nominal = spectral_radius(loop(ms.nominal))
    except (MjfuzzyError, np.linalg.LinAlgError, ValueError) as exc:
        return {"predicted": False, "why": f"the gain or the linear model failed ({exc})"}
    rule = sc.settle or Settle()
    x0 = np.asarray(sc.x0, float)
    span = int(base["steps"]) - rule.hold  # the last step a run can start to settle at
    settles = rule.scale == "x0" and rule.norm == "max" and span > 0 and np.any(x0)
    out = {"predicted": True, "rho_nominal": nominal}
    try:
        _directions(out, lines, loop, x0, rule, span, int(base["steps"]), settles)
    except (MjfuzzyError, np.linalg.LinAlgError, ValueError) as exc:  # a probe's model
        return {"predicted": False, "why": f"the linear model failed along the axis ({exc})"}
    return out


def _directions(out, lines, loop, x0, rule, span, steps, settles) -> None:
    """Each direction's crossings into ``out``."""
    for name, line in lines.items():
        out[name] = {"rho_one": _crossing(lambda v: np.log(spectral_radius(loop(v))), line),
                     "settle": _crossing(lambda v: settle_excess(loop(v), x0, rule.tol, span,
                                                                 steps),
                                         line) if settles else None}


def settle_excess(M, x0, tol: float, span: int, steps: int | None = None) -> float:
    """How far the linear loop ``x+ = M x`` from ``x0`` is from having settled, in log
    units (> 0: not settled): the largest ``max_i |x_i(k)|`` over the samples a settled run
    must hold (k from ``span`` to ``steps``, default ``span``), against the band ``tol
    max_i |x0_i|``. The loop's own response (powers of M), so its transient and a nearly
    repeated eigenvalue count as they are (the dominant mode alone overstated the
    amplitude where two eigenvalues meet)."""
    x = np.asarray(x0, float)
    band = tol * float(np.max(np.abs(x)))
    steps = span if steps is None else steps
    M = np.asarray(M, float)
    worst = 0.0
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps + 1):
            size = float(np.max(np.abs(x)))
            if not np.isfinite(size):  # it blew up: not settled (NaN would compare False)
                return np.inf
            if k >= span:
                worst = max(worst, size)
            x = M @ x
    return float(np.log(max(worst, 1e-300)) - np.log(band))


def _crossing(excess, line) -> float | None:
    """The first value along ``line`` where ``excess(v)`` reaches 0 (None: never in the
    range, or already there at the nominal value), to a relative 1e-5 by bisection."""
    if excess(line.nominal) >= 0:
        return None
    last = line.nominal
    for v in line.probes():
        if excess(v) >= 0:
            break
        last = v
    else:
        return None
    lo, hi = last, v
    if line.integer:
        return hi
    while abs(hi - lo) > 1e-5 * max(abs(hi), abs(lo)):
        mid = math.sqrt(lo * hi) if line.log else 0.5 * (lo + hi)
        if excess(mid) >= 0:
            hi = mid
        else:
            lo = mid
    return hi
