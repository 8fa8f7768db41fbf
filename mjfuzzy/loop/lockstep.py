"""The closed loop of the paper's Fig. 1 for E episodes in lock-step.

At each step k (Te apart), for every episode still running:

1. scheduled parameter changes take effect on its plant row;
2. alpha(k) from the measured state (eq. 5);
3. K_i(k) placed from the current estimates (a failed placement keeps the previous K_i
   and records an event);
4. u(k) = -sum alpha_i K_i y(k) (eq. 8), saturated at the episode's actuator limit
   (``u_cmd`` keeps the command before the clipping);
5. the plant rows advance one period to x(k+1) under the command of step k - delay
   (the episode's input delay; zero before the first delayed command arrives);
6. the estimator predicts x_hat(k+1), forms e(k) and updates the estimates (eqs. 12-15).

The math is the package's own, called once per step on all running episodes (the core
functions broadcast over a leading episode dimension), so one episode
(:func:`~mjfuzzy.loop.simulate.simulate`) and a batch
(:func:`~mjfuzzy.loop.batch.simulate_batch`) run the same code. An episode that diverges
(non-finite, beyond its bounds, a numerical overflow, a MuJoCo warning) stops changing;
the others go on. The stability monitor (eqs. 10, 18-25) runs afterwards over the stored
trajectories and never changes the loop.

The controller (:mod:`mjfuzzy.loop.controllers`) is the paper's adaptive law by default;
``fixed`` skips step 6's update, ``oracle`` replaces the estimates by the true plant's own
local models (at the start and at each scheduled change), and the others (``lqr``, a
user's class) replace steps 2-4 and 6: their rule weights, estimates, gains, predictions
and errors are NaN, their eps and delta 0.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os

import mujoco
import numpy as np
from mujoco import mj_step

from ..errors import ConfigError, PlacementError
from ..plants.base import ParamSchedule
from ..plants.batch import SingleBatch
from ..plants.mujoco_plant import MujocoPlant
from ..ts import kernels
from ..ts.affine import (
    affine_gain,
    local_offsets,
    offset_inputs,
    predict_offsets,
    update_offsets,
)
from ..ts.eigen import lambda_max_compiled
from ..ts.estimator import (
    DeltaSchedule,
    adaptation_gain,
    dead_zone,
    predict_next_state,
    prediction_error,
    regularized_gain,
    update_consequents,
)
from ..ts.pdc import pdc_control
from ..ts.placement import PolePlacer
from ..ts.stability import closed_loop_matrices, condition_22, lambda_max, lyapunov_terms
from ..ts.summary import lyapunov_summary_steps
from .compiled import (
    BAD_COMMAND,
    NEEDS_NUMPY,
    FusedController,
    MonitorPipe,
    SingleMujoco,
    estimate_step,
    mujoco_estimate_step,
    warm,
)
from .controllers import PDC_CONTROLLERS, context_for, make_controller
from .controllers import describe as describe_controller
from .results import BatchTrajectory, PrunedLambda, cond22_summary, lyapunov_summary
from .run_config import check_start, run_bounds, scenario_config
from .scenarios import Scenario

__all__ = ["run_lockstep", "MONITORS", "record_event", "array_bytes", "available_memory",
           "check_size"]

#: ``full``: every per-step monitor array; ``summary``: only what the metrics and the
#: report use (per-episode numbers, computed exactly, no per-step arrays); ``off``: none.
MONITORS = ("full", "summary", "off")

#: The loop's arrays, in the order a Trajectory saves them.
_KEYS = ("x", "y", "x_hat", "e", "u_cmd", "u", "u_applied", "alpha", "A_hat", "B_hat", "K", "eps",
         "delta", "placed", "excited")


def record_event(events: list, k: int, kind: str, detail) -> None:
    """Append an event; a repeat of the previous step's event extends it (``count``)."""
    last = events[-1] if events else None
    if last is not None and last["kind"] == kind and last["detail"] == detail \
            and last["last_k"] == k - 1:
        last["last_k"] = k
        last["count"] += 1
    else:
        events.append({"k": k, "last_k": k, "count": 1, "kind": kind, "detail": detail})


def _allocate(T: int, E: int, n: int, m: int, r: int) -> dict:
    """The loop's arrays, time first (one step's rows are contiguous): NaN where an
    episode has not (or no longer) run; the boolean ``placed`` and ``excited`` are True
    there (their steps are told by the batch's ``taken``)."""
    nan = np.nan
    return {"x": np.full((T + 1, E, n), nan), "y": np.full((T + 1, E, n), nan),
            "x_hat": np.full((T + 1, E, n), nan), "e": np.full((T, E, n), nan),
            "u_cmd": np.full((T, E, m), nan),
            "u": np.full((T, E, m), nan), "u_applied": np.full((T, E, m), nan),
            "alpha": np.full((T, E, r), nan), "A_hat": np.full((T + 1, E, r, n, n), nan),
            "B_hat": np.full((T + 1, E, r, n, m), nan), "K": np.full((T, E, r, m, n), nan),
            "eps": np.full((T, E), nan), "delta": np.full((T, E), nan),
            "placed": np.ones((T, E, r), bool), "excited": np.ones((T, E), bool)}


def array_bytes(T: int, E: int, n: int, m: int, r: int, monitor: str = "full",
                affine: bool = False) -> int:
    """Bytes of the arrays a run of E episodes x T steps allocates (the loop's, and the
    stability monitor's per-step arrays with ``monitor="full"``)."""
    per_step = 4 * n + 3 * m + r + r * n * n + r * n * m + r * m * n + 2  # floats
    per_step += r * n if affine else 0
    if monitor == "full":  # lam_rho, lam_norm, sums, V terms, A_true, B_true
        per_step += 2 * r + 6 + r * n * n + r * n * m
    if monitor != "off":  # the compiled engine's monitor arrays while the loop runs
        per_step += 2 * r
    return int((T + 1) * E * (8 * per_step + r + 1))  # + the bool arrays


