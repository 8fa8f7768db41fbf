"""The compiled engine's closed loop: each step of Fig. 1 as two compiled calls that read
and write the loop's arrays in place, with Python only for the plant and for what is rare.

Why: with the numpy engine one step is ~200 small numpy calls; compiling the math alone
(:class:`~mjfuzzy.ts.kernels.CompiledController`) still left ~60 Python-level calls per step
around it (argument conversion, the per-row guards, fourteen array writes), which cost
three times the compiled math (``python benchmarks/batch.py``). Here, per step:

1. :func:`control_step` -- for every running episode: alpha (eqs. 4-5), the gains
   (eq. 7), the PDC command and its saturation (eq. 8), written into the loop's arrays at k;
2. the plant advances (Python: MuJoCo or the analytic model);
3. :func:`estimate_step` -- x_hat, e, eps and the updated estimates (eqs. 12-15), the new
   state written at k + 1, and the bound test.

The kernels call the same per-system functions as :class:`CompiledController`
(:mod:`mjfuzzy.ts.kernels`), so the results equal that engine's; they come back to Python
only where the numpy placer must decide (a singular or ill-conditioned system, a gain to
verify: the same rules as the numpy engine), and to record events.
"""

from __future__ import annotations

import contextlib
import copy
import signal
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..plants.mujoco_plant import _BAD_IDX
from ..ts import kernels
from ..ts.eigen import lambda_max_steps, numpy_lambda_max
from ..ts.fuzzy import WEIGHT_FLOOR
from ..ts.kernels import _numpy_rows, cpu_threads
from ..ts.summary import summary_steps
from .layout import episode_first
from .results import PrunedLambda

__all__ = ["FusedController", "control_step", "estimate_step"]

#: Per-row flags of :func:`control_step`.
NEEDS_NUMPY, BAD_COMMAND = 1, 2

