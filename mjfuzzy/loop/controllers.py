"""Controllers: the paper's adaptive law and the baselines it is compared with.

Every controller acts on all running episodes of a batch at once and is chosen by name
(``--controller``, ``[controller]`` in a scenario file, a sweep axis ``controller``):

========== ======================================================================
name       what it is
========== ======================================================================
adaptive   the paper's law: T-S estimates updated by eqs. (12)-(15), K_i placed
           from them every step, PDC u = -sum alpha_i K_i x (eq. 8); the default
fixed      the same PDC on the initial (nominal) local models, never updated: the
           estimator's update is skipped (not a tiny delta)
oracle     the same fixed PDC on the *true* plant's own local models (eq. 6) with the
           parameters in force at each step (a scheduled change reaches it at once)
lqr        discrete LQR on the nominal model linearized at the origin, u = -K x; Q and
           R from the scenario, by default Bryson's rule (:mod:`mjfuzzy.loop.weights`);
           on the affine model u = u_eq - K x, u_eq the input that holds the origin
python:M:C a user's class C from module M (or a file ``path/to/file.py``) that
           follows :class:`Controller`
========== ======================================================================

The PDC family (adaptive, fixed, oracle) runs in the loop's own PDC path
(:mod:`mjfuzzy.loop.lockstep`), which saves the rule weights, estimates and gains; the
others follow the small :class:`Controller` protocol: ``reset(context)`` once before step
0 and ``act(k, episodes, y) -> u`` each step on the running episodes. All are clipped to
the same input limits (the scenario's and the plant's own), so the comparison is fair.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import importlib
import importlib.util
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import ConfigError, PlacementError
from .usercode import call as call_user
from .usercode import failure
from .weights import check_weights, resolved_weights

__all__ = ["Controller", "ControlContext", "LQR", "CONTROLLERS", "PDC_CONTROLLERS",
           "check_controller", "make_controller", "lqr_gain", "check_weights",
           "ALLOW_PYTHON_ENV", "python_allowed", "check_consent", "check_file_controller",
           "names_only", "user_target"]

#: The built-in controllers (``python:MODULE:CLASS`` names a user's).
CONTROLLERS = ("adaptive", "fixed", "oracle", "lqr")
#: The ones that run the loop's PDC path (rule weights, estimates, per-rule gains).
PDC_CONTROLLERS = ("adaptive", "fixed", "oracle")


@dataclass(frozen=True)
class ControlContext:
    """What a controller is given before step 0 (all from the nominal model, except
    where it says so).

    Attributes
    ----------
    n_episodes, n_states, n_inputs : int
    dt : float
        Te (s).
    A_origin, B_origin : numpy.ndarray
        The nominal model linearized at x = 0, u = 0, per episode: (E, n, n), (E, n, m).
    A_rules, B_rules : numpy.ndarray
        The initial estimates of the T-S local models at the rule operating points, per
        episode: (E, r, n, n), (E, r, n, m).
    x_ops, u_ops : numpy.ndarray
        The rules' operating points (r, n) and (r, m).
    poles : tuple
        The requested closed-loop poles of each rule.
    u_lo, u_hi : numpy.ndarray
        Per episode and input, the limits the command is clipped to (E, m).
    Q, R : numpy.ndarray
        The LQR weights (n, n) and (m, m): the scenario's; Bryson's rule where
        :func:`~mjfuzzy.loop.nominal.with_nominal` resolved them (the CLI and sweeps do),
        identity where a scenario built in Python gives none.
    u_eq : numpy.ndarray
        Per episode, the input that holds the origin on the nominal model (E, m):
        ``-B^+ d`` with d the affine model's offset at x = 0, u = 0 (zeros for the linear
        model, whose origin is an equilibrium by construction).
    """

    n_episodes: int
    n_states: int
    n_inputs: int
    dt: float
    A_origin: np.ndarray
    B_origin: np.ndarray
    A_rules: np.ndarray
    B_rules: np.ndarray
    x_ops: np.ndarray
    u_ops: np.ndarray
    poles: tuple
    u_lo: np.ndarray
    u_hi: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    u_eq: np.ndarray | None = None


@runtime_checkable
class Controller(Protocol):
    """A batched controller outside the PDC family.

    ``reset(context)`` is called once before step 0 with a :class:`ControlContext`; keep
    per-episode state in arrays of length ``context.n_episodes`` and index them by the
    ``episodes`` given to :meth:`act` (the rows still running: an episode that diverged
    drops out, so a row's position is not its episode). ``act`` returns the command for
    those episodes, shape ``(len(episodes), m)``; the loop clips it to the input limits.
    An optional ``observe(k, episodes, y, u, y_next)`` is called after the plant step
    with the clipped command. An optional ``describe() -> dict`` goes into every run's
    configuration.
    """

    def reset(self, context: ControlContext) -> None: ...

    def act(self, k: int, episodes: np.ndarray, y: np.ndarray) -> np.ndarray: ...


def lqr_gain(A, B, Q, R) -> np.ndarray:
    """The discrete LQR gain ``K = (R + B' P B)^-1 B' P A`` with P from
    ``scipy.linalg.solve_discrete_are`` (the control law u = -K x).

    Raises
    ------
    PlacementError
        The Riccati equation has no stabilizing solution (e.g. (A, B) not stabilizable).
    """
    # deferred: scipy's submodules: ~0.1-0.3 s each to import, only on this path
    from scipy.linalg import solve_discrete_are

    A, B = np.asarray(A, float), np.asarray(B, float)
    try:
        P = solve_discrete_are(A, B, Q, R)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise PlacementError(f"the LQR's Riccati equation has no stabilizing solution on the "
                             f"nominal model at the origin ({exc}); is (A, B) stabilizable?") \
            from None
    return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)


class LQR:
    """Discrete LQR on the nominal model linearized at the origin (one gain per episode:
    the nominal model may differ between episodes only if their scenarios do), with the
    input that holds the origin as feedforward on the affine model: ``u = u_eq - K x``."""

    def reset(self, context: ControlContext) -> None:
        self.Q, self.R = context.Q, context.R
        self.K = np.stack([lqr_gain(A, B, context.Q, context.R)
                           for A, B in zip(context.A_origin, context.B_origin, strict=True)])
        self.u_eq = (np.zeros(self.K.shape[:2]) if context.u_eq is None
                     else np.asarray(context.u_eq, float))

    def act(self, k: int, episodes: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.u_eq[episodes] - np.einsum("emn,en->em", self.K[episodes], y)

    def describe(self) -> dict:
        return {"Q": np.asarray(self.Q).tolist(), "R": np.asarray(self.R).tolist(),
                "K": self.K.tolist(), "u_eq": self.u_eq.tolist()}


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
            _user_class(name)
        return name
    raise ConfigError(f"unknown controller {name!r}; known: {list(CONTROLLERS)}, or "
                      "'python:MODULE:CLASS' for your own (see mjfuzzy.examples)")


def _user_class(name: str):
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
                          "(mjfuzzy.loop.controllers.Controller)")
    return cls


def make_controller(name: str) -> Controller | None:
    """A fresh controller object for ``name``; None for the PDC family (the loop runs
    those itself)."""
    check_controller(name)
    if name in PDC_CONTROLLERS:
        return None
    if name == "lqr":
        return LQR()
    cls = _user_class(name)
    return call_user(name, f"{cls.__name__}()", cls, limit=0)  # a user's constructor


def context_for(scenarios, nominal_origin, A_rules, B_rules, u_lo, u_hi, bounds=None,
                offset=None) -> ControlContext:
    """The :class:`ControlContext` of a batch (``nominal_origin(i) -> (A, B)``; for the
    affine model ``offset(i) -> d``, the nominal model's offset at the origin; ``bounds``
    (E, n): the episodes' divergence bounds, unused since the weights are resolved on the
    scenario, kept for callers)."""
    sc0 = scenarios[0]
    E = len(scenarios)
    A0, B0 = zip(*(nominal_origin(i) for i in range(E)), strict=True)
    A0, B0 = np.stack(A0), np.stack(B0)
    n, m = A_rules.shape[-1], B_rules.shape[-1]
    Q, R = resolved_weights(sc0, n, m)
    u_eq = np.zeros((E, m))
    if offset is not None:  # the input that makes the nominal affine model hold x = 0
        for i in range(E):
            u_eq[i] = -np.linalg.pinv(B0[i]) @ np.asarray(offset(i), float)
    return ControlContext(E, n, m, float(sc0.dt), A0, B0, A_rules.copy(), B_rules.copy(),
                          sc0.x_ops, sc0.u_ops, sc0.poles, u_lo.copy(), u_hi.copy(), Q, R,
                          u_eq)


def describe(controller, name: str) -> dict:
    """The controller's entry in a run's configuration."""
    out = {"name": name}
    if controller is not None and hasattr(controller, "describe"):
        extra = controller.describe()
        if isinstance(extra, dict):
            out.update(extra)
    return out


def replace_weights(scenario, Q=None, R=None):
    """The scenario with LQR weights (nested tuples, so scenarios stay hashable)."""
    def tup(a):
        return None if a is None else tuple(map(tuple, np.asarray(a, float).tolist()))
    return dataclasses.replace(scenario, lqr_Q=tup(Q), lqr_R=tup(R))
