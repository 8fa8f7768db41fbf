"""One floating-point path for the published findings.

The arm's adaptive loop amplifies rounding: numpy's AVX-512 and AVX2 kernels (and
OpenBLAS's per-CPU kernels) differ in the last bit of a few operations, and after a few
hundred steps the arm runs take different paths (measured on one machine: the two
perturbed starts of ``mjfuzzy reproduce`` that diverge at k = 83 and 101 on the pinned
path do not diverge with its AVX-512 kernels). The
README's figures are generated on one path that every x86-64-v3 machine has: numpy's
AVX-512 dispatch off (``NPY_DISABLE_CPU_FEATURES``) and OpenBLAS's Haswell kernels
(``OPENBLAS_CORETYPE``). Both are read when numpy loads, so a pinned run is a fresh
process (:func:`pinned_env`).
"""

from __future__ import annotations

import os
import platform

__all__ = ["PINNED_FLAG", "pinned_env", "is_pinned", "describe_pinning", "path_phrase"]

#: Set in a pinned process's environment.
PINNED_FLAG = "MJFUZZY_PINNED_NUMERICS"


def _avx512_features() -> list[str]:
    """numpy's dispatch targets above AVX2 that this machine has."""
    # deferred: a private numpy module: only when asked
    from numpy._core._multiarray_umath import __cpu_features__

    return sorted(k for k, v in __cpu_features__.items()
                  if v and (k.startswith("AVX512") or k == "X86_V4"))


def pinned_env(environ=None) -> dict:
    """A copy of ``environ`` (default: this process's) that pins the numeric path."""
    env = dict(os.environ if environ is None else environ)
    env[PINNED_FLAG] = "1"
    if platform.machine().lower() in ("x86_64", "amd64"):
        env["OPENBLAS_CORETYPE"] = "Haswell"
        feats = _avx512_features()
        if feats:
            env["NPY_DISABLE_CPU_FEATURES"] = " ".join(feats)
    return env


def is_pinned() -> bool:
    """Whether this process runs on the pinned numeric path."""
    return os.environ.get(PINNED_FLAG) == "1"


def describe_pinning() -> str:
    """One line for a findings file: which path produced it."""
    if not is_pinned():
        return "this machine's default floating-point path (not pinned)"
    return ("the pinned floating-point path (numpy without AVX-512 dispatch, OpenBLAS "
            f"Haswell kernels) on {platform.machine()}")


def path_phrase(command: str) -> str:
    """How a generated study names the floating-point path it ran on: the committed
    docs come from the pinned one (``--update-docs``); a plain run says it is not."""
    if is_pinned():
        return "the pinned floating-point path"
    return (f"this machine's default floating-point path (not pinned: the committed docs come "
            f"from `mjfuzzy {command} --update-docs` on the pinned path, so their last digits "
            "may differ)")
