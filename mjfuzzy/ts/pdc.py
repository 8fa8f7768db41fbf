"""Parallel distributed compensation (paper eqs. 7-8)."""

from __future__ import annotations

import numpy as np

__all__ = ["pdc_control", "saturate"]


def pdc_control(alpha, K, x) -> np.ndarray:
    """PDC law ``u = -sum_i alpha_i K_i x`` (eq. 8).

    Parameters
    ----------
    alpha : array_like, shape (..., r)
    K : array_like, shape (..., r, m, n)
    x : array_like, shape (..., n)

    Returns
    -------
    numpy.ndarray, shape (..., m)
    """
    alpha, K, x = np.asarray(alpha), np.asarray(K), np.asarray(x)
    if alpha.ndim == 1 and K.ndim == 3:  # one episode: a single BLAS call per product
        r, m, n = K.shape
        return -((alpha @ K.reshape(r, m * n)).reshape(m, n) @ x)
    Kbar = np.sum(alpha[..., :, None, None] * K, axis=-3)  # (..., m, n)
    return -np.matmul(Kbar, x[..., :, None])[..., 0]


def saturate(u, u_max):
    """Clip each input to ``[-u_max, u_max]`` (actuator limit; ``None`` = no limit)."""
    if u_max is None:
        return np.asarray(u)
    return np.clip(u, -np.asarray(u_max), np.asarray(u_max))
