"""The LQR baseline's default weights: Bryson's rule, from what the scenario already says.

Bryson's rule (Franklin, Powell & Emami-Naeini, *Feedback Control of Dynamic Systems*)
weighs each state and input by the inverse square of the largest value it may take::

    Q = diag(1 / x_max_i^2),    R = diag(1 / u_max_j^2)

so that no state or input dominates the cost by its units alone. Here:

* ``x_max_i`` is the start's scale, ``max_i |x0_i|``: the deviation the settle band is
  measured against (an episode settles when every ``|x_i|`` stays within 2% of it), capped
  by state i's own divergence bound where that is smaller; 1 where x0 is 0;
* ``u_max_j`` is input j's limit (the smaller side of the scenario's limits within the
  plant's ctrlrange); for an input without a limit, the magnitude of the PDC law's first
  command from x0 on the nominal model (the effort the law it is compared with asks
  for), 1 where that is 0.

Identity weights (the LQR of mjfuzzy 0.6 and earlier) stay available by writing them:
``[controller] Q = [1, 1, ...]``, ``R = [1, ...]``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .controllers import check_weights

__all__ = ["bryson_scales", "bryson_weights", "with_weights", "resolved_weights"]


def bryson_scales(x0, bounds, u_lo, u_hi, u_first=None) -> tuple[np.ndarray, np.ndarray]:
    """``(x_max, u_max)`` of Bryson's rule (see the module's docstring).

    Parameters
    ----------
    x0 : array_like, shape (n,)
        The start (unperturbed: a sweep's base x0).
    bounds : array_like, shape (n,)
        ``|x_i|`` beyond which a run counts as diverged (inf: none).
    u_lo, u_hi : array_like, shape (m,)
        The input limits the command is clipped to (-inf / inf: none).
    u_first : array_like, shape (m,), optional
        The PDC law's first command from x0 (for inputs without a limit).
    """
    x0 = np.abs(np.asarray(x0, float))
    scale = float(x0.max()) if x0.size and x0.max() > 0 else 1.0
    bounds = np.broadcast_to(np.asarray(bounds, float), x0.shape)
    x_max = np.minimum(scale, np.where(bounds > 0, bounds, np.inf))
    lim = np.minimum(-np.asarray(u_lo, float), np.asarray(u_hi, float))
    first = np.zeros(lim.shape) if u_first is None else np.abs(np.asarray(u_first, float))
    fallback = np.where(np.isfinite(first) & (first > 0), first, 1.0)
    u_max = np.where(np.isfinite(lim) & (lim > 0), lim, fallback)
    return x_max, u_max


def bryson_weights(x0, bounds, u_lo, u_hi, u_first=None) -> tuple[np.ndarray, np.ndarray]:
    """``(Q, R)`` of Bryson's rule: ``diag(1 / x_max^2)``, ``diag(1 / u_max^2)``
    (:func:`bryson_scales`)."""
    x_max, u_max = bryson_scales(x0, bounds, u_lo, u_hi, u_first)
    return np.diag(1.0 / x_max ** 2), np.diag(1.0 / u_max ** 2)


def _first_pdc_command(scenario, plant) -> np.ndarray:
    """The PDC law's command at k = 0 from x0 on the initial estimates (the nominal
    plant's local models where the scenario gives none)."""
    from ..ts.pdc import pdc_control
    from ..ts.placement import PolePlacer

    x0 = np.asarray(scenario.x0, float)
    A0, B0 = scenario.A0, scenario.B0
    if A0 is None or B0 is None:
        A0, B0 = plant.linearize(scenario.x_ops, scenario.u_ops)
    K, ok = PolePlacer(scenario.poles, np.shape(B0)[-1]).gains(np.asarray(A0), np.asarray(B0))
    if not np.all(ok):
        return np.zeros(np.shape(B0)[-1])
    alpha, _ = scenario.rules.alpha(x0)
    return np.asarray(pdc_control(alpha, K, x0), float)


def with_weights(scenario, plant):
    """The scenario with its LQR weights resolved: those it gives, Bryson's rule for the
    ones it does not (on its own x0, divergence bounds and input limits with ``plant``,
    the nominal plant); its ``choices`` say which.

    Call it on the scenario as the episodes will run it (input limits applied) but before
    x0 is perturbed, so that every episode of a batch has the same weights.
    """
    # deferred: these import this module's users (a cycle otherwise)
    from .nominal import input_bounds
    from .run_config import run_bounds

    if scenario.lqr_Q is not None and scenario.lqr_R is not None:
        return scenario
    n, m = len(scenario.x0), plant.n_inputs
    lo, hi = input_bounds(scenario, plant)
    try:
        first = _first_pdc_command(scenario, plant)
    except (ValueError, np.linalg.LinAlgError):  # (the run says what is wrong)
        first = None
    x_max, u_max = bryson_scales(scenario.x0, np.broadcast_to(run_bounds(scenario, plant),
                                                              (n,)), lo, hi, first)
    Q = scenario.lqr_Q if scenario.lqr_Q is not None else np.diag(1.0 / x_max ** 2)
    R = scenario.lqr_R if scenario.lqr_R is not None else np.diag(1.0 / u_max ** 2)
    Q, R = check_weights(Q, R, n, m)
    what = []
    if scenario.lqr_Q is None:
        what.append(f"Q = diag(1 / x_max^2), x_max = {_show(x_max)} (the start's scale "
                    "max|x0_i|, capped by each state's divergence bound)")
    if scenario.lqr_R is None:
        what.append(f"R = diag(1 / u_max^2), u_max = {_show(u_max)} (each input's limit; "
                    "without one, the PDC law's first command from x0)")
    choices = {**scenario.choices, "Q, R": "Bryson's rule: " + "; ".join(what)}

    def tup(a):
        return tuple(map(tuple, np.asarray(a, float).tolist()))
    return dataclasses.replace(scenario, lqr_Q=tup(Q), lqr_R=tup(R), choices=choices)


def resolved_weights(scenario, n: int, m: int, u_lo, u_hi, bounds) -> tuple:
    """``(Q, R)`` as arrays for a scenario that may not have been through
    :func:`with_weights` (a Python caller's): Bryson's rule on its own x0 and the given
    limits (no first-command fallback) for the ones it lacks."""
    if scenario.lqr_Q is not None and scenario.lqr_R is not None:
        return check_weights(scenario.lqr_Q, scenario.lqr_R, n, m)
    Qb, Rb = bryson_weights(scenario.x0, np.broadcast_to(bounds, (n,)), u_lo, u_hi)
    return check_weights(Qb if scenario.lqr_Q is None else scenario.lqr_Q,
                         Rb if scenario.lqr_R is None else scenario.lqr_R, n, m)


def _show(v) -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in np.asarray(v, float)) + "]"
