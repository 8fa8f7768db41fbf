"""Joints outside the state that can fail a run: a floating base that fell or tipped over,
an unactuated joint that swung away, while the joints of the state settle.

A scenario file lists them as ``[[outside]]`` tables (``mjfuzzy init`` writes one for each
joint outside the state that can fail). Once the loop is done they are checked on the
simulator's positions it recorded at every step (:func:`first_violation`), and an episode
whose robot left them is ``diverged`` at that step with the joint named, its entries
after it NaN (``mjfuzzy.loop.post_checks``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import ConfigError, UnknownNameError
from .mjcf import object_id, object_labels

__all__ = ["OutsideBound", "ResolvedOutside", "resolve_outside", "first_violation", "tilt"]


@dataclass(frozen=True)
class OutsideBound:
    """A joint outside the state and where it fails the run.

    Parameters
    ----------
    joint : str
        The joint (``#K``: the model's K-th joint, where it is unnamed).
    lo, hi : float
        A hinge or slide: its qpos must stay in ``[lo, hi]`` (rad or m; infinite ends are
        no bound).
    min_height : float
        A free joint: the height of its body's frame (qpos z, m) must stay above it.
    max_tilt : float
        A free joint: the angle between its body's z axis and the world's (rad) must stay
        below it.
    """

    joint: str
    lo: float = -math.inf
    hi: float = math.inf
    min_height: float = -math.inf
    max_tilt: float = math.inf

    def __post_init__(self):
        for key in ("lo", "hi", "min_height", "max_tilt"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v):
                raise ConfigError(f"[[outside]] {self.joint!r}: {key} must be a number; got "
                                  f"{v!r}")
        if not self.lo < self.hi:
            raise ConfigError(f"[[outside]] {self.joint!r}: range must have lo < hi; got "
                              f"[{self.lo:g}, {self.hi:g}]")
        if not self.max_tilt > 0:
            raise ConfigError(f"[[outside]] {self.joint!r}: max_tilt must be > 0 rad; got "
                              f"{self.max_tilt:g}")

    def describe(self) -> dict:
        """JSON-ready (infinite ends as None)."""
        return {k: (None if isinstance(v, float) and math.isinf(v) else v)
                for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class ResolvedOutside:
    """An :class:`OutsideBound` on a compiled model: its qpos address and type."""

    bound: OutsideBound
    qposadr: int
    free: bool


def _joint_id(model, name: str) -> int:
    try:
        return object_id(model, "joint", name)
    except UnknownNameError:
        raise UnknownNameError(f"[[outside]]: the model has no joint named {name!r}; known: "
                               f"{object_labels(model, 'joint')}") from None


def resolve_outside(model, bounds, state_joints=()) -> tuple[ResolvedOutside, ...]:
    """``bounds`` (OutsideBound) on ``model``, checked: each names a joint of the model that
    is not one of ``state_joints`` (ids), a hinge or slide with ``lo``/``hi``, or a free
    joint with ``min_height``/``max_tilt``."""
    out, seen, state = [], set(), set(np.atleast_1d(state_joints).tolist())
    for b in bounds:
        j = _joint_id(model, b.joint)
        if j in seen:
            raise ConfigError(f"[[outside]] names joint {b.joint!r} twice")
        seen.add(j)
        if j in state:
            raise ConfigError(f"[[outside]] {b.joint!r} is a joint of the state: its bound "
                              "belongs in its [[states]] table (bound = ...)")
        kind = int(model.jnt_type[j])
        free = kind == int(mujoco.mjtJoint.mjJNT_FREE)
        one = kind in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        if not (free or one):
            raise ConfigError(f"[[outside]] {b.joint!r} is a ball joint: give a bound for a "
                              "hinge, a slide or a free joint")
        if free and (math.isfinite(b.lo) or math.isfinite(b.hi)):
            raise ConfigError(f"[[outside]] {b.joint!r} is a free joint: bound it with "
                              "min_height and max_tilt, not range")
        if one and (math.isfinite(b.min_height) or math.isfinite(b.max_tilt)):
            raise ConfigError(f"[[outside]] {b.joint!r} is a hinge or slide: bound it with "
                              "range = [lo, hi], not min_height or max_tilt")
        out.append(ResolvedOutside(b, int(model.jnt_qposadr[j]), free))
    return tuple(out)


def tilt(quat) -> np.ndarray:
    """The angle (rad) between a body's z axis and the world's, for unit quaternions
    ``(w, x, y, z)`` in the last axis: ``arccos(1 - 2 (x^2 + y^2))``."""
    q = np.asarray(quat, float)
    return np.arccos(np.clip(1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2), -1.0, 1.0))


def first_violation(qpos, checks) -> tuple[int, str] | None:
    """The first time index t (>= 1) at which a position ``qpos[t]`` (shape (T, nq)) leaves
    one of ``checks`` (ResolvedOutside), with a line naming the joint, or None."""
    first = None
    with np.errstate(invalid="ignore"):  # NaN rows (after an episode's end): no violation
        for c in checks:
            b, a = c.bound, c.qposadr
            if c.free:
                z, angle = qpos[1:, a + 2], tilt(qpos[1:, a + 3:a + 7])
                tests = ((z < b.min_height, z, "below its min_height", b.min_height),
                         (angle > b.max_tilt, angle, "tilted past its max_tilt", b.max_tilt))
            else:
                q = qpos[1:, a]
                tests = ((q < b.lo, q, "below its range's low end", b.lo),
                         (q > b.hi, q, "above its range's high end", b.hi))
            for hit, value, what, limit in tests:
                idx = np.nonzero(hit)[0]
                if idx.size and (first is None or idx[0] + 1 < first[0]):
                    t = int(idx[0]) + 1
                    first = (t, f"outside the state: {b.joint} {value[idx[0]]:.4g} {what} "
                                f"{limit:.4g}")
    return first
