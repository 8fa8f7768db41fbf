"""What an MJCF model offers a scenario file: its joints and actuators, read from the
compiled model, with the properties that decide whether the paper's local models fit.

Used by ``mjfuzzy init`` (to write a file) and ``mjfuzzy check`` (to judge one). Nothing
here simulates.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["JointInfo", "ActuatorInfo", "joints_of", "actuators_of", "actuator_kind",
           "state_joints", "SERVO_KINDS"]

_JOINT_TYPES = {int(mujoco.mjtJoint.mjJNT_FREE): "free", int(mujoco.mjtJoint.mjJNT_BALL): "ball",
                int(mujoco.mjtJoint.mjJNT_SLIDE): "slide",
                int(mujoco.mjtJoint.mjJNT_HINGE): "hinge"}
_TRN = {int(t): name[6:].lower() for name, t in mujoco.mjtTrn.__members__.items()}

#: Actuator kinds whose ``ctrl`` is a setpoint, not a force.
SERVO_KINDS = ("position", "velocity")


@dataclass(frozen=True)
class JointInfo:
    """One joint of the model.

    ``range`` is None for an unlimited joint; ``damping``, ``armature`` and
    ``frictionloss`` are the dof's (the first dof of a multi-dof joint).
    """

    index: int
    name: str
    type: str
    range: tuple[float, float] | None
    damping: float
    armature: float
    frictionloss: float
    qposadr: int
    dofadr: int

    @property
    def one_dof(self) -> bool:
        """A hinge or slide: one position, one velocity, usable as a state."""
        return self.type in ("hinge", "slide")

    @property
    def label(self) -> str:
        """The joint's name, or ``#K`` where the model leaves it unnamed."""
        return self.name or f"#{self.index}"


@dataclass(frozen=True)
class ActuatorInfo:
    """One actuator of the model.

    ``kind`` is ``motor``, ``position``, ``velocity`` or ``general`` (see
    :func:`actuator_kind`); ``target`` names the joint or tendon it drives; ``joints``
    lists the 1-dof joints its force reaches at the reference configuration (through a
    tendon, several).
    """

    index: int
    name: str
    kind: str
    transmission: str
    target: str
    gear: float
    ctrlrange: tuple[float, float] | None
    forcerange: tuple[float, float] | None
    gain: tuple[float, ...]
    bias: tuple[float, ...]
    dyntype: str
    joints: tuple[str, ...]

    @property
    def label(self) -> str:
        """The actuator's name, or ``#K`` where the model leaves it unnamed."""
        return self.name or f"#{self.index}"

    @property
    def servo(self) -> bool:
        """``ctrl`` is a setpoint (position or velocity) of what it drives."""
        return self.kind in SERVO_KINDS

    @property
    def setpoint(self) -> str:
        """What a servo's ``ctrl`` sets, in words with its units: a joint's position, a
        tendon's or a slider-crank's length, a site's displacement (a velocity servo: their
        rates)."""
        table = _SETPOINT_RATE if self.kind == "velocity" else _SETPOINT
        return table.get(self.transmission, table["other"])


#: What a position servo's ``ctrl`` sets, by transmission; and a velocity servo's.
_SETPOINT = {"joint": "the joint's position (rad or m)",
             "jointinparent": "the joint's position (rad or m)",
             "tendon": "the tendon's length (m)",
             "slidercrank": "the slider-crank's length, crank pin to slider (m)",
             "site": "the site's displacement along the gear's axis (m or rad)",
             "other": "its transmission's length"}
_SETPOINT_RATE = {"joint": "the joint's velocity (rad/s or m/s)",
                  "jointinparent": "the joint's velocity (rad/s or m/s)",
                  "tendon": "the tendon's rate of lengthening (m/s)",
                  "slidercrank": "the slider-crank's rate of lengthening (m/s)",
                  "site": "the site's velocity along the gear's axis (m/s or rad/s)",
                  "other": "its transmission's rate"}


def _name(model, kind, i) -> str:
    return mujoco.mj_id2name(model, kind, i) or ""


def joints_of(model) -> list[JointInfo]:
    """Every joint of the model, in model order."""
    out = []
    for j in range(model.njnt):
        dof = int(model.jnt_dofadr[j])
        out.append(JointInfo(
            j, _name(model, mujoco.mjtObj.mjOBJ_JOINT, j), _JOINT_TYPES[int(model.jnt_type[j])],
            tuple(float(v) for v in model.jnt_range[j]) if model.jnt_limited[j] else None,
            float(model.dof_damping[dof]), float(model.dof_armature[dof]),
            float(model.dof_frictionloss[dof]), int(model.jnt_qposadr[j]), dof))
    return out


