"""The paper's examples as named, fully specified scenarios.

A :class:`Scenario` is everything a closed-loop run needs except the plant object: the
physical parameters and their schedule, Te, the rule base, the poles of each rule, the
initial estimates, delta, the initial state and the run length. Where the paper is silent
(membership functions, initial states, delta for the pendulum) the choice is made here,
documented in ``choices`` and saved with every run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError, UnknownNameError
from ..plants import ArmParams, ArmPlant, ParamSchedule, PendulumParams, PendulumPlant
from ..ts.fuzzy import FuzzySet, RuleBase
from ..ts.membership import Complement, Gaussian, SigmoidBand

__all__ = ["Scenario", "SCENARIOS", "get_scenario", "make_plant", "PLANT_KINDS",
           "register_plant_kind", "with_init", "INIT_CHOICES"]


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
        text = ", ".join(show(n, getattr(self.params, n)) for n in shown)
        for k, ch in sorted(self.schedule.items()):
            text += f"; from k={k}: " + ", ".join(show(n, v) for n, v in ch.items())
        if not self.schedule:
            text += "; no parameter change"
        return f"{self.description}: {text}"

    @property
    def u_ops(self) -> np.ndarray:
        """Input operating point of every rule, shape (r, m) (zero: the paper's form)."""
        m = PLANT_CLASSES[self.system].n_inputs
        return np.zeros((self.rules.n_rules, m))


#: Scenario fields whose ``choices`` entry (value) explains the preset's default.
_USER_SET = {"delta": "delta", "x0": "x0", "schedule": "schedule", "noise_std": "noise",
             "u_max": "u_max", "u_limits": "u_limits", "seed": "seed", "delay": "delay",
             "model": "model", "eps_form": "eps_form", "dead_zone": "dead_zone"}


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


# ---------------------------------------------------------------- pendulum (paper §4.1)

PAPER_PENDULUM_A = np.array([[[1.0, 0.01], [0.1709, 1.0]], [[1.0, 0.01], [0.7685, 1.0]]])
PAPER_PENDULUM_B = np.array([[[0.0], [-0.0018]], [[0.0], [-0.29e-3]]])


def _pendulum(layout: str = "paper") -> Scenario:
    if layout != "paper":
        raise UnknownNameError(f"unknown rule layout {layout!r} for pendulum; known: ['paper']")
    about0 = SigmoidBand(low=-np.pi / 4, high=np.pi / 4, slope=7.0)
    sets = (FuzzySet("about 0", about0, 0.0),
            FuzzySet("about ±88°", Complement(about0), float(np.deg2rad(88.0))))
    rules = RuleBase(2, (0,), (sets,), ((0,), (1,)))
    return Scenario(
        name="pendulum",
        description="Inverted pendulum on a cart (paper §4.1)",
        headline=("m", "M"),
        system="pendulum",
        params=PendulumParams(m=2.0, M=8.0, l=0.5, g=9.8),
        schedule={20: {"m": 4.0, "M": 11.0}},
        dt=0.01,
        rules=rules,
        layout=layout,
        poles=((0.7 + 0.0208j, 0.7 - 0.0208j), (0.8, 0.6)),
        A0=PAPER_PENDULUM_A,
        B0=PAPER_PENDULUM_B,
        init="paper",
        delta=1.0,
        x0=(0.3, 0.0),
        steps=300,
        bounds=(np.pi / 2, np.inf),
        choices={
            "membership": "Wang-Tanaka pair on x1: 'about 0' = sigmoid band on [-pi/4, pi/4], "
                          "slope 7; 'about ±88°' its complement (the paper gives none)",
            "operating points": "rule 1 at x1 = 0, rule 2 at x1 = 88° (used for the true "
                                "local models of V, eqs. 16-21)",
            "x0": "0.3 rad, at rest (the paper prints no initial state)",
            "delta": "1.0 constant (the paper gives none for the pendulum)",
            "schedule": "the paper's change: m = 4 kg, M = 11 kg from k = 20",
            "sign": "input term - a cos(x1) u (corrected eq. 28: the paper's own B_i are negative)",
            "A0, B0": "the paper's printed A_i, B_i (A_2, B_2 match no operating point of "
                      "eq. 28)",
        },
    )


# ---------------------------------------------------------------- arm (paper §4.2)

ARM_P1 = (0.1 + 0.1j, 0.1 - 0.1j, 0.4 + 0.2j, 0.4 - 0.2j)
ARM_P2 = (0.0016 + 0.3834j, 0.0016 - 0.3834j, -0.0022 + 0.5879j, -0.0022 - 0.5879j)


def _arm(layout: str = "pairs") -> Scenario:
    near = Gaussian(center=0.0, sigma=0.4)
    sets = (FuzzySet("about 0", near, 0.0), FuzzySet("away from 0", Complement(near), np.pi / 4))
    if layout == "pairs":
        rules = RuleBase(4, (0, 1), (sets, sets), ((0, 0), (1, 1)))
        poles = (ARM_P1, ARM_P2)
    elif layout == "grid":
        rules = RuleBase.grid(4, (0, 1), (sets, sets))
        poles = tuple(ARM_P1 if rule == (0, 0) else ARM_P2 for rule in rules.rules)
    else:
        raise UnknownNameError(f"unknown rule layout {layout!r} for arm; known: "
                               "['pairs', 'grid']")
    scenario = Scenario(
        name="arm",
        description="Two-link robot arm (paper §4.2)",
        headline=("m1", "m2"),
        system="arm",
        params=ArmParams(),
        schedule={30: {"m1": 1.5, "m2": 1.5}},
        dt=0.01,
        rules=rules,
        layout=layout,
        poles=poles,
        A0=None,  # set just below, from the Euler model
        B0=None,
        init="analytic",
        delta=1.0,
        x0=(0.3, 0.3, 0.0, 0.0),
        steps=1000,
        bounds=(np.pi, np.pi, np.inf, np.inf),
        choices={
            "layout": "'pairs': 2 rules with two premises each (x1 and x2 both about 0 / both "
                      "away); 'grid': all 4 combinations (the paper's wording allows both)",
            "membership": "on each of q1, q2: 'about 0' = Gaussian(0, 0.4 rad), 'away from 0' "
                          "its complement, operating point pi/4",
            "poles": "p1 for the rule at the origin, p2 for the others",
            "A0, B0": "the Euler model's Jacobians (eq. 6) at the rule operating points with "
                      "the initial masses, u0 = 0 (controllable); the same on every plant",
            "x0": "q = (0.3, 0.3) rad at rest (the paper prints no initial state)",
            "delta": "1.0 constant (the paper: 'variable between 0 and 2')",
            "schedule": "the paper's change: m1 = m2 = 1.5 kg from k = 30",
        },
    )
    return with_init(scenario, "analytic")


SCENARIOS: dict[str, Callable[..., Scenario]] = {"pendulum": _pendulum, "arm": _arm}
SCENARIO_LAYOUTS = {"pendulum": ("paper",), "arm": ("pairs", "grid")}

PLANT_CLASSES = {"pendulum": PendulumPlant, "arm": ArmPlant}


def _analytic(scenario: Scenario):
    return PLANT_CLASSES[scenario.system](scenario.params, dt=scenario.dt)


#: Plant kinds: ``kind -> factory(scenario) -> Plant``.
PLANT_KINDS: dict[str, Callable] = {"analytic": _analytic}


def register_plant_kind(kind: str, factory: Callable) -> None:
    """Make ``--plant KIND`` build plants with ``factory(scenario)``."""
    PLANT_KINDS[kind] = factory


INIT_CHOICES = ("scenario", "paper", "analytic", "plant")


def with_init(scenario: Scenario, init: str) -> Scenario:
    """The scenario with initial estimates from ``init`` (see :data:`INIT_CHOICES`).

    ``"scenario"`` keeps its default; ``"paper"`` the printed matrices (pendulum only);
    ``"analytic"`` the Euler model's Jacobians at the rule operating points; ``"plant"``
    whatever plant runs it (its own linearization, eq. 6).
    """
    if init == "scenario":
        return scenario
    if init == "paper":
        if scenario.system != "pendulum":
            raise ConfigError("the paper prints initial A_i, B_i only for the pendulum; use "
                              "--init analytic or plant for the arm")
        return _init_choice(scenario.replace(A0=PAPER_PENDULUM_A, B0=PAPER_PENDULUM_B,
                                             D0=None, init="paper"),
                            "the paper's printed A_i, B_i (--init paper)")
    if init == "analytic":
        from ..ts.affine import local_offsets

        plant = _analytic(scenario)
        x_ops, u_ops = scenario.rules.operating_points(), scenario.u_ops
        A0, B0 = plant.linearize(x_ops, u_ops)
        D0 = local_offsets(lambda x, u: plant.transition(x, u, plant.params, plant.dt), A0, B0,
                           x_ops, u_ops)
        return _init_choice(scenario.replace(A0=A0, B0=B0, D0=D0, init="analytic"),
                            "the Euler model's Jacobians (eq. 6) at the rule operating points "
                            "with the initial parameters, u0 = 0 (--init analytic)")
    if init == "plant":
        return _init_choice(scenario.replace(A0=None, B0=None, D0=None, init="plant"),
                            "the running plant's own Te-step Jacobians (eq. 6) at the rule "
                            "operating points with the initial parameters (--init plant)")
    raise ConfigError(f"--init must be one of {list(INIT_CHOICES)}; got {init!r}")


def _init_choice(scenario: Scenario, text: str) -> Scenario:
    return dataclasses.replace(scenario, choices={**scenario.choices, "A0, B0": text})


def _mujoco(scenario: Scenario):
    from ..plants.mujoco_models import arm_plant, cartpole_plant

    make = {"pendulum": cartpole_plant, "arm": arm_plant}[scenario.system]
    return make(scenario.params, dt=scenario.dt)


PLANT_KINDS["mujoco"] = _mujoco


def get_scenario(name: str, layout: str | None = None) -> Scenario:
    """The named scenario (optionally with a rule layout).

    Raises
    ------
    UnknownNameError
        Unknown scenario or layout.
    """
    if name not in SCENARIOS:
        raise UnknownNameError(f"unknown scenario {name!r}; known: {sorted(SCENARIOS)} "
                               "(see 'mjfuzzy list')")
    return SCENARIOS[name]() if layout is None else SCENARIOS[name](layout)


def make_plant(scenario: Scenario, kind: str = "analytic"):
    """Build the plant of ``kind`` for ``scenario``."""
    if kind not in PLANT_KINDS:
        raise UnknownNameError(f"unknown plant kind {kind!r}; known: {sorted(PLANT_KINDS)}")
    plant = PLANT_KINDS[kind](scenario)
    ParamSchedule(scenario.schedule).validate(plant.params)
    return plant
