"""Equilibria of an MJCF plant: the generalized force that holds a state at rest
(MuJoCo's inverse dynamics), and the input that supplies it.

A rule's local model (eq. 6) and the PDC law assume the operating point is an
equilibrium under its input: ``f(x_i, u_i) = x_i``. Where it is not (an arm held
against gravity, a leaning rule), the linear T-S model drops a constant force and the
loop settles off the origin or not at all. :func:`residual` says by how much; with
``[init] equilibrium = "hold"`` the :func:`holding_input` becomes the rule's input
operating point, which the affine model's offset then carries.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import mujoco
import numpy as np

from ..errors import ConfigError

__all__ = ["inverse_force", "actuator_map", "residual", "holding_input", "Equilibrium",
           "is_held", "HOLD_RTOL", "state_acceleration"]

#: A residual below ``HOLD_RTOL (1 + max |qfrc_inverse|)`` (in N or N m) counts as zero:
#: finite differences and the solver leave ~1e-12 on a model that is at rest.
HOLD_RTOL = 1e-6


def _posed(plant, model, x):
    """A fresh MjData at the paper state ``x`` (joints outside the state at the model's
    reference configuration, every velocity and acceleration zero but x's own)."""
    d = mujoco.MjData(model)
    plant.reset_data(d, model)
    plant._write(d, np.asarray(x, float))
    return d


def inverse_force(plant, x, params=None) -> np.ndarray:
    """``qfrc_inverse`` (nv,): the generalized force that gives the state ``x`` zero
    acceleration (``mj_inverse`` with qacc = 0) on the plant's :meth:`smooth_model`;
    the actuators' own forces are not part of it."""
    model = plant.smooth_model(params)
    d = _posed(plant, model, x)
    d.qacc[:] = 0.0
    mujoco.mj_inverse(model, d)
    return d.qfrc_inverse.copy()


def _actuator_force(plant, model, x, U, limited: bool) -> list[np.ndarray]:
    """``qfrc_actuator`` at ``x`` for each input row of ``U``, ctrl never clamped (the
    caller bounds u); with ``limited`` False the actuators' forcerange is lifted too (a
    private copy of the model: the map's slope is the gain, not the cap)."""
    if not limited:
        model = copy.copy(model)
        model.actuator_forcelimited[:] = 0
    saved = model.opt.disableflags
    model.opt.disableflags = saved | int(mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
    try:
        d = _posed(plant, model, x)
        out = []
        for u in U:
            d.ctrl[:] = 0.0
            d.ctrl[plant._act] = u
            mujoco.mj_forward(model, d)
            out.append(d.qfrc_actuator.copy())
    finally:
        model.opt.disableflags = saved
    return out


def actuator_map(plant, x, params=None) -> tuple[np.ndarray, np.ndarray]:
    """``(f0, G)``: the generalized force the plant's inputs give at ``x``,
    ``qfrc_actuator = f0 + G u`` (nv,), (nv, m), without the actuators' forcerange (the
    map's slope is their gain; :func:`holding_input` checks the cap). Exact for MuJoCo's
    fixed-gain actuators (motors and servos: force = gain ctrl + bias(q, qdot))."""
    model = plant.smooth_model(params)
    cols = _actuator_force(plant, model, x, np.vstack([np.zeros(plant.n_inputs),
                                                      np.eye(plant.n_inputs)]), False)
    f0 = cols[0]
    return f0, np.stack([c - f0 for c in cols[1:]], axis=-1)


def residual(plant, x, u, params=None) -> np.ndarray:
    """What the inputs ``u`` leave unheld at ``x``: ``qfrc_inverse - qfrc_actuator(u)``
    (nv,), the actuators' forcerange applied; zero where (x, u) is an equilibrium."""
    model = plant.smooth_model(params)
    given = _actuator_force(plant, model, x, [np.asarray(u, float)], True)[0]
    return inverse_force(plant, x, params) - given


class Equilibrium(NamedTuple):
    """What :func:`holding_input` finds at a state."""

    u: np.ndarray  #: (m,) the holding input, within the bounds where some input there holds x
    residual: np.ndarray  #: (nv,) the force no input can give (zero where x can be held)
    needed: np.ndarray  #: (nv,) qfrc_inverse, the force that holds x


def holding_input(plant, x, params=None, bounds=None) -> Equilibrium:
    """The input that holds ``x`` at rest: the least-squares solution of
    ``f0 + G u = qfrc_inverse``, the smallest one where several exist if it lies within
    ``bounds`` ``(lo, hi)`` (default: the plant's input limits), else a bounded
    least-squares one (``scipy.optimize.lsq_linear``: two motors on one joint, one strong
    and one weak, share the load as their ranges allow, not evenly). The residual is
    taken with the actuators' forcerange applied.

    Returns
    -------
    Equilibrium
        ``u`` inside the bounds whenever some input there holds ``x``.
    """
    f0, G = actuator_map(plant, x, params)
    needed = inverse_force(plant, x, params)
    lo, hi = plant.input_limits() if bounds is None else bounds
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if (lo >= hi).any():
        raise ConfigError(f"the input limits leave no room: {np.c_[lo, hi].tolist()} (the "
                          "file's limits do not overlap the model's ctrlrange)")
    u, *_ = np.linalg.lstsq(G, needed - f0, rcond=None)
    if (u < lo).any() or (u > hi).any():
        # deferred: scipy's submodules: ~0.1-0.3 s each to import, only on this path
        from scipy.optimize import lsq_linear

        u = lsq_linear(G, needed - f0, bounds=(lo, hi), method="bvls").x
    # the residual with the forcerange applied: a hold beyond an actuator's cap is none
    return Equilibrium(u, residual(plant, x, u, params), needed)


def is_held(eq: Equilibrium, dofs=None) -> bool:
    """Whether the inputs hold the state: the residual on ``dofs`` (default: all; give
    the state joints' dofs, ``plant._vadr``, to leave out joints that evolve freely) is
    zero to :data:`HOLD_RTOL`."""
    dofs = slice(None) if dofs is None else dofs
    scale = 1.0 + float(np.max(np.abs(eq.needed[dofs]), initial=0.0))
    return bool(np.max(np.abs(eq.residual[dofs]), initial=0.0) <= HOLD_RTOL * scale)


def state_acceleration(plant, x, force, params=None) -> np.ndarray:
    """The acceleration ``M(q)^-1 force`` of the state's joints (k,), in the state's
    sign, for a generalized force (nv,) at ``x``: what an unheld force does to the
    state."""
    model = plant.smooth_model(params)
    d = _posed(plant, model, x)
    mujoco.mj_forward(model, d)
    acc = np.empty(model.nv)
    mujoco.mj_solveM(model, d, acc.reshape(1, -1), np.asarray(force, float).reshape(1, -1))
    return plant._sign * acc[plant._vadr]
