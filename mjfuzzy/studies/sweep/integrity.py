"""A sweep store checked before it is resumed or reported: its attributes and its chunk
files, each damage one line that says what is wrong and how to get the results back.

What is checked (cheaply: one ``stat`` per stored chunk, no data read):

* the group's attributes (``.zattrs``): ``spec`` (the resolved sweep, JSON) and
  ``versions`` present and readable; the consolidated metadata (``.zmetadata``) JSON;
* each variable's metadata (``.zarray``) readable (those added in 0.7.0 may be absent:
  a store made before), and every chunk file exactly the size
  an uncompressed chunk has (a truncated or overwritten chunk reads as an error or as
  garbage);
* every cell whose ``cell_key`` is set has each of its variables' chunks;
* the ``status`` values read back are status codes (:func:`check_status`).

The fix offered: restore the store from a copy, or rerun the sweep with ``--force``,
which discards the store and recomputes every cell.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from ...errors import ConfigError
from .cell import ADDED_0_7, EPISODE_VARS, STATUS_CODES

__all__ = ["check_store", "read_attrs", "check_status"]

_REQUIRED = ("spec", "versions")


def _fix(path: Path, flag: str) -> str:
    """How to get the results back (``flag``: the sweep's ``--force``, or none for
    ``sweep-report``)."""
    again = ("rerun the sweep with --force to recompute every cell" if flag else
             f"rerun 'mjfuzzy sweep SPEC --out {path.parent} --force' to recompute every cell")
    return f"restore {path} from a copy, or {again}"


def _short(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text[:160]}" if text else type(exc).__name__


def read_attrs(path, flag: str = "") -> dict:
    """The store's attributes, ``spec`` and ``versions`` decoded (a dict each).

    Raises
    ------
    ConfigError
        They are missing or unreadable (one line: what, and :func:`_fix`).
    """
    path = Path(path)
    where = path / ".zattrs"
    try:
        text = where.read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path} has lost its attributes ({where} is missing: the sweep's "
                          f"spec and versions); {_fix(path, flag)}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {where} ({exc.strerror}); {_fix(path, flag)}") \
            from None
    try:
        attrs = json.loads(text)
        if not isinstance(attrs, dict):
            raise ValueError("not a JSON object")
    except ValueError as exc:
        raise ConfigError(f"{where} is not JSON ({_short(exc)}); {_fix(path, flag)}") \
            from None
    missing = [k for k in _REQUIRED if k not in attrs]
    if missing:
        raise ConfigError(f"{path} has lost its attributes ({', '.join(missing)} missing "
                          f"from {where}); {_fix(path, flag)}")
    out = dict(attrs)
    for k in _REQUIRED:
        try:
            out[k] = json.loads(attrs[k])
            if not isinstance(out[k], dict):
                raise ValueError("not a JSON object")
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{where}: its {k!r} attribute is damaged ({_short(exc)}); "
                              f"{_fix(path, flag)}") from None
    spec = out["spec"]
    if not all(k in spec for k in ("base", "axes", "design")):
        raise ConfigError(f"{where}: its 'spec' attribute is not a sweep's (it lacks base, "
                          f"axes or design); {_fix(path, flag)}")
    return out


def _array_meta(path: Path, name: str, flag: str) -> tuple[tuple, int]:
    """``(chunk shape, chunk bytes)`` of variable ``name``."""
    where = path / name / ".zarray"
    try:
        meta = json.loads(where.read_text())
        chunks = tuple(int(c) for c in meta["chunks"])
        size = np.dtype(meta["dtype"]).itemsize * math.prod(chunks)
    except FileNotFoundError:
        raise ConfigError(f"{path} lacks its variable {name!r} ({where} is missing); "
                          f"{_fix(path, flag)}") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{where} is damaged ({_short(exc)}); {_fix(path, flag)}") \
            from None
    return chunks, size


def _chunk_sizes(folder: Path) -> dict:
    """``{chunk file name: size}`` of an array's folder (hidden staging files skipped)."""
    try:
        with os.scandir(folder) as entries:
            return {e.name: e.stat().st_size for e in entries
                    if not e.name.startswith(".") and e.is_file()}
    except OSError:
        return {}


def check_store(path, flag: str = "") -> None:
    """Refuse a damaged store in one line (see the module's docstring).

    Parameters
    ----------
    path : str or Path
        The store (``DIR/results.zarr``).
    flag : str
        ``"--force"`` where the caller is the sweep (the fix names it), ``""`` for
        ``sweep-report``.
    """
    path = Path(path)
    read_attrs(path, flag)
    where = path / ".zmetadata"  # what xarray reads: every array's metadata in one file
    try:
        if "metadata" not in json.loads(where.read_text()):
            raise ValueError("no 'metadata' in it")
    except FileNotFoundError:
        raise ConfigError(f"{path} lacks {where.name} (its metadata); {_fix(path, flag)}") \
            from None
    except (OSError, ValueError, TypeError) as exc:
        raise ConfigError(f"{where} is damaged ({_short(exc)}); {_fix(path, flag)}") \
            from None
    sizes = {}
    for name in (*EPISODE_VARS, "cell_key"):
        if name in ADDED_0_7 and not (path / name).is_dir():
            continue  # a store made before 0.7.0 (see ADDED_0_7)
        _, size = _array_meta(path, name, flag)
        files = _chunk_sizes(path / name)
        for chunk, got in sorted(files.items()):
            if got != size:
                raise ConfigError(f"{path}: the chunk {name}/{chunk} is damaged ({got} bytes, "
                                  f"an intact one has {size}); {_fix(path, flag)}")
        sizes[name] = files
    for chunk in sizes["cell_key"]:  # a stored cell (key set): all of its variables' chunks
        try:
            if not any((path / "cell_key" / chunk).read_bytes()):
                continue  # written as 0 by a rebuild: not stored
        except OSError:
            continue
        # zarr writes no chunk that is all fill value (a cell where no episode diverged
        # has no diverged_step chunk, one without an estimator no rms_e chunk): only
        # status, whose fill -1 is no status a run records, must have one
        if f"{chunk}.0" not in sizes["status"]:
            raise ConfigError(f"{path}: the stored cell {chunk} lacks its chunk "
                              f"status/{chunk}.0; {_fix(path, flag)}")


def check_status(status, keys, path, flag: str = "") -> None:
    """Refuse a store whose ``status`` (array, cells x seeds) holds values that are no
    status code, or none for a stored cell (``keys`` set): a chunk overwritten with
    bytes of the right length."""
    status, keys = np.asarray(status), np.asarray(keys)
    codes = set(STATUS_CODES.values())
    bad = ~np.isin(status, [-1, *codes])
    bad |= (keys != 0)[..., None] & (status < 0)  # a stored cell: every episode's status
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0][:-1])
        raise ConfigError(f"{path}: the status of cell {'.'.join(map(str, index))} is damaged "
                          f"({int(bad.sum())} value(s) that are no status code); "
                          f"{_fix(Path(path), flag)}")
