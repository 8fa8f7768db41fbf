"""A lock-step run's setup and results: the checks of its episodes, their initial
estimates (the scenario's or the plant's own local models, eq. 6), input limits, noise,
delays and bounds, the loop's arrays, the scheduled parameter changes, and the
:class:`~mjfuzzy.loop.results.BatchTrajectory` made from the arrays at the end."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ConfigError, PlacementError
from ..plants.base import ParamSchedule
from ..scenario.controller_choice import PDC_CONTROLLERS
from ..scenario.usercode import call as call_user
from ..ts.affine import local_offsets
from ..ts.estimator import DeltaSchedule
from ..ts.placement import PolePlacer
from .compiled import FusedController
from .controllers import context_for, make_controller
from .controllers import describe as describe_controller
from .disturb import resolve_disturbances
from .engines import ENGINES, MONITORS, resolve_engine
from .events import record_event
from .layout import _allocate, check_size
from .monitor import Truth, monitor_arrays, monitor_summaries
from .numpy_steps import NumpySteps
from .post_checks import joint_limits, outside_state
from .results import BatchTrajectory
from .run_config import check_start, run_bounds, scenario_config

__all__ = ["Run"]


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


class Run(NumpySteps):
    """A lock-step run: its checks and setup (the constructor), the parameter changes of a
    step (:meth:`changes`) and its results (:meth:`results`); the numpy engine's phases of
    one step are :class:`~mjfuzzy.loop.numpy_steps.NumpySteps`'."""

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
        self.disturb = disturb = resolve_disturbances(scenarios, bplant, steps, n, m)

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
            if disturb is not None:
                self.configs[-1]["disturbances"] = disturb.describe(i)
                self.configs[-1]["disturbance_channels"] = disturb.channels
        q0 = bplant.physics_qpos(self.all_rows)
        self.QP = None if q0 is None else np.full((T + 1, E, q0.shape[-1]), np.nan)
        if self.QP is not None:
            self.QP[0] = q0
        Y = self.measure(X, self.all_rows)
        self.Y = Y = Y if disturb is None else disturb.measured(Y, 0, self.all_rows)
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
        if self.disturb is not None:  # what acted besides the controller (T + 1 rows, as x)
            S["d"] = self.disturb.recorded(taken)
            keys += ("d",)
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
