"""Every error mjfuzzy raises, in one place.

Each class subclasses a builtin so callers can catch what they already know
(``ValueError``, ``LookupError``, ``OSError``), and every message says what was
expected, what came, and how to fix it, in one line.
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path

import numpy as np

__all__ = [
    "MjfuzzyError",
    "ConfigError",
    "ShapeError",
    "PoleError",
    "UnknownNameError",
    "PlacementError",
    "ModelError",
    "RenderError",
    "ClusterError",
    "check_array",
    "read_text_file",
    "not_a_file",
    "parse_toml",
]


class MjfuzzyError(Exception):
    """Base class of every mjfuzzy error."""


class ConfigError(MjfuzzyError, ValueError):
    """A parameter, schedule or option has an invalid value."""


class ShapeError(ConfigError):
    """An array has the wrong shape."""


class PoleError(ConfigError):
    """Requested closed-loop poles cannot be placed (outside the unit circle, not
    closed under conjugation, or of too high a multiplicity)."""


class PlacementError(MjfuzzyError, ArithmeticError):
    """A pole placement failed: the pair (A, B) is uncontrollable or too ill-conditioned."""


class UnknownNameError(MjfuzzyError, LookupError):
    """A scenario, plant, rule layout, joint or actuator name is not known."""

    def __str__(self) -> str:  # LookupError would repr() the message
        return str(self.args[0]) if self.args else ""


class ModelError(MjfuzzyError, OSError):
    """A model file is missing or cannot be compiled."""


class ClusterError(MjfuzzyError, RuntimeError):
    """The Dask cluster a sweep runs on failed (a lost scheduler, a cell that kills its
    workers); the cells stored so far are kept."""


class RenderError(MjfuzzyError, RuntimeError):
    """Offscreen rendering is not possible (no OpenGL backend, context failure)."""


def check_array(name: str, value, trailing: tuple[int, ...], *, dtype=float) -> np.ndarray:
    """Convert ``value`` to an array whose last dimensions are ``trailing``.

    Leading (batch) dimensions are allowed and kept.

    Parameters
    ----------
    name : str
        Name used in the error message.
    value : array_like
        The input.
    trailing : tuple of int
        Required trailing shape; ``-1`` accepts any length in that position.
    dtype : numpy dtype
        Target dtype.

    Returns
    -------
    numpy.ndarray

    Raises
    ------
    ShapeError
        If the trailing shape does not match or the values are not numeric.
    """
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be numeric with shape (..., "
                         f"{', '.join(map(str, trailing))}); got {value!r} ({exc})") from None
    nd = len(trailing)
    ok = arr.ndim >= nd and all(
        t == -1 or s == t for s, t in zip(arr.shape[arr.ndim - nd:], trailing, strict=True)
    )
    if not ok:
        want = ", ".join("n" if t == -1 else str(t) for t in trailing)
        raise ShapeError(f"{name} must have shape (..., {want}); got shape {arr.shape}")
    return arr


def not_a_file(mode: int) -> str | None:
    """What a path of this ``st_mode`` is where it is not a regular file (``"a FIFO"``,
    ``"a device"``, ``"a socket"``), else None."""
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return None
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_text_file(path, what: str, missing=None) -> str:
    """The UTF-8 text of an input file, or a one-line error that names it.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is, for the message (``"scenario file"``).
    missing : type, optional
        The error class for a file that does not exist (default :class:`ModelError`).

    Raises
    ------
    ModelError or ConfigError
        Not found, a folder, not UTF-8, or unreadable.
    """

    p = Path(path)
    try:
        # opened without blocking and checked before reading: a FIFO given as a path
        # would block forever on open, a device (/dev/zero) would fill the memory
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(fd, "rb") as f:
            kind = not_a_file(os.fstat(f.fileno()).st_mode)
            if kind:
                raise ConfigError(f"{what} {p} is {kind}, not a file; give the path of a "
                                  "regular file")
            return f.read().decode("utf-8")
    except FileNotFoundError:
        raise (missing or ModelError)(f"{what} not found: {p}") from None
    except IsADirectoryError:
        raise ConfigError(f"{what} {p} is a folder; give the file") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} {p} is not UTF-8 text ({exc.reason} at byte {exc.start}); "
                          "save it as UTF-8") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {p}: {exc.strerror}") from None


def parse_toml(text: str, what: str, path) -> dict:
    """The table of a TOML text, or a one-line error naming the file.

    Raises
    ------
    ConfigError
        Not valid TOML, or nested deeper than the parser can follow (``tomllib``
        recurses: ``a = [[[[...]]]]`` a few thousand deep raised a RecursionError).
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {path} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{what} {path} nests arrays or tables thousands of levels deep, "
                          "deeper than Python's TOML parser reads; no mjfuzzy key needs more "
                          "than a matrix (an array of arrays)") from None
