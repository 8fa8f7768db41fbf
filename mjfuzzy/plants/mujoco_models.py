"""The bundled MJCF models as plants of the paper's scenarios, with their parameter bindings.

A binding writes a parameter dataclass (the same :class:`PendulumParams` /
:class:`ArmParams` as the analytic plants) into the compiled model, so that one
parameter set, and one schedule, drives both plants:

* cart-pole: pole mass m with its COM at l and the uniform-rod inertia m (2l)^2 / 12
  (so a mass change scales the inertia), cart mass M, gravity g;
* arm: m_h, Lc_h (COM), I_h (about the COM, a separate parameter as in §4.2: a mass
  change leaves it, as in the paper's a1..b2), L1 (elbow position), gravity g.
"""

from __future__ import annotations

import numpy as np

from ..assets import model_path
from ..errors import ConfigError
from ..mjcf import JointMap, PlantSpec, body_index
from .arm import ArmParams, ArmPlant
from .mujoco_plant import MujocoPlant
from .pendulum import PendulumParams, PendulumPlant

__all__ = ["cartpole_plant", "arm_plant", "bind_cartpole", "bind_arm"]

#: Tiny inertia about the rod axis (MuJoCo needs a positive-definite body inertia).
_AXIAL = 1e-6


def bind_cartpole(model, p: PendulumParams) -> None:
    """Write :class:`PendulumParams` into ``models/cartpole``."""
    if p.input_sign != -1.0:
        raise ConfigError("the MuJoCo cart-pole has the physical input sign (input_sign = -1); "
                          "input_sign = +1 (eq. 28 as printed) exists only on the analytic plant")
    pole, cart = body_index(model, "pole"), body_index(model, "cart")
    inertia = p.m * (2.0 * p.l) ** 2 / 12.0
    model.body_mass[pole] = p.m
    model.body_ipos[pole] = [0.0, 0.0, p.l]
    model.body_inertia[pole] = [inertia, inertia, _AXIAL]
    model.body_mass[cart] = p.M
    model.opt.gravity[:] = [0.0, 0.0, -p.g]


def bind_arm(model, p: ArmParams) -> None:
    """Write :class:`ArmParams` into ``models/arm``."""
    l1, l2 = body_index(model, "link1"), body_index(model, "link2")
    model.body_mass[l1], model.body_mass[l2] = p.m1, p.m2
    model.body_ipos[l1] = [p.Lc1, 0.0, 0.0]
    model.body_ipos[l2] = [p.Lc2, 0.0, 0.0]
    model.body_inertia[l1] = [_AXIAL, p.I1, p.I1]
    model.body_inertia[l2] = [_AXIAL, p.I2, p.I2]
    model.body_pos[l2] = [p.L1, 0.0, 0.0]
    model.opt.gravity[:] = [0.0, 0.0, -p.g]


def cartpole_plant(params: PendulumParams | None = None, dt: float = 0.01, substeps=None,
                   integrator=None, bounds=None) -> MujocoPlant:
    """``models/cartpole`` as the paper's pendulum: state (pole angle, rate), u = force."""
    spec = PlantSpec(model_path("cartpole"), (JointMap("pole_hinge"),), ("cart_force",), dt,
                     substeps, integrator)
    return MujocoPlant(spec, params or PendulumParams(), bind_cartpole,
                       bounds=(np.pi / 2, np.inf) if bounds is None else bounds,
                       name="pendulum-mujoco", state_names=PendulumPlant.state_names,
                       input_names=PendulumPlant.input_names)


def arm_plant(params: ArmParams | None = None, dt: float = 0.01, substeps=None,
              integrator=None, bounds=None) -> MujocoPlant:
    """``models/arm`` as the paper's arm: state (q1, q2, qd1, qd2), u = joint torques."""
    spec = PlantSpec(model_path("arm"), (JointMap("shoulder"), JointMap("elbow")),
                     ("shoulder_torque", "elbow_torque"), dt, substeps, integrator)
    return MujocoPlant(spec, params or ArmParams(), bind_arm,
                       bounds=(np.pi, np.pi, np.inf, np.inf) if bounds is None else bounds,
                       name="arm-mujoco", state_names=ArmPlant.state_names,
                       input_names=ArmPlant.input_names)