def available_memory() -> int | None:
    """Bytes of memory available now (Linux's MemAvailable), or None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_size(T, E, n, m, r, monitor, affine) -> None:
    """Refuse, before allocating, a run whose arrays would not fit in memory."""
    need, have = array_bytes(T, E, n, m, r, monitor, affine), available_memory()
    if have is not None and need > 0.8 * have:
        gib = 2.0 ** 30
        raise ConfigError(f"{E} episode(s) x {T} steps need about {need / gib:.3g} GiB for "
                          f"their arrays, more than 80% of the {have / gib:.3g} GiB available "
                          "(the rest is left for the figures and the system): run fewer "
                          "steps or episodes" + (", or --monitor summary" if monitor == "full"
                                                 else ""))


def _from_truth(sc) -> bool:
    """Whether an episode's initial estimates are the true plant's own local models: it
    gives none (the plant it runs is its nominal one), asks for them (``estimates =
    "true"``), or runs the oracle."""
    return sc.A0 is None or sc.estimates == "true" or sc.controller == "oracle"


def _initial_estimates(scenarios, truth, r, n, m):
    """A_hat(0), B_hat(0) per episode: the scenario's (the nominal model's), or the
    plant's own local models (eq. 6) where :func:`_from_truth`."""
    E = len(scenarios)
    A, B = np.empty((E, r, n, n)), np.empty((E, r, n, m))
    for i, sc in enumerate(scenarios):
        if _from_truth(sc):
            A[i], B[i] = truth(i)
            continue
        A0, B0 = np.asarray(sc.A0, float), np.asarray(sc.B0, float)
        if A0.shape != (r, n, n) or B0.shape != (r, n, m):
            raise ConfigError(f"initial estimates must have shapes {(r, n, n)} and "
                              f"{(r, n, m)}; got {A0.shape} and {B0.shape}")
        A[i], B[i] = A0, B0
    return A, B


def _initial_offsets(scenarios, bplant, A, B, x_ops, u_ops):
    """d_hat(0) of the affine model per episode: the scenario's D0; zeros where it gives
    A0, B0 but no D0 (the paper prints none); the plant's own (f(x_i, u_i) - A_i x_i -
    B_i u_i at the operating points) where it gives no A0 either."""
    r, n = A.shape[1], A.shape[2]
    D = np.zeros((len(scenarios), r, n))
    for i, sc in enumerate(scenarios):
        if _from_truth(sc):
            D[i] = _true_offsets(bplant, bplant.params[i], A[i], B[i], x_ops, u_ops)
        elif sc.D0 is not None:
            D0 = np.asarray(sc.D0, float)
            if D0.shape != (r, n):
                raise ConfigError(f"initial offsets D0 must have shape {(r, n)}; got "
                                  f"{D0.shape}")
            D[i] = D0
    return D


def _true_offsets(bplant, p, A, B, x_ops, u_ops):
    """The true plant's own offsets (affine model) at the operating points with ``p``."""
    return local_offsets(lambda x, u: bplant.step_map(x, u, p), A, B, x_ops, u_ops)


class _Noise:
    """Additive measurement noise per episode, each with its own seeded generator (the
    draws of episode i are those of a separate run of it)."""

    def __init__(self, scenarios, n: int):
        self.std = np.array([float(sc.noise_std) for sc in scenarios])
        self.rngs = [np.random.default_rng(sc.seed) for sc in scenarios]
        self.n = n
        self.any = bool(self.std.any())

    def __call__(self, X, rows):
        if not self.any:
            return X
        Y = X.copy()
        for j, i in enumerate(rows):
            if self.std[i] > 0:
                Y[j] = X[j] + self.std[i] * self.rngs[i].standard_normal(self.n)
        return Y


def _same_controller(scenarios) -> None:
    first = scenarios[0]
    for i, sc in enumerate(scenarios[1:], 1):
        if sc.rules.describe() != first.rules.describe() or sc.poles != first.poles \
                or sc.dt != first.dt or sc.system != first.system or sc.model != first.model \
                or sc.controller != first.controller or sc.lqr_Q != first.lqr_Q \
                or sc.lqr_R != first.lqr_R:
            raise ConfigError(f"episode {i} has another rule base, poles, Te, model, system or "
                              "controller than episode 0; a batch runs one controller (vary "
                              "x0, seed, parameters, schedule, delta, noise, u_max or delay; "
                              "compare controllers in separate batches or a sweep axis)")


def _input_limits(scenarios, bplant, m):
    """Per episode and input, ``(lo, hi)``: the scenario's limits (``u_limits``, or
    ``±u_max``) intersected with what the plant applies (an MJCF ctrlrange), so that the
    command, and what the estimator learns from, is what the plant receives."""
    plo, phi = bplant.input_limits()
    lo, hi = np.empty((len(scenarios), m)), np.empty((len(scenarios), m))
    for i, sc in enumerate(scenarios):
        if sc.u_limits is not None:
            lim = np.asarray(sc.u_limits, float)
            lo[i], hi[i] = lim[:, 0], lim[:, 1]
        else:
            u = np.broadcast_to(np.inf if sc.u_max is None else np.asarray(sc.u_max, float),
                                (m,))
            lo[i], hi[i] = -u, u
    return np.maximum(lo, plo), np.minimum(hi, phi)


