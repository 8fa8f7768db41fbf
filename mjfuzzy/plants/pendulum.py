"""Inverted pendulum on a cart, paper eq. (28), explicit Euler at Te.

State ``x = [x1, x2]``: pole angle from the vertical (rad) and its rate (rad/s);
input ``u``: force on the cart (N).

Sign of the input term: the paper prints ``+ a cos(x1) u``, but its own B_i are negative,
which matches ``- a cos(x1) u`` (Wang-Tanaka; pushing the cart toward +x makes a pole
leaning toward +x fall back). The default ``input_sign = -1`` is that corrected model;
``input_sign = +1`` is the equation as printed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .base import AnalyticPlant, param_field

__all__ = ["PendulumParams", "pendulum_accel", "pendulum_transition", "PendulumPlant",
           "cartpole_terms", "cart_positions"]


@dataclass(frozen=True)
class PendulumParams:
    """Physical parameters of the cart-pole (paper §4.1)."""

    m: float = param_field(2.0, "kg", "pole mass")
    M: float = param_field(8.0, "kg", "cart mass")
    l: float = param_field(0.5, "m", "half pole length (the pole is 2l long)")  # noqa: E741
    g: float = param_field(9.8, "m/s^2", "gravity")
    input_sign: float = param_field(-1.0, "1", "sign of the a cos(x1) u term (-1 corrected, "
                                                "+1 as printed)")

    def __post_init__(self):
        for name in ("m", "M", "l", "g"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ConfigError(f"pendulum parameter {name} must be > 0; got {v}")
        if self.input_sign not in (-1.0, 1.0):
            raise ConfigError(f"input_sign must be -1 (corrected) or +1 (as printed); got "
                              f"{self.input_sign}")


def pendulum_accel(x1, x2, u, p: PendulumParams):
    """Continuous angular acceleration of eq. (28): ``(g sin x1 - ...)/(4l/3 - a m l cos^2)``."""
    a = 1.0 / (p.m + p.M)
    num = (p.g * np.sin(x1) - 0.5 * a * p.m * p.l * x2 * x2 * np.sin(2.0 * x1)
           + p.input_sign * a * np.cos(x1) * u)
    den = 4.0 * p.l / 3.0 - a * p.m * p.l * np.cos(x1) ** 2
    return num / den


def pendulum_transition(x, u, p: PendulumParams, dt: float):
    """One explicit-Euler period of eq. (28).

    Parameters
    ----------
    x : array_like, shape (..., 2)
    u : array_like, shape (..., 1)
    p : PendulumParams
    dt : float
        Te in seconds.

    Returns
    -------
    numpy.ndarray, shape (..., 2)
    """
    x1, x2 = x[..., 0], x[..., 1]
    return np.stack([x1 + dt * x2, x2 + dt * pendulum_accel(x1, x2, u[..., 0], p)], axis=-1)


class PendulumPlant(AnalyticPlant):
    """The paper's cart-pole, eq. (28) (sign per ``params.input_sign``)."""

    name = "pendulum-analytic"
    n_states = 2
    n_inputs = 1
    state_names = ("x1 angle [rad]", "x2 rate [rad/s]")
    input_names = ("u force [N]",)

    def __init__(self, params: PendulumParams | None = None, dt: float = 0.01, bounds=None):
        super().__init__(params or PendulumParams(), dt,
                         bounds=(np.pi / 2, np.inf) if bounds is None else bounds)

    transition = staticmethod(pendulum_transition)


def cartpole_terms(q, qd, p: PendulumParams):
    """The full cart-pole (cart position s, pole angle theta) in Lagrangian form.

    ``M(q) qdd + bias(q, qd) = [u, 0]`` with ``M = [[M + m, m l cos], [m l cos, 4/3 m l^2]]``
    (uniform rod: inertia m (2l)^2/12 about its COM) and
    ``bias = [-m l sin(theta) theta_dot^2, -m g l sin(theta)]``. Eliminating the cart gives
    eq. (28) with the corrected sign (``pendulum_accel``).

    Parameters
    ----------
    q, qd : array_like, shape (..., 2)
        ``[s, theta]`` and their rates.

    Returns
    -------
    M : numpy.ndarray, shape (..., 2, 2)
    bias : numpy.ndarray, shape (..., 2)
    """
    th, thd = q[..., 1], qd[..., 1]
    c, s = np.cos(th), np.sin(th)
    mlc = p.m * p.l * c
    M = np.stack([np.stack([(p.M + p.m) * np.ones_like(c), mlc], -1),
                  np.stack([mlc, 4.0 / 3.0 * p.m * p.l**2 * np.ones_like(c)], -1)], -2)
    bias = np.stack([-p.m * p.l * s * thd * thd, -p.m * p.g * p.l * s], -1)
    return M, bias


def cart_positions(x, u, params_at, dt: float) -> np.ndarray:
    """Cart position along a pendulum trajectory of the paper's model (for rendering).

    Eq. (28) leaves the cart out of the state; its motion follows from the first row of
    :func:`cartpole_terms`: ``s'' = (u - m l cos(theta) theta'' + m l sin(theta)
    theta'^2) / (M + m)``, with ``theta''`` the Euler model's own ``(x2(k+1) - x2(k))/Te``,
    integrated by explicit Euler like the model.

    Parameters
    ----------
    x : array_like, shape (N+1, 2)
    u : array_like, shape (N, 1)
    params_at : sequence of PendulumParams, length N
    dt : float

    Returns
    -------
    numpy.ndarray, shape (N+1,)
    """
    x, u = np.asarray(x), np.asarray(u)
    s = np.zeros(x.shape[0])
    v = 0.0
    for k in range(u.shape[0]):
        p = params_at[k]
        th, thd = x[k, 0], x[k, 1]
        thdd = (x[k + 1, 1] - thd) / dt
        acc = (u[k, 0] - p.m * p.l * np.cos(th) * thdd + p.m * p.l * np.sin(th) * thd**2) \
            / (p.M + p.m)
        s[k + 1] = s[k] + dt * v
        v += dt * acc
    return s
