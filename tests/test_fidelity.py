"""Physics fidelity: the bundled MJCF models, as MuJoCo simulates them, against the paper.

Every check runs on both models; random states are drawn from a fixed seed.
"""

import numpy as np
import pytest

from mjfuzzy.plants import ArmParams, PendulumParams
from mjfuzzy.plants.arm import arm_accel, arm_transition
from mjfuzzy.plants.assets import model_path
from mjfuzzy.plants.fidelity import (
    analytic_terms,
    mujoco_terms,
    mujoco_trajectory,
    observed_order,
    reference_trajectory,
)
from mjfuzzy.plants.linearize import jacobians
from mjfuzzy.plants.mjcf import load_model
from mjfuzzy.plants.mujoco_models import arm_plant, cartpole_plant
from mjfuzzy.plants.pendulum import pendulum_accel, pendulum_transition

MODELS = [("pendulum", "cartpole"), ("arm", "arm")]
N_STATES = 120


def _states(rng, nv, n=N_STATES):
    return rng.uniform(-1.4, 1.4, (n, nv)), rng.uniform(-3, 3, (n, nv)), rng.uniform(-50, 50, n)


@pytest.mark.parametrize("system,name", MODELS)
def test_mass_matrix_and_bias_equal_the_paper(system, name):
    model = load_model(model_path(name))
    rng = np.random.default_rng(1)
    Q, QD, _ = _states(rng, model.nv)
    worst_M = worst_b = 0.0
    for q, qd in zip(Q, QD, strict=True):
        M, bias, _ = mujoco_terms(model, q, qd)
        Ma, ba = analytic_terms(system, None, q, qd)
        worst_M = max(worst_M, np.max(np.abs(M - Ma)))
        worst_b = max(worst_b, np.max(np.abs(bias - ba)))
    assert worst_M <= 1e-10 and worst_b <= 1e-10, (worst_M, worst_b)


@pytest.mark.parametrize("system,name", MODELS)
def test_qacc_equals_the_continuous_dynamics(system, name):
    model = load_model(model_path(name))
    rng = np.random.default_rng(2)
    Q, QD, _ = _states(rng, model.nv)
    U = rng.uniform(-50, 50, (N_STATES, model.nu))
    worst = 0.0
    for q, qd, u in zip(Q, QD, U, strict=True):
        _, _, qacc = mujoco_terms(model, q, qd, ctrl=u)
        if system == "arm":
            want = arm_accel(q, qd, u, ArmParams())
        else:  # the pole's angular acceleration is eq. (28)'s continuous part
            want = pendulum_accel(q[1], qd[1], u[0], PendulumParams())
            qacc = qacc[1]
        worst = max(worst, np.max(np.abs(qacc - want)))
    assert worst <= 1e-9, worst


@pytest.mark.parametrize("system,name", MODELS)
@pytest.mark.parametrize("integrator,order", [("Euler", 1.0), ("implicitfast", 1.0), ("RK4", 4.0)])
def test_open_loop_converges_at_the_integrators_order(system, name, integrator, order):
    model = load_model(model_path(name))
    rng = np.random.default_rng(3)
    q0, qd0 = rng.uniform(-0.5, 0.5, model.nv), rng.uniform(-0.5, 0.5, model.nv)
    ctrl = rng.uniform(-5, 5, model.nu)
    tau = np.zeros(model.nv)
    tau[model.actuator_trnid[:, 0]] = ctrl
    T = 0.5
    ref = reference_trajectory(system, None, q0, qd0, tau, T)[-1]
    hs = (0.01, 0.005, 0.0025) if integrator == "RK4" else (0.004, 0.002, 0.001)
    errs = [np.max(np.abs(mujoco_trajectory(model, q0, qd0, ctrl, T, h, integrator) - ref))
            for h in hs]
    assert errs[0] > errs[1] > errs[2]
    assert abs(observed_order(hs, errs) - order) < 0.25, errs


def _euler_and_mujoco(system, dt):
    if system == "arm":
        return (lambda x, u: arm_transition(x, u, ArmParams(), dt)), arm_plant(dt=dt, substeps=20)
    return (lambda x, u: pendulum_transition(x, u, PendulumParams(), dt)), \
        cartpole_plant(dt=dt, substeps=20)