def _delayed(U, u_past, d, rows, k):
    """What reaches the plant at step k: the command of step k - d (row by row; zero
    before the first delayed command arrives). ``u_past`` (T, E, m) holds the commands."""
    Up = np.zeros_like(U)
    now = d == 0
    Up[now] = U[now]
    late = (d > 0) & (k - d >= 0)
    Up[late] = u_past[k - d[late], rows[late]]
    return Up


def _rows_guarded(fn, n_rows):
    """``fn(rows)`` on all rows; if numpy overflows, the rows that overflow on their own
    and ``fn`` on the others (the results of a row do not depend on the other rows)."""
    try:
        return fn(slice(None)), {}
    except FloatingPointError:
        pass
    bad = {}
    for j in range(n_rows):
        try:
            fn(np.array([j]))
        except FloatingPointError as exc:
            bad[j] = str(exc)
    good = np.array([j for j in range(n_rows) if j not in bad], dtype=int)
    return (fn(good) if good.size else None), bad


#: ``numpy``: the package's numpy functions (the reference); ``numba``: the same math
#: compiled (:mod:`mjfuzzy.loop.compiled`), equal to round-off; ``auto`` (the default):
#: ``numba`` where the run has a compiled version, else ``numpy`` (the configuration
#: records which ran).
ENGINES = ("auto", "numpy", "numba")


def compiled_reason(scenarios, placer) -> str | None:
    """Why the runs ``scenarios`` (one controller) have no compiled version, or None."""

    sc0 = scenarios[0]
    if not kernels.available():
        return "numba is not installed"
    if sc0.controller not in PDC_CONTROLLERS:
        return f"controller {sc0.controller!r} runs on the numpy engine"
    if sc0.model == "affine":
        return "--model affine runs on the numpy engine"
    if any(sc.eps_form != "paper" or sc.dead_zone > 0 for sc in scenarios):
        return "--eps-form and --dead-zone run on the numpy engine"
    if placer is not None and type(placer) is not PolePlacer:
        return "a placer other than mjfuzzy's PolePlacer runs on the numpy engine"
    try:
        kernels.CompiledRules(sc0.rules)
    except ConfigError:
        return "a membership function without a compiled version runs on the numpy engine"
    return None


def resolve_engine(engine: str, scenarios, placer=None) -> str:
    """The engine a run uses: ``auto`` as ``numba`` where :func:`compiled_reason` finds
    nothing against it, else ``numpy``; ``numba`` where it cannot run is refused.

    Raises
    ------
    ConfigError
        An unknown engine, or ``numba`` for a run without a compiled version.
    """
    if engine not in ENGINES:
        raise ConfigError(f"engine must be one of {list(ENGINES)}; got {engine!r}")
    if engine == "numpy":
        return engine
    why = compiled_reason(scenarios, placer)
    if engine == "numba" and why is not None:
        raise ConfigError(f"{why}; drop --engine numba (the default, auto, picks numpy "
                          "there)")
    return "numpy" if why is not None else "numba"


