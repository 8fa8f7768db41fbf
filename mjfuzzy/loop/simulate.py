"""The closed loop of the paper's Fig. 1: plant, T-S estimator, per-rule pole placement, PDC.

At each step k (Te apart):

1. scheduled parameter changes take effect on the plant;
2. alpha(k) from the measured state (eq. 5);
3. K_i(k) placed from the current estimates A_hat_i(k), B_hat_i(k) (a failed placement
   keeps the previous K_i and records an event);
4. u(k) = -sum alpha_i K_i y(k) (eq. 8), optionally saturated;
5. the plant advances one period to x(k+1);
6. the estimator predicts x_hat(k+1), forms e(k) and updates the estimates (eqs. 12-15).

The stability monitor (eqs. 10, 18-25) is computed afterwards over the stored
trajectory in one vectorized pass: it observes the loop and never changes it.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError, PlacementError
from ..plants.base import ParamSchedule, param_table
from ..ts.estimator import DeltaSchedule, GradientEstimator
from ..ts.pdc import pdc_control, saturate
from ..ts.placement import PolePlacer
from ..ts.stability import closed_loop_matrices, condition_22, lambda_max, lyapunov_terms
from .results import Trajectory
from .scenarios import Scenario, make_plant

__all__ = ["simulate", "scenario_config", "check_start", "run_bounds"]


def run_bounds(scenario: Scenario, plant) -> np.ndarray:
    """|x_i| beyond which the run is diverged: the scenario's bounds, else the plant's."""
    return plant.bounds if scenario.bounds is None else np.asarray(scenario.bounds, float)


def check_start(scenario: Scenario, plant) -> None:
    """Everything about a run's start that can be checked without simulating.

    Raises
    ------
    ConfigError
        x0 of the wrong size, not finite or outside the run's bounds; a rule base for
        another state size; a schedule naming unknown parameters or invalid values.
    """
    n = plant.n_states
    x0 = np.asarray(scenario.x0, float)
    if x0.shape != (n,):
        raise ConfigError(f"x0 needs {n} values for plant {plant.name}; got {x0.size}")
    if not np.isfinite(x0).all():
        raise ConfigError(f"x0 must be finite; got {x0.tolist()}")
    bounds = run_bounds(scenario, plant)
    if (np.abs(x0) > bounds).any():
        raise ConfigError(f"x0 = {x0.tolist()} lies outside the run's bounds |x_i| <= "
                          f"{bounds.tolist()} (beyond them a run counts as diverged); start "
                          "inside them")
    if scenario.rules.n_states != n:
        raise ConfigError(f"the rule base is for {scenario.rules.n_states} states, the plant "
                          f"has {n}")
    ParamSchedule(scenario.schedule).validate(plant.params)


def scenario_config(scenario: Scenario, plant) -> dict:
    """JSON-ready description of everything that defines a run.

    Call it before the run: ``plant.describe()`` holds the plant's parameters *now*, and a
    schedule changes them (the run's changes are in ``schedule`` and in the events).
    """
    return {
        "scenario": scenario.name,
        "description": scenario.summary(),
        "layout": scenario.layout,
        "plant": plant.describe(),
        "params": param_table(scenario.params),
        "schedule": ParamSchedule(scenario.schedule).describe(),
        "dt": scenario.dt,
        "rules": scenario.rules.describe(),
        "operating_points": scenario.rules.operating_points().tolist(),
        "poles": [[[complex(p).real, complex(p).imag] for p in row] for row in scenario.poles],
        "init": scenario.init,
        "delta": DeltaSchedule(scenario.delta).describe(),
        "x0": list(scenario.x0),
        "u_max": scenario.u_max,
        "noise_std": scenario.noise_std,
        "seed": scenario.seed,
        "choices": scenario.choices,
    }


def simulate(scenario: Scenario, plant=None, *, steps: int | None = None, placer=None,
             progress=None) -> Trajectory:
    """Run the adaptive T-S closed loop for ``steps`` periods.

    Parameters
    ----------
    scenario : Scenario
    plant : Plant, optional
        Default: the scenario's analytic plant.
    steps : int, optional
        Default: ``scenario.steps``.
    placer : object with ``gains(A, B) -> (K, ok)``, optional
        Default: :class:`~mjfuzzy.ts.placement.PolePlacer` on the scenario's poles
        (the benchmark swaps in python-control's ``place``).
    progress : callable, optional
        ``progress(k, steps)`` called every 100 steps.

    Returns
    -------
    Trajectory
        Status ``"diverged"`` (with the step) if the state became non-finite or left the
        plant's bounds; everything up to that step is kept.
    """
    plant = make_plant(scenario) if plant is None else plant
    steps = scenario.steps if steps is None else int(steps)
    if steps < 1:
        raise ConfigError(f"steps must be >= 1; got {steps}")
    check_start(scenario, plant)
    rules = scenario.rules
    n, m, r = plant.n_states, plant.n_inputs, rules.n_rules
    schedule = ParamSchedule(scenario.schedule)
    delta = DeltaSchedule(scenario.delta)
    placer = PolePlacer(scenario.poles, m) if placer is None else placer
    x_ops, u_ops = rules.operating_points(), scenario.u_ops

    if scenario.A0 is None:
        A0, B0 = plant.linearize(x_ops, u_ops)
    else:
        A0, B0 = np.asarray(scenario.A0, float), np.asarray(scenario.B0, float)
    if A0.shape != (r, n, n) or B0.shape != (r, n, m):
        raise ConfigError(f"initial estimates must have shapes {(r, n, n)} and {(r, n, m)}; got "
                          f"{A0.shape} and {B0.shape}")
    est = GradientEstimator(A0, B0, delta)
    K_prev, ok = placer.gains(est.A, est.B)
    if not np.all(ok):
        raise PlacementError(f"the initial estimates of rules {np.nonzero(~ok)[0].tolist()} are "
                             "uncontrollable; give controllable A0, B0")

    rng = np.random.default_rng(scenario.seed)
    noise = float(scenario.noise_std)

    def measure(xs):
        return xs + noise * rng.standard_normal(n) if noise > 0 else xs

    u_max = scenario.u_max
    X = np.full((steps + 1, n), np.nan)
    Y = np.full((steps + 1, n), np.nan)
    XH = np.full((steps + 1, n), np.nan)
    E = np.full((steps, n), np.nan)
    U = np.full((steps, m), np.nan)
    UA = np.full((steps, m), np.nan)
    AL = np.full((steps, r), np.nan)
    AH = np.full((steps + 1, r, n, n), np.nan)
    BH = np.full((steps + 1, r, n, m), np.nan)
    KK = np.full((steps, r, m, n), np.nan)
    EPS = np.zeros(steps)
    DEL = np.zeros(steps)
    PLACED = np.ones((steps, r), bool)
    EXC = np.ones(steps, bool)
    params_at = []
    events = []
    status, diverged_step = "ok", None

    x = plant.reset(scenario.x0)
    config = scenario_config(scenario, plant)  # before the loop: the initial parameters
    config["steps"] = steps
    q0 = plant.physics_qpos()
    QP = None if q0 is None else np.full((steps + 1, q0.size), np.nan)
    if QP is not None:
        QP[0] = q0
    y = measure(x)
    X[0], Y[0], AH[0], BH[0] = x, y, est.A, est.B
    bounds = run_bounds(scenario, plant)
    taken = 0
    # Numerical overflow anywhere in a step (e.g. from x0 = (0, 1e308)) ends the run as
    # diverged with an event, instead of spreading inf/NaN through the arrays.
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        for k in range(steps):
            change = schedule.at(k)
            if change:
                plant.set_params(**change)
                _record(events, k, "params_changed", change)
            params_at.append(plant.params)
            try:
                alpha, vanished = rules.alpha(y)
                K, ok = placer.gains(est.A, est.B)
                u = saturate(pdc_control(alpha, K if ok.all() else
                                         np.where(ok[:, None, None], K, K_prev), y), u_max)
            except FloatingPointError as exc:
                status, diverged_step = "diverged", k
                _record(events, k, "overflow", f"controller at k={k}: {exc}")
                break
            if vanished:
                _record(events, k, "weights_vanished", "all rule weights ~0; alpha set uniform")
            if not ok.all():
                K = np.where(ok[:, None, None], K, K_prev)
                PLACED[k] = ok
                _record(events, k, "placement_failed",
                        f"rules {np.nonzero(~ok)[0].tolist()} uncontrollable or "
                        "ill-conditioned; previous gain kept")
            try:
                x_next = plant.step(u)
            except FloatingPointError as exc:  # numpy overflow, or a MuJoCo warning
                x_next = np.full(n, np.nan)
                _record(events, k, "plant_error", str(exc))
            y_next = measure(x_next)
            overflow = False
            try:
                x_hat, e, eps, excited = est.update(alpha, y, u, y_next)
            except FloatingPointError as exc:
                x_hat, e, eps, excited, overflow = np.full(n, np.nan), np.full(n, np.nan), \
                    0.0, True, True
                _record(events, k, "overflow", f"estimator at k={k}: {exc}")
            DEL[k] = est.last_delta
            if not excited:
                EXC[k] = False
                _record(events, k, "no_excitation",
                        "x'x + u'u = 0: eps undefined, no update (eq. 15)")
            X[k + 1], Y[k + 1], XH[k + 1], E[k], U[k], AL[k] = x_next, y_next, x_hat, e, u, \
                alpha
            UA[k] = plant.applied_input(u)
            if QP is not None:
                QP[k + 1] = plant.physics_qpos()
            AH[k + 1], BH[k + 1], KK[k], EPS[k] = est.A, est.B, K, eps
            K_prev = K
            taken = k + 1
            if overflow or not (np.isfinite(x_next).all() and (np.abs(x_next) <= bounds).all()):
                status, diverged_step = "diverged", k + 1
                _record(events, k + 1, "diverged", "state non-finite or beyond the bounds "
                        f"{bounds.tolist()}: {x_next.tolist()}")
                break
            y = y_next
            if progress is not None and (k + 1) % 100 == 0:
                progress(k + 1, steps)
    if progress is not None:
        progress(taken, steps)

    N = taken
    arrays = {
        "t": np.arange(N + 1) * plant.dt, "x": X[:N + 1], "y": Y[:N + 1], "x_hat": XH[:N + 1],
        "e": E[:N], "u": U[:N], "u_applied": UA[:N], "alpha": AL[:N], "A_hat": AH[:N + 1],
        "B_hat": BH[:N + 1],
        "K": KK[:N], "eps": EPS[:N], "delta": DEL[:N], "placed": PLACED[:N],
        "excited": EXC[:N],
    }
    if QP is not None:
        arrays["qpos"] = QP[:N + 1]
    arrays.update(_monitor(arrays, plant, params_at, x_ops, u_ops))
    return Trajectory(arrays, config, status, diverged_step, events)


def _record(events: list, k: int, kind: str, detail) -> None:
    """Append an event; a repeat of the previous step's event extends it (``count``)."""
    last = events[-1] if events else None
    if last is not None and last["kind"] == kind and last["detail"] == detail \
            and last["last_k"] == k - 1:
        last["last_k"] = k
        last["count"] += 1
    else:
        events.append({"k": k, "last_k": k, "count": 1, "kind": kind, "detail": detail})


def _monitor(a: dict, plant, params_at: list, x_ops, u_ops) -> dict:
    """Stability quantities over the whole trajectory (eqs. 10, 16-22)."""
    N = a["u"].shape[0]
    with np.errstate(all="ignore"):
        G = closed_loop_matrices(a["A_hat"][:N], a["B_hat"][:N], a["K"])
        lam_rho, lam_norm = lambda_max(G)
        sum_rho, _ = condition_22(a["alpha"], lam_rho)
        sum_norm, _ = condition_22(a["alpha"], lam_norm)
    # The plant's own local models with the parameters in force at each k (cached per set).
    cache = {}
    # Parameters in force at k = 0..N (a run that stopped in the controller at k = N has
    # params_at up to N already).
    p_list = (params_at + params_at[-1:])[:N + 1]
    At, Bt = [], []
    for p in p_list:
        if p not in cache:
            cache[p] = plant.linearize(x_ops, u_ops, params=p)
        At.append(cache[p][0])
        Bt.append(cache[p][1])
    A_true, B_true = np.stack(At), np.stack(Bt)
    with np.errstate(all="ignore"):
        V1, V2, V3 = lyapunov_terms(a["x"], a["A_hat"], a["B_hat"], A_true, B_true)
    return {"lam_rho": lam_rho, "lam_norm": lam_norm, "sum_rho": sum_rho, "sum_norm": sum_norm,
            "V1": V1, "V2": V2, "V3": V3, "V": V1 + V2 + V3, "A_true": A_true, "B_true": B_true}
