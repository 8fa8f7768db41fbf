"""The loop's arrays: their layout (time first while the loop runs, so that one step's
rows are contiguous for the compiled kernels; episode first in the results), their
allocation, and the check that a run's arrays fit in memory."""

from __future__ import annotations

import os

import numpy as np

from ..errors import ConfigError


def episode_first(a: np.ndarray, block: int = 32) -> np.ndarray:
    """``a`` (T, E, ...) as a new C-contiguous (E, T, ...) array, copied in blocks of
    ``block`` steps: numpy's copy of the whole moved view reads one row per step in
    turn, a page apart, and runs ~8x slower on a 1024-episode batch (TLB misses)."""
    out = np.empty((a.shape[1], a.shape[0]) + a.shape[2:], a.dtype)
    for s in range(0, a.shape[0], block):
        out[:, s:s + block] = np.swapaxes(a[s:s + block], 0, 1)
    return out


def _allocate(T: int, E: int, n: int, m: int, r: int) -> dict:
    """The loop's arrays, time first (one step's rows are contiguous): NaN where an
    episode has not (or no longer) run; the boolean ``placed`` and ``excited`` are True
    there (their steps are told by the batch's ``taken``)."""
    nan = np.nan
    return {"x": np.full((T + 1, E, n), nan), "y": np.full((T + 1, E, n), nan),
            "x_hat": np.full((T + 1, E, n), nan), "e": np.full((T, E, n), nan),
            "u_cmd": np.full((T, E, m), nan),
            "u": np.full((T, E, m), nan), "u_applied": np.full((T, E, m), nan),
            "alpha": np.full((T, E, r), nan), "A_hat": np.full((T + 1, E, r, n, n), nan),
            "B_hat": np.full((T + 1, E, r, n, m), nan), "K": np.full((T, E, r, m, n), nan),
            "eps": np.full((T, E), nan), "delta": np.full((T, E), nan),
            "placed": np.ones((T, E, r), bool), "excited": np.ones((T, E), bool)}


def array_bytes(T: int, E: int, n: int, m: int, r: int, monitor: str = "full",
                affine: bool = False) -> int:
    """Bytes of the arrays a run of E episodes x T steps allocates (the loop's, and the
    stability monitor's per-step arrays with ``monitor="full"``)."""
    per_step = 4 * n + 3 * m + r + r * n * n + r * n * m + r * m * n + 2  # floats
    per_step += r * n if affine else 0
    if monitor == "full":  # lam_rho, lam_norm, sums, V terms, A_true, B_true
        per_step += 2 * r + 6 + r * n * n + r * n * m
    if monitor != "off":  # the compiled engine's monitor arrays while the loop runs
        per_step += 2 * r
    return int((T + 1) * E * (8 * per_step + r + 1))  # + the bool arrays


def available_memory() -> int | None:
    """Bytes of memory available now (Linux's MemAvailable), or None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_size(T, E, n, m, r, monitor, affine) -> None:
    """Refuse, before allocating, a run whose arrays would not fit in memory."""
    need, have = array_bytes(T, E, n, m, r, monitor, affine), available_memory()
    if have is not None and need > 0.8 * have:
        gib = 2.0 ** 30
        raise ConfigError(f"{E} episode(s) x {T} steps need about {need / gib:.3g} GiB for "
                          f"their arrays, more than 80% of the {have / gib:.3g} GiB available "
                          "(the rest is left for the figures and the system): run fewer "
                          "steps or episodes" + (", or --monitor summary" if monitor == "full"
                                                 else ""))
