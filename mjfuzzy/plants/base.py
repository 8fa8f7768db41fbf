"""The plant interface shared by the analytic and the MuJoCo plants, and parameter schedules.

A plant holds its state and physical parameters, advances one sampling period Te per
:meth:`Plant.step` with the input held, accepts parameter changes mid-run, and gives its
own local models (eq. 6) at any operating point with its current parameters; the
stability monitor measures the estimates against those.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod

import numpy as np

from ..errors import ConfigError, check_array
from .linearize import jacobians

__all__ = ["Plant", "AnalyticPlant", "ParamSchedule", "param_table", "param_field"]


def param_field(default: float, unit: str, doc: str):
    """A dataclass field carrying its unit and meaning as metadata."""
    return dataclasses.field(default=default, metadata={"unit": unit, "doc": doc})


def param_table(params) -> dict:
    """``{name: {"value", "unit", "doc"}}`` for a parameter dataclass."""
    out = {}
    for f in dataclasses.fields(params):
        out[f.name] = {"value": getattr(params, f.name), "unit": f.metadata.get("unit", ""),
                       "doc": f.metadata.get("doc", "")}
    return out


class ParamSchedule:
    """Parameter changes applied at given steps: ``{k: {"m": 4.0, ...}}``.

    A change at step k is in force for the transition from x(k) to x(k+1).
    """

    def __init__(self, changes: dict | None = None):
        self.changes = {int(k): dict(v) for k, v in (changes or {}).items()}
        for k in self.changes:
            if k < 0:
                raise ConfigError(f"schedule steps must be >= 0; got {k}")

    def validate(self, params) -> None:
        """Check every scheduled name is a field of ``params`` and every value positive."""
        names = {f.name for f in dataclasses.fields(params)}
        for k, ch in self.changes.items():
            for name, value in ch.items():
                if name not in names:
                    raise ConfigError(f"schedule at k={k} changes unknown parameter {name!r}; "
                                      f"known: {sorted(names)}")
                dataclasses.replace(params, **{name: value})  # runs the dataclass checks

    def at(self, k: int) -> dict:
        """Changes taking effect at step k (empty if none)."""
        return self.changes.get(k, {})

    def describe(self) -> dict:
        """JSON-ready description."""
        return {str(k): v for k, v in sorted(self.changes.items())}


class Plant(ABC):
    """A sampled plant ``x(k+1) = f(x(k), u(k))`` with Te = ``dt``.

    Attributes
    ----------
    name : str
    dt : float
        Sampling period Te in seconds.
    n_states, n_inputs : int
    state_names, input_names : tuple of str
    params : dataclass
        Current physical parameters (frozen).
    bounds : numpy.ndarray, shape (n,)
        A state with ``|x_i| > bounds[i]`` ends a run as diverged.
    """

    name: str = "plant"
    dt: float
    n_states: int
    n_inputs: int
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]

    def __init__(self, params, dt: float, bounds=None):
        if not (dt > 0 and np.isfinite(dt)):
            raise ConfigError(f"the sampling period Te must be > 0 s; got {dt}")
        self.params = params
        self.dt = float(dt)
        self.bounds = (np.full(self.n_states, np.inf) if bounds is None
                       else check_array("bounds", bounds, (self.n_states,)))
        self.state = np.zeros(self.n_states)

    def reset(self, x0) -> np.ndarray:
        """Set the state to ``x0`` and return it."""
        self.state = np.array(check_array("x0", x0, (self.n_states,)), dtype=float)
        return self.state.copy()

    def set_params(self, **changes) -> None:
        """Change physical parameters (e.g. ``m=4.0``) from now on."""
        self.params = dataclasses.replace(self.params, **changes)

    @abstractmethod
    def step(self, u) -> np.ndarray:
        """Hold ``u`` for one period Te; return the new state x(k+1)."""

    def physics_qpos(self):
        """The simulator's full generalized positions (for rendering), or None."""
        return None

    def applied_input(self, u) -> np.ndarray:
        """The input the plant actually applies for a command ``u`` (e.g. after an
        actuator's ctrlrange); the command itself by default."""
        return np.asarray(u)

    @abstractmethod
    def linearize(self, x_ops, u_ops, params=None):
        """The plant's own local models at operating points (eq. 6).

        Parameters
        ----------
        x_ops : array_like, shape (..., n)
        u_ops : array_like, shape (..., m)
        params : dataclass, optional
            Parameters to linearize with (default: the current ones).

        Returns
        -------
        A : numpy.ndarray, shape (..., n, n)
        B : numpy.ndarray, shape (..., n, m)
        """

    def input_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` per input that the plant itself applies (e.g. an MJCF actuator's
        ctrlrange); unlimited here."""
        return np.full(self.n_inputs, -np.inf), np.full(self.n_inputs, np.inf)

    def describe(self) -> dict:
        """JSON-ready description."""
        return {"name": self.name, "dt": self.dt, "states": list(self.state_names),
                "inputs": list(self.input_names), "params": param_table(self.params),
                "bounds": [float(b) for b in self.bounds]}


class AnalyticPlant(Plant):
    """A plant given by a closed-form discrete map ``transition(x, u, params, dt)``.

    Subclasses provide :meth:`transition` written with numpy so that it broadcasts over
    batches and accepts complex input (eq. 6 then uses exact complex-step Jacobians).
    """

    @staticmethod
    @abstractmethod
    def transition(x, u, params, dt):
        """The discrete map f(x, u) for one period."""

    def step(self, u) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if u.shape != (self.n_inputs,):
            u = check_array("u", u, (self.n_inputs,))
        self.state = self.transition(self.state, u, self.params, self.dt)
        return self.state.copy()

    def linearize(self, x_ops, u_ops, params=None):

        p = self.params if params is None else params
        return jacobians(lambda x, u: self.transition(x, u, p, self.dt), x_ops, u_ops,
                         method="complex")