def run_lockstep(scenarios: list[Scenario], bplant, *, steps: int, placer=None,
                 progress=None, monitor: str = "full", engine: str = "auto") -> BatchTrajectory:
    """Run ``len(scenarios)`` episodes on the batch plant ``bplant`` for ``steps`` periods.

    Parameters
    ----------
    scenarios : list of Scenario
        One per episode (same rule base, poles and Te; anything else may differ).
    bplant : batch plant (see :mod:`mjfuzzy.plants.batch`)
    steps : int
    placer : object with ``gains(A, B) -> (K, ok)`` over a leading episode dimension
    progress : callable, optional
        ``progress(k, steps)`` every 100 steps and at the end.
    monitor : {"full", "summary", "off"}
    engine : {"auto", "numpy", "numba"}
        :data:`ENGINES`; ``config["engine"]`` says which ran.

    Returns
    -------
    BatchTrajectory
    """
    if monitor not in MONITORS:
        raise ConfigError(f"monitor must be one of {list(MONITORS)}; got {monitor!r}")
    if engine not in ENGINES:
        raise ConfigError(f"engine must be one of {list(ENGINES)}; got {engine!r}")
    E = len(scenarios)
    if E < 1:
        raise ConfigError("a batch needs at least 1 episode; got 0")
    if bplant.nsim != E:
        raise ConfigError(f"the batch plant has {bplant.nsim} rows for {E} episodes")
    if steps < 1:
        raise ConfigError(f"steps must be >= 1; got {steps}")
    _same_controller(scenarios)
    sc0 = scenarios[0]
    rules = sc0.rules
    n, m, r = bplant.n_states, bplant.n_inputs, rules.n_rules
    check_size(steps, E, n, m, r, monitor, sc0.model == "affine")
    if any(sc.equilibrium == "hold" for sc in scenarios):  # not resolved into u_ops yet
        raise ConfigError("equilibrium = 'hold' needs the holding inputs, which "
                          "mjfuzzy.loop.nominal.with_nominal(scenario, plant) computes on the "
                          "nominal plant: call it before simulating (the CLI and sweeps do)")
    for i, sc in enumerate(scenarios):
        try:
            check_start(sc, bplant, params=bplant.params[i])
        except ConfigError as exc:
            raise ConfigError(f"episode {i}: {exc}" if E > 1 else str(exc)) from None
    name = sc0.controller
    pdc, adapt, oracle = name in PDC_CONTROLLERS, name == "adaptive", name == "oracle"
    if not pdc and sc0.model == "affine":
        raise ConfigError(f"controller {name!r} runs with the linear model; drop --model "
                          "affine")
    engine = resolve_engine(engine, scenarios, placer)
    placer = PolePlacer(sc0.poles, m) if placer is None else placer
    ctl = make_controller(name)  # None: the PDC family, run here
    affine = sc0.model == "affine"
    robust = any(sc.eps_form != "paper" or sc.dead_zone > 0 for sc in scenarios)
    zones = np.array([float(sc.dead_zone) for sc in scenarios])
    regular = np.array([sc.eps_form == "regularized" for sc in scenarios])
    fused = None
    if engine == "numba":

        fused = FusedController(rules, placer, E)
    x_ops, u_ops = sc0.x_ops, sc0.u_ops
    schedules = [ParamSchedule(sc.schedule) for sc in scenarios]
    change_steps = {k for s in schedules for k in s.changes}
    D = np.stack([DeltaSchedule(sc.delta).values(steps) for sc in scenarios], axis=1)
    bounds = np.stack([np.broadcast_to(run_bounds(sc, bplant), (n,)) for sc in scenarios])
    u_lo, u_hi = _input_limits(scenarios, bplant, m)
    limited = bool(np.isfinite(u_lo).any() or np.isfinite(u_hi).any())
    delays = np.array([int(sc.delay) for sc in scenarios])
    measure = _Noise(scenarios, n)

    # Initial estimates: the scenario's, or the plant's own linearization (eq. 6).
    cache = {}

    def truth(params):
        if params not in cache:
            cache[params] = bplant.linearize(x_ops, u_ops, params)
        return cache[params]
    A, B = _initial_estimates(scenarios, lambda i: truth(bplant.params[i]), r, n, m)
    Doff = _initial_offsets(scenarios, bplant, A, B, x_ops, u_ops) if affine else None
    if ctl is not None:
        zero_x, zero_u = np.zeros(n), np.zeros(m)

        def origin(i):
            sc = scenarios[i]
            if sc.nominal_origin is not None and sc.estimates == "nominal":
                return sc.nominal_origin
            return bplant.linearize(zero_x, zero_u, bplant.params[i])
        ctl.reset(context_for(scenarios, origin, A, B, u_lo, u_hi))
        K_prev, ok = np.full((E, r, m, n), np.nan), np.ones((E, r), bool)
    else:
        K_prev, ok = placer.gains(A, B)
    if not np.all(ok):
        bad = np.nonzero(~np.all(ok, axis=-1))[0]
        rules_bad = np.nonzero(~ok[bad[0]])[0].tolist()
        raise PlacementError(f"the initial estimates of rules {rules_bad}"
                             + (f" (episode {bad[0]})" if E > 1 else "")
                             + " are uncontrollable; give controllable A0, B0")
    if fused is not None and ctl is None:
        fused.seed(A, B, K_prev, ok)
    monitored = monitor != "off" and ctl is None
    if monitored:  # the monitor's true models, taken while each parameter set is live
        for p in bplant.params:  # (a live model needs no private copy: 2 ms -> 1.3 ms)
            truth(p)

    T = steps
    S = _allocate(T, E, n, m, r)
    if affine:
        S["d_hat"] = np.full((T + 1, E, r, n), np.nan)
        S["d_hat"][0] = Doff
    events = [[] for _ in range(E)]
    configs = []
    taken = np.zeros(E, int)
    status = ["ok"] * E
    diverged = [None] * E
    version = np.zeros((T + 1, E), np.int32)  # index into param_versions[i]
    param_versions = [[p] for p in bplant.params]

    all_rows = np.arange(E)
    X = bplant.reset(np.stack([np.asarray(sc.x0, float) for sc in scenarios]))
    for i, sc in enumerate(scenarios):
        configs.append(scenario_config(sc, bplant, params=bplant.params[i]))
        configs[-1]["steps"] = steps
    q0 = bplant.physics_qpos(all_rows)
    QP = None if q0 is None else np.full((T + 1, E, q0.shape[-1]), np.nan)
    if QP is not None:
        QP[0] = q0
    Y = measure(X, all_rows)
    S["x"][0], S["y"][0], S["A_hat"][0], S["B_hat"][0] = X, Y, A, B
    active = np.ones(E, bool)
    rows = all_rows
    sel = slice(None)  # rows as an index: a view while every episode runs

    def stop(j_rows, k, kind):
        for j, text in j_rows.items():
            i = rows[j]
            status[i], diverged[i] = "diverged", k
            record_event(events[i], k, kind, text)
            active[i] = False

    def changes(k, rows):
        """The scheduled parameter changes of step k on the episodes ``rows``."""
        for i in rows:
            change = schedules[i].at(k)
            if change:
                p = dataclasses.replace(bplant.params[i], **change)
                bplant.set_params(i, p)
                if monitored or oracle:  # (the same models as later, found cheaper now)
                    At, Bt = truth(p)
                if oracle:  # the oracle knows the true plant at once
                    A[i], B[i] = At, Bt
                    if affine:
                        Doff[i] = _true_offsets(bplant, p, A[i], B[i], x_ops, u_ops)
                param_versions[i].append(p)
                version[k:, i] = len(param_versions[i]) - 1
                record_event(events[i], k, "params_changed", change)
        if hasattr(placer, "invalidate"):  # e.g. an LMI design: redesign now
            placer.invalidate()

    # Numerical overflow anywhere in a step (e.g. from x0 = (0, 1e308)) ends that
    # episode as diverged, instead of spreading inf/NaN through its arrays.
    lam = None  # the compiled engine's monitor eigenvalues, computed during the loop
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        if fused is not None:
            with contextlib.ExitStack() as stack:
                stack.enter_context(fused)
                pipe = None
                if monitored:

                    pipe = stack.enter_context(MonitorPipe(S, T,
                                                           summary=monitor == "summary"))
                _fused_steps(fused, T, S, A, B, K_prev, Y, u_lo, u_hi, limited, delays,
                             measure, D, bounds, bplant, QP, events, status, diverged, active,
                             taken, progress, adapt, change_steps, changes, pipe)
                if pipe is not None:
                    lam = pipe.result(T)
            pipe = None  # its time-first arrays: freed before the results are assembled
        else:
            for k in range(T):
                if k in change_steps:
                    changes(k, rows)
                Ya, Aa, Ba = Y[sel], A[sel], B[sel]
                Da = Doff[sel] if affine else None
                Kp, ua, ul = K_prev[sel], u_hi[sel], u_lo[sel]

                def controller(j, Ya=Ya, Aa=Aa, Ba=Ba, Kp=Kp, ua=ua, Da=Da, ul=ul):
                    alpha, vanished = rules.alpha(Ya[j])
                    K, ok = placer.gains(Aa[j], Ba[j])
                    if not ok.all():
                        K = np.where(ok[..., None, None], K, Kp[j])
                    u = pdc_control(alpha, K, Ya[j])
                    if affine:  # the input that makes each rule's model hold the origin
                        u = u + np.einsum("...i,...im->...m", alpha,
                                          offset_inputs(Ba[j], Da[j])[0])
                    return alpha, vanished, K, ok, (np.clip(u, ul[j], ua[j]) if limited else u), u
                if ctl is None:
                    out, bad = _rows_guarded(controller, len(rows))
                else:  # called once a step (it may keep state): non-finite rows stop
                    out, bad = _external(ctl, name, k, rows, Ya, r, m, n,
                                         (ul, ua) if limited else None)
                if bad:
                    stop({j: f"controller at k={k}: {t}" for j, t in bad.items()}, k, "overflow")
                    keep = np.array([j for j in range(len(rows)) if j not in bad], dtype=int)
                    rows, Ya, Aa, Ba = rows[keep], Ya[keep], Aa[keep], Ba[keep]
                    Da = Da[keep] if affine else None
                    sel = rows
                    if not rows.size:
                        break
                alpha, vanished, K, ok, U, Ucmd = out
                if vanished.any():
                    for j in np.nonzero(vanished)[0]:
                        record_event(events[rows[j]], k, "weights_vanished",
                                     "all rule weights ~0; alpha set uniform")
                if not ok.all():
                    S["placed"][k, sel] = ok
                    for j in np.nonzero(~ok.all(axis=-1))[0]:
                        record_event(events[rows[j]], k, "placement_failed",
                                     f"rules {np.nonzero(~ok[j])[0].tolist()} uncontrollable or "
                                     "ill-conditioned; previous gain kept")
                Up = _delayed(U, S["u"], delays[sel], rows, k) if delays.any() else U
                Xn, errors = bplant.step(Up, rows)
                for i, text in errors.items():
                    record_event(events[i], k, "plant_error", text)
                Yn = measure(Xn, rows)
                dk = D[k, sel]

                def estimator(j, Ya=Ya, Aa=Aa, Ba=Ba, U=U, Yn=Yn, dk=dk, alpha=alpha, Da=Da,
                              rg=regular[sel], zn=zones[sel]):
                    if not adapt:  # fixed, oracle: the models' predictions, no update
                        return _no_update(pdc, affine, j, alpha, Aa, Ba, Da, Ya, U, Yn)
                    xh = predict_next_state(alpha[j], Aa[j], Ba[j], Ya[j], U[j])
                    if affine:
                        xh = xh + predict_offsets(alpha[j], Da[j])
                    e = prediction_error(xh, Yn[j])
                    gain = affine_gain if affine else adaptation_gain
                    eps, exc = gain(dk[j], alpha[j], Ya[j], U[j])
                    if robust:  # beyond the paper: eq. (15) regularized, and a dead zone
                        reg = rg[j]
                        if reg.any():
                            eps_r, _ = regularized_gain(dk[j], alpha[j], Ya[j], U[j])
                            eps, exc = np.where(reg, eps_r, eps), exc | reg
                        eps = dead_zone(eps, e, zn[j])
                    An, Bn = update_consequents(Aa[j], Ba[j], eps, alpha[j], e, Ya[j], U[j])
                    Dn = update_offsets(Da[j], eps, alpha[j], e) if affine else None
                    return xh, e, eps, exc, An, Bn, Dn
                est, bad_est = _rows_guarded(estimator, len(rows))
                if bad_est:
                    keep = np.array([j for j in range(len(rows)) if j not in bad_est], dtype=int)
                    xh, e = np.full((len(rows), n), np.nan), np.full((len(rows), n), np.nan)
                    eps, exc = np.zeros(len(rows)), np.ones(len(rows), bool)
                    An, Bn = Aa.copy(), Ba.copy()
                    Dn = Da.copy() if affine else None
                    if keep.size:
                        xh[keep], e[keep], eps[keep], exc[keep], An[keep], Bn[keep] = est[:6]
                        if affine:
                            Dn[keep] = est[6]
                    for j, t in bad_est.items():
                        record_event(events[rows[j]], k, "overflow", f"estimator at k={k}: {t}")
                else:
                    xh, e, eps, exc, An, Bn, Dn = est
                if not exc.all():
                    for j in np.nonzero(~exc)[0]:
                        record_event(events[rows[j]], k, "no_excitation",
                                     "x'x + u'u = 0: eps undefined, no update (eq. 15)")
                S["x"][k + 1, sel], S["y"][k + 1, sel], S["x_hat"][k + 1, sel] = Xn, Yn, xh
                S["e"][k, sel], S["u"][k, sel], S["alpha"][k, sel] = e, U, alpha
                S["u_cmd"][k, sel] = Ucmd
                S["u_applied"][k, sel] = bplant.applied_input(Up, rows)
                S["A_hat"][k + 1, sel], S["B_hat"][k + 1, sel], S["K"][k, sel] = An, Bn, K
                S["eps"][k, sel], S["delta"][k, sel], S["excited"][k, sel] = \
                    eps, (dk if adapt else 0.0), exc
                if QP is not None:
                    QP[k + 1, sel] = bplant.physics_qpos(rows)
                if ctl is not None and hasattr(ctl, "observe"):
                    ctl.observe(k, rows, Ya, U, Yn)
                A[sel], B[sel], K_prev[sel], Y[sel] = An, Bn, K, Yn
                if affine:
                    S["d_hat"][k + 1, sel] = Dn
                    Doff[sel] = Dn
                taken[sel] = k + 1
                # NaN fails the bound test (no floating-point flag); inf needs isfinite.
                out_of = ~((np.abs(Xn) <= bounds[sel]).all(axis=-1) & np.isfinite(Xn).all(axis=-1))
                if bad_est:
                    out_of[list(bad_est)] = True
                if out_of.any():
                    _diverge(out_of, rows, k, Xn, bounds, status, diverged, events, active)
                    rows = sel = all_rows[active]
                    if not rows.size:
                        break
                if progress is not None and (k + 1) % 100 == 0:
                    progress(k + 1, steps)
    if progress is not None:
        progress(int(taken.max()), steps)

    if QP is not None:
        excursions = _joint_limits(bplant, QP, taken, status, events)
        for c, exc in zip(configs, excursions, strict=True):
            if exc:
                c["unmapped_excursion"] = exc
    if ctl is not None:  # no T-S model: no estimates to show
        S["A_hat"][:], S["B_hat"][:] = np.nan, np.nan
        monitor = "off"
    arrays = {key: np.moveaxis(S.pop(key), 0, 1) for key in _KEYS + (("d_hat",) if affine else ())}
    if QP is not None:
        arrays["qpos"] = np.moveaxis(QP, 0, 1)
    models = _Truth(param_versions, version, truth) if monitor != "off" else None
    summaries = None
    if monitor == "full":
        arrays.update(_monitor(arrays, models, taken, engine, lam=lam))
    elif monitor == "summary":
        summaries = _monitor_summaries(arrays, models, taken, engine, lam=lam)
    design = placer.describe() if hasattr(placer, "describe") else {"kind": "custom"}
    controller = describe_controller(ctl, name)
    for c in configs:
        c["engine"] = engine
        c["design"] = design if pdc else None
        c["controller"] = controller
    return BatchTrajectory(arrays, configs, status, diverged, events, taken.tolist(),
                           monitor=monitor, monitor_summaries=summaries)


