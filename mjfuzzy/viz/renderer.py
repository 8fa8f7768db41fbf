"""An offscreen MuJoCo renderer for one scene (EGL by default: a GPU where there is one,
Mesa's llvmpipe where there is not), its quality decided once, and the probe of the OpenGL
backend."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import ConfigError, RenderError, UnknownNameError
from ..plants.gl import GL_HINT, check_backend, import_mujoco, quiet_gl
from ..plants.mjcf import load_model
from .view import default_view

__all__ = ["Renderer", "probe_gl", "GHOST_RGBA", "GL_STATE"]


#: Colour of the ghost (the analytic run): pale and translucent over the MuJoCo model.
GHOST_RGBA = (0.85, 1.0, 0.85, 0.28)
SOFTWARE_GL = ("llvmpipe", "softpipe", "swrast", "software")
GL_STATE = {"used": False}  # whether this process has made an OpenGL context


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
        GL_STATE["used"] = True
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
    GL_STATE["used"] = True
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
