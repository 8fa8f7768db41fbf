"""Which joints ``mjfuzzy init`` puts in the state and where their operating points sit:
the unactuated joints the inputs reach (:func:`reachable_only`), a true reason for each
joint left out (:func:`left_out_reason`), the offsets (0, mid-range, or a keyframe's
pose: :func:`range_offset`) and the passive joints moved to where they hang at rest
(:func:`balance`)."""

from __future__ import annotations

import math

import numpy as np

from ..plants.constraints import pinned_joints
from ..plants.equilibrium import inverse_force
from ..plants.inventory import floating_base
from ..plants.mjcf import JointMap, PlantSpec, object_id, object_labels
from ..plants.mujoco_plant import MujocoPlant
from .preflight import ILL_CONDITIONED

__all__ = ["range_offset", "reachable_only", "left_out_reason", "balance", "closed_joints"]


def range_offset(j, keyed=None) -> float:
    """0, or mid-range where 0 lies outside a joint's range or within 10% of its ends;
    with ``keyed`` (a model whose ``qpos0`` is a keyframe's), the joint's qpos there."""
    if keyed is not None:
        return float(keyed.qpos0[keyed.jnt_qposadr[j.index]])
    lo, hi = j.range if j.range is not None else (-math.inf, math.inf)
    margin = 0.1 * (hi - lo) if math.isfinite(hi - lo) else 0.0
    return 0.0 if lo + margin <= 0 <= hi - margin else 0.5 * (lo + hi)


def reachable_only(xml, joints, acts, te, substeps, keyframe=None, model=None):
    """The candidate state joints without the unactuated ones the inputs do not reach:
    of the unactuated joints :func:`~mjfuzzy.plants.inventory.state_joints` finds in the
    actuated chain, keep each whose modes of the free (u = 0) local model at the origin
    (those it takes a share of 0.1 or more of) u controls well (the PBH test per mode,
    with :mod:`.preflight`'s thresholds), and each in an unstable mode (a pole on a cart:
    leaving it out would hide the mode the law exists for). A sprung link chained to a
    driven one (dm_control's lqr) stays; a joint in a mode u cannot move, or barely, would
    make (A, B) uncontrollable or its gains huge, and is left out. Returns ``(kept
    joints, labels of those left out)``."""

    actuated = {name for a in acts for name in a.joints}
    passive = [i for i, j in enumerate(joints) if j.label not in actuated]
    if not passive:
        return joints, []
    keyed = model if keyframe is not None else None
    spec = PlantSpec(xml, tuple(JointMap(j.label, range_offset(j, keyed)) for j in joints),
                     tuple(a.label for a in acts), te, substeps, keyframe=keyframe)
    plant = MujocoPlant(spec)
    A, B = plant.linearize(np.zeros(2 * len(joints)), np.zeros(len(acts)))
    lam, vec = np.linalg.eig(A)
    k, n = len(joints), A.shape[0]
    unstable, good, poor = set(), set(), set()
    for col in range(n):
        s = np.linalg.svd(np.hstack([A - lam[col] * np.eye(n), B]), compute_uv=False)
        ratio = s[-1] / s[0] if s[0] > 0 else 0.0
        v = np.abs(vec[:, col])
        share = np.maximum(v[:k], v[k:]) / max(float(v.max()), 1e-300)
        mine = {i for i in passive if share[i] > 0.1}
        if abs(lam[col]) > 1 + 1e-6:
            unstable |= mine  # its joints are what the law must move
        elif ratio < 1.0 / ILL_CONDITIONED:
            poor |= mine  # a stable mode u cannot move, or barely
        else:
            good |= mine
    kept = unstable | (good - poor)
    return ([j for i, j in enumerate(joints) if i not in passive or i in kept],
            [joints[i].label for i in passive if i not in kept])


def closed_joints(model, acts) -> dict:
    """``{label: reason}`` of the unactuated hinges and slides an equality constraint puts
    (:func:`~mjfuzzy.plants.constraints.pinned_joints`: a twin finger slaved to its
    driver, a four-bar's coupler and rocker): they are no states, and every pose has them
    where the constraint puts them."""
    actuated = {name for a in acts for name in a.joints}
    labels = object_labels(model, "joint")
    ids = [j for j, label in enumerate(labels) if label in actuated]
    return {labels[j]: why for j, why in pinned_joints(model, keep=ids).items()
            if labels[j] not in actuated}


def left_out_reason(model, label: str, state: set, unreachable, closed=None) -> str:
    """Why the 1-dof joint ``label`` is not in the state, truthfully: an equality
    constraint puts it, the inputs cannot reach it, it is a floating base's, or its body
    is not in the actuated chain."""
    if closed and label in closed:
        return f"{closed[label]}: its position follows from the state's"
    if label in unreachable:
        return ("a passive joint the inputs do not reach (a stable mode of it that u cannot "
                "move, or barely: the PBH test at the origin): it moves on its own")
    body = int(model.jnt_bodyid[object_id(model, "joint", label)])
    if floating_base(model, body):
        return "a floating base's joint (its body's other joints too): it evolves freely"
    labels = object_labels(model, "joint")
    roots = {int(model.body_rootid[model.jnt_bodyid[i]]) for i, name in enumerate(labels)
             if name in state}
    root = int(model.body_rootid[body])
    if root not in roots:
        return "a separate body's (not in the actuated chain): it evolves freely"
    return "not reached by any input's chain: it evolves freely"


def balance(xml, joints, acts, offsets, te, substeps, keyframe=None) -> list[float]:
    """The offsets with each unactuated state joint moved to where no force is needed to
    hold it (Newton on ``qfrc_inverse`` of those dofs, the actuated joints at their
    offsets): no input can hold an unactuated joint off its balance, so the state's
    origin must be the balance itself (Gymnasium's pole is drawn 1 mm off vertical:
    upright is qpos -0.00167). Kept as they are where Newton does not converge within
    0.2 of the start or leaves the joint's range."""

    actuated = {name for a in acts for name in a.joints}
    free = [i for i, j in enumerate(joints) if j.label not in actuated]
    if not free:
        return list(offsets)
    spec = PlantSpec(xml, tuple(JointMap(j.label) for j in joints),
                     tuple(a.label for a in acts), te, substeps, keyframe=keyframe)
    plant = MujocoPlant(spec)
    q = np.array(offsets, float)
    k = len(joints)
    dofs = plant._vadr[free]

    def force(qq):
        return inverse_force(plant, np.concatenate([qq, np.zeros(k)]))[dofs]

    f = force(q)
    for _ in range(20):
        if np.max(np.abs(f)) < 1e-10:
            break
        J = np.empty((len(free), len(free)))
        for c, i in enumerate(free):
            dq = np.zeros(k)
            dq[i] = 1e-6
            J[:, c] = (force(q + dq) - force(q - dq)) / 2e-6
        try:
            q[free] -= np.linalg.solve(J, f)
        except np.linalg.LinAlgError:
            return list(offsets)
        f = force(q)
    moved = np.abs(q - np.asarray(offsets)).max()
    inside = all(j.range is None or j.range[0] <= q[i] <= j.range[1]
                 for i, j in enumerate(joints))
    if np.max(np.abs(f)) > 1e-8 or moved > 0.2 or not inside:
        return list(offsets)
    return [float(v) if i in free and abs(v - offsets[i]) > 1e-12 else offsets[i]
            for i, v in enumerate(q)]
