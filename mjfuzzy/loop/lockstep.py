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
the others go on. The stability monitor (eqs. 10, 18-25) runs beside the loop on the
compiled engine (a background thread, on the steps already taken) and after it on numpy;
it never changes the loop.

On the compiled engine a MuJoCo batch of 64 episodes or more per thread (LANE_ROWS,
LANE_BLOCK) runs in lanes (:func:`_laned_steps`): each thread runs its share of the
episodes' whole loop -- physics on a one-thread batch of its own, controller, estimator,
monitor -- so no CPU waits at a barrier between the physics and the rest, as it does
with mujoco.batch's threads stepping all episodes and the loop's kernels between their
calls.

The controller (:mod:`mjfuzzy.loop.controllers`) is the paper's adaptive law by default;
``fixed`` skips step 6's update, ``oracle`` replaces the estimates by the true plant's own
local models (at the start and at each scheduled change), and the others (``lqr``, a
user's class) replace steps 2-4 and 6: their rule weights, estimates, gains, predictions
and errors are NaN, their eps and delta 0.
"""

from __future__ import annotations

import contextlib
import dataclasses
import threading

import numpy as np
from mujoco import mj_step

from ..errors import ConfigError, PlacementError
from ..plants.base import ParamSchedule
from ..plants.batch import MujocoBatch, SingleBatch
from ..plants.mujoco_plant import MujocoPlant
from ..scenario.controller_choice import PDC_CONTROLLERS
from ..scenario.registry import Scenario
from ..scenario.usercode import call as call_user
from ..ts import kernels
from ..ts.affine import (
    affine_gain,
    local_offsets,
    offset_inputs,
    predict_offsets,
    update_offsets,
)
from ..ts.estimator import (
    DeltaSchedule,
    adaptation_gain,
    dead_zone,
    predict_next_state,
    prediction_error,
    regularized_gain,
    update_consequents,
)
from ..ts.kernels import cpu_threads
from ..ts.pdc import pdc_control
from ..ts.placement import PolePlacer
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
from .controllers import context_for, make_controller
from .controllers import describe as describe_controller
from .events import record_event
from .layout import _allocate, array_bytes, available_memory, check_size
from .monitor import Truth, monitor_arrays, monitor_summaries
from .post_checks import joint_limits, outside_state
from .results import BatchTrajectory
from .run_config import check_start, run_bounds, scenario_config

__all__ = ["run_lockstep", "MONITORS", "record_event", "array_bytes", "available_memory",
           "check_size"]

#: ``full``: every per-step monitor array; ``summary``: only what the metrics and the
#: report use (per-episode numbers, computed exactly, no per-step arrays); ``off``: none.
MONITORS = ("full", "summary", "off")

#: The loop's arrays, in the order a Trajectory saves them.
_KEYS = ("x", "y", "x_hat", "e", "u_cmd", "u", "u_applied", "alpha", "A_hat", "B_hat", "K", "eps",
         "delta", "placed", "excited")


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

    Each step is the paper's Fig. 1 in four phases, on every episode still running: the
    controller (eqs. 5, 7, 8) from the current estimates, the plant for one period, the
    estimator (eqs. 11-15), and the bookkeeping (events, stops, the arrays). The setup
    (checks, initial estimates, arrays) is :class:`_Run`; the phases are its methods on
    the numpy engine and :func:`_fused_steps` on the compiled one.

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
    run = _Run(scenarios, bplant, steps, placer, monitor, engine)
    lam = None  # the compiled engine's monitor eigenvalues, computed during the loop
    # Numerical overflow anywhere in a step (e.g. from x0 = (0, 1e308)) ends that
    # episode as diverged, instead of spreading inf/NaN through its arrays.
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        if run.fused is not None:
            lam = _fused_loop(run, progress)
        else:
            for k in range(run.T):
                if k in run.change_steps:
                    run.changes(k)
                step = run.control(k)  # Fig. 1: the controller
                if step is None:
                    break
                run.plant(k, step)  # Fig. 1: the plant, one period
                run.estimate(k, step)  # Fig. 1: the estimator
                if not run.record(k, step):  # the bookkeeping
                    break
                if progress is not None and (k + 1) % 100 == 0:
                    progress(k + 1, steps)
    if progress is not None:
        progress(int(run.taken.max()), steps)
    return run.results(lam)


class _Step:
    """One step's values on the running rows, passed from phase to phase."""

    __slots__ = ("Ya", "Aa", "Ba", "Da", "alpha", "K", "U", "Ucmd", "Up", "Xn", "Yn", "dk",
                 "est", "bad_est")


class _Run:
    """A lock-step run: its checks and setup (the constructor), the numpy engine's phases
    of one step (:meth:`control`, :meth:`plant`, :meth:`estimate`, :meth:`record`), and
    its results (:meth:`results`)."""

    def __init__(self, scenarios, bplant, steps, placer, monitor, engine):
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
                              "mjfuzzy.scenario.nominal.with_nominal(scenario, plant) computes on "
                              "the nominal plant: call it before simulating (the CLI and "
                              "sweeps do)")
        for i, sc in enumerate(scenarios):
            try:
                check_start(sc, bplant, params=bplant.params[i])
            except ConfigError as exc:
                raise ConfigError(f"episode {i}: {exc}" if E > 1 else str(exc)) from None
        name = sc0.controller
        pdc, adapt, oracle = name in PDC_CONTROLLERS, name == "adaptive", name == "oracle"
        self.engine = resolve_engine(engine, scenarios, placer)
        self.placer = placer = PolePlacer(sc0.poles, m) if placer is None else placer
        self.ctl = ctl = make_controller(name)  # None: the PDC family, run here
        self.scenarios, self.bplant, self.T = scenarios, bplant, steps
        self.rules, self.n, self.m, self.r, self.E = rules, n, m, r, E
        self.name, self.pdc, self.adapt, self.oracle = name, pdc, adapt, oracle
        self.affine = affine = sc0.model == "affine"
        self.robust = any(sc.eps_form != "paper" or sc.dead_zone > 0 for sc in scenarios)
        self.zones = np.array([float(sc.dead_zone) for sc in scenarios])
        self.regular = np.array([sc.eps_form == "regularized" for sc in scenarios])
        self.fused = FusedController(rules, placer, E) if self.engine == "numba" else None
        self.x_ops, self.u_ops = x_ops, u_ops = sc0.x_ops, sc0.u_ops
        self.schedules = [ParamSchedule(sc.schedule) for sc in scenarios]
        self.change_steps = {k for s in self.schedules for k in s.changes}
        self.D = np.stack([DeltaSchedule(sc.delta).values(steps) for sc in scenarios], axis=1)
        self.bounds = np.stack([np.broadcast_to(run_bounds(sc, bplant), (n,))
                                for sc in scenarios])
        self.u_lo, self.u_hi = _input_limits(scenarios, bplant, m)
        self.limited = bool(np.isfinite(self.u_lo).any() or np.isfinite(self.u_hi).any())
        self.delays = np.array([int(sc.delay) for sc in scenarios])
        self.measure = _Noise(scenarios, n)

        # Initial estimates: the scenario's, or the plant's own linearization (eq. 6).
        self._linearized = {}
        A, B = _initial_estimates(scenarios, lambda i: self.truth(bplant.params[i]), r, n, m)
        self.A, self.B = A, B
        self.Doff = _initial_offsets(scenarios, bplant, A, B, x_ops, u_ops) if affine else None
        if ctl is not None:
            zero_x, zero_u = np.zeros(n), np.zeros(m)

            def u0(i):  # the input the origin's model is linearized at (origin_u)
                sc = scenarios[i]
                return zero_u if sc.origin_u is None else np.asarray(sc.origin_u, float)

            def origin(i):
                sc = scenarios[i]
                if sc.nominal_origin is not None and sc.estimates == "nominal":
                    return sc.nominal_origin
                return bplant.linearize(zero_x, u0(i), bplant.params[i])

            def offset(i):  # the affine model's offset at the origin: f(0, u0) - B u0
                sc = scenarios[i]
                if sc.nominal_offset is not None and sc.estimates == "nominal":
                    return np.asarray(sc.nominal_offset, float)
                f0 = bplant.step_map(zero_x[None], u0(i)[None], bplant.params[i])
                return np.asarray(f0, float)[0] - np.asarray(origin(i)[1]) @ u0(i)
            context = context_for(scenarios, origin, A, B, self.u_lo, self.u_hi, self.bounds,
                                  offset if affine else None)
            call_user(name, "reset()", ctl.reset, context, limit=0)  # failures: one line
            K_prev, ok = np.full((E, r, m, n), np.nan), np.ones((E, r), bool)
        else:
            K_prev, ok = placer.gains(A, B)
        if not np.all(ok):
            bad = np.nonzero(~np.all(ok, axis=-1))[0]
            rules_bad = np.nonzero(~ok[bad[0]])[0].tolist()
            raise PlacementError(f"the initial estimates of rules {rules_bad}"
                                 + (f" (episode {bad[0]})" if E > 1 else "")
                                 + " are uncontrollable; give controllable A0, B0")
        self.K_prev = K_prev
        if self.fused is not None and ctl is None:
            self.fused.seed(A, B, K_prev, ok)
        self.monitor = monitor
        self.monitored = monitor != "off" and ctl is None
        if self.monitored:  # the monitor's true models, taken while each set is live
            for p in bplant.params:  # (a live model needs no private copy: 2 ms -> 1.3 ms)
                self.truth(p)

        T = steps
        self.S = S = _allocate(T, E, n, m, r)
        if affine:
            S["d_hat"] = np.full((T + 1, E, r, n), np.nan)
            S["d_hat"][0] = self.Doff
        self.events = [[] for _ in range(E)]
        self.taken = np.zeros(E, int)
        self.status = ["ok"] * E
        self.diverged = [None] * E
        self.version = np.zeros((T + 1, E), np.int32)  # index into param_versions[i]
        self.param_versions = [[p] for p in bplant.params]

        self.all_rows = np.arange(E)
        X = bplant.reset(np.stack([np.asarray(sc.x0, float) for sc in scenarios]))
        self.configs = []
        for i, sc in enumerate(scenarios):
            self.configs.append(scenario_config(sc, bplant, params=bplant.params[i]))
            self.configs[-1]["steps"] = steps
        q0 = bplant.physics_qpos(self.all_rows)
        self.QP = None if q0 is None else np.full((T + 1, E, q0.shape[-1]), np.nan)
        if self.QP is not None:
            self.QP[0] = q0
        self.Y = Y = self.measure(X, self.all_rows)
        S["x"][0], S["y"][0], S["A_hat"][0], S["B_hat"][0] = X, Y, A, B
        self.active = np.ones(E, bool)
        self.rows = self.all_rows
        self.sel = slice(None)  # rows as an index: a view while every episode runs

    def truth(self, params):
        """The plant's own local models at the rule operating points with ``params``
        (linearized once per parameter set)."""
        if params not in self._linearized:
            self._linearized[params] = self.bplant.linearize(self.x_ops, self.u_ops, params)
        return self._linearized[params]

    def changes(self, k: int, rows=None, bplant=None) -> None:
        """The scheduled parameter changes of step k on the episodes ``rows`` (default:
        those running) of ``bplant`` (default: the run's; a lane's plant in lanes)."""
        bplant = self.bplant if bplant is None else bplant
        for i in self.rows if rows is None else rows:
            change = self.schedules[i].at(k)
            if change:
                p = dataclasses.replace(bplant.params[i], **change)
                bplant.set_params(i, p)
                if self.monitored or self.oracle:  # (the same models as later, found now)
                    At, Bt = self.truth(p)
                if self.oracle:  # the oracle knows the true plant at once
                    self.A[i], self.B[i] = At, Bt
                    # the saved estimates of step k are what K[k] is placed on (the
                    # record of step k - 1 wrote the old models there)
                    self.S["A_hat"][k, i], self.S["B_hat"][k, i] = At, Bt
                    if self.affine:
                        self.Doff[i] = _true_offsets(bplant, p, self.A[i], self.B[i],
                                                     self.x_ops, self.u_ops)
                        self.S["d_hat"][k, i] = self.Doff[i]
                self.param_versions[i].append(p)
                self.version[k:, i] = len(self.param_versions[i]) - 1
                record_event(self.events[i], k, "params_changed", change)
        if hasattr(self.placer, "invalidate"):  # e.g. an LMI design: redesign now
            self.placer.invalidate()

    def _stop(self, j_rows: dict, k: int, kind: str) -> None:
        for j, text in j_rows.items():
            i = self.rows[j]
            self.status[i], self.diverged[i] = "diverged", k
            record_event(self.events[i], k, kind, text)
            self.active[i] = False

    # -- the numpy engine's phases of one step (Fig. 1)

    def control(self, k: int) -> _Step | None:
        """alpha (eq. 5), the gains (eq. 7) and u (eq. 8) of the running rows, saturated;
        rows whose controller overflows stop. None when no row is left."""
        sel, affine, limited, placer, rules = self.sel, self.affine, self.limited, \
            self.placer, self.rules
        st = _Step()
        st.Ya, st.Aa, st.Ba = Ya, Aa, Ba = self.Y[sel], self.A[sel], self.B[sel]
        st.Da = Da = self.Doff[sel] if affine else None
        Kp, ua, ul = self.K_prev[sel], self.u_hi[sel], self.u_lo[sel]

        def controller(j):
            alpha, vanished = rules.alpha(Ya[j])
            K, ok = placer.gains(Aa[j], Ba[j])
            if not ok.all():
                K = np.where(ok[..., None, None], K, Kp[j])
            u = pdc_control(alpha, K, Ya[j])
            if affine:  # the input that makes each rule's model hold the origin
                u = u + np.einsum("...i,...im->...m", alpha, offset_inputs(Ba[j], Da[j])[0])
            return alpha, vanished, K, ok, (np.clip(u, ul[j], ua[j]) if limited else u), u
        if self.ctl is None:
            out, bad = _rows_guarded(controller, len(self.rows))
        else:  # called once a step (it may keep state): non-finite rows stop
            out, bad = _external(self.ctl, self.name, k, self.rows, Ya, self.r, self.m,
                                 self.n, (ul, ua) if limited else None)
        if bad:
            self._stop({j: f"controller at k={k}: {t}" for j, t in bad.items()}, k,
                       "overflow")
            keep = np.array([j for j in range(len(self.rows)) if j not in bad], dtype=int)
            self.rows = self.rows[keep]
            st.Ya, st.Aa, st.Ba = Ya[keep], Aa[keep], Ba[keep]
            st.Da = Da[keep] if affine else None
            self.sel = self.rows
            if not self.rows.size:
                return None
        st.alpha, vanished, st.K, ok, st.U, st.Ucmd = out
        events, rows = self.events, self.rows
        if vanished.any():
            for j in np.nonzero(vanished)[0]:
                record_event(events[rows[j]], k, "weights_vanished",
                             "all rule weights ~0; alpha set uniform")
        if not ok.all():
            self.S["placed"][k, self.sel] = ok
            for j in np.nonzero(~ok.all(axis=-1))[0]:
                record_event(events[rows[j]], k, "placement_failed",
                             f"rules {np.nonzero(~ok[j])[0].tolist()} uncontrollable or "
                             "ill-conditioned; previous gain kept")
        return st

    def plant(self, k: int, st: _Step) -> None:
        """The plant rows one period on: x(k+1) under the command of step k - delay, and
        its measurement."""
        rows, sel = self.rows, self.sel
        st.Up = _delayed(st.U, self.S["u"], self.delays[sel], rows, k) \
            if self.delays.any() else st.U
        st.Xn, errors = self.bplant.step(st.Up, rows)
        for i, text in errors.items():
            record_event(self.events[i], k, "plant_error", text)
        st.Yn = self.measure(st.Xn, rows)

    def estimate(self, k: int, st: _Step) -> None:
        """The prediction, its error and the updated estimates (eqs. 11-15) of the running
        rows; rows whose update overflows keep their estimates (and stop at
        :meth:`record`)."""
        n, affine, adapt, pdc, robust = self.n, self.affine, self.adapt, self.pdc, self.robust
        Ya, Aa, Ba, Da, U, Yn, alpha = st.Ya, st.Aa, st.Ba, st.Da, st.U, st.Yn, st.alpha
        st.dk = dk = self.D[k, self.sel]
        rg, zn = self.regular[self.sel], self.zones[self.sel]

        def estimator(j):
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
        est, bad_est = _rows_guarded(estimator, len(self.rows))
        if bad_est:
            nr = len(self.rows)
            keep = np.array([j for j in range(nr) if j not in bad_est], dtype=int)
            xh, e = np.full((nr, n), np.nan), np.full((nr, n), np.nan)
            eps, exc = np.zeros(nr), np.ones(nr, bool)
            An, Bn = Aa.copy(), Ba.copy()
            Dn = Da.copy() if affine else None
            if keep.size:
                xh[keep], e[keep], eps[keep], exc[keep], An[keep], Bn[keep] = est[:6]
                if affine:
                    Dn[keep] = est[6]
            for j, t in bad_est.items():
                record_event(self.events[self.rows[j]], k, "overflow", f"estimator at k={k}: {t}")
            est = (xh, e, eps, exc, An, Bn, Dn)
        st.est, st.bad_est = est, bad_est

    def record(self, k: int, st: _Step) -> bool:
        """The step's arrays, estimates and events; rows that left their bounds (or whose
        estimator overflowed) stop. False when no row is left."""
        S, sel, rows = self.S, self.sel, self.rows
        xh, e, eps, exc, An, Bn, Dn = st.est
        if not exc.all():
            for j in np.nonzero(~exc)[0]:
                record_event(self.events[rows[j]], k, "no_excitation",
                             "x'x + u'u = 0: eps undefined, no update (eq. 15)")
        Xn, Yn = st.Xn, st.Yn
        S["x"][k + 1, sel], S["y"][k + 1, sel], S["x_hat"][k + 1, sel] = Xn, Yn, xh
        S["e"][k, sel], S["u"][k, sel], S["alpha"][k, sel] = e, st.U, st.alpha
        S["u_cmd"][k, sel] = st.Ucmd
        S["u_applied"][k, sel] = self.bplant.applied_input(st.Up, rows)
        S["A_hat"][k + 1, sel], S["B_hat"][k + 1, sel], S["K"][k, sel] = An, Bn, st.K
        S["eps"][k, sel], S["delta"][k, sel], S["excited"][k, sel] = \
            eps, (st.dk if self.adapt else 0.0), exc
        if self.QP is not None:
            self.QP[k + 1, sel] = self.bplant.physics_qpos(rows)
        if self.ctl is not None and hasattr(self.ctl, "observe"):
            call_user(self.name, f"observe() at k = {k}", self.ctl.observe, k, rows, st.Ya,
                      st.U, Yn)
        self.A[sel], self.B[sel], self.K_prev[sel], self.Y[sel] = An, Bn, st.K, Yn
        if self.affine:
            S["d_hat"][k + 1, sel] = Dn
            self.Doff[sel] = Dn
        self.taken[sel] = k + 1
        # NaN fails the bound test (no floating-point flag); inf needs isfinite.
        out_of = ~((np.abs(Xn) <= self.bounds[sel]).all(axis=-1) & np.isfinite(Xn).all(axis=-1))
        if st.bad_est:
            out_of[list(st.bad_est)] = True
        if out_of.any():
            _diverge(out_of, rows, k, Xn, self.bounds, self.status, self.diverged,
                     self.events, self.active)
            self.rows = self.sel = self.all_rows[self.active]
            if not self.rows.size:
                return False
        return True

    # -- the results

    def results(self, lam=None) -> BatchTrajectory:
        """The run's trajectories, configurations and monitor (``lam``: the compiled
        engine's eigenvalues, computed during the loop)."""
        S, QP, ctl, configs, taken = self.S, self.QP, self.ctl, self.configs, self.taken
        monitor = self.monitor
        if QP is not None:
            outside_state(self.bplant, QP, S, taken, self.status, self.diverged, self.events)
            excursions = joint_limits(self.bplant, QP, taken, self.status, self.events)
            for c, exc in zip(configs, excursions, strict=True):
                if exc:
                    c["unmapped_excursion"] = exc
        if ctl is not None:  # no T-S model: no estimates to show
            S["A_hat"][:], S["B_hat"][:] = np.nan, np.nan
            monitor = "off"
        keys = _KEYS + (("d_hat",) if self.affine else ())
        arrays = {key: np.moveaxis(S.pop(key), 0, 1) for key in keys}  # views, episode first
        if QP is not None:
            arrays["qpos"] = np.moveaxis(QP, 0, 1)
        models = Truth(self.param_versions, self.version, self.truth) \
            if monitor != "off" else None
        summaries = None
        if monitor == "full":
            arrays.update(monitor_arrays(arrays, models, taken, self.engine, lam=lam))
        elif monitor == "summary":
            summaries = monitor_summaries(arrays, models, taken, self.engine, lam=lam)
        placer = self.placer
        design = placer.describe() if hasattr(placer, "describe") else {"kind": "custom"}
        controller = describe_controller(ctl, self.name)
        for c in configs:
            c["engine"] = self.engine
            c["design"] = design if self.pdc else None
            c["controller"] = controller
        return BatchTrajectory(arrays, configs, self.status, self.diverged, self.events,
                               taken.tolist(), monitor=monitor, monitor_summaries=summaries)


