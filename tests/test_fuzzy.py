import numpy as np
import pytest

from mjfuzzy.errors import ConfigError, ShapeError
from mjfuzzy.ts.fuzzy import FuzzySet, RuleBase, normalized_weights, rule_weights, ts_model_step
from mjfuzzy.ts.membership import Complement, Gaussian, Triangular


def _arm_like():
    near = Gaussian(0.0, 0.5)
    sets = (FuzzySet("Z", near, 0.0), FuzzySet("L", Complement(near), 0.8))
    return RuleBase.grid(4, (0, 1), (sets, sets)), near


def test_product_tnorm_by_hand():
    rb, near = _arm_like()
    x = np.array([0.2, -0.4, 1.0, 2.0])
    m1, m2 = near(0.2), near(-0.4)
    want = [m1 * m2, m1 * (1 - m2), (1 - m1) * m2, (1 - m1) * (1 - m2)]  # grid order
    np.testing.assert_allclose(rule_weights(rb, x), want)
    alpha, vanished = rb.alpha(x)
    np.testing.assert_allclose(alpha, np.array(want) / np.sum(want))
    assert not vanished


def test_explicit_rule_list_and_operating_points():
    _, near = _arm_like()
    sets = (FuzzySet("Z", near, 0.0), FuzzySet("L", Complement(near), 0.8))
    rb = RuleBase(4, (0, 1), (sets, sets), ((0, 0), (1, 1)))
    assert rb.n_rules == 2
    np.testing.assert_allclose(rb.operating_points(), [[0, 0, 0, 0], [0.8, 0.8, 0, 0]])
    assert rb.labels()[1] == "x1 is L and x2 is L"


def test_alpha_sums_to_one_and_batch_equals_loop(rng):
    rb, _ = _arm_like()
    X = rng.uniform(-2, 2, (7, 3, 4))
    alpha, _ = rb.alpha(X)
    np.testing.assert_allclose(alpha.sum(-1), 1.0)
    for idx in np.ndindex(7, 3):
        np.testing.assert_allclose(alpha[idx], rb.alpha(X[idx])[0], rtol=0, atol=0)


def test_vanished_weights_fall_back_to_uniform():
    t = Triangular(-1, 0, 1)
    sets = (FuzzySet("a", t, 0.0), FuzzySet("b", Triangular(0, 1, 2), 1.0))
    rb = RuleBase(1, (0,), (sets,), ((0,), (1,)))
    alpha, vanished = rb.alpha(np.array([[5.0], [0.5]]))
    np.testing.assert_allclose(alpha, [[0.5, 0.5], [0.5, 0.5]])
    assert vanished.tolist() == [True, False]
    assert np.all(np.isfinite(normalized_weights(np.zeros(3))[0]))


def test_ts_model_step_by_hand():
    A = np.array([[[1.0, 2.0], [0.0, 1.0]], [[0.5, 0.0], [1.0, 1.0]]])
    B = np.array([[[0.0], [1.0]], [[1.0], [0.0]]])
    x, u, alpha = np.array([1.0, 2.0]), np.array([3.0]), np.array([0.25, 0.75])
    want = 0.25 * (A[0] @ x + B[0] @ u) + 0.75 * (A[1] @ x + B[1] @ u)
    np.testing.assert_allclose(ts_model_step(alpha, A, B, x, u), want)


def test_bad_rule_bases():
    rb, near = _arm_like()
    sets = (FuzzySet("Z", near, 0.0),)
    with pytest.raises(ConfigError):
        RuleBase(2, (5,), (sets,), ((0,),))
    with pytest.raises(ConfigError):
        RuleBase(2, (0,), (sets,), ((3,),))
    with pytest.raises(ShapeError, match=r"\(\.\.\., 4\)"):
        rb.weights(np.zeros(3))