def _diverge(out_of, rows, k, Xn, bounds, status, diverged, events, active) -> None:
    """The rows ``out_of`` (a mask over ``rows``) left their bounds or went non-finite at
    k + 1: status, step, a ``diverged`` event with the state, and no longer active."""
    for j in np.nonzero(out_of)[0]:
        i = rows[j]
        status[i], diverged[i] = "diverged", k + 1
        record_event(events[i], k + 1, "diverged", "state non-finite or beyond the bounds "
                     f"{bounds[i].tolist()}: {Xn[j].tolist()}")
        active[i] = False


def _fused_steps(fc, T, S, A, B, K_prev, Y, u_lo, u_hi, limited, delays, measure, D, bounds,
                 bplant, QP, events, status, diverged, active, taken, progress, adapt,
                 change_steps, changes, pipe=None) -> None:
    """The loop's steps on the compiled engine (:mod:`mjfuzzy.loop.compiled`): the same
    steps, events and stops as the numpy loop above, two compiled calls per step."""

    rows = np.nonzero(active)[0]
    lo, hi = np.ascontiguousarray(u_lo, float), np.ascontiguousarray(u_hi, float)
    fc.bind(Y, A, B, K_prev, lo, hi, limited, S)
    fc.bind_estimator(adapt, Y, A, B, K_prev, np.ascontiguousarray(D, float), bounds, S)
    est_args = fc.estimate_args
    delayed = bool(delays.any())
    S_u, S_applied, excited = S["u"], S["u_applied"], S["excited"]
    single = None
    # (the exact class: a subclass may step, clip or record otherwise)
    if type(bplant) is SingleBatch and type(bplant.proto) is MujocoPlant \
            and not delayed and not measure.any and QP is not None:


        single = SingleMujoco(bplant.proto, S, QP)
    warm(fc, Y, pipe, single)
    sel = slice(None) if rows.size == len(active) else rows  # a view while all run
    for k in range(T):
        if k in change_steps:
            changes(k, rows)
        if fc.control(k, rows):
            nr = len(rows)
            fc.bad_text.clear()
            if (fc.flags[:nr] == NEEDS_NUMPY).any():
                fc.finish(k, rows, A, B, S)
            bad = fc.flags[:nr] == BAD_COMMAND
            for j in np.nonzero(bad)[0]:  # numba does not raise on overflow
                i = rows[j]
                status[i], diverged[i] = "diverged", k
                text = fc.bad_text.get(j, "non-finite control (compiled engine)")
                record_event(events[i], k, "overflow", f"controller at k={k}: {text}")
                active[i] = False
                for key in ("alpha", "K", "u", "u_cmd"):
                    S[key][k, i] = np.nan
                S["placed"][k, i] = True
            vanished, ok = fc.vanished[:nr][~bad], fc.ok[:nr][~bad]
            if bad.any():
                rows = sel = rows[~bad]
                if not rows.size:
                    break
            for j in np.nonzero(vanished)[0]:
                record_event(events[rows[j]], k, "weights_vanished",
                             "all rule weights ~0; alpha set uniform")
            for j in np.nonzero(~ok.all(axis=-1))[0]:
                record_event(events[rows[j]], k, "placement_failed",
                             f"rules {np.nonzero(~ok[j])[0].tolist()} uncontrollable or "
                             "ill-conditioned; previous gain kept")
        code = -1
        if single is not None:  # one MuJoCo episode: the plant's step in the kernel
            single.ctrl[single.aix] = S_u[k, 0]
            mj_step(single.model, single.data, single.substeps)
            code = mujoco_estimate_step(k, *single.args, rows, *est_args)
            Xn = single.Xn
        if code < 0 or code == 2:  # the general path (or the step of a MuJoCo warning)
            U = S_u[k, sel]
            Up = _delayed(U, S_u, delays[sel], rows, k) if delayed else U
            if code == 2:
                Xn, errors = np.full((1, Y.shape[1]), np.nan), {0: single.error()}
            else:
                Xn, errors = bplant.step(Up, rows)
            for i, text in errors.items():
                record_event(events[i], k, "plant_error", text)
            Yn = measure(Xn, rows)
            S_applied[k, sel] = bplant.applied_input(Up, rows)
            rare = estimate_step(k, rows, np.ascontiguousarray(Yn, float),
                                 np.ascontiguousarray(Xn, float), *est_args)
            if QP is not None:
                QP[k + 1, sel] = bplant.physics_qpos(rows)
        else:
            rare = code == 1
        taken[sel] = k + 1
        if rare:
            nr = len(rows)
            for j in np.nonzero(fc.bad[:nr])[0]:
                record_event(events[rows[j]], k, "overflow",
                             f"estimator at k={k}: non-finite estimate (compiled engine)")
            for j in np.nonzero(~excited[k, rows])[0]:
                record_event(events[rows[j]], k, "no_excitation",
                             "x'x + u'u = 0: eps undefined, no update (eq. 15)")
            out_of = fc.out_of[:nr]
            _diverge(out_of, rows, k, Xn, bounds, status, diverged, events, active)
            if out_of.any():
                rows = sel = rows[~out_of]
                if not rows.size:
                    break
        if pipe is not None:
            pipe.feed(k + 1)
        if progress is not None and (k + 1) % 100 == 0:
            progress(k + 1, T)
    if single is not None:  # the state it last read, as MujocoPlant.step keeps it
        x = S["x"][taken[0], 0]
        single.finish(x if np.isfinite(x).all() else S["x"][max(taken[0] - 1, 0), 0])


