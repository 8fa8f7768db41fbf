"""The failure bounds ``mjfuzzy init`` writes: one for every state, and one for every joint
outside the state that can show a failure, so that a fallen robot or a spinning pole ends
a run as ``diverged`` instead of counting as bounded or settled.

The rules (documented in the file ``init`` writes, next to each bound):

========================================  ==============================================
a state joint with a range                its range and :data:`RANGE_MARGIN` of its
                                          width, about the state's offset
an unlimited hinge, unactuated            :data:`UNSTABLE_HINGE` (pi/2: a pole past
                                          horizontal) about the offset
an unlimited hinge, actuated              :data:`ACTUATED_HINGE` (pi: half a turn)
an unlimited slide                        :data:`SLIDE_EXTENTS` x the model's extent
a state's velocity                        :data:`VELOCITY_RATE` x its position's bound,
                                          per second
a floating base (free joint)              its height at least :data:`BASE_HEIGHT` of its
                                          start, its tilt at most :data:`BASE_TILT` more
                                          than at the start
a root hinge (a planar base's pitch)      :data:`BASE_TILT` about its start
a root slide along the vertical           its body no lower than :data:`BASE_HEIGHT` of
                                          its starting height
a root slide along the ground             none: the robot may travel
another unlimited hinge outside the state  :data:`UNSTABLE_HINGE` about its start
another unlimited slide outside           :data:`SLIDE_EXTENTS` x the extent about its
                                          start
a limited joint outside the state         none: reaching its range is the ``limit``
                                          status already
a joint of a separate body (a ball)       none: it is not the robot
========================================  ==============================================
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..plants.outside import OutsideBound, tilt

__all__ = ["state_bound", "outside_bounds", "robot_joints", "RANGE_MARGIN", "UNSTABLE_HINGE",
           "ACTUATED_HINGE", "SLIDE_EXTENTS", "VELOCITY_RATE", "BASE_HEIGHT", "BASE_TILT"]

#: An unactuated hinge in the state (in an unstable mode: a pole): past horizontal.
UNSTABLE_HINGE = math.pi / 2
#: An actuated, unlimited hinge: half a turn from its target.
ACTUATED_HINGE = math.pi
#: A limited state joint's bound lies this share of its range's width past its range (a
#: joint pressed against its range is the ``limit`` status, not a divergence).
RANGE_MARGIN = 0.5
#: An unlimited slide: this many times the model's extent (``model.stat.extent``).
SLIDE_EXTENTS = 5.0
#: A velocity's bound: its position's bound crossed in 1/VELOCITY_RATE s.
VELOCITY_RATE = 100.0
#: A base below this fraction of its starting height has fallen.
BASE_HEIGHT = 0.5
#: A base tilted this much more than at its start (rad) has fallen over.
BASE_TILT = math.pi / 4


def state_bound(joint, offset: float, actuated: bool, extent: float) -> tuple[float, str]:
    """The position bound of a state joint (``|x| <= bound``, x = qpos - offset) and why."""
    if joint.range is not None:  # (just past it: a joint at its range is the limit status)
        lo, hi = joint.range
        return (max(abs(lo - offset), abs(hi - offset)) + RANGE_MARGIN * (hi - lo),
                f"its range and {RANGE_MARGIN:.0%} of its width (at its range: the limit "
                "status)")
    if joint.type == "hinge":
        if actuated:
            return ACTUATED_HINGE, "an unlimited actuated hinge: half a turn"
        return UNSTABLE_HINGE, "an unlimited unactuated hinge: past horizontal"
    return SLIDE_EXTENTS * extent, f"an unlimited slide: {SLIDE_EXTENTS:g} x the model's extent"


def _data_at_start(model):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return data


def _top(model, body: int) -> int:
    """The body's ancestor attached to the world (itself if it is)."""
    while int(model.body_parentid[body]) != 0:
        body = int(model.body_parentid[body])
    return body


def robot_joints(model, state_labels) -> list[int]:
    """The joints outside ``state_labels`` that belong to the robot: those in a tree under
    the world that also holds a state joint (a separate body, a ball or a target, moves
    on its own: its fall is not the robot's)."""
    names = [model.joint(j).name or f"#{j}" for j in range(model.njnt)]
    trees = {_top(model, int(model.jnt_bodyid[j])) for j in range(model.njnt)
             if names[j] in state_labels}
    return [j for j in range(model.njnt) if names[j] not in state_labels
            and _top(model, int(model.jnt_bodyid[j])) in trees]


def outside_bounds(model, state_labels) -> list[tuple[OutsideBound, str]]:
    """For every joint of the robot (:func:`robot_joints`) outside ``state_labels`` that can
    show a failure: its :class:`~mjfuzzy.plants.outside.OutsideBound` about its starting
    position (``qpos0``) and why (the module's table)."""
    data = _data_at_start(model)
    extent = float(model.stat.extent)
    out = []
    for j in robot_joints(model, state_labels):
        label = model.joint(j).name or f"#{j}"
        kind = mujoco.mjtJoint(int(model.jnt_type[j])).name[6:].lower()
        adr = int(model.jnt_qposadr[j])
        q0 = float(model.qpos0[adr])
        body = int(model.jnt_bodyid[j])
        root = int(model.body_parentid[body]) == 0
        if kind == "free":
            z0 = float(model.qpos0[adr + 2])
            t0 = float(tilt(model.qpos0[adr + 3:adr + 7]))
            out.append((OutsideBound(label, min_height=BASE_HEIGHT * z0,
                                     max_tilt=t0 + BASE_TILT),
                        f"a floating base: fallen below {BASE_HEIGHT:g} x its starting "
                        f"height {z0:.4g} m, or tilted past {math.degrees(BASE_TILT):.0f} deg"))
            continue
        if kind == "ball" or bool(model.jnt_limited[j]):
            continue  # (a limited joint at its range is the limit status already)
        axis = np.asarray(data.xaxis[j])
        vertical = abs(float(axis[2])) > 0.9
        if kind == "hinge":
            width, why = ((BASE_TILT, "a base's tilt: fallen over past "
                           f"{math.degrees(BASE_TILT):.0f} deg") if root and not vertical
                          else (UNSTABLE_HINGE, "an unlimited hinge outside the state: "
                                "swung away past a quarter turn"))
            out.append((OutsideBound(label, q0 - width, q0 + width), why))
        elif root and vertical:
            z0 = float(data.xpos[body][2])
            drop = (1 - BASE_HEIGHT) * z0 * float(np.sign(axis[2]))
            if z0 > 0:
                out.append((OutsideBound(label, q0 - abs(drop)) if drop > 0 else
                            OutsideBound(label, hi=q0 + abs(drop)),
                            f"a base's height: its body below {BASE_HEIGHT:g} x its starting "
                            f"height {z0:.4g} m"))
        elif not root:
            width = SLIDE_EXTENTS * extent
            out.append((OutsideBound(label, q0 - width, q0 + width),
                        f"an unlimited slide outside the state: {SLIDE_EXTENTS:g} x the "
                        "model's extent"))
    return out
