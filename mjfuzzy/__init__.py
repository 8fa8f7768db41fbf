"""mjfuzzy: a MuJoCo-backed validation harness for indirect adaptive T-S fuzzy control.

The paper's method (Takagi-Sugeno model, normalized gradient estimator, per-rule pole
placement, PDC law, stability monitor) on the paper's analytic plants and on MJCF plants
simulated by MuJoCo.
"""

import os as _os

# Offscreen rendering: EGL works with and without a GPU (Mesa llvmpipe on a CPU-only
# machine). MuJoCo reads MUJOCO_GL when it is first imported, so this must run before
# any mujoco import; a value the user set is kept.
_os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.7.0"
