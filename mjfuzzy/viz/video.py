"""Offscreen videos of runs, rendered from saved trajectories.

Frames are drawn after simulating, from the trajectory's stored positions, so rendering
never changes the physics, and the same trajectory always gives the same frames. MuJoCo
renders offscreen through EGL by default (``MUJOCO_GL=egl``, set in ``mjfuzzy/__init__``
before MuJoCo is imported): a GPU where there is one, Mesa's llvmpipe where there is not.
On a software renderer shadows, reflections and multisampling cost most of a frame
(``python benchmarks/render.py``), so ``quality="auto"`` turns them off there.

A frame holds the model (seen by :func:`default_view`'s camera, chosen from the model's
geometry: from the side for motion in a vertical plane, following the system as before;
from above for motion in the horizontal plane; a three-quarter view of a 3-D arm; the
latter two framing the whole reach), optionally a translucent *ghost* of a
second trajectory (the analytic plant's run), a text overlay (k, t and the current
masses) and optionally a plot panel (x, x_hat and u with a moving cursor).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import queue
import signal
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import ConfigError, RenderError, UnknownNameError
from ..output.progress import progress_bar
from ..output.staging import check_file, staged_file
from ..plants import ArmParams, PendulumParams
from ..plants.assets import model_path
from ..plants.gl import GL_HINT, check_backend, import_mujoco, quiet_gl
from ..plants.mjcf import load_model
from ..plants.mujoco_models import variant_for
from ..plants.pendulum import cart_positions
from ..ts.kernels import cpu_threads

__all__ = ["VideoOptions", "Renderer", "render_frames", "write_video", "make_video",
           "check_output", "frame_steps", "scene_model", "read_video", "bundled_scene",
           "View", "default_view", "motion_plane", "check_renderer", "render_workers"]

#: Colour of the ghost (the analytic run): pale and translucent over the MuJoCo model.
GHOST_RGBA = (0.85, 1.0, 0.85, 0.28)
SOFTWARE_GL = ("llvmpipe", "softpipe", "swrast", "software")


@dataclass(frozen=True)
class VideoOptions:
    """How to render a video.

    Attributes
    ----------
    fps : int
        Frames per second; frames sample the trajectory at real time.
    size : tuple of int
        Render width and height in pixels (the plot panel adds to the width).
    camera : str or None
        A camera of the scene by name, or None for :func:`default_view`'s, chosen from
        the model's geometry.
    ghost : bool
        Draw the ghost trajectory (if one is given) as a translucent copy.
    plot : bool
        Add a plot panel beside the render.
    overlay : bool
        Draw the k / t / masses text.
    quality : {"auto", "fast", "full"}
        "fast": no shadows, reflections, skybox or multisampling; "full": the model's
        visuals;
        "auto": fast on a software OpenGL renderer, full on a GPU.
    """

    fps: int = 30
    size: tuple[int, int] = (640, 480)
    camera: str | None = None
    ghost: bool = False
    plot: bool = False
    overlay: bool = True
    quality: str = "auto"

    def __post_init__(self):
        if not (isinstance(self.fps, int) and 1 <= self.fps <= 240):
            raise ConfigError(f"fps must be an integer in [1, 240]; got {self.fps}")
        w, h = self.size
        if w < 16 or h < 16:
            raise ConfigError(f"video size must be at least 16x16; got {w}x{h}")
        if w % 2 or h % 2:  # H.264 (yuv420p) takes even sizes only: refused before rendering
            raise ConfigError(f"video size must be even in both dimensions (H.264); got "
                              f"{w}x{h}: give e.g. {w + w % 2}x{h + h % 2}")
        if self.quality not in ("auto", "fast", "full"):
            raise ConfigError(f"quality must be auto, fast or full; got {self.quality!r}")


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> ``(640, 480)``."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--size must be WIDTHxHEIGHT like 640x480; got {text!r}") from None
    return w, h


#: Written into every video mjfuzzy encodes (the mp4's comment tag, a gif's comment
#: block): an existing file that lacks it is not mjfuzzy's, and is replaced only with
#: ``--force``.
VIDEO_MARK = b"written by mjfuzzy"


def written_by_mjfuzzy(path) -> bool:
    """Whether the video at ``path`` carries :data:`VIDEO_MARK` (mjfuzzy encoded it)."""
    try:
        with open(path, "rb") as f:
            data = f.read(256 << 20)  # videos mjfuzzy writes are far smaller
    except OSError:
        return False
    return VIDEO_MARK in data


def check_output(path, option: str = "--out", gif: bool | None = None,
                 force: bool = False) -> Path:
    """Check that a video can be written at ``path``, before any simulation; create nothing.

    ``gif`` (the ``--gif`` flag): True demands a ``.gif`` path, so the flag is never
    silently ignored. An existing file that mjfuzzy did not write is refused unless
    ``force``.
    """
    path = Path(path)
    if path.suffix.lower() not in (".mp4", ".gif"):
        raise ConfigError(f"{option}: a video file must end in .mp4 or .gif; got {path}")
    if gif and path.suffix.lower() != ".gif":
        raise ConfigError(f"--gif writes a gif, but {option} is {path}; end it in .gif or "
                          "drop --gif")
    path = check_file(path, option)  # lengths, folders, permissions first
    if path.is_file() and not force and not written_by_mjfuzzy(path):
        raise ConfigError(f"{option} {path} exists and mjfuzzy did not write it; give another "
                          f"{option}, or --force to replace it")
    return path


def frame_steps(n_steps: int, dt: float, fps: int) -> np.ndarray:
    """The trajectory step shown by each frame, sampling real time at ``fps``."""
    duration = n_steps * dt
    n_frames = int(np.floor(duration * fps + 1e-9)) + 1
    return np.minimum(np.rint(np.arange(n_frames) / fps / dt).astype(int), n_steps)


def params_history(traj) -> list[dict]:
    """Parameter values in force at each step of a saved run (config + schedule)."""
    base = {k: v["value"] for k, v in traj.config["params"].items()}
    changes = {int(k): v for k, v in traj.config.get("schedule", {}).items()}
    out, cur = [], dict(base)
    for k in range(traj.n_steps + 1):
        cur.update(changes.get(k, {}))
        out.append(dict(cur))
    return out


def bundled_scene(system: str) -> Path:
    """The bundled scene file a paper model (``"pendulum"`` or ``"arm"``) is rendered in."""
    return model_path("cartpole" if system == "pendulum" else "arm", scene=True)


def scene_path(traj) -> Path:
    """The scene file of a run: the bundled scene, or a foreign MJCF itself."""
    spec = traj.config["plant"].get("spec")
    if spec and traj.config["plant"]["name"].startswith("mjcf:"):
        return Path(spec["xml"])
    return bundled_scene(run_system(traj))


def run_system(traj) -> str:
    """The paper's model a run was on (``"pendulum"`` or ``"arm"``): its config's
    ``system``, not the scenario's name (a copy of the pendulum's file under another name
    is still the pendulum). A run saved without one: by its parameters' names.

    Raises
    ------
    ConfigError
        Neither model's parameters.
    """
    system = traj.config.get("system")
    if system in ("pendulum", "arm"):
        return system
    names = set(traj.config.get("params", {}))
    for system, cls in (("pendulum", PendulumParams), ("arm", ArmParams)):
        if names and names <= {f.name for f in dataclasses.fields(cls)}:
            return system
    raise ConfigError(f"the run's system {system!r} is neither the paper's pendulum nor its "
                      f"arm, and it names no MJCF model to render it in (parameters "
                      f"{sorted(names)})")


def scene_model(traj):
    """The scene to render a run in, as a compiled model: for the paper's systems the
    bundled scene built through MjSpec with the run's initial parameters (a pole drawn 2l
    long, links L1, L2 long); a foreign MJCF as it is."""
    spec = traj.config["plant"].get("spec")
    if spec and traj.config["plant"]["name"].startswith("mjcf:"):
        return scene_path(traj)

    system = run_system(traj)
    values = {k: v["value"] for k, v in traj.config["params"].items()}
    params = (PendulumParams if system == "pendulum" else ArmParams)(**values)
    if system == "pendulum" and params.input_sign != -1.0:
        params = dataclasses.replace(params, input_sign=-1.0)  # drawing only
    return variant_for(system, params, scene=True)


def trajectory_qpos(traj, nq: int) -> np.ndarray:
    """Generalized positions along a run: stored by MuJoCo plants, rebuilt for analytic ones
    (the arm's q directly; the cart-pole's cart from :func:`cart_positions`)."""
    if "qpos" in traj.arrays:
        return traj.arrays["qpos"]
    x = traj.arrays["x"]
    if run_system(traj) == "pendulum":
        hist = [PendulumParams(**p) for p in params_history(traj)]
        s = cart_positions(x, traj.arrays["u"], hist, traj.config["dt"])
        q = np.stack([s, x[:, 0]], axis=-1)
    else:
        q = x[:, : x.shape[1] // 2]
    if q.shape[1] != nq:
        raise ConfigError(f"the run has {q.shape[1]} positions but the scene model has {nq}")
    return q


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


class Renderer:
    """An offscreen MuJoCo renderer for one scene, with the quality decided once."""

    def __init__(self, scene, size, quality="auto", camera=None):
        mujoco = import_mujoco()

        self.mujoco = mujoco
        self.model = scene if isinstance(scene, mujoco.MjModel) else load_model(scene)
        scene = scene if not isinstance(scene, mujoco.MjModel) else "scene.xml"
        w, h = size
        offw, offh = self.model.vis.global_.offwidth, self.model.vis.global_.offheight
        if w > offw or h > offh:
            raise ConfigError(f"video size {w}x{h} exceeds the scene's offscreen buffer "
                              f"{offw}x{offh}; use a smaller --size or raise <visual><global "
                              "offwidth offheight> in the scene")
        if camera is not None and mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA,
                                                    camera) < 0:
            names = [self.model.camera(i).name for i in range(self.model.ncam)]
            raise UnknownNameError(f"no camera named {camera!r} in {Path(scene).name}; cameras: "
                                   f"{names} (or leave --camera out for a following camera)")
        self.gl_renderer = probe_gl()
        software = any(s in self.gl_renderer.lower() for s in SOFTWARE_GL)
        self.fast = quality == "fast" or (quality == "auto" and software)
        if self.fast:
            self.model.vis.quality.offsamples = 0
        # The low-level MuJoCo calls, not mujoco.Renderer: it copies the scene flags and
        # makes the context current at every frame, 2.5 ms of a 10 ms llvmpipe frame.
        _GL["used"] = True
        error = None
        with quiet_gl() as said:
            try:
                self.ctx = mujoco.GLContext(w, h)
                self.ctx.make_current()
                self.con = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_150)
                mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.con)
            except Exception as exc:  # noqa: BLE001
                error = " ".join(str(exc).split())
        if error is not None:
            why = "; ".join(dict.fromkeys([*said, error]))
            raise RenderError(f"could not create an offscreen OpenGL context ({why}); "
                              f"{GL_HINT}")
        self.scene = mujoco.MjvScene(self.model, maxgeom=2 * self.model.ngeom + 100)
        self.rect = mujoco.MjrRect(0, 0, w, h)
        self._rgb = np.empty((h, w, 3), dtype=np.uint8)
        self.camera = camera
        self._fixed = None
        if camera is not None:
            self._fixed = mujoco.MjvCamera()
            self._fixed.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self._fixed.fixedcamid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA,
                                                       camera)
        self.data = mujoco.MjData(self.model)
        self.ghost_data = mujoco.MjData(self.model)
        self.option = mujoco.MjvOption()
        self.pert = mujoco.MjvPerturb()
        self.free = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(self.model, self.free)
        self.view = default_view(self.model, aspect=w / h)
        self.free.azimuth, self.free.elevation = self.view.azimuth, self.view.elevation
        self.free.distance = self.view.distance
        self.free.lookat[:] = self.view.lookat
        self._offset = None  # lookat minus the tracked body's subtree COM
        if self.view.track is not None:
            mujoco.mj_forward(self.model, self.data)
            self._offset = self.view.lookat - self.data.subtree_com[self.view.track]
        if self.fast:
            for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                         mujoco.mjtRndFlag.mjRND_SKYBOX):
                self.scene.flags[flag] = 0

    def frame(self, qpos, ghost_qpos=None) -> np.ndarray:
        """Render one frame (H, W, 3) uint8."""
        mj, d = self.mujoco, self.data
        d.qpos[:] = qpos
        mj.mj_forward(self.model, d)
        if self._fixed is None:
            if self._offset is not None:  # follow the system (default_view's track)
                self.free.lookat[:] = d.subtree_com[self.view.track] + self._offset
            cam = self.free
        else:
            cam = self._fixed
        scn = self.scene
        mj.mjv_updateScene(self.model, d, self.option, self.pert, cam, mj.mjtCatBit.mjCAT_ALL,
                           scn)
        if ghost_qpos is not None:
            g = self.ghost_data
            g.qpos[:] = ghost_qpos
            mj.mj_forward(self.model, g)
            start = scn.ngeom
            mj.mjv_addGeoms(self.model, g, self.option, self.pert,
                            mj.mjtCatBit.mjCAT_DYNAMIC, scn)
            for i in range(start, scn.ngeom):
                scn.geoms[i].rgba[:] = GHOST_RGBA
        mj.mjr_render(self.rect, scn, self.con)
        mj.mjr_readPixels(self._rgb, None, self.rect, self.con)
        return self._rgb[::-1].copy()  # OpenGL rows run bottom-up

    def close(self):
        """Free the OpenGL context."""
        if getattr(self, "con", None) is not None:
            self.con.free()
            self.con = None
        if getattr(self, "ctx", None) is not None:
            self.ctx.free()
            self.ctx = None


def probe_gl() -> str:
    """The OpenGL renderer string of a throwaway offscreen context (e.g. 'llvmpipe')."""
    mujoco = import_mujoco()
    check_backend()  # a backend that cannot work here: one line, before any context
    _GL["used"] = True
    with quiet_gl() as said:  # GLFW warns before it fails: its text joins the message
        try:
            ctx = mujoco.GLContext(16, 16)
            ctx.make_current()
            from OpenGL import GL  # deferred: the renderer's GL calls: only when rendering

            name = GL.glGetString(GL.GL_RENDERER)
            ctx.free()
        except Exception as exc:  # noqa: BLE001 - EGL/OSMesa raise many kinds
            error = " ".join(str(exc).split())
        else:
            error = None
    if error is not None:
        why = "; ".join(dict.fromkeys([*said, error]))
        raise RenderError(f"no usable OpenGL backend for MUJOCO_GL="
                          f"{os.environ.get('MUJOCO_GL')!r} ({why}); {GL_HINT}")
    return name.decode() if isinstance(name, bytes) else str(name)


class _TextOverlay:
    """White text with a dark shadow in the top-left corner.

    Each distinct line is rasterized once (PIL) and cached as an alpha mask, so a frame
    costs one fresh line (k, t) and array blends, not a full text render per line.
    """

    def __init__(self, height: int):
        from PIL import ImageFont  # deferred: the overlay's fonts: only when rendering

        try:
            self.font = ImageFont.load_default(size=max(12, height // 30))
        except TypeError:  # Pillow < 10.1
            self.font = ImageFont.load_default()
        self.step = int(getattr(self.font, "size", 11) * 1.25)
        self._cache = {}

    def _mask(self, line):
        if line not in self._cache:
            from PIL import Image, ImageDraw  # deferred: the overlay's fonts: only when rendering

            left, top, right, bottom = self.font.getbbox(line or " ")
            img = Image.new("L", (right + 2, bottom + 2), 0)
            ImageDraw.Draw(img).text((0, 0), line, fill=255, font=self.font)
            self._cache[line] = np.asarray(img, dtype=np.float32)[..., None] / 255.0
            if len(self._cache) > 256:  # the k/t line changes every frame
                self._cache.pop(next(iter(self._cache)))
        return self._cache[line]

    def draw(self, frame, lines):
        out = frame.copy()
        y = 6
        for line in lines:
            a = self._mask(line)
            h = min(a.shape[0], out.shape[0] - y - 1)
            w = min(a.shape[1], out.shape[1] - 9)
            if h <= 0 or w <= 0:
                break
            a = a[:h, :w]
            shadow = out[y + 1:y + 1 + h, 9:9 + w].astype(np.float32)
            out[y + 1:y + 1 + h, 9:9 + w] = (shadow * (1 - a)).astype(np.uint8)
            region = out[y:y + h, 8:8 + w].astype(np.float32)
            out[y:y + h, 8:8 + w] = (region * (1 - a) + 255.0 * a).astype(np.uint8)
            y += self.step
        return out


def _overlay_lines(traj, k, hist):
    t = k * traj.config["dt"]
    masses = "  ".join(f"{n} = {v:g} kg" for n, v in hist[k].items()
                       if traj.config["params"][n]["unit"] == "kg")
    return [f"{traj.config['scenario']} on {traj.config['plant']['name']}",
            f"k = {k:4d}   t = {t:5.2f} s", masses]


class _PlotPanel:
    """x, x_hat and u drawn once; each frame only moves a cursor (cheap)."""

    def __init__(self, traj, height):
        import matplotlib  # deferred: matplotlib: ~0.5 s to import, only for the plot panel

        matplotlib.use("Agg")
        # deferred: matplotlib: ~0.5 s to import, only for the plot panel
        import matplotlib.pyplot as plt

        n, m = traj.x.shape[1], traj.u.shape[1]
        width = int(height * 1.1)
        fig, axes = plt.subplots(n + 1, 1, figsize=(width / 100, height / 100), dpi=100,
                                 sharex=True)
        k = np.arange(traj.x.shape[0])
        for i in range(n):
            axes[i].plot(k, traj.x[:, i], lw=1.2, label=f"x{i + 1}")
            axes[i].plot(k, traj.x_hat[:, i], "--", lw=0.9, label=f"x̂{i + 1}")
            axes[i].set_ylabel(f"x{i + 1}", fontsize=7)
        for j in range(m):
            axes[n].plot(np.arange(traj.u.shape[0]), traj.u[:, j], lw=1.0, label=f"u{j + 1}")
        axes[n].set_yscale("symlog", linthresh=1.0)
        axes[n].set_ylabel("u", fontsize=7)
        axes[n].set_xlabel("k", fontsize=7)
        for ax in axes:
            ax.tick_params(labelsize=6)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=6, loc="upper right", ncol=2)
        fig.tight_layout(pad=0.4)
        fig.canvas.draw()
        self.image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        self.boxes = []
        H = self.image.shape[0]
        for ax in axes:
            (x0, y0), (x1, y1) = ax.get_window_extent().get_points()
            self.boxes.append((ax, int(H - y1), int(H - y0)))
        plt.close(fig)

    def at(self, k):
        img = self.image.copy()
        for ax, top, bottom in self.boxes:
            px = int(round(ax.transData.transform((k, 0))[0]))
            if 0 <= px < img.shape[1]:
                img[top:bottom, max(px - 1, 0):px + 1] = (220, 40, 40)
        return img


class _Frames:
    """The frames of a saved run, each drawn alone from its step (:meth:`frame`): the
    renderer's state carries nothing from one frame to the next, so any process can draw
    any of them."""

    def __init__(self, traj, options: VideoOptions, ghost=None,
                 renderer: Renderer | None = None):
        self.own = renderer is None
        self.r = r = renderer or Renderer(scene_model(traj), options.size, options.quality,
                                          options.camera)
        try:
            self.traj = traj
            self.qpos = trajectory_qpos(traj, r.model.nq)
            self.gq = trajectory_qpos(ghost, r.model.nq) \
                if (ghost is not None and options.ghost) else None
            self.hist = params_history(traj)
            self.panel = _PlotPanel(traj, options.size[1]) if options.plot else None
            self.text = _TextOverlay(options.size[1]) if options.overlay else None
            self.steps = frame_steps(traj.n_steps, traj.config["dt"], options.fps)
        except BaseException:
            self.close()
            raise

    def frame(self, i: int) -> np.ndarray:
        """Frame ``i`` (H, W', 3) uint8, a fresh array."""
        k = self.steps[i]
        g = None if self.gq is None else self.gq[min(k, self.gq.shape[0] - 1)]
        frame = self.r.frame(self.qpos[k], g)
        if self.text is not None:
            frame = self.text.draw(frame, _overlay_lines(self.traj, int(k), self.hist))
        if self.panel is not None:
            side = self.panel.at(int(k))
            if side.shape[0] != frame.shape[0]:
                side = side[: frame.shape[0]]
                pad = frame.shape[0] - side.shape[0]
                if pad > 0:
                    side = np.pad(side, ((0, pad), (0, 0), (0, 0)), constant_values=255)
            frame = np.concatenate([frame, side], axis=1)
        return frame

    def close(self) -> None:
        if self.own:
            self.r.close()


def render_frames(traj, options: VideoOptions = VideoOptions(), ghost=None, progress=None,
                  renderer: Renderer | None = None, workers: int = 1):
    """Frames of a saved run (generator of (H, W, 3) uint8 arrays).

    Parameters
    ----------
    traj : Trajectory
    options : VideoOptions
    ghost : Trajectory, optional
        Drawn translucent when ``options.ghost`` (same scene, e.g. the analytic run).
    progress : callable, optional
        ``progress(i, n_frames)``.
    renderer : Renderer, optional
        Reuse an existing renderer (same scene and size).
    workers : int
        Processes that draw the frames (each with its own OpenGL context; the frames
        come back in order and equal this process's bit for bit); 0: as many as
        :func:`render_workers` finds useful. 1 (and with ``renderer``): this process.
    """
    n = len(frame_steps(traj.n_steps, traj.config["dt"], options.fps))
    workers = render_workers(n) if workers == 0 else workers
    if renderer is None and workers > 1:
        yield from _frames_in_processes(traj, options, ghost, progress, workers, n)
        return
    frames = _Frames(traj, options, ghost, renderer)
    try:
        for i in range(n):
            frame = frames.frame(i)
            if progress is not None:
                progress(i + 1, n)
            yield frame
    finally:
        frames.close()


#: Frames a drawing process hands back at a time (640x480: 7 MB).
CHUNK = 8
#: The most drawing processes :func:`render_workers` picks.
MAX_WORKERS = 4
_GL = {"used": False}  # whether this process has made an OpenGL context
_drawer: dict = {}  # a drawing process's _Frames and what it draws


def render_workers(n_frames: int) -> int:
    """Processes worth drawing ``n_frames`` in: one per CPU (at most MAX_WORKERS) where
    processes can be forked, MuJoCo renders offscreen through EGL or OSMesa, there are
    two chunks of frames per process or more, and this process has made no OpenGL
    context yet (a fork would copy its half-initialized driver); else 1. A software
    renderer (llvmpipe) draws a frame on one CPU here: two processes draw the arm's
    10 s video in about half the time (``python benchmarks/render.py``)."""
    if _GL["used"] or "fork" not in multiprocessing.get_all_start_methods() \
            or os.environ.get("MUJOCO_GL", "egl").lower() not in ("egl", "osmesa") \
            or multiprocessing.current_process().daemon:
        return 1
    return max(1, min(cpu_threads(), MAX_WORKERS, n_frames // (2 * CHUNK)))


def check_renderer(scene, options: VideoOptions) -> None:
    """What a :class:`Renderer` checks before a run (an OpenGL context, the camera, the
    offscreen buffer's size), raising its error; where frames will be drawn in forked
    processes (:func:`render_workers`), checked in a forked child, so that this process
    makes no OpenGL context."""
    if render_workers(MAX_WORKERS * 2 * CHUNK) <= 1:
        Renderer(scene, options.size, options.quality, options.camera).close()
        return
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)

    def probe():
        try:
            Renderer(scene, options.size, options.quality, options.camera).close()
            send.send(None)
        except BaseException as exc:  # noqa: BLE001 - raised in the parent
            send.send(exc)

    child = ctx.Process(target=probe, name="mjfuzzy-gl-check", daemon=True)
    child.start()
    try:
        error = receive.recv()
    except EOFError:  # the child died in the driver
        error = RenderError(f"the OpenGL check crashed (exit code {child.exitcode}); "
                            f"{GL_HINT}")
    finally:
        child.join()
    if error is not None:
        raise error


def _start_drawer(traj, options, ghost, threads) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C: the parent ends the pool
    if threads is not None:  # (read when the driver starts: this process's first context)
        os.environ["LP_NUM_THREADS"] = str(threads)
    _drawer.update(traj=traj, options=options, ghost=ghost)


def _draw(span) -> np.ndarray:
    """Frames span[0] <= i < span[1], in a drawing process (its renderer made at its
    first chunk, so that an error reaches the parent as this call's)."""
    if "frames" not in _drawer:
        _drawer["frames"] = _Frames(_drawer["traj"], _drawer["options"], _drawer["ghost"])
    frames = _drawer["frames"]
    return np.stack([frames.frame(i) for i in range(*span)])


def _frames_in_processes(traj, options, ghost, progress, workers, n):
    """:func:`render_frames` drawn by ``workers`` forked processes, in order. The run
    reaches them through the fork, not pickled."""
    spans = [(i, min(i + CHUNK, n)) for i in range(0, n, CHUNK)]
    # llvmpipe's own threads split each frame over every CPU; with a process per CPU
    # each draws on one (unless the user set LP_NUM_THREADS)
    threads = max(1, cpu_threads() // workers) if "LP_NUM_THREADS" not in os.environ \
        else None
    pool = multiprocessing.get_context("fork").Pool(
        workers, initializer=_start_drawer, initargs=(traj, options, ghost, threads))
    try:
        done = 0
        for block in pool.imap(_draw, spans):
            for frame in block:
                done += 1
                if progress is not None:
                    progress(done, n)
                yield frame
        pool.close()
        pool.join()
    finally:
        pool.terminate()


def _use_bundled_ffmpeg():
    import imageio_ffmpeg  # deferred: the encoder: only when writing a video
    import mediapy  # deferred: the encoder: only when writing a video

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())  # no system ffmpeg needed
    return mediapy


def read_video(path) -> np.ndarray:
    """Read a video back with mediapy (frames, with ``.metadata``: fps, shape)."""
    return _use_bundled_ffmpeg().read_video(path)


def write_video(frames, path, fps: int) -> Path:
    """Encode frames as H.264 mp4 or gif (by suffix) with imageio-ffmpeg's ffmpeg.

    Frames are streamed to ffmpeg while they are produced (encoding overlaps rendering).
    """
    mediapy = _use_bundled_ffmpeg()
    path = Path(path)
    gif = path.suffix.lower() == ".gif"
    it = iter(frames)
    first = next(it)
    shape = first.shape[:2]
    if not gif and (shape[0] % 2 or shape[1] % 2):  # H.264 needs even sizes
        raise ConfigError(f"mp4 frames need even width and height; got {shape[1]}x{shape[0]}")
    # x264 "veryfast" halves the encoder's CPU share against "medium" at the same quality
    # target (crf 20) and a few % more bytes: on 2 cores the encoder competes with llvmpipe.
    kwargs = {"codec": "gif"} if gif else {
        "codec": "h264", "crf": 20,
        "ffmpeg_args": ["-preset", "veryfast", "-metadata",
                        f"comment={VIDEO_MARK.decode()}"]}
    try:
        with mediapy.VideoWriter(path, shape=shape, fps=fps, **kwargs) as w:
            w.add_image(first)
            _write_behind(w, it)
    except (RuntimeError, BrokenPipeError) as exc:
        # Ctrl-C reaches ffmpeg too; mediapy's close then raises RuntimeError("") over the
        # KeyboardInterrupt. Give the interrupt back; any other ffmpeg failure is one line.
        cause = exc
        while cause is not None:
            if isinstance(cause, KeyboardInterrupt):
                raise KeyboardInterrupt from None
            cause = cause.__context__
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise RenderError(f"ffmpeg could not write {path.name}: {msg}") from None
    if gif:
        _mark_gif(path)
    return path


#: Frames rendered ahead of the encoder (640x480: 0.9 MB each).
WRITE_AHEAD = 8


def _write_behind(writer, frames) -> None:
    """Hand ``frames`` (rendered as they are pulled, on this thread) to ``writer`` (the
    ffmpeg pipe) from a second thread through a bounded queue: a write blocks until
    ffmpeg reads (the pipe holds 64 KB of a 0.9 MB frame), so rendering and encoding
    took turns; now they overlap (``python benchmarks/render.py``). The writer's error
    (ffmpeg gone: Ctrl-C reaches it too) is raised here after the queue is closed. Each
    frame must be its own array (up to :data:`WRITE_AHEAD` wait in the queue):
    :func:`render_frames` yields fresh ones."""
    q = queue.Queue(maxsize=WRITE_AHEAD)
    failed = []

    def drain():
        try:
            while (f := q.get()) is not None:
                writer.add_image(f)
        except BaseException as exc:  # noqa: BLE001 - re-raised on the caller's thread
            failed.append(exc)
            while q.get() is not None:  # let the producer finish without blocking
                pass

    t = threading.Thread(target=drain, name="mjfuzzy-video-writer", daemon=True)
    t.start()
    try:
        for f in frames:
            if failed:
                break
            q.put(f)
    finally:
        q.put(None)
        t.join()
    if failed:
        raise failed[0]


def _mark_gif(path: Path) -> None:
    """Insert a GIF89a comment extension (``0x21 0xFE``) holding :data:`VIDEO_MARK`
    before the trailer byte ``0x3B``; ffmpeg's gif muxer writes no comment itself."""
    data = path.read_bytes()
    if not data.endswith(b"\x3b"):
        return
    block = b"\x21\xfe" + bytes([len(VIDEO_MARK)]) + VIDEO_MARK + b"\x00"
    path.write_bytes(data[:-1] + block + b"\x3b")


def make_video(traj, path, options: VideoOptions = VideoOptions(), ghost=None,
               show_progress: bool = False, option: str = "--out", force: bool = False,
               workers: int = 0) -> Path:
    """Render a saved run and encode it to ``path`` (.mp4 or .gif).

    The file is encoded under a hidden staging name and renamed to ``path`` when complete:
    an error or Ctrl-C leaves no partial video under the final name. An existing file
    mjfuzzy did not write is replaced only with ``force``. ``workers``: the drawing
    processes (:func:`render_frames`; 0: :func:`render_workers`).
    """
    path = check_output(path, option, force=force)
    n = len(frame_steps(traj.n_steps, traj.config["dt"], options.fps))
    with progress_bar(n, f"rendering {path.name}", unit="frame",
                      enabled=show_progress) as bar, staged_file(path, option) as tmp:
        frames = render_frames(traj, options, ghost=ghost,
                               progress=lambda i, _: bar.update(i - bar.n), workers=workers)
        write_video(frames, tmp, options.fps)
    return path
