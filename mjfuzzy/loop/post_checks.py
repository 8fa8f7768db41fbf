"""What the loop checks on a MuJoCo run's recorded positions once it is done: joints
outside the state that left their ``[[outside]]`` bounds (the episode then ends as
diverged there, as if the loop had stopped it) and joints that reached their range (the
``limit`` status)."""

from __future__ import annotations

import mujoco
import numpy as np

from ..plants.outside import first_violation
from .events import record_event

__all__ = ["outside_state", "joint_limits", "LIMIT_TOL"]


#: A joint within this fraction of its range's width of an end has reached it.
LIMIT_TOL = 1e-3


def outside_state(bplant, QP, S, taken, status, diverged, events) -> None:
    """MuJoCo plants with ``[[outside]]`` bounds: an episode whose joint outside the state
    left its bound at time t (a fallen base, a swung-away joint) is ``diverged`` at t, as
    if the loop had stopped it there: ``taken`` = t, an ``outside_state`` event naming the
    joint, and every entry after it NaN (the booleans True), like a state beyond its bound.
    Checked on the recorded positions once the loop is done (each episode is independent:
    what it did after t touches no other)."""
    checks = getattr(bplant.proto, "outside", ())
    if not checks:
        return
    T = S["u"].shape[0]
    for i in range(QP.shape[1]):
        hit = first_violation(QP[:taken[i] + 1, i], checks)
        if hit is None:
            continue
        t, text = hit
        status[i], diverged[i], taken[i] = "diverged", t, t
        kept = [e for e in events[i] if e["k"] <= t]  # what happened before the stop
        for e in kept:
            if e["last_k"] > t:
                e["count"], e["last_k"] = e["count"] - (e["last_k"] - t), t
        events[i][:] = kept
        record_event(events[i], t, "outside_state", text)
        for v in S.values():
            start = t + 1 if v.shape[0] == T + 1 else t
            v[start:, i] = True if v.dtype == bool else np.nan
        QP[t + 1:, i] = np.nan


def joint_limits(bplant, QP, taken, status, events) -> list[dict]:
    """MuJoCo plants: a joint (mapped or not) that reached its range makes the run's
    status ``limit`` (a ``joint_limit`` event at the first such step; a diverged run
    stays diverged). Returns, per episode, each hinge or slide outside the state with
    its largest excursion from where it started (``metrics()["unmapped_excursion"]``)."""

    model = getattr(bplant.proto, "model", None)
    mapped = set(np.atleast_1d(getattr(bplant.proto, "_qadr", [])).tolist())
    out = [{} for _ in range(QP.shape[1])]
    if model is None:
        return out
    single = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    joints = [j for j in range(model.njnt) if int(model.jnt_type[j]) in single]
    for i in range(QP.shape[1]):
        q = QP[:taken[i] + 1, i]
        excursion = {}
        for j in joints:
            adr, name = int(model.jnt_qposadr[j]), model.joint(j).name or f"#{j}"
            if model.jnt_limited[j]:
                lo, hi = model.jnt_range[j]
                tol = LIMIT_TOL * (hi - lo)
                with np.errstate(invalid="ignore"):  # NaN after a divergence: no hit
                    hit = np.nonzero((q[:, adr] <= lo + tol) | (q[:, adr] >= hi - tol))[0]
                if hit.size:
                    if status[i] == "ok":
                        status[i] = "limit"
                    record_event(events[i], int(hit[0]), "joint_limit",
                                 f"joint {name} reached its range [{lo:g}, {hi:g}]")
            if adr not in mapped:
                with np.errstate(invalid="ignore"):
                    excursion[name] = float(np.nanmax(np.abs(q[:, adr] - q[0, adr])))
        out[i] = excursion
    return out
