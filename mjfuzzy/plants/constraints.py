"""Equality constraints at a state: MuJoCo's joint, connect, weld and tendon couplings
(a gripper's twin fingers, a four-bar's closed loop) hold only if the joints outside the
state sit where the constraints put them. MuJoCo projects nothing by itself: set a state
joint and leave the others at ``qpos0``, and the equality rows' residual becomes a spring
force of its own (166 to 4182 N m of "holding force" on a closed-chain gripper).

:func:`project` moves the hinge and slide joints outside the state so that the active
equality rows' residual (``efc_pos`` of the rows with ``efc_type == mjCNSTR_EQUALITY``,
after ``mj_fwdPosition``) vanishes: Gauss-Newton with minimum-norm steps on a
finite-difference Jacobian (written here: MuJoCo has no projection onto its equality
constraints, and ``efc_J`` is sparse on large models). A model without active equality
constraints is left as it was, bit for bit.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["movable_joints", "equality_residual", "project", "RESIDUAL_TOL",
           "equality_names", "pinned_joints"]

#: An equality row whose residual (m or rad) is below this after :func:`project` holds.
RESIDUAL_TOL = 1e-8
_HINGE_SLIDE = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


def movable_joints(model, state_joint_ids) -> np.ndarray:
    """``(qpos address, dof address)`` rows of the joints :func:`project` may move: every
    hinge and slide not in the state, where the model has equality constraints (none
    otherwise)."""
    if model.neq == 0:
        return np.zeros((0, 2), int)
    state = set(int(j) for j in state_joint_ids)
    return np.array([(int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j]))
                     for j in range(model.njnt)
                     if int(model.jnt_type[j]) in _HINGE_SLIDE and j not in state],
                    int).reshape(-1, 2)


def equality_residual(model, data) -> np.ndarray:
    """The active equality rows' residual at ``data.qpos`` (runs ``mj_fwdPosition``)."""
    mujoco.mj_fwdPosition(model, data)
    n = data.nefc
    rows = data.efc_type[:n] == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    return np.array(data.efc_pos[:n][rows], float)


def equality_names(model) -> list[str]:
    """Each equality constraint as ``"TYPE NAME"`` (``#K`` where unnamed), model order."""
    out = []
    for i in range(model.neq):
        kind = mujoco.mjtEq(int(model.eq_type[i])).name[5:].lower()
        out.append(f"{kind} {model.eq(i).name or f'#{i}'}")
    return out


def _jacobian(model, data, qadr, r, step) -> np.ndarray:
    """d(residual)/d(qpos[qadr]) by forward differences (1-dof joints: qpos = dof)."""
    J = np.empty((r.size, len(qadr)))
    for c, a in enumerate(qadr):
        keep = data.qpos[a]
        data.qpos[a] = keep + step
        J[:, c] = (equality_residual(model, data) - r) / step
        data.qpos[a] = keep
    return J


def project(model, data, movable, state=None, start=None, iters: int = 40,
            step: float = 1e-7) -> float:
    """Move the joints ``movable`` so that the active equality constraints hold, in
    position and in velocity; every other joint is kept. Returns the largest position
    residual left (0 where there is none).

    Parameters
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    movable : array (k, 2) of int
        ``(qpos, dof)`` addresses (:func:`movable_joints`).
    state : array (s, 2) of int, optional
        ``(qpos, dof)`` of the state's joints, whose velocities the movable joints' are
        solved against (J_m qdot_m = -J_s qdot_s, minimum norm).
    start : array (s,), optional
        The state joints' positions the chain was closed at before they were set (the
        reference pose): the state joints are then moved there in steps of at most 0.2
        (rad or m), the chain closed at each, so that it stays on the branch of its
        reference pose (a four-bar does not flip to its crossed assembly).
    iters : int
        Gauss-Newton iterations at most.
    step : float
        The finite difference of the Jacobian (rad or m).
    """
    movable = np.asarray(movable, int).reshape(-1, 2)
    if model.neq == 0 or not np.any(data.eq_active):
        return 0.0
    r = equality_residual(model, data)
    if not movable.size or not r.size:
        return float(np.max(np.abs(r), initial=0.0))
    qm = movable[:, 0]
    if start is not None and state is not None and len(state):
        sq = np.asarray(state, int).reshape(-1, 2)[:, 0]
        target = data.qpos[sq].copy()
        start = np.asarray(start, float)
        legs = int(np.ceil(np.max(np.abs(target - start), initial=0.0) / 0.2))
        for t in np.arange(1, legs) / max(legs, 1):  # the way there, closed at each step
            data.qpos[sq] = start + t * (target - start)
            _close(model, data, qm, equality_residual(model, data), iters, step)
        data.qpos[sq] = target
        r = equality_residual(model, data)
    r = _close(model, data, qm, r, iters, step)
    if state is not None and len(state):  # the velocities the constraints allow
        state = np.asarray(state, int).reshape(-1, 2)
        Jm = _jacobian(model, data, qm, r, step)
        Js = _jacobian(model, data, state[:, 0], r, step)
        rate = Js @ data.qvel[state[:, 1]] + Jm @ data.qvel[movable[:, 1]]
        data.qvel[movable[:, 1]] += np.linalg.lstsq(Jm, -rate, rcond=None)[0]
        equality_residual(model, data)  # (data's positions computed again)
    return float(np.max(np.abs(r), initial=0.0))