def _external(ctl, name, k, episodes, Y, r, m, n, limits=None):
    """A controller outside the PDC family on the rows ``episodes``, called once: the
    loop's controller tuple for the rows whose command is finite (its PDC parts NaN; the
    command clipped to ``limits = (lo, hi)`` per row, if any) and ``{row: message}`` for
    the others (they stop as an overflow)."""
    try:
        with np.errstate(all="ignore"):
            u = np.array(ctl.act(k, np.array(episodes), Y.copy()), float)
    except Exception as exc:  # a user's controller: one line, its error named
        raise ConfigError(f"controller {name!r}: act() failed at k = {k} "
                          f"({type(exc).__name__}: {exc})") from None
    E = len(Y)
    if u.shape != (E, m):
        raise ConfigError(f"controller {name!r}: act() returned shape {u.shape} at k = {k}; "
                          f"it must return ({E}, {m}): one command per running episode")
    fine = np.isfinite(u).all(axis=-1)
    bad = {int(j): f"non-finite command from controller {name!r} at k={k}"
           for j in np.nonzero(~fine)[0]}
    G, cmd = int(fine.sum()), u[fine]
    clipped = cmd if limits is None else np.clip(cmd, limits[0][fine], limits[1][fine])
    return (np.full((G, r), np.nan), np.zeros(G, bool), np.full((G, r, m, n), np.nan),
            np.ones((G, r), bool), clipped, cmd), bad


