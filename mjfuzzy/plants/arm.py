"""Two-link planar robot arm of paper §4.2 (eq. 29), explicit Euler at Te.

State ``x = [q1, q2, qd1, qd2]`` (rad, rad/s), input ``u = [u1, u2]`` joint torques (N m).
``q = 0`` is the horizontal arm; positive q lifts (gravity enters through cos).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .base import AnalyticPlant, param_field

__all__ = ["ArmParams", "arm_terms", "arm_accel", "arm_transition", "ArmPlant"]


@dataclass(frozen=True)
class ArmParams:
    """Physical parameters of the arm (paper §4.2)."""

    m1: float = param_field(1.0, "kg", "mass of link 1")
    m2: float = param_field(1.0, "kg", "mass of link 2")
    L1: float = param_field(1.0, "m", "length of link 1")
    L2: float = param_field(1.0, "m", "length of link 2")
    Lc1: float = param_field(0.5, "m", "joint 1 to COM of link 1")
    Lc2: float = param_field(0.5, "m", "joint 2 to COM of link 2")
    I1: float = param_field(5.0, "kg m^2", "inertia of link 1 about its COM")
    I2: float = param_field(2.0, "kg m^2", "inertia of link 2 about its COM")
    g: float = param_field(9.8, "m/s^2", "gravity")

    def __post_init__(self):
        for name in ("m1", "m2", "L1", "L2", "Lc1", "Lc2", "I1", "I2"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ConfigError(f"arm parameter {name} must be > 0; got {v}")
        if not (self.g >= 0 and np.isfinite(self.g)):
            raise ConfigError(f"arm parameter g must be >= 0; got {self.g}")

    @property
    def coefficients(self):
        """``(a1, a2, a3, b1, b2)`` of §4.2."""
        a1 = (self.m1 * self.Lc1**2 + self.m2 * self.Lc2**2 + self.m2 * self.L1**2
              + self.I1 + self.I2)
        a2 = self.m2 * self.Lc2**2 + self.I2
        a3 = self.m2 * self.L1 * self.Lc2
        b1 = (self.m1 * self.Lc1 + self.m2 * self.L1) * self.g
        b2 = self.m2 * self.Lc2 * self.g
        return a1, a2, a3, b1, b2


def arm_terms(q, qd, p: ArmParams):
    """``M(q)`` and ``C(q, qd) qd + G(q)`` of eq. (29).

    Returns
    -------
    M : numpy.ndarray, shape (..., 2, 2)
    bias : numpy.ndarray, shape (..., 2)
    """
    a1, a2, a3, b1, b2 = p.coefficients
    q1, q2 = q[..., 0], q[..., 1]
    w1, w2 = qd[..., 0], qd[..., 1]
    c2, s2 = np.cos(q2), np.sin(q2)
    M11 = a1 + 2.0 * a3 * c2
    M12 = a2 + a3 * c2
    M22 = a2 * np.ones_like(c2)
    M = np.stack([np.stack([M11, M12], -1), np.stack([M12, M22], -1)], -2)
    g12 = b2 * np.cos(q1 + q2)
    bias = np.stack([a3 * s2 * (-w2 * w1 - (w1 + w2) * w2) + b1 * np.cos(q1) + g12,
                     a3 * s2 * w1 * w1 + g12], -1)
    return M, bias


def arm_accel(q, qd, u, p: ArmParams):
    """``qdd = M(q)^-1 (u - C(q, qd) qd - G(q))`` = F(x) + H(x) u of §4.2.

    Written out term by term, with the 2x2 inverse in closed form: it broadcasts, is
    complex-safe for eq. 6's complex step, and costs a third of building M and calling
    ``np.linalg.solve`` (it runs at every step of every episode). :func:`arm_terms` is
    the same model in matrix form, and the tests check that the two agree.
    """
    a1, a2, a3, b1, b2 = p.coefficients
    q1, q2 = q[..., 0], q[..., 1]
    w1, w2 = qd[..., 0], qd[..., 1]
    c2, s2 = np.cos(q2), np.sin(q2)
    g12 = b2 * np.cos(q1 + q2)
    # tau = u - C(q, qd) qd - G(q), then M^-1 tau with M = [[M11, M12], [M12, a2]]
    t1 = u[..., 0] - (a3 * s2 * (-w2 * w1 - (w1 + w2) * w2) + b1 * np.cos(q1) + g12)
    t2 = u[..., 1] - (a3 * s2 * w1 * w1 + g12)
    M11 = a1 + 2.0 * a3 * c2
    M12 = a2 + a3 * c2
    det = M11 * a2 - M12 * M12
    return np.stack([(a2 * t1 - M12 * t2) / det, (M11 * t2 - M12 * t1) / det], -1)


def arm_transition(x, u, p: ArmParams, dt: float):
    """One explicit-Euler period of the arm (§4.2's discrete equations).

    Parameters
    ----------
    x : array_like, shape (..., 4)
    u : array_like, shape (..., 2)
    p : ArmParams
    dt : float

    Returns
    -------
    numpy.ndarray, shape (..., 4)
    """
    q, qd = x[..., :2], x[..., 2:]
    return np.concatenate([q + dt * qd, qd + dt * arm_accel(q, qd, u, p)], axis=-1)


class ArmPlant(AnalyticPlant):
    """The paper's 2-link arm with explicit Euler."""

    name = "arm-analytic"
    n_states = 4
    n_inputs = 2
    state_names = ("x1 q1 [rad]", "x2 q2 [rad]", "x3 qd1 [rad/s]", "x4 qd2 [rad/s]")
    input_names = ("u1 torque [N m]", "u2 torque [N m]")

    def __init__(self, params: ArmParams | None = None, dt: float = 0.01, bounds=None):
        super().__init__(params or ArmParams(), dt,
                         bounds=(np.pi, np.pi, np.inf, np.inf) if bounds is None else bounds)

    transition = staticmethod(arm_transition)
