import numpy as np
import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.ts.membership import (
    Complement,
    Gaussian,
    Sigmoid,
    SigmoidBand,
    Trapezoidal,
    Triangular,
)


def test_gaussian_values():
    g = Gaussian(1.0, 2.0)
    assert g(1.0) == 1.0
    assert g(3.0) == pytest.approx(np.exp(-0.5))


def test_sigmoid_and_complement_pair_sum_to_one():
    s = Sigmoid(0.0, 4.0)
    z = np.linspace(-3, 3, 13)
    assert s(0.0) == pytest.approx(0.5)
    np.testing.assert_allclose(s(z) + Complement(s)(z), 1.0)
    assert s(1.0) == pytest.approx(1 / (1 + np.exp(-4.0)))


def test_sigmoid_band_wang_tanaka_values():
    b = SigmoidBand(-np.pi / 4, np.pi / 4, 7.0)
    sig = lambda s: 1 / (1 + np.exp(-s))  # noqa: E731
    z = 0.3
    want = sig(7 * (z + np.pi / 4)) * (1 - sig(7 * (z - np.pi / 4)))
    assert b(z) == pytest.approx(want)
    assert b(0.0) > 0.99 and b(np.deg2rad(88)) < 0.01


def test_triangular_and_trapezoidal():
    t = Triangular(0.0, 1.0, 3.0)
    np.testing.assert_allclose(t([-1, 0, 0.5, 1, 2, 3, 4]), [0, 0, 0.5, 1, 0.5, 0, 0])
    tr = Trapezoidal(0.0, 1.0, 2.0, 4.0)
    np.testing.assert_allclose(tr([0.5, 1.5, 3.0, 5.0]), [0.5, 1.0, 0.5, 0.0])
    open_left = Trapezoidal(-np.inf, -np.inf, 0.0, 1.0)
    np.testing.assert_allclose(open_left([-100.0, 0.0, 0.5, 2.0]), [1.0, 1.0, 0.5, 0.0])


def test_broadcasts_over_batches(rng):
    z = rng.standard_normal((3, 5))
    for mf in (Gaussian(0, 1), Sigmoid(0, 2), SigmoidBand(-1, 1, 3), Triangular(-1, 0, 1)):
        out = mf(z)
        assert out.shape == (3, 5)
        assert np.all((out >= 0) & (out <= 1))


@pytest.mark.parametrize("make", [lambda: Gaussian(0, 0), lambda: Sigmoid(0, 0),
                                  lambda: SigmoidBand(1, 0, 1), lambda: Triangular(2, 1, 0),
                                  lambda: Trapezoidal(0, 2, 1, 3)])
def test_bad_parameters(make):
    with pytest.raises(ConfigError):
        make()