def _no_update(pdc, affine, j, alpha, A, B, D, Y, U, Yn):
    """The estimator's outputs without its update (eqs. 13-15 skipped): the models'
    prediction and its error for the PDC family, NaN for the others; eps = 0."""
    E = len(Y[j])
    if pdc:
        xh = predict_next_state(alpha[j], A[j], B[j], Y[j], U[j])
        if affine:
            xh = xh + predict_offsets(alpha[j], D[j])
        e = prediction_error(xh, Yn[j])
    else:
        xh = e = np.full(Y[j].shape, np.nan)
    return (xh, e, np.zeros(E), np.ones(E, bool), A[j], B[j],
            D[j] if affine else None)


#: A joint within this fraction of its range's width of an end has reached it.
LIMIT_TOL = 1e-3


def _joint_limits(bplant, QP, taken, status, events) -> list[dict]:
    """MuJoCo plants: a joint (mapped or not) that reached its range makes the run's
    status ``limit`` (a ``joint_limit`` event at the first such step; a diverged run
    stays diverged). Returns, per episode, each hinge or slide outside the state with
    its largest excursion from where it started (``metrics()["unmapped_excursion"]``)."""

    model = getattr(bplant.proto, "model", None)
    mapped = set(np.atleast_1d(getattr(bplant.proto, "_qadr", [])).tolist())
    out = [{} for _ in range(QP.shape[1])]
    if model is None:
        return out
    single = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    joints = [j for j in range(model.njnt) if int(model.jnt_type[j]) in single]
    for i in range(QP.shape[1]):
        q = QP[:taken[i] + 1, i]
        excursion = {}
        for j in joints:
            adr, name = int(model.jnt_qposadr[j]), model.joint(j).name or f"#{j}"
            if model.jnt_limited[j]:
                lo, hi = model.jnt_range[j]
                tol = LIMIT_TOL * (hi - lo)
                with np.errstate(invalid="ignore"):  # NaN after a divergence: no hit
                    hit = np.nonzero((q[:, adr] <= lo + tol) | (q[:, adr] >= hi - tol))[0]
                if hit.size:
                    if status[i] == "ok":
                        status[i] = "limit"
                    record_event(events[i], int(hit[0]), "joint_limit",
                                 f"joint {name} reached its range [{lo:g}, {hi:g}]")
            if adr not in mapped:
                with np.errstate(invalid="ignore"):
                    excursion[name] = float(np.nanmax(np.abs(q[:, adr] - q[0, adr])))
        out[i] = excursion
    return out