if kernels.numba is not None:
    _jit = kernels._jit
    alpha_row, ackermann_sys, parametric_sys = (kernels.alpha_row, kernels.ackermann_sys,
                                                kernels.parametric_sys)
    pdc_row, estimate_row = kernels.pdc_row, kernels.estimate_row

    @_jit
    def control_step(k, rows, Y, A, B, Kprev, lo, hi, limited,
                     premises, code, par, flips, n_sets, index, floor,
                     coeffs, lam, F, cond_max, refine_cond, verify_cond,
                     alpha_s, K_s, u_s, ucmd_s, placed_s, vanished, Kraw, ok, cond, fallback,
                     flags):
        """Steps 2-4 of the loop for the episodes ``rows`` (indices into the E episodes).

        Writes alpha, K (the previous K_i where placement failed), u (clipped) and u_cmd at
        k for rows whose gains need nothing more; ``flags[j]`` is NEEDS_NUMPY where the
        numpy placer must finish row j (a fallback, or a gain to verify: :func:`finish`
        does it), BAD_COMMAND where its command is not finite. Returns whether any row
        is flagged, vanished or failed a placement.
        """
        r = index.shape[0]
        n = Y.shape[1]
        m = Kprev.shape[2]
        mu = np.empty((premises.shape[0], code.shape[1]))
        C, Ci, P, T = np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
        M = np.empty((n, n), np.complex128)
        rhs = np.empty(n, np.complex128)
        v = np.empty(n, np.complex128)
        V = np.empty((n, n), np.complex128)
        Vi = np.empty((n, n), np.complex128)
        ucmd = np.empty(m)
        rare = False
        for j in range(rows.shape[0]):
            e = rows[j]
            vanished[j] = alpha_row(Y[e], premises, code, par, flips, n_sets, index, floor,
                                    mu, alpha_s[k, e])
            rare = rare or vanished[j]
            need = False
            for i in range(r):
                if m == 1:
                    ok[j, i], cond[j, i] = ackermann_sys(A[e, i], B[e, i], coeffs[i], cond_max,
                                                         Kraw[j, i], C, Ci, P, T)
                    fallback[j, i] = False
                else:
                    ok[j, i], fallback[j, i], cond[j, i] = parametric_sys(
                        A[e, i], B[e, i], lam[i], F[i], cond_max, refine_cond, Kraw[j, i],
                        M, rhs, v, V, Vi)
                if fallback[j, i] or (ok[j, i] and cond[j, i] > verify_cond):
                    need = True
                placed_s[k, e, i] = ok[j, i]
                rare = rare or not ok[j, i]
            flags[j] = 0
            if need:
                flags[j] = NEEDS_NUMPY
                rare = True
                continue
            if _command(k, e, j, alpha_s, Kraw, Kprev, ok, Y, lo, hi, limited, K_s, u_s,
                        ucmd_s, ucmd):
                flags[j] = BAD_COMMAND
                rare = True
        return rare

    @_jit
    def _command(k, e, j, alpha_s, Kraw, Kprev, ok, Y, lo, hi, limited, K_s, u_s, ucmd_s,
                 ucmd):
        """The PDC command of row j into the loop's arrays; True if it is not finite."""
        m = ucmd.shape[0]
        pdc_row(alpha_s[k, e], Kraw[j], Kprev[e], ok[j], Y[e], lo[e], hi[e], False, K_s[k, e],
                ucmd)
        bad = False
        for q in range(m):
            ucmd_s[k, e, q] = ucmd[q]
            u = min(max(ucmd[q], lo[e, q]), hi[e, q]) if limited else ucmd[q]
            u_s[k, e, q] = u
            if not np.isfinite(ucmd[q]):
                bad = True
        return bad

    @_jit
    def command_rows(k, rows, js, alpha_s, Kraw, Kprev, ok, Y, lo, hi, limited, K_s, u_s,
                     ucmd_s, flags):
        """The PDC command of the rows ``js`` (after the numpy placer finished them)."""
        ucmd = np.empty(Kprev.shape[2])
        for j in js:
            flags[j] = BAD_COMMAND if _command(k, rows[j], j, alpha_s, Kraw, Kprev, ok, Y, lo,
                                               hi, limited, K_s, u_s, ucmd_s, ucmd) else 0

    @_jit
    def estimate_step(k, rows, Yn, Xn, adapt, Y, A, B, Kprev, D, tiny, bounds,
                      alpha_s, u_s, K_s, x_s, y_s, xh_s, e_s, eps_s, delta_s, exc_s, Ah_s,
                      Bh_s, bad, out_of):
        """Step 6 for the rows ``rows`` (their new state ``Xn``, measured ``Yn``, one row
        each; delta ``D[k]``): eqs. 12-15 (the prediction only where not ``adapt``), the
        loop's arrays at k and k + 1, the estimates, gains and measured state carried to
        the next step.

        ``bad[j]``: the estimates of row j overflowed from a finite measurement (its
        update is dropped, x_hat and e are NaN); ``out_of[j]``: its state is not finite or
        beyond ``bounds`` (or ``bad``). Returns whether any row was not excited, bad or
        out of bounds.
        """
        r, n = A.shape[1], A.shape[2]
        m = B.shape[3]
        An, Bn = np.empty((r, n, n)), np.empty((r, n, m))
        xh, err = np.empty(n), np.empty(n)
        rare = False
        for j in range(rows.shape[0]):
            e = rows[j]
            eps, exc = estimate_row(alpha_s[k, e], A[e], B[e], Y[e], u_s[k, e], Yn[j],
                                    D[k, e] if adapt else 0.0, tiny, xh, err, An, Bn)
            if not adapt:
                eps, exc = 0.0, True
            fine = True
            yfinite = True
            for c in range(n):
                yfinite = yfinite and np.isfinite(Yn[j, c])
            if yfinite and adapt:
                for i in range(r):
                    for row in range(n):
                        for c in range(n):
                            fine = fine and np.isfinite(An[i, row, c])
                        for q in range(m):
                            fine = fine and np.isfinite(Bn[i, row, q])
            elif yfinite:  # no update: the prediction itself (numpy raises there)
                for c in range(n):
                    fine = fine and np.isfinite(xh[c])
            bad[j] = not fine
            within = True
            for c in range(n):
                x_s[k + 1, e, c] = Xn[j, c]
                y_s[k + 1, e, c] = Yn[j, c]
                xh_s[k + 1, e, c] = xh[c] if fine else np.nan
                e_s[k, e, c] = err[c] if fine else np.nan
                within = within and np.isfinite(Xn[j, c]) and abs(Xn[j, c]) <= bounds[e, c]
                Y[e, c] = Yn[j, c]
            out_of[j] = not within or not fine
            eps_s[k, e] = eps if fine else 0.0
            delta_s[k, e] = D[k, e] if adapt else 0.0
            exc_s[k, e] = exc or not fine
            for i in range(r):
                for row in range(n):
                    for c in range(n):
                        if adapt and fine:
                            A[e, i, row, c] = An[i, row, c]
                        Ah_s[k + 1, e, i, row, c] = A[e, i, row, c]
                    for q in range(m):
                        if adapt and fine:
                            B[e, i, row, q] = Bn[i, row, q]
                        Bh_s[k + 1, e, i, row, q] = B[e, i, row, q]
                    for q in range(m):
                        Kprev[e, i, q, row] = K_s[k, e, i, q, row]
            rare = rare or bad[j] or out_of[j] or not exc_s[k, e]
        return rare


