import numpy as np

from mjfuzzy.ts.pdc import pdc_control, saturate


def test_pdc_by_hand():
    K = np.array([[[1.0, 2.0]], [[3.0, -1.0]]])  # (r=2, m=1, n=2)
    alpha = np.array([0.25, 0.75])
    x = np.array([2.0, 1.0])
    # u = -(0.25 * (2 + 2) + 0.75 * (6 - 1)) = -(1 + 3.75)
    np.testing.assert_allclose(pdc_control(alpha, K, x), [-4.75])


def test_pdc_batch_equals_loop(rng):
    K = rng.standard_normal((5, 3, 2, 4))
    alpha = rng.dirichlet(np.ones(3), 5)
    x = rng.standard_normal((5, 4))
    u = pdc_control(alpha, K, x)
    for b in range(5):
        want = -sum(alpha[b, i] * K[b, i] @ x[b] for i in range(3))
        np.testing.assert_allclose(u[b], want, rtol=1e-14)


def test_saturation():
    np.testing.assert_array_equal(saturate(np.array([-5.0, 0.5, 9.0]), 1.0), [-1.0, 0.5, 1.0])
    np.testing.assert_array_equal(saturate(np.array([-5.0, 9.0]), [2.0, 3.0]), [-2.0, 3.0])
    np.testing.assert_array_equal(saturate(np.array([1e6]), None), [1e6])