def _close(model, data, qm, r, iters, step) -> np.ndarray:
    """Gauss-Newton on ``qpos[qm]`` from ``r`` (backtracking); returns the residual."""
    for _ in range(iters):
        if np.max(np.abs(r)) <= 0.01 * RESIDUAL_TOL:
            break
        dq = np.linalg.lstsq(_jacobian(model, data, qm, r, step), -r, rcond=None)[0]
        start = data.qpos[qm].copy()
        for _ in range(12):  # backtracking: the full step, then halves, while it helps
            data.qpos[qm] = start + dq
            r_new = equality_residual(model, data)
            if np.max(np.abs(r_new)) < np.max(np.abs(r)):
                break
            dq = 0.5 * dq
        else:  # no step helps: the closest the chain gets
            data.qpos[qm] = start
            r = equality_residual(model, data)
            break
        r = r_new
    return r


def _chain(model, body: int, stop: set) -> list[int]:
    """The bodies from ``body`` up to (not including) the first in ``stop`` or the world."""
    out = []
    while body > 0 and body not in stop:
        out.append(body)
        body = int(model.body_parentid[body])
    return out


def _ancestors(model, body: int) -> set:
    out = set()
    while body > 0:
        out.add(body)
        body = int(model.body_parentid[body])
    return out | {0}


def pinned_joints(model, keep=()) -> dict:
    """``{joint id: reason}`` for the 1-dof joints whose position an equality constraint
    fixes given the others: a joint equality's first joint (``joint1 = poly(joint2)``);
    in a loop that a connect or weld closes (the bodies from each of its two bodies, or
    sites', up to their common ancestor), as many of the loop's hinges and slides as the
    constraint takes degrees of freedom (the rank of its rows' Jacobian at ``qpos0``: a
    four-bar's connect 2 of its 3 hinges, a five-bar's 2 of 4), chosen deepest first among
    the joints not in ``keep`` (ids: the actuated ones, which stay states). Only
    constraints active at ``qpos0``."""
    out = {}
    names = equality_names(model)
    keep = set(int(j) for j in keep)
    for i in range(model.neq):
        if not model.eq_active0[i]:
            continue
        kind = int(model.eq_type[i])
        a, b = int(model.eq_obj1id[i]), int(model.eq_obj2id[i])
        if kind == int(mujoco.mjtEq.mjEQ_JOINT):
            other = model.joint(b).name or f"#{b}" if b >= 0 else None
            out.setdefault(a, f"slaved to joint {other!r} by the equality '{names[i]}'"
                           if other else f"held fixed by the equality '{names[i]}'")
        elif kind in (int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_WELD)):
            if int(model.eq_objtype[i]) == int(mujoco.mjtObj.mjOBJ_SITE):  # site1/site2
                a, b = int(model.site_bodyid[a]), int(model.site_bodyid[b])
            common = _ancestors(model, a) & _ancestors(model, b)
            loop = _chain(model, a, common) + _chain(model, b, common)
            joints = [j for j in range(model.njnt) if int(model.jnt_bodyid[j]) in loop
                      and int(model.jnt_type[j]) in _HINGE_SLIDE]
            for j in _loop_pins(model, i, joints, keep | set(out)):
                out.setdefault(j, f"in the loop the equality '{names[i]}' closes")
    return out


def _loop_pins(model, i: int, joints: list, keep: set) -> list:
    """Of a loop's ``joints``, the ones equality ``i`` pins: as many as the rank of its
    rows' Jacobian over all of them, deepest first among those not in ``keep``, each
    taken where it adds to the rank."""
    if not joints:
        return []
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    r = equality_residual(model, data)
    rows = np.flatnonzero(data.efc_type[:data.nefc]
                          == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY))
    mine = data.efc_id[rows] == i
    qadr = [int(model.jnt_qposadr[j]) for j in joints]
    J = _jacobian(model, data, qadr, r, 1e-7)[mine]
    if not J.size:
        return []
    scale = max(float(np.abs(J).max()), 1e-300)
    need = int(np.linalg.matrix_rank(J, tol=1e-6 * scale))
    chosen: list[int] = []
    for c in sorted(range(len(joints)), key=lambda c: -joints[c]):  # deepest first
        if len(chosen) == need:
            break
        if joints[c] in keep:
            continue
        if np.linalg.matrix_rank(J[:, chosen + [c]], tol=1e-6 * scale) > len(chosen):
            chosen.append(c)
    return [joints[c] for c in chosen]
