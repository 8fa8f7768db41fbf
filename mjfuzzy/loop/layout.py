"""The loop's array layout: time first while it runs (one step's rows are contiguous for
the compiled kernels), episode first in the results."""

from __future__ import annotations

import numpy as np


def episode_first(a: np.ndarray, block: int = 32) -> np.ndarray:
    """``a`` (T, E, ...) as a new C-contiguous (E, T, ...) array, copied in blocks of
    ``block`` steps: numpy's copy of the whole moved view reads one row per step in
    turn, a page apart, and runs ~8x slower on a 1024-episode batch (TLB misses)."""
    out = np.empty((a.shape[1], a.shape[0]) + a.shape[2:], a.dtype)
    for s in range(0, a.shape[0], block):
        out[:, s:s + block] = np.swapaxes(a[s:s + block], 0, 1)
    return out
