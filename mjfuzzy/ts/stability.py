"""Stability monitor: the quantities of the paper's theorem (eqs. 10, 18-25).

The paper's condition (22) uses ``lambda_i,max``, "the maximum eigenvalues of the
estimates of G_ij", while its proof bounds ``||G_ij||``. The two differ (the spectral
radius does not bound the norm), so both are computed: ``rho`` (max over j of the spectral
radius of G_ij) and ``norm`` (max over j of the 2-norm). All functions broadcast over
leading dimensions, so a whole trajectory is monitored in one call.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "closed_loop_matrices",
    "lambda_max",
    "condition_22",
    "condition_23",
    "lyapunov_terms",
]


def closed_loop_matrices(A, B, K) -> np.ndarray:
    """``G_ij = A_i - B_i K_j`` (eq. 10).

    Parameters
    ----------
    A : array_like, shape (..., r, n, n)
    B : array_like, shape (..., r, n, m)
    K : array_like, shape (..., r, m, n)

    Returns
    -------
    numpy.ndarray, shape (..., r, r, n, n)
        ``G[..., i, j]``.
    """
    A = np.asarray(A)
    BK = np.matmul(np.asarray(B)[..., :, None, :, :], np.asarray(K)[..., None, :, :, :])
    return A[..., :, None, :, :] - BK


def lambda_max(G):
    """``lambda_i,max`` over j of ``G_ij`` (eqs. 22, 25), as spectral radius and 2-norm.

    Parameters
    ----------
    G : array_like, shape (..., r, r, n, n)

    Returns
    -------
    rho : numpy.ndarray, shape (..., r)
        ``max_j max |eig(G_ij)|``.
    norm : numpy.ndarray, shape (..., r)
        ``max_j ||G_ij||_2``.
    """
    G = np.asarray(G)
    finite = np.all(np.isfinite(G), axis=(-2, -1))
    Gs = np.where(finite[..., None, None], G, 0.0)
    rho = np.abs(np.linalg.eigvals(Gs)).max(axis=-1)
    # ||G||_2 = sqrt(largest eigenvalue of G^T G): eigvalsh is ~40% cheaper than the SVD
    # behind np.linalg.norm(ord=2) on a whole trajectory of small matrices.
    nrm = np.sqrt(np.maximum(np.linalg.eigvalsh(np.swapaxes(Gs, -1, -2) @ Gs)[..., -1], 0.0))
    rho = np.where(finite, rho, np.nan).max(axis=-1)
    nrm = np.where(finite, nrm, np.nan).max(axis=-1)
    return rho, nrm


def condition_22(alpha, lam):
    """``sum_i alpha_i lambda_i,max`` and whether it is < 1 (eq. 22).

    Returns
    -------
    total : numpy.ndarray, shape (...)
    holds : numpy.ndarray of bool, shape (...)
    """
    total = np.sum(np.asarray(alpha) * np.asarray(lam), axis=-1)
    return total, total < 1.0


def condition_23(delta):
    """Whether ``0 < delta < 2`` (eq. 23)."""
    delta = np.asarray(delta)
    return (delta > 0.0) & (delta < 2.0)


def lyapunov_terms(x, A_hat, B_hat, A_true, B_true):
    """``V = V1 + V2 + V3`` (eqs. 18-21).

    ``V1 = ||x||``, ``V2 = sum_i tr(A~_i^T A~_i)``, ``V3 = sum_i tr(B~_i^T B~_i)``, with
    ``A~ = A_hat - A`` and ``B~ = B_hat - B`` (eqs. 16-17) measured against the plant's
    own local models ``A``, ``B`` at the rule operating points.

    Returns
    -------
    V1, V2, V3 : numpy.ndarray, shape (...)
    """
    V1 = np.linalg.norm(np.asarray(x), axis=-1)
    dA = np.asarray(A_hat) - np.asarray(A_true)
    dB = np.asarray(B_hat) - np.asarray(B_true)
    V2 = np.sum(dA * dA, axis=(-3, -2, -1))  # tr(X^T X) = squared Frobenius norm
    V3 = np.sum(dB * dB, axis=(-3, -2, -1))
    return V1, V2, V3
