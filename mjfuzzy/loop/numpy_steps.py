"""The numpy reference of one step of the paper's Fig. 1, phase by phase, on the episodes
still running: the controller (alpha by eq. 5, K_i by eq. 7, u by eq. 8, saturated), the
plant for one period (under the command of step k - delay), the estimator (eqs. 11-15) and
the bookkeeping (the arrays, the events, the episodes that stop).

The math is the package's own (:mod:`mjfuzzy.ts`), called once per step on all running
episodes (the core functions broadcast over a leading episode dimension).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..scenario.usercode import call as call_user
from ..ts.affine import affine_gain, offset_inputs, predict_offsets, update_offsets
from ..ts.estimator import (
    adaptation_gain,
    dead_zone,
    predict_next_state,
    prediction_error,
    regularized_gain,
    update_consequents,
)
from ..ts.pdc import pdc_control
from .events import record_event

__all__ = ["NumpySteps"]


class _Step:
    """One step's values on the running rows, passed from phase to phase."""

    __slots__ = ("Ya", "Aa", "Ba", "Da", "alpha", "K", "U", "Ucmd", "Up", "Xn", "Yn", "dk",
                 "est", "bad_est")


def delayed_input(U, u_past, d, rows, k):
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


def diverge(out_of, rows, k, Xn, bounds, status, diverged, events, active) -> None:
    """The rows ``out_of`` (a mask over ``rows``) left their bounds or went non-finite at
    k + 1: status, step, a ``diverged`` event with the state, and no longer active."""
    for j in np.nonzero(out_of)[0]:
        i = rows[j]
        status[i], diverged[i] = "diverged", k + 1
        record_event(events[i], k + 1, "diverged", "state non-finite or beyond the bounds "
                     f"{bounds[i].tolist()}: {Xn[j].tolist()}")
        active[i] = False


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


class NumpySteps:
    """The numpy engine's phases of one step of Fig. 1 on the rows still running: the
    controller (:meth:`control`, eqs. 5, 7, 8), the plant (:meth:`plant`), the estimator
    (:meth:`estimate`, eqs. 11-15) and the bookkeeping (:meth:`record`). The readable
    reference of the loop: the compiled engine (:mod:`mjfuzzy.loop.fused`) is held equal
    to it. Mixed into :class:`~mjfuzzy.loop.run_setup.Run`, which sets up the state these
    methods read and write."""

    def _stop(self, j_rows: dict, k: int, kind: str) -> None:
        for j, text in j_rows.items():
            i = self.rows[j]
            self.status[i], self.diverged[i] = "diverged", k
            record_event(self.events[i], k, kind, text)
            self.active[i] = False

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
        st.Up = delayed_input(st.U, self.S["u"], self.delays[sel], rows, k) \
            if self.delays.any() else st.U
        if self.disturb is not None:  # pushes, and what the input disturbance adds
            self.disturb.forces(self.bplant, k, rows)
            st.Up = self.disturb.command(st.Up, k, rows, self.u_lo[sel], self.u_hi[sel])
        st.Xn, errors = self.bplant.step(st.Up, rows)
        for i, text in errors.items():
            record_event(self.events[i], k, "plant_error", text)
        st.Yn = self.measure(st.Xn, rows)
        if self.disturb is not None:
            st.Yn = self.disturb.measured(st.Yn, k + 1, rows)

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
            diverge(out_of, rows, k, Xn, self.bounds, self.status, self.diverged,
                     self.events, self.active)
            self.rows = self.sel = self.all_rows[self.active]
            if not self.rows.size:
                return False
        return True
