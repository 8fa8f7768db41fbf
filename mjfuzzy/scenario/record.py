"""The :class:`Scenario` record: everything a closed-loop run needs except the plant
object, and the choices of initial estimates that need no scenario file (the registry of
named scenarios and the plants that run them are in :mod:`mjfuzzy.scenario.registry`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..plants import ArmPlant, PendulumPlant
from ..ts.affine import local_offsets
from ..ts.fuzzy import RuleBase

__all__ = ["Scenario", "PLANT_CLASSES", "INIT_CHOICES", "analytic_plant", "analytic_init",
           "plant_init"]


@dataclass(frozen=True)
class Scenario:
    """A fully specified closed-loop experiment.

    Attributes
    ----------
    name : str
    description : str
        What the system is (the parameters and their schedule are described by
        :meth:`summary`, from the values actually in force).
    system : str
        Model family (``"pendulum"`` or ``"arm"``); selects the plant classes.
    params : dataclass
        Initial physical parameters.
    schedule : dict
        ``{k: {param: value}}`` changes applied at step k.
    dt : float
        Sampling period Te (s).
    rules : RuleBase
    layout : str
        Name of the rule layout.
    poles : tuple
        Requested closed-loop poles of each rule, shape (r, n).
    A0, B0 : numpy.ndarray or None
        Initial estimates (r, n, n) and (r, n, m); ``None`` = the plant's own
        linearization at the rule operating points (eq. 6), e.g. the MJCF's Te-step
        Jacobians on a MuJoCo plant.
    init : str
        Where A0, B0 come from: ``"paper"`` (printed matrices), ``"analytic"`` (the Euler
        model's Jacobians) or ``"plant"`` (the plant's own, ``A0 = None``).
    delta : float or dict
        Adaptation gain delta or a schedule ``{k: delta}``.
    x0 : tuple
        Initial state.
    steps : int
        Default run length.
    u_max : float, tuple or None
        Actuator limit |u_j| <= u_max (None = no saturation, the paper's setting). The
        plant's own limits (an MJCF actuator's ctrlrange) always apply too: the command
        is clipped to them, so the estimator learns from what the plant applies.
    u_limits : tuple or None
        Asymmetric limits per input, ``((lo, hi), ...)``; instead of ``u_max``.
    noise_std : float
        Standard deviation of additive measurement noise (0 = none).
    seed : int
        Seed of the noise generator.
    model : str
        ``"linear"`` (the paper's T-S model) or ``"affine"`` (local models with offsets
        d_i, estimated too, and the PDC offset that holds the origin; see
        :mod:`mjfuzzy.ts.affine`).
    D0 : numpy.ndarray or None
        Initial offsets (r, n) of the affine model: the local models' own with
        ``init="analytic"``; None: zeros where A0, B0 are given (the paper prints none),
        the plant's own where they are not.
    eps_form : str
        The step of eq. (15): ``"paper"`` or ``"regularized"`` (``1 + x'x + u'u``; see
        :func:`mjfuzzy.ts.estimator.regularized_gain`).
    dead_zone : float
        No update while ``max_j |e_j| <= dead_zone`` (0: the paper's law).
    delay : int
        Input delay in control periods: the command computed at step k reaches the plant
        at step k + delay (zero before the first one arrives). The controller does not
        know it: its estimator is fed the command it computed (a mismatch factor the
        paper does not model; 0 = the paper's setting).
    bounds : tuple or None
        ``|x_i| > bounds[i]`` ends a run as diverged (e.g. the pole past horizontal);
        applies to every plant, your own MJCF included. None: the plant's own bounds.
    choices : dict
        What this scenario decided where the paper is silent, and why.
    headline : tuple of str
        Parameters shown by :meth:`summary` even when the schedule leaves them alone.
    ops_x, ops_u : numpy.ndarray or None
        Operating points of the rules, (r, n) and (r, m) (eq. 6); None: the premise sets'
        centers with the other states at 0, and u = 0.
    plant_spec : PlantSpec or None
        The MJCF plant of a scenario file with an ``xml`` plant (``system = "mjcf"``).
    source : str or None
        The scenario file it was read from.
    state_names : tuple of str
        Names of the positions (velocities follow), as the file gives them.
    n_inputs : int or None
        Input size m (None: the paper's model's).
    layouts : tuple of str
        The rule layouts its file defines, the default first.
    controller : str
        Which controller runs (:mod:`mjfuzzy.loop.controllers`): ``"adaptive"`` (the
        paper's law), ``"fixed"``, ``"oracle"``, ``"lqr"`` or ``"python:MODULE:CLASS"``.
    estimates : str
        ``"nominal"``: the controller's models come from the nominal model (the
        scenario's plant with its own parameters); ``"true"``: the initial estimates are
        the true plant's own local models (an oracle start). See
        :mod:`mjfuzzy.scenario.nominal`.
    lqr_Q, lqr_R : tuple or None
        The LQR's weights (nested tuples; None: identity).
    nominal_origin : tuple or None
        ``(A, B)`` of the nominal model linearized at the origin, fixed by
        :func:`~mjfuzzy.scenario.nominal.with_nominal`; None: the running plant's own.
    nominal_offset : tuple or None
        The affine model's offset ``d`` of the nominal model at the origin, in
        ``x+ = A x + B u + d`` about ``origin_u`` (``d = f(0, u0) - B u0``; the LQR's
        feedforward holds it), fixed by :func:`~mjfuzzy.scenario.nominal.with_nominal`; None:
        the linear model, or the running plant's own.
    origin_u : tuple or None
        The input the origin's model (the LQR's) is linearized at: on the affine model with
        ``[init] equilibrium = "hold"``, the input that holds the origin (a position servo
        whose force saturates at u = 0 has no input gain there); None: u = 0.
    settle : Settle or None
        When a run counts as settled (:mod:`mjfuzzy.scenario.settling`); None: the default.
    equilibrium : str
        ``"none"``: the rules' input operating points are the file's (zero by default);
        ``"hold"``: the input that holds each rule's operating point at rest (an MJCF
        plant's inverse dynamics), set by :func:`~mjfuzzy.scenario.nominal.with_nominal`.
    disturbances : tuple of Disturbance
        What acts on the run besides the controller: pushes on bodies, forces on joints,
        disturbances of the input and of the measurement
        (:mod:`mjfuzzy.scenario.disturbances`); empty: none.
    """

    name: str
    description: str
    system: str
    params: object
    schedule: dict
    dt: float
    rules: RuleBase
    layout: str
    poles: tuple
    A0: np.ndarray | None
    B0: np.ndarray | None
    init: str
    delta: float | dict
    x0: tuple
    steps: int
    u_max: float | tuple | None = None
    u_limits: tuple | None = None
    noise_std: float = 0.0
    seed: int = 0
    delay: int = 0
    model: str = "linear"
    D0: np.ndarray | None = None
    eps_form: str = "paper"
    dead_zone: float = 0.0
    bounds: tuple | None = None
    choices: dict = field(default_factory=dict)
    headline: tuple = ()
    ops_x: np.ndarray | None = None
    ops_u: np.ndarray | None = None
    plant_spec: object | None = None
    source: str | None = None
    state_names: tuple = ()
    n_inputs: int | None = None
    layouts: tuple = ()
    controller: str = "adaptive"
    estimates: str = "nominal"
    lqr_Q: tuple | None = None
    lqr_R: tuple | None = None
    nominal_origin: tuple | None = None
    nominal_offset: tuple | None = None
    origin_u: tuple | None = None
    settle: object | None = None
    equilibrium: str = "none"
    disturbances: tuple = ()

    def replace(self, **changes) -> Scenario:
        """A copy with fields changed (e.g. ``delta=0.5``).

        A changed field that ``choices`` explains (delta, x0, the schedule, noise, the
        actuator limit) gets its explanation replaced by "set by the user: VALUE", so the
        saved provenance never describes a default that was not used.
        """
        new = dataclasses.replace(self, **changes)
        choices = dict(new.choices)
        for key, what in _USER_SET.items():
            if key in changes and not _same(changes[key], getattr(self, key)):
                choices[what] = f"set by the user: {_show(changes[key])}"
        return dataclasses.replace(new, choices=choices)

    def summary(self) -> str:
        """One line: the system, its initial parameters and its schedule (or none)."""
        shown = [f.name for f in dataclasses.fields(self.params)
                 if f.name in {n for ch in self.schedule.values() for n in ch}
                 or f.name in self.headline]
        units = {f.name: f.metadata.get("unit", "") for f in dataclasses.fields(self.params)}

        def show(n, v):
            return f"{n}={v:g}" + (f" {units[n]}" if units.get(n) else "")
        parts = [", ".join(show(n, getattr(self.params, n)) for n in shown)] if shown else []
        for k, ch in sorted(self.schedule.items()):
            parts.append(f"from k={k}: " + ", ".join(show(n, v) for n, v in ch.items()))
        if not self.schedule:
            parts.append("no parameter change")
        return f"{self.description}: {'; '.join(parts)}"

    @property
    def u_ops(self) -> np.ndarray:
        """Input operating point of every rule, shape (r, m) (zero: the paper's form)."""
        if self.ops_u is not None:
            return np.asarray(self.ops_u, float)
        m = self.n_inputs if self.n_inputs is not None else PLANT_CLASSES[self.system].n_inputs
        return np.zeros((self.rules.n_rules, m))

    @property
    def x_ops(self) -> np.ndarray:
        """State operating point of every rule, shape (r, n) (eq. 6): the file's, else the
        premise sets' centers with the other states at 0."""
        if self.ops_x is not None:
            return np.asarray(self.ops_x, float)
        return self.rules.operating_points()


#: Scenario fields whose ``choices`` entry (value) explains the preset's default.
_USER_SET = {"delta": "delta", "x0": "x0", "schedule": "schedule", "noise_std": "noise",
             "u_max": "u_max", "u_limits": "u_limits", "seed": "seed", "delay": "delay",
             "model": "model", "eps_form": "eps_form", "dead_zone": "dead_zone",
             "controller": "controller", "estimates": "estimates", "settle": "settle"}


def _same(a, b) -> bool:
    try:
        return bool(np.array_equal(np.asarray(a, dtype=object), np.asarray(b, dtype=object))) \
            if not isinstance(a, dict) else a == b
    except (TypeError, ValueError):
        return a == b


def _show(value) -> str:
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {v}" for k, v in sorted(value.items())) + "}" \
            if value else "none"
    return str(value)


PLANT_CLASSES = {"pendulum": PendulumPlant, "arm": ArmPlant}


def analytic_plant(scenario: Scenario):
    """The paper's Euler model (:data:`PLANT_CLASSES`) of ``scenario``."""
    if scenario.system not in PLANT_CLASSES:
        raise ConfigError(f"scenario {scenario.name!r} runs on its own MJCF model (--plant "
                          "mjcf); the paper's Euler models are the pendulum and the arm")
    return PLANT_CLASSES[scenario.system](scenario.params, dt=scenario.dt)


INIT_CHOICES = ("scenario", "paper", "analytic", "plant")


def analytic_init(scenario: Scenario) -> Scenario:
    """The scenario with initial estimates from the Euler model's Jacobians at the rule
    operating points (``--init analytic``)."""
    plant = analytic_plant(scenario)
    x_ops, u_ops = scenario.x_ops, scenario.u_ops
    A0, B0 = plant.linearize(x_ops, u_ops)
    D0 = local_offsets(lambda x, u: plant.transition(x, u, plant.params, plant.dt), A0, B0,
                       x_ops, u_ops)
    return record_init_choice(scenario.replace(A0=A0, B0=B0, D0=D0, init="analytic"),
                        "the Euler model's Jacobians (eq. 6) at the rule operating points "
                        "with the initial parameters, u0 = 0 (--init analytic)")


def plant_init(scenario: Scenario) -> Scenario:
    """The scenario with initial estimates left to the running plant (``--init plant``:
    its own Te-step Jacobians, eq. 6)."""
    return record_init_choice(scenario.replace(A0=None, B0=None, D0=None, init="plant"),
                        "the running plant's own Te-step Jacobians (eq. 6) at the rule "
                        "operating points with the initial parameters (--init plant)")


def record_init_choice(scenario: Scenario, text: str) -> Scenario:
    return dataclasses.replace(scenario, choices={**scenario.choices, "A0, B0": text})
