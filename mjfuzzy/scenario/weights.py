"""The LQR baseline's default weights: Bryson's rule, from what the scenario already says.

Bryson's rule (Franklin, Powell & Emami-Naeini, *Feedback Control of Dynamic Systems*)
weighs each state and input by the inverse square of the largest value it may take::

    Q = diag(1 / x_max_i^2),    R = diag(1 / u_max_j^2)

so that no state or input dominates the cost by its units alone. Here:

* ``x_max_i`` is the start's scale, ``max_i |x0_i|``: the deviation the settle band is
  measured against (an episode settles when every ``|x_i|`` stays within 2% of it), capped
  by state i's own divergence bound where that is smaller; 1 where x0 is 0;
* ``u_max_j`` is input j's limit (the smaller side of the scenario's limits within the
  plant's ctrlrange), measured on the affine model from ``u_eq``, the input that holds the
  origin and that the LQR's ``-K x`` moves about (a position servo held at -1.58 within
  [-3.32, 0.174] has 1.74 of room, not 0.174); for an input without a limit, the
  magnitude of the PDC law's first command from x0 on the nominal model (the effort the
  law it is compared with asks for), 1 where that is 0.

:func:`~mjfuzzy.scenario.nominal.with_weights` resolves them on a scenario (the CLI and sweeps
call it through ``with_nominal``); a scenario built in Python that has not been through
it keeps the weights it gives, identity where none (:func:`resolved_weights`). Identity
weights (the LQR of mjfuzzy 0.6 and earlier) stay available by writing them:
``[controller] Q = [1, 1, ...]``, ``R = [1, ...]``.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError

__all__ = ["bryson_scales", "bryson_weights", "resolved_weights", "check_weights"]


def bryson_scales(x0, bounds, u_lo, u_hi, u_first=None,
                  u_center=None) -> tuple[np.ndarray, np.ndarray]:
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
    u_center : array_like, shape (m,), optional
        The input the law moves about (the affine model's u_eq, which holds the origin;
        default 0): u_max is the room from it to the nearer limit, the LQR's ``-K x``
        having only that room before it is clipped. A centre outside its limits leaves
        no room: that input falls back as an unlimited one does.
    """
    x0 = np.abs(np.asarray(x0, float))
    scale = float(x0.max()) if x0.size and x0.max() > 0 else 1.0
    bounds = np.broadcast_to(np.asarray(bounds, float), x0.shape)
    x_max = np.minimum(scale, np.where(bounds > 0, bounds, np.inf))
    lo, hi = np.asarray(u_lo, float), np.asarray(u_hi, float)
    c = np.zeros(lo.shape) if u_center is None else np.asarray(u_center, float)
    with np.errstate(invalid="ignore"):  # inf - inf where a centre is not finite
        lim = np.minimum(c - lo, hi - c)
    lim = np.where(np.isfinite(c), lim, np.inf)
    first = np.zeros(lim.shape) if u_first is None else np.abs(np.asarray(u_first, float))
    fallback = np.where(np.isfinite(first) & (first > 0), first, 1.0)
    u_max = np.where(np.isfinite(lim) & (lim > 0), lim, fallback)
    return _weighable(x_max), _weighable(u_max)


def _weighable(v) -> np.ndarray:
    """``v`` where ``1 / v^2`` is a finite positive number, 1 elsewhere (a scale so small
    or large that its square under- or overflows: 1e-170 from a generated x0)."""
    with np.errstate(over="ignore", under="ignore", divide="ignore"):
        w = 1.0 / np.square(v)
    return np.where(np.isfinite(w) & (w > 0), v, 1.0)


def bryson_weights(x0, bounds, u_lo, u_hi, u_first=None,
                   u_center=None) -> tuple[np.ndarray, np.ndarray]:
    """``(Q, R)`` of Bryson's rule: ``diag(1 / x_max^2)``, ``diag(1 / u_max^2)``
    (:func:`bryson_scales`)."""
    x_max, u_max = bryson_scales(x0, bounds, u_lo, u_hi, u_first, u_center)
    return np.diag(1.0 / x_max ** 2), np.diag(1.0 / u_max ** 2)


def resolved_weights(scenario, n: int, m: int) -> tuple:
    """``(Q, R)`` as arrays: the scenario's, identity for one it lacks. A scenario the CLI
    or a sweep runs has been through :func:`~mjfuzzy.scenario.nominal.with_weights` (Bryson's
    rule, fixed before x0 is perturbed); one a Python caller builds keeps what it gives,
    so that a batch and the separate runs of its episodes (whose x0 differ) have the same
    gains. Call ``with_nominal(scenario, plant)`` for Bryson's rule."""
    return check_weights(scenario.lqr_Q, scenario.lqr_R, n, m)


def check_weights(Q, R, n: int, m: int, where: str = "[controller]") -> tuple:
    """Q (n x n, symmetric, positive semidefinite) and R (m x m, symmetric, positive
    definite) as arrays; a list of n (m) numbers is a diagonal; None is the identity.

    Raises
    ------
    ConfigError
        Wrong shape, not finite, not symmetric, Q not positive semidefinite, R not
        positive definite.
    """
    out = []
    for name, value, size, strict in (("Q", Q, n, False), ("R", R, m, True)):
        if value is None:
            out.append(np.eye(size))
            continue
        try:
            a = np.asarray(value, float)
        except (TypeError, ValueError):
            raise ConfigError(f"{where} {name} must be numbers: a {size}x{size} matrix or "
                              f"{size} diagonal entries; got {value!r}") from None
        if a.shape == (size,):
            a = np.diag(a)
        if a.shape != (size, size) or not np.isfinite(a).all():
            raise ConfigError(f"{where} {name} must be a finite {size}x{size} matrix (or "
                              f"{size} diagonal entries); got shape {a.shape}")
        if not np.allclose(a, a.T, rtol=0, atol=1e-12 * (1 + np.abs(a).max())):
            raise ConfigError(f"{where} {name} must be symmetric; got {a.tolist()}")
        low = float(np.linalg.eigvalsh(a).min())
        if (strict and low <= 0) or (not strict and low < -1e-12 * (1 + np.abs(a).max())):
            what = "positive definite" if strict else "positive semidefinite"
            raise ConfigError(f"{where} {name} must be {what}; its smallest eigenvalue is "
                              f"{low:.3g}")
        out.append(a)
    return tuple(out)
