"""Which controller a scenario names: the built-ins, a user's ``python:MODULE:CLASS``,
and the consent that importing a user's class needs.

A name read from a file (a scenario's ``controller``, a sweep's ``controller`` axis) that
would import code is refused before anything is imported unless the user consented
(``--allow-python`` or ``MJFUZZY_ALLOW_PYTHON=1``); ``mjfuzzy check`` and the sweep report
read names only (:func:`names_only`). The controllers themselves, and the protocol a user's
class follows, are in :mod:`mjfuzzy.loop.controllers`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import importlib
import importlib.util
import os
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .usercode import failure
from .weights import check_weights

__all__ = ["CONTROLLERS", "PDC_CONTROLLERS", "ALLOW_PYTHON_ENV", "python_allowed",
           "names_only", "user_target", "check_consent", "check_file_controller",
           "check_controller", "user_class", "check_weights", "replace_weights"]

#: The built-in controllers (``python:MODULE:CLASS`` names a user's).
CONTROLLERS = ("adaptive", "fixed", "oracle", "lqr")
#: The ones that run the loop's PDC path (rule weights, estimates, per-rule gains).
PDC_CONTROLLERS = ("adaptive", "fixed", "oracle")


#: The environment variable that, set to ``1``, gives the consent ``--allow-python`` gives.
ALLOW_PYTHON_ENV = "MJFUZZY_ALLOW_PYTHON"

_NAMES_ONLY = [0]  # > 0 inside names_only(): no user module is imported, whatever asks


def python_allowed(allow_python: bool = False) -> bool:
    """Whether a ``python:`` controller named in a file may be imported: ``allow_python``
    (the CLI's ``--allow-python``) or ``MJFUZZY_ALLOW_PYTHON=1`` in the environment (the
    value ``1`` only, spaces around it ignored: ``0``, an empty value, ``yes`` or
    ``true`` are no consent)."""
    return bool(allow_python) or os.environ.get(ALLOW_PYTHON_ENV, "").strip() == "1"


@contextlib.contextmanager
def names_only():
    """Within it, no user controller is imported: :func:`check_controller` checks a
    ``python:`` name's form only, a file's ``python:`` name needs no consent (nothing
    will run it), and anything that would import one (:func:`make_controller`) is a
    :class:`~mjfuzzy.errors.ConfigError` instead. ``mjfuzzy check`` and the sweep
    report read files this way."""
    _NAMES_ONLY[0] += 1
    try:
        yield
    finally:
        _NAMES_ONLY[0] -= 1


def user_target(name) -> tuple[str, str] | None:
    """``(module, class)`` of a ``python:MODULE:CLASS`` name (MODULE may be a file
    ``path/to/file.py``); None for any other name. Imports nothing.

    Raises
    ------
    ConfigError
        A ``python:`` name without both parts.
    """
    if not isinstance(name, str) or not name.startswith("python:"):
        return None
    module, sep, cls_name = name[len("python:"):].rpartition(":")
    if not sep or not module or not cls_name:
        raise ConfigError(f"a user controller is 'python:MODULE:CLASS' (e.g. "
                          f"python:mjfuzzy.examples.nominal_placement:NominalPlacement); got "
                          f"{name!r}")
    return module, cls_name


def check_consent(name, where: str, allow_python: bool = False) -> None:
    """Refuse a ``python:`` controller name read from a file (``where``: the file and
    its key, e.g. ``"sweep.toml: [axes] controller"``) unless :func:`python_allowed`
    or inside :func:`names_only`. Imports nothing, whatever the answer.

    Raises
    ------
    ConfigError
        A ``python:`` name without consent, naming ``where``, the name and the flag.
    """
    if isinstance(name, str) and name.startswith("python:") and not _NAMES_ONLY[0] \
            and not python_allowed(allow_python):
        raise ConfigError(f"{where} = {name!r} would import and run code from the file; "
                          f"pass --allow-python (or set {ALLOW_PYTHON_ENV}=1) if you trust it")


def check_file_controller(name, where: str, allow_python: bool = False) -> str:
    """:func:`check_controller` for a name read from a file: a ``python:`` name, which
    would import and run the module it names, is refused by :func:`check_consent`
    *before* anything is imported (inside :func:`names_only`: its form is checked,
    nothing is imported).

    Raises
    ------
    ConfigError
        What :func:`check_consent` or :func:`check_controller` refuses.
    """
    check_consent(name, where, allow_python)
    return check_controller(name)


def check_controller(name) -> str:
    """The name if it is a built-in controller or a ``python:MODULE:CLASS`` that imports
    and follows :class:`Controller` (inside :func:`names_only`: of that form, not
    imported).

    Raises
    ------
    ConfigError
        Unknown name, a module that does not import, no such class, or a class without
        ``reset`` and ``act``.
    """
    if not isinstance(name, str):
        raise ConfigError(f"a controller is a name ({list(CONTROLLERS)}) or "
                          f"'python:MODULE:CLASS'; got {name!r}")
    if name in CONTROLLERS:
        return name
    if name.startswith("python:"):
        user_target(name)
        if not _NAMES_ONLY[0]:
            user_class(name)
        return name
    raise ConfigError(f"unknown controller {name!r}; known: {list(CONTROLLERS)}, or "
                      "'python:MODULE:CLASS' for your own (see mjfuzzy.examples)")


def user_class(name: str):
    if _NAMES_ONLY[0]:  # the guarantee of names_only(), whatever path led here
        raise ConfigError(f"controller {name!r}: not imported here (this command reads "
                          "controller names only)")
    return _import_user_class(name)


@functools.lru_cache(maxsize=64)  # every episode's check names it: import (or exec) once
def _import_user_class(name: str):
    module, cls_name = user_target(name)
    try:
        if module.endswith(".py"):
            path = Path(module)
            if not path.is_file():
                raise ConfigError(f"controller {name!r}: file {module} not found")
            spec = importlib.util.spec_from_file_location(f"mjfuzzy_user_{path.stem}", path)
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
        else:
            mod = importlib.import_module(module)
    except ConfigError:
        raise
    except Exception as exc:  # a user's module: any error it raises on import
        raise ConfigError(f"controller {name!r}: module {module} does not import "
                          f"({type(exc).__name__}: {exc})") from None
    except BaseException as exc:  # sys.exit() or a KeyboardInterrupt of its own (user code)
        raise failure(name, f"module {module} (on import)", exc) from None
    cls = getattr(mod, cls_name, None)
    if cls is None or not callable(cls):
        raise ConfigError(f"controller {name!r}: {module} has no class {cls_name!r}")
    missing = [m for m in ("reset", "act") if not callable(getattr(cls, m, None))]
    if missing:
        raise ConfigError(f"controller {name!r}: {cls_name} lacks {missing}; a controller "
                          "has reset(context) and act(k, episodes, y) -> u "
                          "(mjfuzzy.Controller)")
    return cls


def replace_weights(scenario, Q=None, R=None):
    """The scenario with LQR weights (nested tuples, so scenarios stay hashable)."""
    def tup(a):
        return None if a is None else tuple(map(tuple, np.asarray(a, float).tolist()))
    return dataclasses.replace(scenario, lqr_Q=tup(Q), lqr_R=tup(R))
