"""Normalized gradient estimator of the local models (paper eqs. 11-15).

Pure functions, one per equation, broadcasting over leading batch dimensions, and a small
stateful :class:`GradientEstimator` in the predict/update style (public ``A``, ``B``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import ConfigError, check_array
from .fuzzy import ts_model_step

__all__ = [
    "predict_next_state",
    "prediction_error",
    "adaptation_gain",
    "update_consequents",
    "regularized_gain",
    "dead_zone",
    "EPS_FORMS",
    "DeltaSchedule",
    "GradientEstimator",
]


_TINY = np.finfo(float).tiny


def predict_next_state(alpha, A_hat, B_hat, x, u) -> np.ndarray:
    """Model prediction ``x_hat(k+1) = sum_i alpha_i (A_hat_i x + B_hat_i u)`` (eq. 12)."""
    return ts_model_step(alpha, A_hat, B_hat, x, u)


def prediction_error(x_hat_next, x_next) -> np.ndarray:
    """Prediction error ``e(k) = x_hat(k+1) - x(k+1)`` (eq. 12)."""
    return np.asarray(x_hat_next) - np.asarray(x_next)


def adaptation_gain(delta, alpha, x, u):
    """Normalized step ``eps = delta / (sum_i alpha_i^2 (x'x + u'u))`` (eq. 15).

    Returns
    -------
    eps : numpy.ndarray, shape (...)
        0 where the excitation ``x'x + u'u`` is zero (eps is undefined there: no update)
        or below the smallest normal float (eps would overflow).
    excited : numpy.ndarray of bool, shape (...)
        False where the excitation was zero.
    """
    x = np.asarray(x)
    u = np.asarray(u)
    alpha = np.asarray(alpha)
    denom = (alpha * alpha).sum(axis=-1) * ((x * x).sum(axis=-1) + (u * u).sum(axis=-1))
    # Below the smallest normal float, delta/denom overflows: treat as no excitation.
    excited = denom > _TINY
    if excited.all():
        return np.asarray(delta) / denom, excited
    eps = np.asarray(delta) / np.where(excited, denom, 1.0)
    return np.where(excited, eps, 0.0), excited


#: Forms of the step of eq. (15): ``paper`` (as printed), ``regularized`` (the
#: normalization ``1 + x'x + u'u``, beyond the paper).
EPS_FORMS = ("paper", "regularized")


def regularized_gain(delta, alpha, x, u):
    """``eps = delta / (sum_i alpha_i^2 (1 + x'x + u'u))``: eq. (15) with the usual
    regularization of normalized gradient laws (beyond the paper). Near the origin the
    paper's step grows without bound (eps reached 4.7e8 on a foreign cart-pole); this
    one stays below ``delta / sum_i alpha_i^2``, and it is always defined."""
    alpha, x, u = np.asarray(alpha), np.asarray(x), np.asarray(u)
    denom = (alpha * alpha).sum(axis=-1) * (1.0 + (x * x).sum(axis=-1) + (u * u).sum(axis=-1))
    return np.asarray(delta) / denom, np.ones(denom.shape, bool)


def dead_zone(eps, e, width):
    """No update (eps = 0) where the prediction error is inside the dead zone,
    ``max_j |e_j| <= width`` (beyond the paper: noise and unmodelled dynamics then do not
    drag the estimates). ``width`` may be per row; 0 changes nothing."""
    width = np.asarray(width, float)
    inside = (width > 0) & (np.max(np.abs(np.asarray(e)), axis=-1) <= width)
    return np.where(inside, 0.0, eps)


def update_consequents(A_hat, B_hat, eps, alpha, e, x, u):
    """Gradient step on the consequents (eqs. 13-14).

    ``A_i <- A_i - eps alpha_i e x^T`` and ``B_i <- B_i - eps alpha_i e u^T``.

    Parameters
    ----------
    A_hat : array_like, shape (..., r, n, n)
    B_hat : array_like, shape (..., r, n, m)
    eps : array_like, shape (...)
    alpha : array_like, shape (..., r)
    e, x : array_like, shape (..., n)
    u : array_like, shape (..., m)

    Returns
    -------
    A_next, B_next : numpy.ndarray
        New estimates (the inputs are not modified).
    """
    g = (np.asarray(eps)[..., None] * np.asarray(alpha))[..., :, None, None]  # (..., r, 1, 1)
    e = np.asarray(e)[..., None, :, None]  # (..., 1, n, 1)
    A_next = A_hat - g * (e * np.asarray(x)[..., None, None, :])
    B_next = B_hat - g * (e * np.asarray(u)[..., None, None, :])
    return A_next, B_next


class DeltaSchedule:
    """The adaptation gain delta(k): a constant or piecewise constant in k.

    Parameters
    ----------
    value : float or dict or callable
        A constant; a mapping ``{k_start: delta}`` (must contain 0); or a callable
        ``k -> delta``.

    Raises
    ------
    ConfigError
        A value outside the open interval (0, 2) (eq. 23).
    """

    def __init__(self, value: float | dict | Callable[[int], float]):
        if callable(value) and not isinstance(value, (int, float)):
            self._fn = value
            self._table = None
        elif isinstance(value, dict):
            if 0 not in value:
                raise ConfigError(f"a delta schedule must give the value at k=0; got steps "
                                  f"{sorted(value)}")
            self._table = sorted((int(k), float(v)) for k, v in value.items())
            for _, v in self._table:
                self._check(v)
            self._fn = None
        else:
            self._table = [(0, self._check(float(value)))]
            self._fn = None

    @staticmethod
    def _check(d: float) -> float:
        if not (0.0 < d < 2.0) or not np.isfinite(d):
            raise ConfigError(f"delta must lie in the open interval (0, 2) (eq. 23); got {d}")
        return d

    def __call__(self, k: int) -> float:
        """delta(k), checked against eq. (23)."""
        if self._fn is not None:
            return self._check(float(self._fn(k)))
        value = self._table[0][1]
        for start, v in self._table:
            if k >= start:
                value = v
        return value

    def values(self, steps: int) -> np.ndarray:
        """delta(k) for k = 0..steps-1, shape (steps,)."""
        if self._fn is not None:
            return np.array([self(k) for k in range(steps)], dtype=float)
        out = np.empty(steps)
        for start, v in self._table:
            out[min(start, steps):] = v
        return out

    def describe(self):
        """JSON-ready description."""
        if self._fn is not None:
            return {"callable": getattr(self._fn, "__name__", repr(self._fn))}
        if len(self._table) == 1:
            return self._table[0][1]
        return {str(k): v for k, v in self._table}


class GradientEstimator:
    """Online estimates of the local models ``A_hat_i``, ``B_hat_i`` (eqs. 12-15).

    Parameters
    ----------
    A0 : array_like, shape (..., r, n, n)
    B0 : array_like, shape (..., r, n, m)
        Initial estimates (copied).
    delta : float, dict or callable
        Adaptation gain, see :class:`DeltaSchedule`.

    Attributes
    ----------
    A, B : numpy.ndarray
        Current estimates.
    k : int
        Number of updates taken (the time index of the estimates).
    """

    def __init__(self, A0, B0, delta=1.0):
        A0 = check_array("A0", A0, (-1, -1, -1))
        r, n = A0.shape[-3], A0.shape[-1]
        A0 = check_array("A0", A0, (r, n, n))
        B0 = check_array("B0", B0, (r, n, -1))
        self.A = np.array(A0, dtype=float)
        self.B = np.array(B0, dtype=float)
        self.delta = delta if isinstance(delta, DeltaSchedule) else DeltaSchedule(delta)
        self.k = 0

    def predict(self, alpha, x, u) -> np.ndarray:
        """``x_hat(k+1)`` from the current estimates (eq. 12)."""
        return predict_next_state(alpha, self.A, self.B, x, u)

    def update(self, alpha, x, u, x_next):
        """One estimator step from ``x(k), u(k)`` and the measured ``x(k+1)``.

        Returns
        -------
        x_hat_next : numpy.ndarray
            The prediction made before the update.
        e : numpy.ndarray
            Prediction error (eq. 12).
        eps : numpy.ndarray
            Step taken (eq. 15), 0 where there was no excitation.
        excited : numpy.ndarray of bool
            False where x'x + u'u = 0 and no update was made.
        """
        x_hat_next = self.predict(alpha, x, u)
        e = prediction_error(x_hat_next, x_next)
        self.last_delta = self.delta(self.k)
        eps, excited = adaptation_gain(self.last_delta, alpha, x, u)
        self.A, self.B = update_consequents(self.A, self.B, eps, alpha, e, x, u)
        self.k += 1
        return x_hat_next, e, eps, excited