def actuator_kind(model, a: int) -> str:
    """``motor`` (force = gear ctrl), ``position`` (force = kp (ctrl - q) - kv qdot),
    ``velocity`` (force = kv (ctrl - qdot)) or ``general`` (anything else), from the
    actuator's gain and bias (what MuJoCo's shortcuts ``<motor>``, ``<position>``,
    ``<velocity>`` compile to)."""
    gt, bt = int(model.actuator_gaintype[a]), int(model.actuator_biastype[a])
    g, b = model.actuator_gainprm[a], model.actuator_biasprm[a]
    if gt != int(mujoco.mjtGain.mjGAIN_FIXED):
        return "general"
    if bt == int(mujoco.mjtBias.mjBIAS_NONE):
        return "motor"
    if bt == int(mujoco.mjtBias.mjBIAS_AFFINE) and b[0] == 0:
        if b[1] != 0 and np.isclose(b[1], -g[0]):
            return "position"
        if b[1] == 0 and b[2] != 0 and np.isclose(b[2], -g[0]):
            return "velocity"
    return "general"


def _reached_joints(model, data, a: int, joints: list[JointInfo]) -> tuple[str, ...]:
    """The 1-dof joints an actuator's force reaches (its moment arm row in ``data``, at
    qpos0)."""
    moment = np.zeros(model.nv)
    rownnz, rowadr = data.moment_rownnz[a], data.moment_rowadr[a]
    cols = data.moment_colind[rowadr:rowadr + rownnz]
    moment[cols] = data.actuator_moment[rowadr:rowadr + rownnz]
    return tuple(j.label for j in joints if j.one_dof and abs(moment[j.dofadr]) > 1e-12)


def actuators_of(model) -> list[ActuatorInfo]:
    """Every actuator of the model, in model order."""
    joints = joints_of(model)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # the moment arms at the reference configuration
    out = []
    for a in range(model.nu):
        trn = _TRN.get(int(model.actuator_trntype[a]), "undefined")
        tid = int(model.actuator_trnid[a, 0])
        obj = {"joint": mujoco.mjtObj.mjOBJ_JOINT, "jointinparent": mujoco.mjtObj.mjOBJ_JOINT,
               "tendon": mujoco.mjtObj.mjOBJ_TENDON, "site": mujoco.mjtObj.mjOBJ_SITE,
               "slidercrank": mujoco.mjtObj.mjOBJ_SITE,
               "body": mujoco.mjtObj.mjOBJ_BODY}.get(trn)
        target = (_name(model, obj, tid) or f"#{tid}") if obj is not None and tid >= 0 else ""
        dyn = mujoco.mjtDyn(int(model.actuator_dyntype[a])).name[6:].lower()
        out.append(ActuatorInfo(
            a, _name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a), actuator_kind(model, a), trn,
            target, float(model.actuator_gear[a, 0]),
            tuple(float(v) for v in model.actuator_ctrlrange[a])
            if model.actuator_ctrllimited[a] else None,
            tuple(float(v) for v in model.actuator_forcerange[a])
            if model.actuator_forcelimited[a] else None,
            tuple(float(v) for v in model.actuator_gainprm[a, :3]),
            tuple(float(v) for v in model.actuator_biasprm[a, :3]), dyn,
            _reached_joints(model, data, a, joints)))
    return out


def floating_base(model, body: int) -> bool:
    """Whether ``body`` is a floating base: a root body (its parent the world) with two or
    more joints (a planar walker's x, z and pitch)."""
    count = int(np.count_nonzero(np.asarray(model.jnt_bodyid) == body))
    return int(model.body_rootid[body]) == body and count >= 2


def state_joints(model) -> tuple[list[JointInfo], list[ActuatorInfo]]:
    """The default state and input map, both in model order.

    The state: the 1-dof joints some usable actuator (no activation dynamics) reaches,
    and the unactuated 1-dof joints of the same kinematic tree (a pole on an actuated
    cart, an acrobot's shoulder): they move with the actuated chain, so leaving them out
    would hide an unstable mode. A floating base (a root body with two or more joints,
    as a planar walker's x, z, pitch) and separate bodies (a target, a ball) stay out:
    they evolve freely. The input: those actuators.
    """
    acts = [a for a in actuators_of(model) if a.dyntype == "none" and a.joints]
    joints = joints_of(model)
    reached = {name for a in acts for name in a.joints}
    by_label = {j.label: j for j in joints}
    roots = {int(model.body_rootid[model.jnt_bodyid[by_label[n].index]]) for n in reached}

    def coupled(j: JointInfo) -> bool:
        body = int(model.jnt_bodyid[j.index])
        return int(model.body_rootid[body]) in roots and not floating_base(model, body)

    return [j for j in joints if j.one_dof and (j.label in reached or coupled(j))], acts