class _Truth:
    """The plant's own local models with the parameters in force at each step: each
    episode's parameter versions (a few) linearized once, then gathered by the step's
    version index."""

    def __init__(self, param_versions, version, truth):
        self.version = version  # (T + 1, E)
        self.tables = [(np.stack([truth(p)[0] for p in ps]), np.stack([truth(p)[1] for p in ps]))
                       for ps in param_versions]

    def models(self, episodes: slice, T: int):
        """A_true (E', T+1, r, n, n), B_true (E', T+1, r, n, m) of ``episodes``."""
        idx = range(len(self.tables))[episodes]
        At = np.stack([self.tables[i][0][self.version[:T + 1, i]] for i in idx])
        Bt = np.stack([self.tables[i][1][self.version[:T + 1, i]] for i in idx])
        return At, Bt


def _monitor(a: dict, truth: _Truth, taken, engine: str = "numpy",
             episodes: slice = slice(None), lam=None) -> dict:
    """Stability quantities over the whole trajectories (eqs. 10, 16-22) of ``episodes``:
    the numpy functions on the numpy engine (the reference), the compiled
    ``lambda_max`` (:mod:`mjfuzzy.ts.eigen`, equal to round-off) on the compiled one, or
    ``lam = (rho, norm)`` of all episodes where the loop computed them already."""
    T = a["u"].shape[1]
    with np.errstate(all="ignore"):
        if lam is not None:
            lam_rho, lam_norm = lam[0][episodes], lam[1][episodes]
        elif engine == "numba":

            lam_rho, lam_norm = lambda_max_compiled(a["A_hat"][:, :T], a["B_hat"][:, :T],
                                                    a["K"], taken)
        else:
            G = closed_loop_matrices(a["A_hat"][:, :T], a["B_hat"][:, :T], a["K"])
            lam_rho, lam_norm = lambda_max(G)
        sum_rho, _ = condition_22(a["alpha"], lam_rho)
        sum_norm, _ = condition_22(a["alpha"], lam_norm)
    return {"lam_rho": lam_rho, "lam_norm": lam_norm, "sum_rho": sum_rho, "sum_norm": sum_norm,
            **_lyapunov(a, truth, episodes)}


def _lyapunov(a: dict, truth: _Truth, episodes: slice) -> dict:
    """The Lyapunov terms V1, V2, V3, V of eqs. 16-21 of ``episodes``, and the true models
    they use."""
    T = a["u"].shape[1]
    A_true, B_true = truth.models(episodes, T)
    with np.errstate(all="ignore"):
        V1, V2, V3 = lyapunov_terms(a["x"], a["A_hat"], a["B_hat"], A_true, B_true)
    return {"V1": V1, "V2": V2, "V3": V3, "V": V1 + V2 + V3, "A_true": A_true, "B_true": B_true}


def _monitor_summaries(a: dict, truth: _Truth, taken, engine: str = "numpy",
                       chunk: int = 64, lam=None) -> list[dict]:
    """What the metrics need of the monitor, per episode, in chunks of episodes (the
    per-step arrays of one chunk at a time). ``lam`` may be a
    :class:`~mjfuzzy.loop.results.PrunedLambda` (the compiled summary monitor's): eq. 22's
    numbers then come from it and the Lyapunov function's from one compiled pass
    (:func:`~mjfuzzy.ts.summary.lyapunov_summary_steps`), with no per-step arrays."""
    E = a["u"].shape[0]
    if isinstance(lam, PrunedLambda):

        V = np.empty((E, 3))
        first = np.cumsum([0] + [len(tb[0]) for tb in truth.tables[:-1]])
        At = np.concatenate([tb[0] for tb in truth.tables])
        Bt = np.concatenate([tb[1] for tb in truth.tables])
        tf = {k: np.moveaxis(a[k], 0, 1) for k in ("x", "A_hat", "B_hat")}  # time first
        lyapunov_summary_steps(tf["x"], tf["A_hat"], tf["B_hat"], At, Bt,
                               first.astype(np.int64), truth.version,
                               np.asarray(taken, np.int64), V)
        return [{**lam.cond22(e, a["alpha"][e], int(taken[e])), "V_first": float(V[e, 0]),
                 "V_last": float(V[e, 1]), "V23_increase_steps": int(V[e, 2])}
                for e in range(E)]
    out = []
    for s in range(0, E, chunk):
        part = {k: v[s:s + chunk] for k, v in a.items()}
        mon = _monitor(part, truth, taken[s:s + chunk], engine, slice(s, s + chunk), lam)
        for j in range(mon["V"].shape[0]):
            t = int(taken[s + j])
            out.append({**cond22_summary(mon["sum_rho"][j, :t], mon["sum_norm"][j, :t]),
                        **lyapunov_summary(*(mon[k][j, :t + 1] for k in ("V", "V2", "V3")))})
    return out