#: Batches of at least this many running episodes split the controller's step across
#: threads (the physics' threads are idle meanwhile); below it a thread hand-off costs more
#: than it saves.
PARALLEL_ROWS = 32


if kernels.numba is not None:
    @_jit
    def mujoco_estimate_step(k, qpos, qvel, qadr, vadr, sign2, offset2, plain, warn, bad_idx,
                             wlast, plo, phi, plimited, applied_s, QP, Xn, rows, adapt, Y, A,
                             B, Kprev, D, tiny, bounds, alpha_s, u_s, K_s, x_s, y_s, xh_s, e_s,
                             eps_s, delta_s, exc_s, Ah_s, Bh_s, bad, out_of):
        """One MuJoCo episode without noise or delay, after its ``mj_step``: what
        :meth:`~mjfuzzy.plants.mujoco_plant.MujocoPlant.step` does after the physics (the
        bad-value warnings' counters against ``wlast``, the state read from qpos, qvel
        with the plant's sign and offset), the input it applied (its ctrlrange), its qpos
        recorded at k + 1, then :func:`estimate_step` with y = x. Returns 2 where a
        warning's counter moved (nothing else done), else 1 where :func:`estimate_step`
        found something rare, else 0."""
        for i in range(bad_idx.shape[0]):
            if warn[bad_idx[i]] != wlast[i]:
                return 2
        nq = qadr.shape[0]
        for c in range(nq):
            Xn[0, c] = qpos[qadr[c]]
            Xn[0, nq + c] = qvel[vadr[c]]
        if not plain:
            for c in range(2 * nq):
                Xn[0, c] = sign2[c] * (Xn[0, c] - offset2[c])
        e = rows[0]
        for q in range(u_s.shape[2]):
            u = u_s[k, e, q]
            applied_s[k, e, q] = min(max(u, plo[q]), phi[q]) if plimited else u
        for c in range(qpos.shape[0]):
            QP[k + 1, e, c] = qpos[c]
        rare = estimate_step(k, rows, Xn, Xn, adapt, Y, A, B, Kprev, D, tiny, bounds, alpha_s,
                             u_s, K_s, x_s, y_s, xh_s, e_s, eps_s, delta_s, exc_s, Ah_s, Bh_s,
                             bad, out_of)
        return 1 if rare else 0


class SingleMujoco:
    """The plant side of one MuJoCo episode without noise or delay, in the compiled loop:
    the command written to ``d.ctrl``, ``mj_step`` called here, and the rest of
    :meth:`~mjfuzzy.plants.mujoco_plant.MujocoPlant.step` in :func:`mujoco_estimate_step`
    (the same arithmetic: the results equal the general path's bit for bit)."""

    def __init__(self, proto, S, QP):

        self.proto = proto
        self.model, self.data, self.substeps = proto.model, proto.data, proto.substeps
        qpos, qvel, self.ctrl = proto._views
        self.aix = proto._aix
        self.bad_idx = _BAD_IDX.astype(np.int64)
        self.wlast = proto._warnings[self.bad_idx].astype(np.int64)
        plo, phi = proto.input_limits()
        self.Xn = np.empty((1, proto.n_states))
        self.args = (qpos, qvel, np.asarray(proto._qadr, np.int64),
                     np.asarray(proto._vadr, np.int64), np.asarray(proto._sign2, float),
                     np.asarray(proto._offset2, float), bool(proto._plain), proto._warnings,
                     self.bad_idx, self.wlast, np.asarray(plo, float), np.asarray(phi, float),
                     bool(proto._limited), S["u_applied"], QP, self.Xn)

    def error(self):
        """The plant error of a step whose warnings moved (``code`` 2), as
        :class:`~mjfuzzy.plants.batch.SingleBatch` reports it; the counters rebased."""
        after = self.proto._warnings[self.bad_idx].astype(np.int64)
        text = self.proto.warning_message(self.wlast, after)
        self.wlast[:] = after
        return text

    def finish(self, x) -> None:
        """The plant's ``state`` after the run: its last state read (``x``)."""
        self.proto.state = np.array(x, float)


