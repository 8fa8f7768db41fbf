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
           R from the scenario, by default Bryson's rule (:mod:`mjfuzzy.scenario.weights`);
           on the affine model u = u_eq - K x, u_eq the input that holds the origin
python:M:C a user's class C from module M (or a file ``path/to/file.py``) that
           follows :class:`Controller` (the names, and the consent a user's class
           needs: :mod:`mjfuzzy.scenario.controller_choice`)
========== ======================================================================

The PDC family (adaptive, fixed, oracle) runs in the loop's own PDC path
(:mod:`mjfuzzy.loop.lockstep`), which saves the rule weights, estimates and gains; the
others follow the small :class:`Controller` protocol: ``reset(context)`` once before step
0 and ``act(k, episodes, y) -> u`` each step on the running episodes. All are clipped to
the same input limits (the scenario's and the plant's own), so the comparison is fair.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import PlacementError
from ..scenario.controller_choice import PDC_CONTROLLERS, check_controller, user_class
from ..scenario.usercode import call as call_user
from ..scenario.weights import resolved_weights

__all__ = ["Controller", "ControlContext", "LQR", "make_controller", "lqr_gain",
           "context_for", "describe"]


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
        :func:`~mjfuzzy.scenario.nominal.with_nominal` resolved them (the CLI and sweeps do),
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


def make_controller(name: str) -> Controller | None:
    """A fresh controller object for ``name``; None for the PDC family (the loop runs
    those itself)."""
    check_controller(name)
    if name in PDC_CONTROLLERS:
        return None
    if name == "lqr":
        return LQR()
    cls = user_class(name)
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


