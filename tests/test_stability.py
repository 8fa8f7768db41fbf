import numpy as np
import pytest

from mjfuzzy.ts.stability import (
    closed_loop_matrices,
    condition_22,
    condition_23,
    lambda_max,
    lyapunov_terms,
)


def test_closed_loop_matrices_by_hand(rng):
    A, B, K = rng.standard_normal((2, 3, 3)), rng.standard_normal((2, 3, 1)), \
        rng.standard_normal((2, 1, 3))
    G = closed_loop_matrices(A, B, K)
    assert G.shape == (2, 2, 3, 3)
    for i in range(2):
        for j in range(2):
            np.testing.assert_allclose(G[i, j], A[i] - B[i] @ K[j], rtol=1e-14)


def test_lambda_max_spectral_radius_and_norm():
    G = np.zeros((2, 2, 2, 2))
    G[0, 0] = [[0.5, 10.0], [0.0, 0.5]]  # rho 0.5, norm ~10
    G[0, 1] = np.diag([0.9, 0.1])
    G[1, 0] = np.diag([0.2, 0.3])
    G[1, 1] = [[0.0, -0.4], [0.4, 0.0]]  # rotation-like, rho 0.4
    rho, nrm = lambda_max(G)
    np.testing.assert_allclose(rho, [0.9, 0.4])
    assert nrm[0] == pytest.approx(np.linalg.norm(G[0, 0], 2))
    assert nrm[1] == pytest.approx(0.4)
    total, holds = condition_22(np.array([0.5, 0.5]), rho)
    assert total == pytest.approx(0.65) and holds
    total, holds = condition_22(np.array([0.5, 0.5]), nrm)
    assert not holds


def test_condition_23():
    assert condition_23(np.array([0.0, 0.5, 1.99, 2.0])).tolist() == [False, True, True, False]


def test_lyapunov_terms_by_hand():
    x = np.array([3.0, 4.0])
    A_hat = np.ones((2, 2, 2))
    A = np.zeros((2, 2, 2))
    B_hat = np.full((2, 2, 1), 2.0)
    B = np.ones((2, 2, 1))
    V1, V2, V3 = lyapunov_terms(x, A_hat, B_hat, A, B)
    assert V1 == 5.0 and V2 == 8.0 and V3 == 4.0


def test_condition_22_at_its_boundary():
    # eq. (22) is strict: sum_i alpha_i lambda_i = 1 exactly does not hold, the next float
    # below does (catches: <= for <); alpha and lambda chosen so the sum is exact in binary
    alpha = np.array([0.25, 0.75])
    for lam, expect in (([1.0, 1.0], False), ([2.5, 0.5], False),
                        ([np.nextafter(1.0, 0.0)] * 2, True), ([1.0, np.nextafter(1.0, 2)],
                                                               False)):
        total, holds = condition_22(alpha, np.array(lam))
        assert bool(holds) == expect and bool(holds) == (total < 1.0), (lam, total)
    total, holds = condition_22(alpha, np.array([1.0, 1.0]))
    assert total == 1.0 and not holds