def _diverge(out_of, rows, k, Xn, bounds, status, diverged, events, active) -> None:
    """The rows ``out_of`` (a mask over ``rows``) left their bounds or went non-finite at
    k + 1: status, step, a ``diverged`` event with the state, and no longer active."""
    for j in np.nonzero(out_of)[0]:
        i = rows[j]
        status[i], diverged[i] = "diverged", k + 1
        record_event(events[i], k + 1, "diverged", "state non-finite or beyond the bounds "
                     f"{bounds[i].tolist()}: {Xn[j].tolist()}")
        active[i] = False


#: A MuJoCo batch on the compiled engine runs in lanes where each gets this many episodes
#: or more (:func:`_lane_count`); below it, mujoco.batch's own threads.
LANE_ROWS = 32
#: Lanes are dealt episodes in blocks of this many, so that two lanes seldom write to one
#: cache line of the loop's arrays (one byte per episode and step in some): dealt one by
#: one, the arm's 1024-episode batch ran at 1.63x its physics alone, in blocks of 16 at
#: 1.32x with the monitor off but 1.67x with the summary, in blocks of 64 at 1.23x and
#: 1.35x (300 steps, setup included); and a sweep's neighbouring cells, which tend to
#: diverge together, are spread over the lanes.
LANE_BLOCK = 64


