import numpy as np
import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.ts.estimator import (
    DeltaSchedule,
    GradientEstimator,
    adaptation_gain,
    predict_next_state,
    prediction_error,
    update_consequents,
)
from mjfuzzy.ts.fuzzy import FuzzySet, RuleBase, ts_model_step
from mjfuzzy.ts.membership import Complement, Sigmoid


def test_one_update_by_hand():
    A = np.array([[[1.0, 0.0], [0.0, 1.0]], [[2.0, 0.0], [0.0, 2.0]]])
    B = np.array([[[0.0], [1.0]], [[0.0], [2.0]]])
    alpha = np.array([0.5, 0.5])
    x, u, x_next = np.array([1.0, 1.0]), np.array([1.0]), np.array([1.0, 2.0])
    x_hat = predict_next_state(alpha, A, B, x, u)  # 0.5*[1, 2] + 0.5*[2, 4] = [1.5, 3]
    np.testing.assert_allclose(x_hat, [1.5, 3.0])
    e = prediction_error(x_hat, x_next)
    np.testing.assert_allclose(e, [0.5, 1.0])
    eps, excited = adaptation_gain(1.0, alpha, x, u)  # 1 / (0.5 * 3)
    assert excited and eps == pytest.approx(1 / 1.5)
    A1, B1 = update_consequents(A, B, eps, alpha, e, x, u)
    g = eps * 0.5
    np.testing.assert_allclose(A1[0], A[0] - g * np.outer(e, x))
    np.testing.assert_allclose(B1[1], B[1] - g * np.outer(e, u))
    np.testing.assert_allclose(A, [[[1, 0], [0, 1]], [[2, 0], [0, 2]]])  # inputs untouched


def test_zero_excitation_makes_no_update():
    est = GradientEstimator(np.ones((2, 2, 2)), np.ones((2, 2, 1)), delta=1.0)
    _, e, eps, excited = est.update(np.array([0.5, 0.5]), np.zeros(2), np.zeros(1),
                                    np.array([0.1, 0.0]))
    assert not excited and eps == 0.0
    np.testing.assert_array_equal(est.A, 1.0)
    np.testing.assert_array_equal(est.B, 1.0)
    # subnormal excitation would overflow eps: also no update, and no NaN
    _, _, eps, excited = est.update(np.array([0.5, 0.5]), np.array([1e-160, 0]), np.zeros(1),
                                    np.zeros(2))
    assert not excited and np.all(np.isfinite(est.A))


@pytest.mark.parametrize("bad", [0.0, 2.0, -0.5, 2.5, float("nan")])
def test_delta_outside_open_interval_rejected(bad):
    with pytest.raises(ConfigError, match=r"\(0, 2\)"):
        GradientEstimator(np.ones((1, 1, 1)), np.ones((1, 1, 1)), delta=bad)


def test_delta_schedule():
    d = DeltaSchedule({0: 1.5, 100: 0.5})
    assert d(0) == 1.5 and d(99) == 1.5 and d(100) == 0.5 and d(10_000) == 0.5
    with pytest.raises(ConfigError):
        DeltaSchedule({10: 1.0})
    with pytest.raises(ConfigError):
        DeltaSchedule(lambda k: 3.0)(0)
    assert DeltaSchedule(lambda k: 1.0 / (1 + k))(3) == 0.25


def _ts_plant():
    s = Sigmoid(0.0, 3.0)
    sets = (FuzzySet("neg", Complement(s), -1.0), FuzzySet("pos", s, 1.0))
    rules = RuleBase(2, (0,), (sets,), ((0,), (1,)))
    A = np.array([[[0.9, 0.1], [-0.2, 0.8]], [[1.0, -0.3], [0.4, 0.7]]])
    B = np.array([[[0.0], [0.5]], [[0.2], [-0.4]]])
    return rules, A, B


def test_estimator_converges_on_a_ts_plant_under_persistent_excitation(rng):
    rules, A, B = _ts_plant()
    est = GradientEstimator(np.zeros_like(A) + np.eye(2), np.zeros_like(B), delta=1.0)
    for _ in range(4000):
        x = rng.uniform(-3, 3, 2)
        u = rng.uniform(-1, 1, 1)
        alpha, _ = rules.alpha(x)
        est.update(alpha, x, u, ts_model_step(alpha, A, B, x, u))
    np.testing.assert_allclose(est.A, A, atol=1e-6)
    np.testing.assert_allclose(est.B, B, atol=1e-6)


