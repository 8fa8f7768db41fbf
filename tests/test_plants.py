import numpy as np
import pytest

from mjfuzzy.errors import ConfigError, ShapeError
from mjfuzzy.plants import ArmParams, ArmPlant, ParamSchedule, PendulumParams, PendulumPlant
from mjfuzzy.plants.arm import arm_accel, arm_terms


def test_pendulum_step_by_hand():
    p = PendulumParams()
    plant = PendulumPlant(p, dt=0.01)
    x1, x2, u = 0.2, 0.5, 10.0
    a = 1 / 10
    acc = (9.8 * np.sin(x1) - 0.5 * a * 2 * 0.5 * x2**2 * np.sin(2 * x1) - a * np.cos(x1) * u) / (
        4 * 0.5 / 3 - a * 2 * 0.5 * np.cos(x1) ** 2)
    plant.reset([x1, x2])
    np.testing.assert_allclose(plant.step([u]), [x1 + 0.01 * x2, x2 + 0.01 * acc], rtol=1e-15)


def test_printed_sign_option_flips_the_input():
    x = np.array([0.1, 0.0])
    corrected = PendulumPlant(PendulumParams()).transition(x, np.array([5.0]), PendulumParams(),
                                                           0.01)
    printed = PendulumPlant().transition(x, np.array([5.0]), PendulumParams(input_sign=1.0), 0.01)
    free = PendulumPlant().transition(x, np.array([0.0]), PendulumParams(), 0.01)
    np.testing.assert_allclose(corrected[1] - free[1], -(printed[1] - free[1]))
    assert corrected[1] < free[1]  # pushing toward +x makes a +x-leaning pole fall back


def test_arm_terms_by_hand():
    p = ArmParams()
    q, qd = np.array([0.3, -0.4]), np.array([0.7, -1.1])
    a1 = 1 * 0.25 + 1 * 0.25 + 1 * 1 + 5 + 2
    a2, a3, b1, b2 = 0.25 + 2, 0.5, (0.5 + 1) * 9.8, 0.5 * 9.8
    M, bias = arm_terms(q, qd, p)
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    np.testing.assert_allclose(M, [[a1 + 2 * a3 * c2, a2 + a3 * c2], [a2 + a3 * c2, a2]])
    C = a3 * s2 * np.array([[-qd[1], -(qd[0] + qd[1])], [qd[0], 0.0]])
    G = [b1 * np.cos(q[0]) + b2 * np.cos(q.sum()), b2 * np.cos(q.sum())]
    np.testing.assert_allclose(bias, C @ qd + G, rtol=1e-14)
    u = np.array([3.0, -2.0])
    np.testing.assert_allclose(arm_accel(q, qd, u, p), np.linalg.solve(M, u - bias), rtol=1e-13)


def test_arm_origin_is_not_an_equilibrium():
    # q = 0 is horizontal, gravity G(0) = [b1 + b2, b2] != 0.
    plant = ArmPlant()
    plant.reset(np.zeros(4))
    x = plant.step(np.zeros(2))
    assert x[2] < 0 and x[3] != 0  # the arm starts falling


def test_set_params_changes_dynamics_and_validates():
    plant = ArmPlant()
    A1, B1 = plant.linearize(np.zeros(4), np.zeros(2))
    plant.set_params(m1=1.5, m2=1.5)
    A2, B2 = plant.linearize(np.zeros(4), np.zeros(2))
    assert not np.allclose(B1, B2)
    with pytest.raises(ConfigError, match="m1"):
        plant.set_params(m1=-1.0)


def test_schedule_validation():
    ParamSchedule({20: {"m": 4.0}}).validate(PendulumParams())
    with pytest.raises(ConfigError, match="unknown parameter"):
        ParamSchedule({20: {"mass": 4.0}}).validate(PendulumParams())
    with pytest.raises(ConfigError, match="must be > 0"):
        ParamSchedule({20: {"M": 0.0}}).validate(PendulumParams())


def test_bad_state_and_input_shapes():
    plant = PendulumPlant()
    with pytest.raises(ShapeError, match=r"\(\.\.\., 2\)"):
        plant.reset([0.1, 0.0, 0.0])
    plant.reset([0.1, 0.0])
    with pytest.raises(ShapeError):
        plant.step([1.0, 2.0])
    with pytest.raises(ConfigError, match="Te"):
        PendulumPlant(dt=0.0)