def _lane_count(run: _Run) -> int:
    """How many lanes a run's loop takes: one per thread of its MuJoCo batch (and CPU),
    each with LANE_ROWS episodes and one block (LANE_BLOCK) or more; 1 (no lanes) for any
    other plant."""
    if type(run.bplant) is not MujocoBatch:
        return 1
    threads = min(run.bplant.batch.nthread, cpu_threads())
    return max(1, min(threads, int(run.active.sum()) // max(LANE_ROWS, LANE_BLOCK)))


def _fused_loop(run: _Run, progress):
    """The compiled engine's loop (its controller and its monitor's pipeline open
    around it); returns the monitor's eigenvalues computed during the loop."""
    lam = None
    lanes = _lane_count(run)
    with contextlib.ExitStack() as stack:
        stack.enter_context(run.fused)
        pipe = None
        if run.monitored:
            pipe = stack.enter_context(MonitorPipe(run.S, run.T,
                                                   summary=run.monitor == "summary",
                                                   background=lanes == 1))
        if lanes > 1:
            _laned_steps(run, progress, pipe, lanes)
        else:
            _fused_steps(run, progress, pipe)
        if pipe is not None:
            lam = pipe.result(run.T)
    return lam  # (the full monitor's time-first arrays are freed before the results)


class _Lane:
    """One lane of a batch's loop: its episodes (``rows``, its blocks of the batch's), its
    plant (a :class:`~mjfuzzy.plants.batch.MujocoLane`), its controller's work arrays, the
    steps it has finished and those its monitor has computed."""

    def __init__(self, rows, plant, fc):
        self.rows, self.plant, self.fc = rows, plant, fc
        self.k = 0
        self.monitored = 0


class _Lanes:
    """What a run's lanes share: a lock (for the rare steps that touch shared Python
    state: parameter changes, the numpy placer, progress), a stop flag (an error or
    Ctrl-C in any lane stops them all) and the progress made by the slowest lane."""

    def __init__(self, lanes, progress, T):
        self.lanes, self.progress, self.T = lanes, progress, T
        self.lock, self.stop = threading.Lock(), threading.Event()
        self.reported = 0

    def advance(self, lane, k) -> None:
        """Lane ``lane`` finished step ``k`` (T: it has ended): ``progress`` of the
        slowest lane every 100 steps, as one loop reports them."""
        lane.k = k
        if self.progress is not None:
            with self.lock:
                low = min(other.k for other in self.lanes)
                step = low - low % 100
                if step > self.reported:
                    self.reported = step
                    self.progress(step, self.T)


def _laned_steps(run: _Run, progress, pipe, count: int) -> None:
    """The compiled loop of a MuJoCo batch in ``count`` lanes run side by side, one per
    thread (this one and count - 1 started here): each lane runs its episodes' whole loop
    (:func:`_fused_steps`) on a one-thread batch of its own, so a CPU never waits for
    another between the physics and the controller, and the monitor runs in each lane on
    its own episodes instead of taking a CPU from the physics. Episodes are independent,
    so the results equal one loop's bit for bit (tests/test_lanes.py), but for one text:
    MuJoCo's warning messages do not name their simulation, so an episode's
    ``plant_error`` carries those of its batch call, which in lanes is its lane's. The
    lanes' episodes are dealt in blocks of LANE_BLOCK."""
    bplant = run.bplant
    plants = bplant.lanes(count, LANE_BLOCK)
    running = np.nonzero(run.active)[0]
    lanes = [_Lane(running[np.isin(running, p.rows)], p, run.fused.lane(len(p.rows)))
             for p in plants]
    shared = _Lanes(lanes, progress, run.T)
    _bind(run, lanes[0].fc)
    warm(lanes[0].fc, run.Y, pipe)  # compiled (or loaded) once, here, with Ctrl-C held
    errors = [None] * count

    def go(i):
        try:
            with np.errstate(over="raise", invalid="raise", divide="raise"):  # (per thread)
                _fused_steps(run, None, pipe, lanes[i], shared)
        except BaseException as exc:  # noqa: BLE001 (raised on the caller's thread below)
            errors[i] = exc
            shared.stop.set()

    threads = [threading.Thread(target=go, args=(i,), name=f"mjfuzzy-lane-{i}", daemon=True)
               for i in range(1, count)]
    for t in threads:
        t.start()
    go(0)
    for t in threads:
        while t.is_alive():
            try:
                t.join()
            except BaseException as exc:  # Ctrl-C while waiting: stop the lanes, then raise
                errors[0] = errors[0] or exc
                shared.stop.set()
    bplant.join(plants)
    for exc in errors:
        if exc is not None:
            raise exc


def _bind(run: _Run, fc) -> None:
    """The run's arrays bound to a compiled controller's calls."""
    lo, hi = np.ascontiguousarray(run.u_lo, float), np.ascontiguousarray(run.u_hi, float)
    fc.bind(run.Y, run.A, run.B, run.K_prev, lo, hi, run.limited, run.S)
    fc.bind_estimator(run.adapt, run.Y, run.A, run.B, run.K_prev,
                      np.ascontiguousarray(run.D, float), run.bounds, run.S)


def _fused_steps(run: _Run, progress, pipe=None, lane=None, shared=None) -> None:
    """The loop's steps on the compiled engine (:mod:`mjfuzzy.loop.compiled`): the same
    phases, events and stops as the numpy engine's (:class:`_Run`), two compiled calls per
    step (the controller; the estimator, with one MuJoCo episode's state read inside).
    With ``lane`` (:func:`_laned_steps`), that lane's episodes, plant and controller."""
    T, S, A, B, Y = run.T, run.S, run.A, run.B, run.Y
    delays, measure, bounds, QP = run.delays, run.measure, run.bounds, run.QP
    events, status, diverged, active, taken = run.events, run.status, run.diverged, \
        run.active, run.taken
    change_steps = run.change_steps
    if lane is None:
        fc, bplant, rows = run.fused, run.bplant, np.nonzero(active)[0]
        changes, guard = run.changes, contextlib.nullcontext()
    else:  # the lanes' shared Python state (the truth's linearization shares an MjData;
        # the numpy placer's fallbacks) is touched under their lock
        fc, bplant, rows, guard = lane.fc, lane.plant, lane.rows, shared.lock

        def changes(k, rows):
            with guard:
                run.changes(k, rows, bplant)
    _bind(run, fc)
    est_args = fc.estimate_args
    delayed = bool(delays.any())
    S_u, S_applied, excited = S["u"], S["u_applied"], S["excited"]
    single = None
    # (the exact class: a subclass may step, clip or record otherwise)
    if type(bplant) is SingleBatch and type(bplant.proto) is MujocoPlant \
            and not delayed and not measure.any and QP is not None:
        single = SingleMujoco(bplant.proto, S, QP)
    if lane is None:
        warm(fc, Y, pipe, single)
    sel = slice(None) if rows.size == len(active) else rows  # a view while all run
    for k in range(T):
        if shared is not None and shared.stop.is_set():  # another lane failed
            return
        if k in change_steps:
            changes(k, rows)
        # Fig. 1, the controller: one compiled call; Python only for its rare events
        if fc.control(k, rows):
            nr = len(rows)
            fc.bad_text.clear()
            if (fc.flags[:nr] == NEEDS_NUMPY).any():
                with guard:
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
        # Fig. 1, the plant and the estimator: one MuJoCo episode's state is read inside
        # the estimator's kernel; any other plant steps in Python first
        code = -1
        if single is not None:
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
        # the bookkeeping: the kernels wrote the arrays; Python records the rare events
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
        if lane is not None:
            if pipe is not None:
                lane.monitored = pipe.inline(lane.plant.rows, lane.monitored, k + 1)
            shared.advance(lane, k + 1)
            continue
        if pipe is not None:
            pipe.feed(k + 1)
        if progress is not None and (k + 1) % 100 == 0:
            progress(k + 1, T)
    if lane is not None:  # the lane's last monitor steps (to T, as the pipe's result)
        if pipe is not None:
            pipe.inline(lane.plant.rows, lane.monitored, T, final=True)
        shared.advance(lane, T)
    if single is not None:  # the state it last read, as MujocoPlant.step keeps it
        x = S["x"][taken[0], 0]
        single.finish(x if np.isfinite(x).all() else S["x"][max(taken[0] - 1, 0), 0])


def _external(ctl, name, k, episodes, Y, r, m, n, limits=None):
    """A controller outside the PDC family on the rows ``episodes``, called once: the
    loop's controller tuple for the rows whose command is finite (its PDC parts NaN; the
    command clipped to ``limits = (lo, hi)`` per row, if any) and ``{row: message}`` for
    the others (they stop as an overflow)."""
    with np.errstate(all="ignore"):  # a user's: exits, raises, overruns are one line
        u = call_user(name, f"act() at k = {k}", ctl.act, k, np.array(episodes), Y.copy())
    try:
        u = np.array(u, float)
    except Exception as exc:  # noqa: BLE001 - whatever it returned
        raise ConfigError(f"controller {name!r}: act() at k = {k} returned no array of "
                          f"numbers ({type(exc).__name__}: {exc}) (user code)") from None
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
