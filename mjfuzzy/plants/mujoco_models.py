"""The bundled MJCF models as plants of the paper's scenarios, with their parameter bindings.

Two ways parameters reach a model:

* *variants* (:func:`cartpole_variant`, :func:`arm_variant`): the MJCF is edited through
  ``mujoco.MjSpec`` and recompiled, so that everything, drawn geometry included (a pole
  2l long, links L1 and L2 long), follows the parameters. Used when a plant or a video
  scene is built.

* *bindings* (:func:`bind_cartpole`, :func:`bind_arm`): the dynamic parameters are
  written into the compiled model in place (no recompilation), for mid-run schedules.

Both take the same :class:`PendulumParams` / :class:`ArmParams` as the analytic plants,
so one parameter set, and one schedule, drives both plants:

* cart-pole: pole mass m with its COM at l and the uniform-rod inertia m (2l)^2 / 12
  (so a mass change scales the inertia), cart mass M, gravity g;
* arm: m_h, Lc_h (COM), I_h (about the COM, a separate parameter as in §4.2: a mass
  change leaves it, as in the paper's a1..b2), L1 (elbow position), gravity g.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import ConfigError
from .arm import ArmParams, ArmPlant
from .assets import model_path
from .mjcf import JointMap, PlantSpec, body_index
from .mujoco_plant import MujocoPlant
from .pendulum import PendulumParams, PendulumPlant

__all__ = ["cartpole_plant", "arm_plant", "bind_cartpole", "bind_arm", "cartpole_variant",
           "arm_variant", "variant_for"]

#: Tiny inertia about a rod's own axis (MuJoCo needs a positive-definite body inertia).
_AXIAL = 1e-6


def _pole_inertia(p: PendulumParams):
    """Uniform rod: m (2l)^2 / 12 about the COM, and a tiny axial term that scales with the
    mass (so the triangle inequality MuJoCo checks holds for any mass)."""
    inertia = p.m * (2.0 * p.l) ** 2 / 12.0
    return [inertia, inertia, min(_AXIAL * p.m / 2.0, 0.5 * inertia)]


def bind_cartpole(model, p: PendulumParams) -> None:
    """Write :class:`PendulumParams` into ``models/cartpole``."""
    if p.input_sign != -1.0:
        raise ConfigError("the MuJoCo cart-pole has the physical input sign (input_sign = -1); "
                          "input_sign = +1 (eq. 28 as printed) exists only on the analytic plant")
    pole, cart = body_index(model, "pole"), body_index(model, "cart")
    model.body_mass[pole] = p.m
    model.body_ipos[pole] = [0.0, 0.0, p.l]
    model.body_inertia[pole] = _pole_inertia(p)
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


def _compile(spec, what):
    try:
        return spec.compile()
    except ValueError as exc:
        raise ConfigError(f"the {what} variant does not compile: {' '.join(str(exc).split())}") \
            from None


def cartpole_variant(p: PendulumParams | None = None, scene: bool = False) -> mujoco.MjModel:
    """``models/cartpole`` (or its scene) edited through MjSpec to carry ``p``."""
    p = p or PendulumParams()
    if p.input_sign != -1.0:
        bind_cartpole(None, p)  # raises the explanatory error
    spec = mujoco.MjSpec.from_file(str(model_path("cartpole", scene=scene)))
    pole, cart = spec.body("pole"), spec.body("cart")
    pole.mass, pole.ipos, pole.inertia = p.m, [0.0, 0.0, p.l], _pole_inertia(p)
    cart.mass = p.M
    spec.geom("pole_rod").fromto = [0.0, 0.0, 0.0, 0.0, 0.0, 2.0 * p.l]
    spec.site("pole_tip").pos = [0.0, 0.0, 2.0 * p.l]
    spec.option.gravity = [0.0, 0.0, -p.g]
    return _compile(spec, "cart-pole")


def arm_variant(p: ArmParams | None = None, scene: bool = False) -> mujoco.MjModel:
    """``models/arm`` (or its scene) edited through MjSpec to carry ``p``."""
    p = p or ArmParams()
    spec = mujoco.MjSpec.from_file(str(model_path("arm", scene=scene)))
    l1, l2 = spec.body("link1"), spec.body("link2")
    l1.mass, l1.ipos, l1.inertia = p.m1, [p.Lc1, 0.0, 0.0], [_AXIAL, p.I1, p.I1]
    l2.mass, l2.ipos, l2.inertia = p.m2, [p.Lc2, 0.0, 0.0], [_AXIAL, p.I2, p.I2]
    l2.pos = [p.L1, 0.0, 0.0]
    spec.geom("link1_geom").fromto = [0.0, 0.0, 0.0, p.L1, 0.0, 0.0]
    spec.geom("link2_geom").fromto = [0.0, 0.0, 0.0, p.L2, 0.0, 0.0]
    spec.site("tip").pos = [p.L2, 0.0, 0.0]
    spec.option.gravity = [0.0, 0.0, -p.g]
    return _compile(spec, "arm")


def variant_for(system: str, params, scene: bool = False) -> mujoco.MjModel:
    """The bundled model of ``system`` ("pendulum" or "arm") carrying ``params``."""
    return (cartpole_variant if system == "pendulum" else arm_variant)(params, scene=scene)


def cartpole_plant(params: PendulumParams | None = None, dt: float = 0.01, substeps=None,
                   integrator=None, bounds=None) -> MujocoPlant:
    """``models/cartpole`` as the paper's pendulum: state (pole angle, rate), u = force."""
    spec = PlantSpec(model_path("cartpole"), (JointMap("pole_hinge"),), ("cart_force",), dt,
                     substeps, integrator)
    params = params or PendulumParams()
    return MujocoPlant(spec, params, bind_cartpole, model=cartpole_variant(params),
                       bounds=(np.pi / 2, np.inf) if bounds is None else bounds,
                       name="pendulum-mujoco", state_names=PendulumPlant.state_names,
                       input_names=PendulumPlant.input_names)


def arm_plant(params: ArmParams | None = None, dt: float = 0.01, substeps=None,
              integrator=None, bounds=None) -> MujocoPlant:
    """``models/arm`` as the paper's arm: state (q1, q2, qd1, qd2), u = joint torques."""
    spec = PlantSpec(model_path("arm"), (JointMap("shoulder"), JointMap("elbow")),
                     ("shoulder_torque", "elbow_torque"), dt, substeps, integrator)
    params = params or ArmParams()
    return MujocoPlant(spec, params, bind_arm, model=arm_variant(params),
                       bounds=(np.pi, np.pi, np.inf, np.inf) if bounds is None else bounds,
                       name="arm-mujoco", state_names=ArmPlant.state_names,
                       input_names=ArmPlant.input_names)