class FusedController:
    """A rule base and a :class:`~mjfuzzy.ts.placement.PolePlacer` as the arguments of
    :func:`control_step`, with its per-row work arrays for up to E rows; a context manager
    (it owns the threads that split big batches)."""

    def __init__(self, rules, placer, E: int):
        # the same refusals (numba, placer, membership functions), and its rule arrays
        cr = kernels.CompiledController(rules, placer).rules
        self.placer = placer
        r, n, m = rules.n_rules, placer.n_states, placer.n_inputs
        single = m == 1
        self.rule_args = (cr.premises, cr.code, cr.par, cr.flips, cr.n_sets, cr.index,
                          float(WEIGHT_FLOOR))
        coeffs = placer._coeffs if single else np.zeros((r, n + 1))
        F = np.zeros((r, 1, n), complex) if single else placer._F.astype(np.complex128)
        refine = -1.0 if placer.refine_cond is None else placer.refine_cond
        self.placer_args = (coeffs, placer.poles, F, placer.cond_max, refine,
                            placer.verify_cond)
        self._sizes = (r, n, m)
        self._work(E)
        self.tiny = float(np.finfo(float).tiny)
        self._seed = None
        threads = min(cpu_threads(), 8)
        self._pool = ThreadPoolExecutor(threads - 1) if threads > 1 and E >= PARALLEL_ROWS \
            else None
        self._threads = threads

    def _work(self, E: int) -> None:
        """The per-row work arrays (row j of the rows a call is given) for up to E rows."""
        r, n, m = self._sizes
        self.vanished = np.zeros(E, np.bool_)
        self.Kraw = np.zeros((E, r, m, n))
        self.ok = np.zeros((E, r), np.bool_)
        self.cond = np.zeros((E, r))
        self.fallback = np.zeros((E, r), np.bool_)
        self.flags = np.zeros(E, np.int64)
        self.bad = np.zeros(E, np.bool_)
        self.out_of = np.zeros(E, np.bool_)
        self.bad_text = {}

    def lane(self, E: int) -> FusedController:
        """The same controller (rule base, placer, seed gains) with work arrays of its own
        for up to E rows and no threads of its own: one lane of a batch
        (:func:`~mjfuzzy.loop.lockstep.run_lockstep`), run on a thread of the caller's."""
        other = copy.copy(self)
        other._work(E)
        other._pool, other._threads = None, 1
        return other

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.shutdown()

    def seed(self, A, B, K, ok) -> None:
        """The numpy placer's gains of the initial estimates (the loop's setup computes
        them): step 0's fallbacks reuse them instead of placing the same systems again."""
        self._seed = (A.copy(), B.copy(), K.copy(), ok.copy())

    def bind(self, Y, A, B, Kprev, lo, hi, limited, S) -> None:
        """The arrays of a run (the same objects every step): :meth:`control` passes them
        without rebuilding its argument list."""
        self._args = (Y, A, B, Kprev, lo, hi, limited, *self.rule_args, *self.placer_args,
                      S["alpha"], S["K"], S["u"], S["u_cmd"], S["placed"], self.vanished,
                      self.Kraw, self.ok, self.cond, self.fallback, self.flags)
        self._bound = (Y, A, B, Kprev, lo, hi, limited, S)

    def bind_estimator(self, adapt, Y, A, B, Kprev, D, bounds, S) -> None:
        """The same for :func:`estimate_step` (``estimate_args``)."""
        self.estimate_args = (adapt, Y, A, B, Kprev, D, self.tiny, bounds, S["alpha"],
                              S["u"], S["K"], S["x"], S["y"], S["x_hat"], S["e"], S["eps"],
                              S["delta"], S["excited"], S["A_hat"], S["B_hat"], self.bad,
                              self.out_of)

    def control(self, k, rows) -> bool:
        """:func:`control_step` on ``rows`` with the arrays of :meth:`bind`, split in
        contiguous parts across threads where there are many (each part writes its own
        rows: the results do not depend on the split)."""
        if self._pool is None or len(rows) < PARALLEL_ROWS:
            return control_step(k, rows, *self._args)
        Y, A, B, Kprev, lo, hi, limited, S = self._bound
        tail = (S["alpha"], S["K"], S["u"], S["u_cmd"], S["placed"])
        nr, parts = len(rows), self._threads
        cuts = [nr * t // parts for t in range(parts + 1)]

        def part(a, b):
            return control_step(k, rows[a:b], Y, A, B, Kprev, lo, hi, limited,
                                *self.rule_args, *self.placer_args, *tail, self.vanished[a:b],
                                self.Kraw[a:b], self.ok[a:b], self.cond[a:b],
                                self.fallback[a:b], self.flags[a:b])
        # the first part on this thread: a worker's wake-up costs ~100 us on a VM
        futures = [self._pool.submit(part, cuts[t], cuts[t + 1]) for t in range(1, parts)]
        rare = part(cuts[0], cuts[1])
        return any([f.result() for f in futures]) or rare

    def finish(self, k, rows, A, B, S) -> None:
        """The rows :func:`control_step` flagged NEEDS_NUMPY: the numpy placer's fallback
        and verification (as :class:`~mjfuzzy.ts.kernels.CompiledController` does), then
        their commands. A row whose numpy placement overflows is flagged BAD_COMMAND with
        the error in ``bad_text`` (numpy's loop stops it as an overflow too)."""
        js = np.nonzero(self.flags[:len(rows)] == NEEDS_NUMPY)[0]
        try:
            self._finish(k, rows, js, A, B, S)
        except FloatingPointError:  # numpy overflowed: the rows one by one, as numpy's loop
            for j in js:
                try:
                    self._finish(k, rows, js[js == j], A, B, S)
                except FloatingPointError as exc:
                    self.flags[j] = BAD_COMMAND
                    self.bad_text[j] = str(exc)
            js = js[self.flags[js] != BAD_COMMAND]
        self.command(k, rows, js)

    def command(self, k, rows, js) -> None:
        """The PDC command of the rows ``js`` of ``rows`` (after :meth:`finish`)."""
        Y, A, B, Kprev, lo, hi, limited, S = self._bound
        command_rows(k, rows, js, S["alpha"], self.Kraw, Kprev, self.ok, Y, lo, hi, limited,
                     S["K"], S["u"], S["u_cmd"], self.flags)

    def _finish(self, k, rows, js, A, B, S) -> None:
        e = rows[js]
        Ks, ok, cond = self.Kraw[js], self.ok[js], self.cond[js]
        fb = self.fallback[js]
        if fb.any():
            t, i = np.nonzero(fb)
            if k == 0 and self._seed is not None and \
                    np.array_equal(A[e], self._seed[0][e]) and \
                    np.array_equal(B[e], self._seed[1][e]):
                # the estimates the loop's setup placed with the numpy placer, unchanged:
                # its gains are what _numpy_rows would compute again
                Ks[t, i], ok[t, i] = self._seed[2][e[t], i], self._seed[3][e[t], i]
            else:
                Ks[t, i], ok[t, i] = _numpy_rows(self.placer, A[e], B[e], t, i)
            cond[t, i] = 0.0  # the numpy placer verified them already
        self.placer.verify(A[e], B[e], Ks, ok, cond)
        self.Kraw[js], self.ok[js] = Ks, ok
        S["placed"][k, e] = ok


class MonitorPipe:
    """The stability monitor's eigenvalue part computed during the loop, a chunk of
    finished steps at a time; what is left at the end is computed then. The steps a chunk
    reads are final when it is sent.

    ``background=True``: each chunk goes to a background thread (a compiled call without
    the GIL, the chunks in order, one at a time), which one episode's loop leaves a CPU
    for. ``background=False``: each lane of a batch computes its own episodes' chunks on
    its own thread (:meth:`inline`), where a background thread would take a CPU from the
    physics.

    ``summary=False``: every step (:func:`~mjfuzzy.ts.eigen.lambda_max_steps`);
    :meth:`result` gives rho, norm (E, T, r). ``summary=True``: only the steps the
    summary's numbers depend on (:func:`~mjfuzzy.ts.summary.summary_steps`); :meth:`result`
    gives a :class:`~mjfuzzy.loop.results.PrunedLambda`.

    Use as a context manager.
    """

    def __init__(self, S, T: int, chunk: int | None = None, summary: bool = False,
                 background: bool = True):
        self.S = S
        self.summary = summary
        E, r = S["alpha"].shape[1:]
        self.rho = np.full((T, E, r), np.nan)
        self.nrm = np.full((T, E, r), np.nan)
        if summary:
            self._fn = summary_steps
            self.exact = np.zeros((T, E), np.bool_)
            self.best = np.full((E, 2), -np.inf)
            self.below = np.zeros((T, E, 2), np.bool_)
        else:
            self._fn = lambda_max_steps
        # ~0.5 ms of work a chunk or more: large against a thread hand-off (~0.1 ms), and
        # little left to compute after the last step (the summary's steps cost ~1/4)
        work = 1024 if summary else 256
        self.chunk = chunk or max(8, work // max(E * r * r, 1))
        self.done = 0
        self._all = np.arange(E)
        self._futures = []
        self._parts = []  # the lanes' (appended from their threads: list.append is atomic)
        self.background = background
        self._pool = ThreadPoolExecutor(1) if background and cpu_threads() > 1 else None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.shutdown(wait=True)

    def _run(self, t0, t1, rows=None):
        S = self.S
        rows = self._all if rows is None else rows
        if self.summary:
            return t0, self._fn(S["A_hat"], S["B_hat"], S["K"], S["alpha"], t0, t1, rows,
                                self.rho, self.nrm, self.exact, self.best, self.below)
        return t0, self._fn(S["A_hat"], S["B_hat"], S["K"], t0, t1, rows, self.rho, self.nrm)

    def feed(self, k: int) -> None:
        """Steps before ``k`` are final (background mode)."""
        if self._pool is not None and k - self.done >= self.chunk:
            self._futures.append(self._pool.submit(self._run, self.done, k))
            self.done = k

    def inline(self, rows, done: int, k: int, final: bool = False) -> int:
        """A lane's episodes ``rows``, on the caller's thread: their steps ``done`` <= t <
        ``k`` once they are ``chunk`` or more (any with ``final``); returns the steps done
        since."""
        if k - done >= self.chunk or (final and k > done):
            self._parts.append(self._run(done, k, rows))
            return k
        return done

    def result(self, steps: int):
        """The monitor's eigenvalues after ``steps`` steps (QR failures redone by
        numpy); without the background thread, every lane has called :meth:`inline` up
        to ``steps`` (the last with ``final``)."""
        parts = [f.result() for f in self._futures] + self._parts
        if self.background and steps > self.done:
            parts.append(self._run(self.done, steps))
        rho, nrm = self.rho, self.nrm
        for t0, failed in parts:
            t, e = np.nonzero(failed)
            if t.size:
                S = self.S
                rho[t0 + t, e], nrm[t0 + t, e] = numpy_lambda_max(
                    S["A_hat"][t0 + t, e], S["B_hat"][t0 + t, e], S["K"][t0 + t, e])
        if self.summary:  # (views: read an episode at a time, at its exact steps)
            return PrunedLambda(*(np.moveaxis(a, 0, 1)
                                  for a in (rho, nrm, self.exact, self.below)))
        return episode_first(rho), episode_first(nrm)


@contextlib.contextmanager
def deferred_interrupt():
    """Hold Ctrl-C (SIGINT) until the block ends, then raise it: numba compiles and loads
    its cache inside ctypes callbacks, where a KeyboardInterrupt prints a traceback and is
    lost. Only on the main thread (elsewhere signals are not delivered)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.getsignal(signal.SIGINT)
    if old in (signal.SIG_IGN, None):  # ignored (a worker, nohup), or not Python's
        yield
        return
    got = []
    signal.signal(signal.SIGINT, lambda signum, frame: got.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if got:
        if callable(old) and old is not signal.default_int_handler:
            old(signal.SIGINT, got[0])  # the handler that was there decides
        else:
            raise KeyboardInterrupt


def warm(fc, Y, pipe, single=None) -> None:
    """Compile (or load from the cache) the kernels for the loop's argument types by
    calling them on no rows, with Ctrl-C held (:func:`deferred_interrupt`); the first run
    after an install compiles for ~20 s, later processes load the cache in < 1 s."""
    none = np.zeros(0, np.int64)
    n = Y.shape[1]
    with deferred_interrupt():
        fc.control(0, none)
        fc.command(0, none, none)
        empty = np.zeros((0, n))
        estimate_step(0, none, empty, empty, *fc.estimate_args)
        if pipe is not None:
            pipe._run(0, 0)
        if single is not None:  # a moved warning counter returns at once (code 2)
            args = list(single.args)
            args[9] = single.wlast + 1
            mujoco_estimate_step(0, *args, none, *fc.estimate_args)
