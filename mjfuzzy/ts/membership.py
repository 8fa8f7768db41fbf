"""Membership functions mu(z) of the fuzzy sets M_ij (paper eq. 5, w_i = prod_j mu_ij).

The paper never gives its membership functions, so mjfuzzy offers the usual
shapes. Each is a frozen dataclass, callable on an array of any shape (broadcasting), and
returns degrees in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = [
    "MembershipFunction",
    "Gaussian",
    "Sigmoid",
    "SigmoidBand",
    "Triangular",
    "Trapezoidal",
    "Complement",
]


def _sigmoid(s):
    # tanh form: no overflow warning for large |s|, exact at s = 0.
    return 0.5 * (1.0 + np.tanh(0.5 * s))


class MembershipFunction:
    """Base class: ``mf(z)`` returns the membership degree of ``z``."""

    def __call__(self, z):  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> dict:
        """Return a JSON-ready description (type and parameters)."""
        d = {"type": type(self).__name__}
        for k, v in self.__dict__.items():
            d[k] = v.describe() if isinstance(v, MembershipFunction) else v
        return d


@dataclass(frozen=True)
class Gaussian(MembershipFunction):
    """``exp(-(z - center)^2 / (2 sigma^2))``."""

    center: float
    sigma: float

    def __post_init__(self):
        if not self.sigma > 0:
            raise ConfigError(f"Gaussian sigma must be > 0; got {self.sigma}")

    def __call__(self, z):
        d = (np.asarray(z) - self.center) / self.sigma
        return np.exp(-0.5 * d * d)


@dataclass(frozen=True)
class Sigmoid(MembershipFunction):
    """``1 / (1 + exp(-slope (z - center)))``; a negative slope gives the falling side."""

    center: float
    slope: float

    def __post_init__(self):
        if self.slope == 0:
            raise ConfigError("Sigmoid slope must be nonzero; got 0")

    def __call__(self, z):
        return _sigmoid(self.slope * (np.asarray(z) - self.center))


@dataclass(frozen=True)
class SigmoidBand(MembershipFunction):
    """A band made of a rising and a falling sigmoid: "z is about (low + high)/2".

    ``sigma(slope (z - low)) * (1 - sigma(slope (z - high)))``, the Wang-Tanaka
    cart-pole set "x1 is about 0" with low = -pi/4, high = pi/4, slope = 7.
    """

    low: float
    high: float
    slope: float

    def __post_init__(self):
        if not self.high > self.low:
            raise ConfigError(f"SigmoidBand needs high > low; got low={self.low}, high={self.high}")
        if not self.slope > 0:
            raise ConfigError(f"SigmoidBand slope must be > 0; got {self.slope}")

    def __call__(self, z):
        z = np.asarray(z)
        rise = _sigmoid(self.slope * (z - self.low))
        return rise * (1.0 - _sigmoid(self.slope * (z - self.high)))


@dataclass(frozen=True)
class Triangular(MembershipFunction):
    """Triangle with feet ``a``, ``c`` and peak ``b`` (a <= b <= c, a < c)."""

    a: float
    b: float
    c: float

    def __post_init__(self):
        if not (self.a <= self.b <= self.c and self.a < self.c):
            raise ConfigError(f"Triangular needs a <= b <= c and a < c; got {self.a}, {self.b}, "
                              f"{self.c}")

    def __call__(self, z):
        z = np.asarray(z, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(self.b > self.a, (z - self.a) / (self.b - self.a), 1.0)
            down = np.where(self.c > self.b, (self.c - z) / (self.c - self.b), 1.0)
        return np.clip(np.minimum(up, down), 0.0, 1.0)


@dataclass(frozen=True)
class Trapezoidal(MembershipFunction):
    """Trapezoid with feet ``a``, ``d`` and shoulders ``b``, ``c`` (a <= b <= c <= d).

    Infinite feet make open shoulders: ``Trapezoidal(-inf, -inf, 0, 1)`` is 1 for z <= 0.
    """

    a: float
    b: float
    c: float
    d: float

    def __post_init__(self):
        if not (self.a <= self.b <= self.c <= self.d):
            raise ConfigError(f"Trapezoidal needs a <= b <= c <= d; got {self.a}, {self.b}, "
                              f"{self.c}, {self.d}")

    def __call__(self, z):
        z = np.asarray(z, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(self.b > self.a, (z - self.a) / (self.b - self.a), 1.0)
            down = np.where(self.d > self.c, (self.d - z) / (self.d - self.c), 1.0)
        up = np.where(np.isfinite(up), up, 1.0)
        down = np.where(np.isfinite(down), down, 1.0)
        return np.clip(np.minimum(up, down), 0.0, 1.0)


@dataclass(frozen=True)
class Complement(MembershipFunction):
    """``1 - of(z)``: the other half of a complementary pair."""

    of: MembershipFunction

    def __call__(self, z):
        return 1.0 - self.of(z)
