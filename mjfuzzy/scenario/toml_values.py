"""The small checked readers of a file's values, shared by the scenario reader and the
sweep reader: numbers (``pi/2``, ``30 deg``), complex poles, tables with exactly their
keys, lists, strings, whole numbers, matrices, unique names. Each refuses a bad value in one
line that names the key."""

from __future__ import annotations

import re

import numpy as np

from ..errors import ConfigError
from .keys import SCENARIO as _SECTIONS
from .validate import whole

__all__ = ["parse_number"]


_PI = re.compile(r"^\s*(-)?\s*(\d*\.?\d*)\s*\*?\s*pi\s*(?:/\s*(\d+\.?\d*))?\s*$")
_DEG = re.compile(r"^\s*(-?\d*\.?\d+(?:[eE][-+]?\d+)?)\s*deg\s*$")


def parse_number(value, where: str) -> float:
    """A number from TOML: an int or float, or a string ``"88 deg"`` or ``"-pi/4"``,
    ``"3*pi/2"`` (radians); ``"inf"`` and ``"-inf"`` too."""
    if isinstance(value, bool):
        raise ConfigError(f"{where} must be a number; got {value!r}")
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        text = value.strip()
        if text in ("inf", "+inf", "-inf"):
            return float(text)
        m = _DEG.match(text)
        if m:
            return float(np.deg2rad(float(m.group(1))))
        m = _PI.match(text)
        if m:
            k = float(m.group(2)) if m.group(2) not in ("", ".") else 1.0
            out = k * np.pi / (float(m.group(3)) if m.group(3) else 1.0)
            return -out if m.group(1) else out
    raise ConfigError(f"{where} must be a number, 'N deg' or a multiple of pi like '-pi/4'; "
                      f"got {value!r}")


def _complex(value, where: str) -> complex:
    if isinstance(value, str):
        try:
            return complex(value.replace(" ", ""))
        except ValueError:
            pass
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        return complex(value)
    raise ConfigError(f"{where} must be a number or a complex number like '0.7+0.02j'; got "
                      f"{value!r}")


def _is_complex(text: str) -> bool:
    try:
        complex(text.replace(" ", ""))
        return True
    except ValueError:
        return False


def _keys(table, allowed, where: str, required=()) -> None:
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table; got {table!r}")
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; known: {sorted(allowed)}")
    missing = [k for k in required if k not in table]
    if missing:
        raise ConfigError(f"{where} needs {missing}")


def _check(table, section: str, where: str, free=()) -> None:
    """``table`` against one section of the keys' table (:mod:`mjfuzzy.scenario.keys`):
    its fixed keys and the free keys ``free`` allowed, its required keys needed."""
    sec = _SECTIONS[section]
    _keys(table, sec.allowed(free), where, required=sec.required)


def _own(table) -> tuple:
    """A free section's keys: every key it has (none where it is not a table)."""
    return tuple(table) if isinstance(table, dict) else ()


def _list(value, where: str, n: int | None = None) -> list:
    if not isinstance(value, list):
        raise ConfigError(f"{where} must be a list; got {value!r}")
    if n is not None and len(value) != n:
        raise ConfigError(f"{where} needs {n} entries; got {len(value)}")
    return value


def _str(value, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where} must be a non-empty string; got {value!r}")
    return value


def _int(value, where: str, low: int = 0) -> int:
    return whole(value, where, low=low)


def _matrix(value, where: str, shape) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{where} must be nested lists of numbers of shape {shape}") from None
    if a.shape != tuple(shape) or not np.isfinite(a).all():
        raise ConfigError(f"{where} must be finite numbers of shape {tuple(shape)}; got shape "
                          f"{a.shape}")
    return a


def _unique(names, where: str) -> None:
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ConfigError(f"{where}: {repeated} appear more than once; give each once")