@pytest.mark.parametrize("system", ["pendulum", "arm"])
def test_one_te_step_differs_from_the_papers_euler_by_te_squared(system):
    rng = np.random.default_rng(4)
    n = 2 if system == "pendulum" else 4
    X = rng.uniform(-0.5, 0.5, (N_STATES, n))
    U = rng.uniform(-5, 5, (N_STATES, n // 2))
    diffs = []
    for dt in (0.01, 0.005):
        euler, plant = _euler_and_mujoco(system, dt)
        diffs.append(np.abs(plant.transition(X, U) - euler(X, U)).max(axis=-1))
    ratio = diffs[0] / diffs[1]
    assert np.all(np.abs(ratio - 4.0) < 0.4), (ratio.min(), ratio.max())


@pytest.mark.parametrize("system", ["pendulum", "arm"])
def test_te_step_jacobians_differ_from_the_euler_jacobians_by_te_squared(system):
    n = 2 if system == "pendulum" else 4
    x_ops = np.zeros((2, n))
    x_ops[1, : n // 2] = 0.6
    u_ops = np.zeros((2, n // 2))
    dA, dB = [], []
    for dt in (0.01, 0.005):
        euler, plant = _euler_and_mujoco(system, dt)
        Ae, Be = jacobians(euler, x_ops, u_ops)
        Am, Bm = plant.linearize(x_ops, u_ops)
        dA.append(np.abs(Am - Ae).max())
        dB.append(np.abs(Bm - Be).max())
    assert abs(dA[0] / dA[1] - 4.0) < 0.4 and abs(dB[0] / dB[1] - 4.0) < 0.4, (dA, dB)


@pytest.mark.parametrize("system", ["pendulum", "arm"])
def test_mass_change_alters_the_dynamics_as_the_analytic_model_predicts(system):
    rng = np.random.default_rng(5)
    if system == "arm":
        plant, change, accel = arm_plant(), {"m1": 1.5, "m2": 1.5}, \
            lambda q, qd, u, p: arm_accel(q, qd, u, p)
    else:
        plant, change, accel = cartpole_plant(), {"m": 4.0, "M": 11.0}, \
            lambda q, qd, u, p: pendulum_accel(q[1], qd[1], u[0], p)
    x0 = rng.uniform(-0.5, 0.5, plant.n_states)
    plant.reset(x0)
    qpos_before = plant.data.qpos.copy()
    plant.set_params(**change)
    np.testing.assert_array_equal(plant.data.qpos, qpos_before)  # mj_setConst kept the state
    worst = 0.0
    for _ in range(N_STATES):
        q, qd = rng.uniform(-1, 1, plant.model.nv), rng.uniform(-2, 2, plant.model.nv)
        u = rng.uniform(-20, 20, plant.model.nu)
        _, _, qacc = mujoco_terms(plant.model, q, qd, ctrl=u)
        want = accel(q, qd, u, plant.params)
        got = qacc if system == "arm" else qacc[1]
        worst = max(worst, np.max(np.abs(got - want)))
    assert worst <= 1e-9, worst
    # and the MuJoCo physics did change: a fresh plant (paper's initial masses) differs
    fresh = arm_plant() if system == "arm" else cartpole_plant()
    _, _, before = mujoco_terms(fresh.model, q, qd, ctrl=u)
    assert np.max(np.abs(before - qacc)) > 1e-2


@pytest.mark.parametrize("name", ["cartpole", "arm"])
@pytest.mark.parametrize("integrator,order", [("Euler", 1.0), ("RK4", 4.0)])
def test_undamped_motion_conserves_energy_to_the_integrators_order(name, integrator, order):
    model = load_model(model_path(name))
    q0, qd0 = np.full(model.nv, 0.4), np.full(model.nv, -0.3)
    drift = []
    hs = (0.01, 0.005, 0.0025) if integrator == "RK4" else (0.002, 0.001, 0.0005)
    for h in hs:
        _, energy = mujoco_trajectory(model, q0, qd0, np.zeros(model.nu), 1.0, h, integrator,
                                      record_energy=True)
        drift.append(np.max(np.abs(energy - energy[0])))
    assert drift[0] > drift[1] > drift[2]
    assert abs(observed_order(hs, drift) - order) < 0.3, drift
