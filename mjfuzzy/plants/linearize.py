"""Local models as Jacobians of the discrete Te-step map (paper eq. 6).

``A_i = df/dx`` and ``B_i = df/du`` at the rule operating points ``(x_0i, u_0i)``, where
``f`` is the whole sampled transition ``x(k+1) = f(x(k), u(k))``, not the continuous
vector field.

Two differentiators, both evaluating ``f`` once on a batch of all perturbations:

* ``"complex"``: complex-step differentiation, ``Im f(x + i h e_j) / h``. Exact to machine
  precision for analytic maps written with numpy (the paper's Euler models); no
  subtractive cancellation, so ``h`` can be tiny.
* ``"central"``: centred finite differences, O(h^2), for maps that only take real input
  (a physics engine).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import ConfigError, check_array

__all__ = ["jacobians"]


def jacobians(f: Callable, x0, u0, *, method: str = "complex", h: float | None = None):
    """Jacobians of a discrete map at operating points (eq. 6).

    Parameters
    ----------
    f : callable
        ``f(x, u) -> x_next``, broadcasting over leading dimensions of ``x`` (..., n) and
        ``u`` (..., m). For ``method="complex"`` it must accept complex arrays.
    x0 : array_like, shape (..., n)
        State operating points.
    u0 : array_like, shape (..., m)
        Input operating points (broadcast against ``x0``).
    method : {"complex", "central"}
        Differentiator, see the module docstring.
    h : float, optional
        Step; defaults to 1e-20 (complex) or 1e-6 scaled by ``1 + |x|`` (central).

    Returns
    -------
    A : numpy.ndarray, shape (..., n, n)
    B : numpy.ndarray, shape (..., n, m)
    """
    x0 = np.asarray(x0, dtype=float)
    u0 = np.asarray(u0, dtype=float)
    x0 = check_array("x0", x0, (-1,))
    u0 = check_array("u0", u0, (-1,))
    n, m = x0.shape[-1], u0.shape[-1]
    batch = np.broadcast_shapes(x0.shape[:-1], u0.shape[:-1])
    z0 = np.concatenate([np.broadcast_to(x0, batch + (n,)), np.broadcast_to(u0, batch + (m,))],
                        axis=-1)  # (..., n+m)
    eye = np.eye(n + m)
    if method == "complex":
        step = 1e-20 if h is None else float(h)
        z = z0[..., None, :] + 1j * step * eye  # (..., n+m, n+m): row j perturbs variable j
        fz = np.asarray(f(z[..., :n], z[..., n:]))
        J = np.imag(fz) / step  # (..., n+m, n) : row j = df/dz_j
    elif method == "central":
        scale = (1.0 + np.abs(z0))[..., None, :] * eye
        step = 1e-6 if h is None else float(h)
        dz = step * scale
        zp = z0[..., None, :] + dz
        zm = z0[..., None, :] - dz
        both = np.concatenate([zp, zm], axis=-2)
        fz = np.asarray(f(both[..., :n], both[..., n:]))
        fp, fm = fz[..., : n + m, :], fz[..., n + m:, :]
        J = (fp - fm) / (2.0 * np.sum(dz, axis=-1, keepdims=True))
    else:
        raise ConfigError(f"method must be 'complex' or 'central'; got {method!r}")
    J = np.swapaxes(J, -1, -2)  # (..., n, n+m)
    return J[..., :n], J[..., n:]
