import numpy as np
import pytest

from mjfuzzy.plants import ArmParams, PendulumParams
from mjfuzzy.plants.arm import arm_terms, arm_transition
from mjfuzzy.plants.linearize import jacobians
from mjfuzzy.plants.pendulum import pendulum_transition

TE = 0.01


def test_pendulum_jacobian_at_origin_matches_notes():
    p = PendulumParams()
    A, B = jacobians(lambda x, u: pendulum_transition(x, u, p, TE), np.zeros(2), np.zeros(1))
    # eq. (28) at x = 0, u = 0: x2' = (g x1 - a u) / (l (4/3 - a m)), a = 1 / (m + M)
    m, M, half, g = 2.0, 8.0, 0.5, 9.8  # half = l, the half length
    a = 1.0 / (m + M)
    den = half * (4.0 / 3.0 - a * m)
    np.testing.assert_allclose(A, [[1, TE], [TE * g / den, 1]], rtol=1e-14)
    np.testing.assert_allclose(B, [[0], [-TE * a / den]], rtol=1e-14)


def test_pendulum_jacobian_general_point_by_hand():
    p = PendulumParams()
    x1, x2, u = 0.4, -0.7, 12.0
    a = 1 / (p.m + p.M)
    num = p.g * np.sin(x1) - 0.5 * a * p.m * p.l * x2**2 * np.sin(2 * x1) - a * np.cos(x1) * u
    den = 4 * p.l / 3 - a * p.m * p.l * np.cos(x1) ** 2
    dnum = p.g * np.cos(x1) - a * p.m * p.l * x2**2 * np.cos(2 * x1) + a * np.sin(x1) * u
    dden = 2 * a * p.m * p.l * np.cos(x1) * np.sin(x1)
    want_A = [[1, TE], [TE * (dnum * den - num * dden) / den**2,
                        1 + TE * (-a * p.m * p.l * x2 * np.sin(2 * x1)) / den]]
    want_B = [[0], [-TE * a * np.cos(x1) / den]]
    A, B = jacobians(lambda x, u: pendulum_transition(x, u, p, TE), [x1, x2], [u])
    np.testing.assert_allclose(A, want_A, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(B, want_B, rtol=1e-13, atol=1e-16)


def test_arm_input_jacobian_is_te_times_inverse_mass_matrix(rng):
    p = ArmParams()
    x = np.array([0.3, -0.5, 0.2, 0.1])
    _, B = jacobians(lambda x, u: arm_transition(x, u, p, TE), x, np.zeros(2))
    M, _ = arm_terms(x[:2], x[2:], p)
    np.testing.assert_allclose(B[:2], 0.0, atol=1e-18)
    np.testing.assert_allclose(B[2:], TE * np.linalg.inv(M), rtol=1e-13)


def test_complex_step_agrees_with_central_differences_in_batch(rng):
    p = ArmParams()
    X = rng.uniform(-1, 1, (5, 4))
    U = rng.uniform(-10, 10, (5, 2))
    f = lambda x, u: arm_transition(x, u, p, TE)  # noqa: E731
    A, B = jacobians(f, X, U)
    Ac, Bc = jacobians(f, X, U, method="central")
    assert A.shape == (5, 4, 4) and B.shape == (5, 4, 2)
    np.testing.assert_allclose(A, Ac, atol=1e-8)
    np.testing.assert_allclose(B, Bc, atol=1e-10)
    for i in range(5):
        np.testing.assert_allclose(jacobians(f, X[i], U[i])[0], A[i], rtol=0, atol=1e-15)


def test_unknown_method():
    with pytest.raises(ValueError, match="complex"):
        jacobians(lambda x, u: x, np.zeros(2), np.zeros(1), method="forward")
