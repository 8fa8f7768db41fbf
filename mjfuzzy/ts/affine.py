"""The affine T-S model and its PDC offset (beyond the paper, ``--model affine``).

Local models ``x(k+1) = A_i x + B_i u + d_i``: the offset d_i is what the paper's linear
form drops, e.g. gravity at a configuration that is not an equilibrium (the arm at
q = 0, which is horizontal). The same normalized gradient law (eqs. 13-15) runs on the
extended regressor ``[x; u; 1]``:

* ``x_hat(k+1) = sum_i alpha_i (A_i y + B_i u + d_i)``;
* ``eps = delta / (sum_i alpha_i^2 (y'y + u'u + 1))``;
* ``d_i <- d_i - eps alpha_i e`` beside the updates of A_i and B_i.

The PDC law gains, per rule, the input that makes the rule's model hold the origin,
``u0_i = argmin ||B_i u0 + d_i||`` (least squares: B_i is n x m), and becomes
``u = sum_i alpha_i (-K_i y + u0_i)``. The residual ``||B_i u0_i + d_i||`` is what no
input can cancel (zero when d_i lies in the range of B_i, as gravity does for the arm).
"""

from __future__ import annotations

import numpy as np

__all__ = ["predict_offsets", "affine_gain", "update_offsets", "offset_inputs",
           "local_offsets", "MODELS"]

#: ``linear``: the paper's T-S model; ``affine``: with the offsets d_i.
MODELS = ("linear", "affine")

_TINY = np.finfo(float).tiny


def predict_offsets(alpha, d_hat) -> np.ndarray:
    """``sum_i alpha_i d_i``: what the offsets add to the prediction (eq. 12, affine)."""
    return np.einsum("...i,...ij->...j", np.asarray(alpha), np.asarray(d_hat))


def affine_gain(delta, alpha, x, u):
    """Eq. (15) on the regressor [x; u; 1]: ``delta / (sum alpha_i^2 (x'x + u'u + 1))``.

    The ``+ 1`` is the offset's regressor; the step is never undefined (always excited).
    """
    alpha, x, u = np.asarray(alpha), np.asarray(x), np.asarray(u)
    denom = (alpha * alpha).sum(axis=-1) * ((x * x).sum(axis=-1) + (u * u).sum(axis=-1) + 1.0)
    return np.asarray(delta) / np.maximum(denom, _TINY), np.ones(denom.shape, bool)


def update_offsets(d_hat, eps, alpha, e) -> np.ndarray:
    """``d_i <- d_i - eps alpha_i e`` (the gradient step on the offsets)."""
    g = np.asarray(eps)[..., None] * np.asarray(alpha)  # (..., r)
    return np.asarray(d_hat) - g[..., :, None] * np.asarray(e)[..., None, :]


def offset_inputs(B_hat, d_hat):
    """``u0_i = -B_i^+ d_i`` and the residual ``||B_i u0_i + d_i||`` per rule.

    Parameters
    ----------
    B_hat : array_like, shape (..., r, n, m)
    d_hat : array_like, shape (..., r, n)

    Returns
    -------
    u0 : numpy.ndarray, shape (..., r, m)
    residual : numpy.ndarray, shape (..., r)
    """
    B, d = np.asarray(B_hat, float), np.asarray(d_hat, float)
    u0 = -np.einsum("...mn,...n->...m", np.linalg.pinv(B), d)
    res = np.linalg.norm(np.einsum("...nm,...m->...n", B, u0) + d, axis=-1)
    return u0, res


def local_offsets(f, A, B, x_ops, u_ops) -> np.ndarray:
    """``d_i = f(x_i, u_i) - A_i x_i - B_i u_i``: the offset of each local model at its
    operating point, from the one-period map ``f`` (shape (r, n))."""
    x_ops, u_ops = np.asarray(x_ops, float), np.asarray(u_ops, float)
    fx = np.asarray(f(x_ops, u_ops), float)
    return fx - np.einsum("rij,rj->ri", A, x_ops) - np.einsum("rij,rj->ri", B, u_ops)
