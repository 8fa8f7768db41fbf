"""The numbers control engineers report for a run, from its arrays: error integrals,
overshoot, settling time, effort, the input's total variation, time saturated and time to
failure.

With x(k) the state at step k (k = 0, ..., N over the finite rows of a run: a diverged
run's last state may be inf), Te the period and u(k) the command after the clip to the
input limits (``u``: what the controller sent; ``u_applied`` is what reached the plant):

=================  ===============================================================
``ise``            Te sum_k sum_i x_i(k)^2 (integral of squared error)
``iae``            Te sum_k sum_i |x_i(k)| (integral of absolute error)
``itae``           Te sum_k (k Te) sum_i |x_i(k)| (time-weighted: late error costs more)
``overshoot``      per state, max_k(-sign(x_i(0)) x_i(k)) / |x_i(0)|, at least 0: how far
                   past the origin it swings, as a share of where it started (None for a
                   state that starts at 0)
``settle_time``    the settle step times Te, in s (None: never settled)
``effort``         Te sum_k |u(k)|^2 (the control effort)
``tv_u``           sum_k sum_j |u_j(k+1) - u_j(k)| (total variation of the command)
``saturated_time`` Te times the steps at which some input was clipped, in s
``time_to_failure`` the time at which the run diverged, in s, or its length when it did
                   not (``failed`` False: a right-censored time, as a survival curve takes it)
=================  ===============================================================

``ise``, ``iae`` and ``itae`` have per-state forms beside them (``ise_per_state``, ...).
"""

from __future__ import annotations

import numpy as np

__all__ = ["PERFORMANCE_KEYS", "error_integrals", "overshoot", "effort", "total_variation",
           "performance"]

#: The keys :func:`performance` adds to a run's metrics.
PERFORMANCE_KEYS = ("ise", "iae", "itae", "ise_per_state", "iae_per_state",
                    "itae_per_state", "overshoot", "settle_time", "effort", "tv_u",
                    "saturated_time", "time_to_failure", "failed")


def _finite_rows(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of ``x`` (N+1, n) that are finite, and their steps k."""
    keep = np.isfinite(x).all(axis=-1)
    return x[keep], np.nonzero(keep)[0]


def error_integrals(x: np.ndarray, dt: float) -> dict:
    """ISE, IAE and ITAE of a run's states ``x`` (N+1, n), total and per state (see the
    module's table), over its finite rows."""
    xf, k = _finite_rows(np.asarray(x, float))
    with np.errstate(over="ignore", invalid="ignore"):
        ax, t = np.abs(xf), (k * dt)[:, None]
        return {"ise": float(dt * np.sum(xf ** 2)), "iae": float(dt * np.sum(ax)),
                "itae": float(dt * np.sum(t * ax)),
                "ise_per_state": (dt * np.sum(xf ** 2, axis=0)).tolist(),
                "iae_per_state": (dt * np.sum(ax, axis=0)).tolist(),
                "itae_per_state": (dt * np.sum(t * ax, axis=0)).tolist()}


def overshoot(x: np.ndarray) -> list:
    """Per state, how far past the origin it swings as a share of ``|x_i(0)|`` (0 if it
    never crosses; None for a state that starts at 0), over the finite rows."""
    xf, _ = _finite_rows(np.asarray(x, float))
    if not xf.size:
        return [None] * np.shape(x)[-1]
    x0 = xf[0]
    out = []
    for i, s in enumerate(x0):
        if s == 0:
            out.append(None)
            continue
        past = np.max(-np.sign(s) * xf[:, i])
        out.append(float(max(past, 0.0) / abs(s)))
    return out


def effort(u: np.ndarray, dt: float) -> float:
    """Te sum_k |u(k)|^2 over the finite rows of ``u`` (N, m)."""
    u = np.asarray(u, float)
    with np.errstate(over="ignore", invalid="ignore"):
        return float(dt * np.sum(u[np.isfinite(u).all(axis=-1)] ** 2))


def total_variation(u: np.ndarray) -> float:
    """sum_k sum_j |u_j(k+1) - u_j(k)| over the finite rows of ``u`` (N, m)."""
    u = np.asarray(u, float)
    uf = u[np.isfinite(u).all(axis=-1)]
    with np.errstate(over="ignore", invalid="ignore"):
        return float(np.sum(np.abs(np.diff(uf, axis=0)))) if len(uf) > 1 else 0.0


def performance(arrays: dict, dt: float, settle_step, diverged_step, steps: int,
                saturated_fraction) -> dict:
    """The numbers of :data:`PERFORMANCE_KEYS` for one run (``arrays``: its ``x``, ``u``;
    the settle and divergence steps and the saturated fraction from its metrics)."""
    x, u = arrays["x"], arrays["u"]
    failed = diverged_step is not None
    return {**error_integrals(x, dt), "overshoot": overshoot(x),
            "settle_time": None if settle_step is None else float(settle_step * dt),
            "effort": effort(u, dt), "tv_u": total_variation(u),
            "saturated_time": None if saturated_fraction is None
            else float(saturated_fraction * steps * dt),
            "time_to_failure": float((diverged_step if failed else steps) * dt),
            "failed": failed}
