"""MuJoCo's import, which loads the OpenGL backend MUJOCO_GL names (``mjfuzzy/__init__``
sets ``egl`` unless it is set): a backend that cannot load is one line, not a traceback.
Nothing here imports MuJoCo at module level, so the check can run before anything else.

:func:`check_backend` tells, before any OpenGL context is made, whether the backend can
work here at all (``osmesa`` without the OSMesa library, ``glx``/``glfw`` without a
display, rendering turned off): one line naming MUJOCO_GL and the fix, instead of GLFW's
warnings or PyOpenGL's ``__del__`` traceback before the error. :func:`quiet_gl` keeps
GLFW's warnings out of stderr while a context is made, and returns their text for the
error message.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import platform
import warnings

from ..errors import RenderError

__all__ = ["GL_HINT", "check_backend", "import_mujoco", "quiet_gl"]

GL_HINT = ("set MUJOCO_GL=egl (Debian packages libegl1 libegl-mesa0 libgl1-mesa-dri) or "
           "MUJOCO_GL=osmesa (Debian package libosmesa6)")

#: The MUJOCO_GL values MuJoCo reads as GLFW (a window on a display), and as no rendering.
GLFW_VALUES = ("glfw", "glx", "", "enable", "enabled", "on", "true", "1")
OFF_VALUES = ("disable", "disabled", "off", "false", "0")

#: The shared-library names each offscreen backend loads (PyOpenGL's and MuJoCo's).
_LIBRARIES = {"osmesa": ("OSMesa", ("libOSMesa.so", "libOSMesa.so.8", "libOSMesa.so.6")),
              "egl": ("EGL", ("libEGL.so.1", "libEGL.so"))}


def import_mujoco():
    """Import MuJoCo, turning an unusable MUJOCO_GL backend into a one-line error."""
    try:
        import mujoco  # deferred: the renderer's backend loads here, its error made one line
    except Exception as exc:  # noqa: BLE001 - MuJoCo raises several kinds here
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise RenderError(f"MuJoCo could not load the OpenGL backend MUJOCO_GL="
                          f"{os.environ.get('MUJOCO_GL')!r} ({msg}); {GL_HINT}") from None
    return mujoco


def _loadable(names) -> bool:
    base, files = names
    if ctypes.util.find_library(base):
        return True
    for name in files:
        try:
            ctypes.CDLL(name)
        except OSError:
            continue
        return True
    return False


def check_backend() -> None:
    """Refuse, before any OpenGL context is made, a MUJOCO_GL that cannot render here.

    Raises
    ------
    RenderError
        ``osmesa`` or ``egl`` without its library, ``glx``/``glfw`` (or another value
        MuJoCo reads as GLFW) on Linux without ``DISPLAY`` or ``WAYLAND_DISPLAY``, or a
        value that turns rendering off: one line naming MUJOCO_GL and the fix.
    """
    raw = os.environ.get("MUJOCO_GL")
    value = (raw or "").strip().lower()
    shown = f"MUJOCO_GL={raw!r}" if raw is not None else "MUJOCO_GL (unset)"
    if value in OFF_VALUES:
        raise RenderError(f"{shown} turns MuJoCo's rendering off, and a video needs it; "
                          "unset it or set MUJOCO_GL=egl")
    if value in _LIBRARIES and not _loadable(_LIBRARIES[value]):
        lib = _LIBRARIES[value][1][0]
        other = "egl" if value == "osmesa" else "osmesa"
        package = {"osmesa": "libosmesa6", "egl": "libegl1 libegl-mesa0"}[value]
        raise RenderError(f"{shown} needs the {lib} library, which is not installed here: "
                          f"set MUJOCO_GL={other}, or install it (Debian package {package})")
    if value in GLFW_VALUES and platform.system() == "Linux" \
            and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise RenderError(f"{shown} renders through GLFW into a window on a display, and no "
                          "display is set (DISPLAY is empty): for offscreen rendering set "
                          "MUJOCO_GL=egl (Debian packages libegl1 libegl-mesa0 "
                          "libgl1-mesa-dri)")


@contextlib.contextmanager
def quiet_gl():
    """Keep the warnings GLFW (and PyOpenGL) raise while a context is made off stderr;
    yields the list their texts are appended to, for the error message."""
    said: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield said
        finally:
            said.extend(" ".join(str(w.message).split()) for w in caught)
