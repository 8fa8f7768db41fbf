"""The default camera, chosen from a model's geometry: from the side for motion in a
vertical plane, from above for motion in the horizontal plane, a three-quarter view of a
3-D arm; the latter two framing the whole reach."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..plants.gl import import_mujoco

__all__ = ["View", "default_view", "motion_plane"]


#: The free camera's angles (degrees) for each kind of motion :func:`default_view` tells
#: apart: a side view for motion in a vertical plane (the paper's cart-pole and arm), a
#: top-down view for motion in the horizontal plane, a three-quarter view otherwise.
SIDE_ELEVATION, TOP_ELEVATION = -8.0, -90.0
OBLIQUE_AZIMUTH, OBLIQUE_ELEVATION = 135.0, -25.0
#: Joint axes within this angle (degrees) of a direction count as along it.
AXIS_TOLERANCE_DEG = 10.0
#: Room left around the reach: the camera stands this much farther than the distance at
#: which the reach's bounding sphere would touch the image's edges.
FRAME_MARGIN = 1.1


class View(NamedTuple):
    """A free camera's placement, from :func:`default_view`.

    Attributes
    ----------
    lookat : numpy.ndarray
        The point looked at (world frame, metres), with the model at ``qpos0``.
    distance : float
        From the camera to ``lookat`` (metres).
    azimuth, elevation : float
        The camera's angles in degrees, as ``mujoco.MjvCamera`` takes them (elevation -90:
        looking straight down).
    track : int or None
        A body whose subtree centre of mass the camera follows (``lookat`` moves with it
        from its place at ``qpos0``), or None for a camera that stays put.
    motion : str
        What decided the angles: ``"vertical"`` (planar motion in a vertical plane),
        ``"horizontal"`` (planar motion in the horizontal plane), ``"spatial"`` (any other
        motion) or ``"static"`` (no movable body).
    """

    lookat: np.ndarray
    distance: float
    azimuth: float
    elevation: float
    track: int | None
    motion: str


def _unit(v) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return None if n < 1e-12 else np.asarray(v, float) / n


def motion_plane(model, data) -> tuple[str, np.ndarray | None]:
    """How the joints move the bodies, from their world axes at ``data`` (``qpos0``).

    Returns ``(kind, normal)``: ``"vertical"`` or ``"horizontal"`` with the unit normal of
    the plane that all motion stays in (every hinge axis along the normal, every slide
    across it; rotation about parallel axes keeps them parallel, so what holds at ``qpos0``
    holds at every pose); ``"spatial"`` with None for motion in 3-D (ball or free joints,
    hinges not parallel, three independent slides) or in a tilted plane; ``"static"`` with
    None for no joints. Vertical and horizontal are about world +z, the up of MuJoCo's
    free camera (and of gravity in dm_control's models): the camera must look along the
    normal, whichever way gravity points.
    """
    mj = import_mujoco()
    if model.njnt == 0:
        return "static", None
    types = np.asarray(model.jnt_type)
    if np.any((types == int(mj.mjtJoint.mjJNT_FREE)) | (types == int(mj.mjtJoint.mjJNT_BALL))):
        return "spatial", None
    up = np.array([0.0, 0.0, 1.0])
    axes = np.array([_unit(a) for a in data.xaxis])
    hinges = axes[types == int(mj.mjtJoint.mjJNT_HINGE)]
    slides = axes[types == int(mj.mjtJoint.mjJNT_SLIDE)]
    cos_tol = np.cos(np.radians(AXIS_TOLERANCE_DEG))
    sin_tol = np.sin(np.radians(AXIS_TOLERANCE_DEG))
    crossing = [np.cross(slides[0], s) for s in slides[1:]]
    crossing = [c for c in crossing if np.linalg.norm(c) > sin_tol]
    if len(hinges):
        normal = hinges[0]
    elif crossing:  # slides only: the plane of the first two that are not parallel
        normal = _unit(crossing[0])
    else:  # slides along one line: seen across it, from the side if it can be
        normal = _unit(np.cross(slides[0], up))
        if normal is None:  # a vertical line lies in every vertical plane
            normal = np.array([0.0, 1.0, 0.0])
    if np.any(np.abs(hinges @ normal) < cos_tol) or np.any(np.abs(slides @ normal) > sin_tol):
        return "spatial", None
    tilt = abs(float(normal @ up))
    if tilt >= cos_tol:
        return "horizontal", normal
    if tilt <= sin_tol:
        return "vertical", normal
    return "spatial", None


def _reach(model, data):
    """A sphere ``(centre, radius)`` holding every pose of the model's bodies, or None when
    a body can go arbitrarily far (a free joint or a slide without a range).

    Along each body's chain of joints from the world, slides before the first hinge move
    the chain rigidly (their axes never turn): they add a box of displacements (their
    ranges); from the first hinge (or ball) on, a geom stays within the sum of the
    distances from joint anchor to joint anchor and on to the geom, plus its bounding
    radius and the ranges of later slides (the triangle inequality, whatever the joint
    angles). The
    static geoms of bodies other than the world (a robot's base) count as they are;
    planes, height fields and geoms hidden by default (groups above 2) do not."""
    mj = import_mujoco()
    slide, free = int(mj.mjtJoint.mjJNT_SLIDE), int(mj.mjtJoint.mjJNT_FREE)
    skip = (int(mj.mjtGeom.mjGEOM_PLANE), int(mj.mjtGeom.mjGEOM_HFIELD))
    parts = []  # (centre, box_lo, box_hi, radius) per geom
    for gi in range(model.ngeom):
        b = int(model.geom_bodyid[gi])
        if b == 0 or int(model.geom_type[gi]) in skip or model.geom_group[gi] > 2:
            continue
        chain = []  # joints from the world down to body b
        while b != 0:
            adr, num = int(model.body_jntadr[b]), int(model.body_jntnum[b])
            chain[:0] = list(range(adr, adr + num))
            b = int(model.body_parentid[b])
        lo, hi = np.zeros(3), np.zeros(3)
        radius = float(model.geom_rbound[gi])
        point = None  # the anchor of the first hinge, once met
        last = None
        for j in chain:
            jt = int(model.jnt_type[j])
            if jt == free:
                return None
            if jt == slide:
                if not model.jnt_limited[j]:
                    return None
                q0 = model.qpos0[model.jnt_qposadr[j]]
                seg = np.outer(np.asarray(model.jnt_range[j], float) - q0, data.xaxis[j])
                if point is None:
                    lo, hi = lo + seg.min(axis=0), hi + seg.max(axis=0)
                else:
                    radius += float(np.abs(model.jnt_range[j] - q0).max())
                continue
            anchor = np.asarray(data.xanchor[j], float)
            if point is None:
                point = anchor
            else:
                radius += float(np.linalg.norm(anchor - last))
            last = anchor
        geom = np.asarray(data.geom_xpos[gi], float)
        if point is None:
            parts.append((geom, lo, hi, radius))
        else:
            parts.append((point, lo, hi, radius + float(np.linalg.norm(geom - last))))
    if not parts:
        return None
    lows = np.array([c + lo - r for c, lo, _, r in parts])
    highs = np.array([c + hi + r for c, _, hi, r in parts])
    centre = 0.5 * (lows.min(axis=0) + highs.max(axis=0))
    radius = max(float(np.linalg.norm(np.maximum(np.abs(c + lo - centre),
                                                 np.abs(c + hi - centre)))) + r
                 for c, lo, hi, r in parts)
    return centre, radius


def _com_radius(model, data, root: int) -> float:
    """Radius of the moving bodies' geoms around the subtree centre of mass of ``root``,
    at ``data``'s pose (the floor and rails of a scene are static, so they do not widen
    the view)."""
    moving = model.body_weldid[model.geom_bodyid] != 0
    if not moving.any():
        return max(float(model.stat.extent), 0.5)
    centre = data.subtree_com[root]
    reach = np.linalg.norm(data.geom_xpos[moving] - centre, axis=-1) \
        + model.geom_rbound[moving]
    return float(max(np.max(reach), 0.3))


def default_view(model, aspect: float = 4 / 3) -> View:
    """The free camera for a model, chosen from its geometry alone.

    The angles follow the joints' motion (:func:`motion_plane`): seen from the side,
    across the plane, when the motion lies in a vertical plane (the paper's cart-pole and
    arm); from straight above when it lies in the horizontal plane (all hinge axes
    vertical, slides horizontal: dm_control's reacher and point mass); from a
    three-quarter view above otherwise (a 3-D arm such as the Kinova Jaco).

    Side views follow the subtree centre of mass of body 1 at 3.2 times the moving geoms'
    radius around it, raised by a quarter of that radius (the pole's tip is in frame),
    as this renderer always did. The other views look at the centre of a sphere that holds
    every pose the joints' ranges allow (:func:`_reach`) from where that sphere fits the
    image with a margin (:data:`FRAME_MARGIN`); a model whose bodies can go arbitrarily
    far (a free joint, a slide without range) is followed instead.

    Parameters
    ----------
    model : mujoco.MjModel
    aspect : float, optional
        Image width over height: a portrait image fits the reach across its width.

    Returns
    -------
    View
        ``(lookat, distance, azimuth, elevation, track, motion)``; ``lookat`` is for the
        model at ``qpos0``.
    """
    mj = import_mujoco()
    data = mj.MjData(model)
    mj.mj_forward(model, data)
    root = 1 if model.nbody > 1 else 0
    moving = bool(np.any(model.body_weldid[model.geom_bodyid] != 0))
    kind, normal = motion_plane(model, data)
    if not moving:
        kind = "static"
    if kind in ("vertical", "static"):
        azimuth = 90.0 if normal is None else float(
            np.degrees(np.arctan2(normal[1], normal[0])) % 180.0)
        r = _com_radius(model, data, root)
        lookat = np.array(data.subtree_com[root], float)
        lookat[2] += 0.25 * r  # frame the pole tip, not its COM
        return View(lookat, 3.2 * r, azimuth, SIDE_ELEVATION, root, kind)
    azimuth, elevation = (90.0, TOP_ELEVATION) if kind == "horizontal" else \
        (OBLIQUE_AZIMUTH, OBLIQUE_ELEVATION)
    reach = _reach(model, data)
    if reach is None:  # unbounded: follow the system as a side view does
        r = _com_radius(model, data, root)
        return View(np.array(data.subtree_com[root], float), 3.2 * r, azimuth, elevation,
                    root, kind)
    centre, radius = reach
    half = np.arctan(np.tan(np.radians(model.vis.global_.fovy) / 2) * min(1.0, aspect))
    return View(centre, FRAME_MARGIN * radius / np.sin(half), azimuth, elevation, None, kind)
