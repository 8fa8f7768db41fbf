"""MuJoCo's import, which loads the OpenGL backend MUJOCO_GL names (``mjfuzzy/__init__``
sets ``egl`` unless it is set): a backend that cannot load is one line, not a traceback.
Nothing here imports MuJoCo at module level, so the check can run before anything else.
"""

from __future__ import annotations

import os

from ..errors import RenderError

__all__ = ["GL_HINT", "import_mujoco"]

GL_HINT = ("set MUJOCO_GL=egl (Debian packages libegl1 libegl-mesa0 libgl1-mesa-dri) or "
           "MUJOCO_GL=osmesa (Debian package libosmesa6)")


def import_mujoco():
    """Import MuJoCo, turning an unusable MUJOCO_GL backend into a one-line error."""
    try:
        import mujoco  # deferred: the renderer's backend loads here, its error made one line
    except Exception as exc:  # noqa: BLE001 - MuJoCo raises several kinds here
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise RenderError(f"MuJoCo could not load the OpenGL backend MUJOCO_GL="
                          f"{os.environ.get('MUJOCO_GL')!r} ({msg}); {GL_HINT}") from None
    return mujoco