@pytest.mark.parametrize("delta", [0.05, 1.0, 1.95])
def test_v2_plus_v3_never_increases_on_a_ts_plant(rng, delta):
    rules, A, B = _ts_plant()
    est = GradientEstimator(A + rng.normal(0, 0.5, A.shape), B + rng.normal(0, 0.5, B.shape),
                            delta=delta)
    v = [np.sum((est.A - A) ** 2) + np.sum((est.B - B) ** 2)]
    for _ in range(300):
        x, u = rng.uniform(-3, 3, 2), rng.uniform(-1, 1, 1)
        alpha, _ = rules.alpha(x)
        est.update(alpha, x, u, ts_model_step(alpha, A, B, x, u))
        v.append(np.sum((est.A - A) ** 2) + np.sum((est.B - B) ** 2))
    dv = np.diff(v)
    assert np.all(dv <= 1e-12 * np.asarray(v[:-1]))
    assert v[-1] < 0.5 * v[0]


def test_batch_update_equals_loop(rng):
    rules, A, B = _ts_plant()
    A0 = A + rng.normal(0, 0.3, (6,) + A.shape)
    B0 = B + rng.normal(0, 0.3, (6,) + B.shape)
    X, U = rng.uniform(-2, 2, (6, 2)), rng.uniform(-1, 1, (6, 1))
    alpha, _ = rules.alpha(X)
    Xn = ts_model_step(alpha, A, B, X, U)
    batch = GradientEstimator(A0, B0, 0.7)
    batch.update(alpha, X, U, Xn)
    for i in range(6):
        one = GradientEstimator(A0[i], B0[i], 0.7)
        one.update(alpha[i], X[i], U[i], Xn[i])
        np.testing.assert_allclose(batch.A[i], one.A, rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(batch.B[i], one.B, rtol=1e-15, atol=1e-15)


def test_regularized_step_and_dead_zone_beyond_the_paper():
    from mjfuzzy.ts.estimator import dead_zone, regularized_gain

    alpha, x, u = np.array([0.6, 0.4]), np.array([1e-9, 0.0]), np.array([0.0])
    # by hand: delta / (sum alpha^2 (1 + x'x + u'u)); near the origin bounded by
    # delta / sum alpha^2, where the paper's step is ~1e18
    eps, ok = regularized_gain(1.0, alpha, x, u)
    assert eps == pytest.approx(1.0 / (0.52 * (1 + 1e-18))) and ok
    paper, _ = adaptation_gain(1.0, alpha, x, u)
    assert paper > 1e17
    e = np.array([[1e-5, -2e-5], [1e-3, 0.0]])
    np.testing.assert_array_equal(dead_zone(np.array([2.0, 3.0]), e, 1e-4), [0.0, 3.0])
    np.testing.assert_array_equal(dead_zone(np.array([2.0, 3.0]), e, 0.0), [2.0, 3.0])


def test_robust_forms_in_the_loop():
    from mjfuzzy.loop.simulate import simulate
    from mjfuzzy.scenario.registry import get_scenario

    sc = get_scenario("pendulum")
    paper = simulate(sc)
    reg = simulate(sc.replace(eps_form="regularized"))
    zone = simulate(sc.replace(dead_zone=1e-4))
    assert paper.eps.max() > 1e30  # eq. (15) as printed near the origin
    bound = 1.0 / np.min(np.sum(reg.alpha**2, axis=1))
    assert reg.eps.max() <= bound * (1 + 1e-12)
    inside = np.max(np.abs(zone.e), axis=1) <= 1e-4
    assert inside.sum() > 100 and np.all(zone.eps[inside] == 0)
    np.testing.assert_array_equal(zone.A_hat[1:][inside], zone.A_hat[:-1][inside])
    for tr in (reg, zone):
        assert tr.metrics()["outcome"] == "settled"
    assert reg.config["eps_form"] == "regularized" and zone.config["dead_zone"] == 1e-4
