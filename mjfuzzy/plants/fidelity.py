"""Physics fidelity: does the MJCF, as MuJoCo simulates it, equal the paper's equations?

Helpers shared by the fidelity tests and ``benchmarks/integrator_study.py``: MuJoCo's
mass matrix, bias forces and accelerations at arbitrary states; a high-accuracy ODE
reference of the same continuous dynamics (scipy's DOP853); open-loop MuJoCo
trajectories at any timestep and integrator; observed convergence orders.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np
from scipy.integrate import solve_ivp

from .arm import ArmParams, arm_terms
from .mjcf import INTEGRATORS
from .pendulum import PendulumParams, cartpole_terms

__all__ = ["analytic_terms", "mujoco_terms", "reference_trajectory", "mujoco_trajectory",
           "observed_order"]


def analytic_terms(system: str, params, q, qd):
    """Paper-side ``M(q)`` and ``bias(q, qd)`` in MuJoCo's generalized coordinates.

    The cart-pole's coordinates are (cart position, pole angle); the arm's (q1, q2).
    """
    if system == "pendulum":
        return cartpole_terms(np.asarray(q), np.asarray(qd), params or PendulumParams())
    return arm_terms(np.asarray(q), np.asarray(qd), params or ArmParams())


def mujoco_terms(model, q, qd, ctrl=None):
    """MuJoCo's ``mj_fullM``, ``qfrc_bias`` and ``qacc`` at one state (``mj_forward``)."""
    d = mujoco.MjData(model)
    d.qpos[:] = q
    d.qvel[:] = qd
    if ctrl is not None:
        d.ctrl[:] = ctrl
    mujoco.mj_forward(model, d)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, M)
    return M, d.qfrc_bias.copy(), d.qacc.copy()


def reference_trajectory(system: str, params, q0, qd0, tau, T: float, times=None,
                         rtol: float = 1e-12):
    """The continuous dynamics ``M qdd + bias = tau`` integrated by DOP853.

    Returns the states ``[q, qd]`` at ``times`` (default: T only), shape (len(times), 2 nv).
    """
    tau = np.asarray(tau, float)

    def rhs(_t, s):
        nv = s.size // 2
        M, bias = analytic_terms(system, params, s[:nv], s[nv:])
        return np.concatenate([s[nv:], np.linalg.solve(M, tau - bias)])

    times = np.atleast_1d(T if times is None else times)
    sol = solve_ivp(rhs, (0.0, float(times[-1])), np.concatenate([q0, qd0]), method="DOP853",
                    rtol=rtol, atol=rtol, t_eval=times)
    return sol.y.T


def mujoco_trajectory(model, q0, qd0, ctrl, T: float, timestep: float, integrator: str,
                      record_energy: bool = False):
    """Open-loop MuJoCo run of length T with constant ctrl.

    Returns the final ``[qpos, qvel]`` and, if asked, the total energy at every step.
    """
    m = copy.copy(model)
    m.opt.timestep = timestep
    m.opt.integrator = INTEGRATORS[integrator.lower()]
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.ctrl[:] = q0, qd0, ctrl
    n = int(round(T / timestep))
    energy = []
    if record_energy:
        mujoco.mj_forward(m, d)
        energy.append(d.energy.sum())
        for _ in range(n):
            mujoco.mj_step(m, d)
            mujoco.mj_forward(m, d)  # energy of the new state
            energy.append(d.energy.sum())
    else:
        mujoco.mj_step(m, d, n)
    final = np.concatenate([d.qpos, d.qvel])
    return (final, np.asarray(energy)) if record_energy else final


def observed_order(steps, errors) -> float:
    """Least-squares slope of log(error) against log(step)."""
    return float(np.polyfit(np.log(steps), np.log(errors), 1)[0])
