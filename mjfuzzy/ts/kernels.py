"""The controller's per-step math compiled with numba: the same equations as the numpy
functions of this package, for all running episodes in one call.

Why: one episode's step is ~60 small numpy calls (1-2 µs of dispatch each) around a few
hundred floating-point operations on 2x2 and 4x4 matrices; the physics of a step costs
less than that dispatch (``python benchmarks/batch.py``). A compiled loop removes it.

What is compiled: the membership degrees and normalized weights (eqs. 4-5; Gaussian,
sigmoid, sigmoid band, triangular, trapezoidal sets and their complements), per-rule pole
placement (eq. 7: Ackermann for m = 1, the parametric eigenstructure assignment for
m > 1, with the same condition-number test), the PDC law with saturation (eq. 8) and the
estimator step (eqs. 12-15). A system that needs more (the placer's greedy refinement of
an ill-conditioned eigenvector matrix, an exactly singular A - lambda I) is flagged and
placed by the numpy :class:`~mjfuzzy.ts.placement.PolePlacer` instead, so the results
follow the same rules. Small linear systems are solved by Gaussian elimination with
partial pivoting here (LAPACK's call overhead is larger than the work at n = 4), so the
results equal the numpy path's to round-off, not bit for bit (``tests/test_kernels.py``).
numba does not raise on overflow: a non-finite result from finite inputs is reported
as an overflow by the caller.

Compiled on first use with ``cache=True`` (the compile time is printed by
``python benchmarks/batch.py``; later processes load the cache).
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import ConfigError
from .fuzzy import WEIGHT_FLOOR
from .membership import Complement, Gaussian, Sigmoid, SigmoidBand, Trapezoidal, Triangular
from .placement import PolePlacer

try:  # numba is a dependency, but the numpy path must work without it
    import numba
except ImportError:  # pragma: no cover
    numba = None

__all__ = ["available", "CompiledRules", "CompiledController"]

_CODES = {Gaussian: 0, Sigmoid: 1, SigmoidBand: 2, Triangular: 3, Trapezoidal: 4}


def available() -> bool:
    """Whether numba is installed."""
    return numba is not None


def cpu_threads() -> int:
    """CPUs this process may run on (the compiled engine's thread splits)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


def _encode(mf):
    """(code, params[4], complements) of a membership function, or None if not compiled."""
    flips = 0
    while isinstance(mf, Complement):
        mf, flips = mf.of, flips + 1
    code = _CODES.get(type(mf))
    if code is None:
        return None
    if code == 0:
        p = (mf.center, mf.sigma, 0.0, 0.0)
    elif code == 1:
        p = (mf.center, mf.slope, 0.0, 0.0)
    elif code == 2:
        p = (mf.low, mf.high, mf.slope, 0.0)
    elif code == 3:
        p = (mf.a, mf.b, mf.c, 0.0)
    else:
        p = (mf.a, mf.b, mf.c, mf.d)
    return code, p, flips


class CompiledRules:
    """A :class:`~mjfuzzy.ts.fuzzy.RuleBase` as arrays for the kernels."""

    def __init__(self, rules):
        P = len(rules.premises)
        S = max(len(s) for s in rules.sets)
        self.premises = np.asarray(rules.premises, np.int64)
        self.code = np.zeros((P, S), np.int64)
        self.par = np.zeros((P, S, 4))
        self.flips = np.zeros((P, S), np.int64)
        self.n_sets = np.asarray([len(s) for s in rules.sets], np.int64)
        for j, sets in enumerate(rules.sets):
            for s, fs in enumerate(sets):
                enc = _encode(fs.mf)
                if enc is None:
                    raise ConfigError(f"membership function {type(fs.mf).__name__} has no "
                                      "compiled version; use engine='numpy'")
                self.code[j, s], self.par[j, s], self.flips[j, s] = enc[0], enc[1], enc[2]
        self.index = np.asarray(rules._index, np.int64)


if numba is not None:
    # error_model="numpy": IEEE results (inf, NaN) instead of ZeroDivisionError, as numpy.
    _jit = numba.njit(cache=True, nogil=True, error_model="numpy")

    @_jit
    def _sig(s):
        return 0.5 * (1.0 + np.tanh(0.5 * s))

    @_jit
    def _mf(code, p, z):
        if code == 0:
            d = (z - p[0]) / p[1]
            return np.exp(-0.5 * d * d)
        if code == 1:
            return _sig(p[1] * (z - p[0]))
        if code == 2:
            return _sig(p[2] * (z - p[0])) * (1.0 - _sig(p[2] * (z - p[1])))
        if code == 3:
            up = (z - p[0]) / (p[1] - p[0]) if p[1] > p[0] else 1.0
            down = (p[2] - z) / (p[2] - p[1]) if p[2] > p[1] else 1.0
            return min(max(min(up, down), 0.0), 1.0)
        up = (z - p[0]) / (p[1] - p[0]) if p[1] > p[0] else 1.0
        down = (p[3] - z) / (p[3] - p[2]) if p[3] > p[2] else 1.0
        if not np.isfinite(up):
            up = 1.0
        if not np.isfinite(down):
            down = 1.0
        return min(max(min(up, down), 0.0), 1.0)

    @_jit
    def alpha_row(y, premises, code, par, flips, n_sets, index, floor, mu, alpha):
        """Normalized weights of one measured state ``y`` into ``alpha`` (eqs. 4-5);
        True where they all vanished (alpha set uniform). ``mu``: (P, S) work array."""
        r, P = index.shape
        for j in range(P):
            z = y[premises[j]]
            for s in range(n_sets[j]):
                v = _mf(code[j, s], par[j, s], z)
                for _ in range(flips[j, s]):
                    v = 1.0 - v
                mu[j, s] = v
        tot = 0.0
        for i in range(r):
            w = mu[0, index[i, 0]]
            for j in range(1, P):
                w = w * mu[j, index[i, j]]
            alpha[i] = w
            tot += w
        if tot <= floor:
            for i in range(r):
                alpha[i] = 1.0 / r
            return True
        for i in range(r):
            alpha[i] = alpha[i] / tot
        return False

    @_jit
    def _alpha(Y, premises, code, par, flips, n_sets, index, floor, alpha, vanished):
        mu = np.empty((premises.shape[0], code.shape[1]))
        for e in range(Y.shape[0]):
            vanished[e] = alpha_row(Y[e], premises, code, par, flips, n_sets, index, floor,
                                    mu, alpha[e])

    @_jit
    def _pivot(a, c):
        """Row of the largest |a[i, c]|, i >= c (partial pivoting); -1 if it is 0 or not
        finite (singular)."""
        piv, best = c, abs(a[c, c])
        for i in range(c + 1, a.shape[0]):
            if abs(a[i, c]) > best:
                piv, best = i, abs(a[i, c])
        return piv if best > 0.0 and np.isfinite(best) else -1

    @_jit
    def _inverse(M, out):
        """Gauss-Jordan inverse with partial pivoting; False if singular or non-finite."""
        n = M.shape[0]
        a = M.copy()
        for i in range(n):
            for j in range(n):
                out[i, j] = 1.0 if i == j else 0.0
        for c in range(n):
            piv = _pivot(a, c)
            if piv < 0:
                return False
            if piv != c:
                for j in range(n):
                    a[c, j], a[piv, j] = a[piv, j], a[c, j]
                    out[c, j], out[piv, j] = out[piv, j], out[c, j]
            d = a[c, c]
            for j in range(n):
                a[c, j] = a[c, j] / d
                out[c, j] = out[c, j] / d
            for i in range(n):
                if i != c:
                    f = a[i, c]
                    if f != 0:
                        for j in range(n):
                            a[i, j] = a[i, j] - f * a[c, j]
                            out[i, j] = out[i, j] - f * out[c, j]
        return True

    @_jit
    def _norm1(M):
        best = 0.0
        for j in range(M.shape[1]):
            s = 0.0
            for i in range(M.shape[0]):
                s += abs(M[i, j])
            if s > best:
                best = s
        return best

    @_jit
    def ackermann_sys(A, B, coeffs, cond_max, K, C, Ci, P, T):
        """Ackermann's formula for one single-input system into ``K`` (1, n) (eq. 7);
        (ok, cond of the controllability matrix). C, Ci, P, T: (n, n) work arrays."""
        n = A.shape[0]
        for row in range(n):
            C[row, 0] = B[row, 0]
        for c in range(1, n):
            for row in range(n):
                s = 0.0
                for q in range(n):
                    s += A[row, q] * C[q, c - 1]
                C[row, c] = s
        good = _inverse(C, Ci)
        cond = _norm1(C) * _norm1(Ci) if good else np.inf
        ok = good and cond < cond_max
        if not ok:
            for c in range(n):
                K[0, c] = 0.0
            return ok, cond
        for row in range(n):  # P = A + c1 I, then P = P A + ck I
            for c in range(n):
                P[row, c] = A[row, c] + (coeffs[1] if row == c else 0.0)
        for k in range(2, n + 1):
            for row in range(n):
                for c in range(n):
                    s = 0.0
                    for q in range(n):
                        s += P[row, q] * A[q, c]
                    T[row, c] = s + (coeffs[k] if row == c else 0.0)
            P[:, :] = T
        for c in range(n):
            s = 0.0
            for q in range(n):
                s += Ci[n - 1, q] * P[q, c]
            K[0, c] = s
        return ok, cond

    @_jit
    def _ackermann(A, B, coeffs, cond_max, K, ok, condout):
        E, r, n, _ = A.shape
        C, Ci, P, T = np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
        for e in range(E):
            for i in range(r):
                ok[e, i], condout[e, i] = ackermann_sys(A[e, i], B[e, i], coeffs[i], cond_max,
                                                        K[e, i], C, Ci, P, T)

    @_jit
    def _solve(M, b, x):
        """x = M^-1 b by elimination with partial pivoting (complex); False if singular."""
        n = M.shape[0]
        a = M.copy()
        y = b.copy()
        for c in range(n):
            piv = _pivot(a, c)
            if piv < 0:
                return False
            if piv != c:
                for j in range(n):
                    a[c, j], a[piv, j] = a[piv, j], a[c, j]
                y[c], y[piv] = y[piv], y[c]
            for i in range(c + 1, n):
                f = a[i, c] / a[c, c]
                if f != 0:
                    for j in range(c, n):
                        a[i, j] = a[i, j] - f * a[c, j]
                    y[i] = y[i] - f * y[c]
        for i in range(n - 1, -1, -1):
            s = y[i]
            for j in range(i + 1, n):
                s = s - a[i, j] * x[j]
            x[i] = s / a[i, i]
        return True

    @_jit
    def _same_column(F, a, b):
        for q in range(F.shape[0]):
            if F[q, a] != F[q, b]:
                return False
        return True

    @_jit
    def parametric_sys(A, B, lam, F, cond_max, refine_cond, K, M, rhs, v, V, Vi):
        """Parametric eigenstructure assignment for one system into ``K`` (m, n) (eq. 7);
        (ok, fallback, cond): ``fallback`` where the numpy placer must decide (a singular
        A - lambda I or V, or V worse conditioned than ``refine_cond``). M, V, Vi: (n, n),
        rhs, v: (n,) complex work arrays."""
        n, m = B.shape
        for j in range(n):
            if j > 0 and lam[j].imag != 0.0 and lam[j] == np.conj(lam[j - 1]) \
                    and _same_column(F, j - 1, j):
                # the pole's conjugate with the same parameter: the same system conjugated,
                # whose elimination (pivots by |a|) gives the conjugate bit for bit
                for row in range(n):
                    V[row, j] = np.conj(V[row, j - 1])
                continue
            for row in range(n):
                for c in range(n):
                    M[row, c] = A[row, c] - (lam[j] if row == c else 0.0)
                s = 0.0
                for q in range(m):
                    s += B[row, q] * F[q, j]
                rhs[row] = s
            if not _solve(M, rhs, v):
                return False, True, 0.0
            for row in range(n):
                V[row, j] = v[row]
        if not _inverse(V, Vi):
            return False, True, 0.0
        cond = _norm1(V) * _norm1(Vi)
        if refine_cond > 0 and not (cond < refine_cond):
            return False, True, cond
        ok = cond < cond_max
        for q in range(m):
            for c in range(n):
                s = 0j
                for j in range(n):
                    s += F[q, j] * Vi[j, c]
                K[q, c] = s.real if ok else 0.0
        return ok, False, cond

    @_jit
    def _parametric(A, B, lam, F, cond_max, refine_cond, K, ok, fallback, condout):
        E, r, n, _ = A.shape
        M = np.empty((n, n), np.complex128)
        rhs = np.empty(n, np.complex128)
        v = np.empty(n, np.complex128)
        V = np.empty((n, n), np.complex128)
        Vi = np.empty((n, n), np.complex128)
        for e in range(E):
            for i in range(r):
                good, fallback[e, i], cond = parametric_sys(A[e, i], B[e, i], lam[i], F[i],
                                                            cond_max, refine_cond, K[e, i], M,
                                                            rhs, v, V, Vi)
                if not fallback[e, i]:
                    ok[e, i], condout[e, i] = good, cond
                elif cond > 0.0:
                    condout[e, i] = cond

    @_jit
    def pdc_row(alpha, K, Kprev, ok, y, lo, hi, limited, Kout, u):
        """The PDC law for one episode (eq. 8) into ``u``, clipped to [lo, hi] where
        ``limited``; ``Kout``: K_i, or the previous K_i where placement failed."""
        r, m, n = K.shape
        for i in range(r):
            src = K if ok[i] else Kprev
            for q in range(m):
                for c in range(n):
                    Kout[i, q, c] = src[i, q, c]
        for q in range(m):
            s = 0.0
            for c in range(n):
                kb = 0.0
                for i in range(r):
                    kb += alpha[i] * Kout[i, q, c]
                s += kb * y[c]
            v = -s
            if limited:
                v = min(max(v, lo[q]), hi[q])
            u[q] = v

    @_jit
    def _pdc(alpha, K, Kprev, ok, Y, lo, hi, limited, Kout, U):
        for e in range(K.shape[0]):
            pdc_row(alpha[e], K[e], Kprev[e], ok[e], Y[e], lo[e], hi[e], limited, Kout[e],
                    U[e])

    @_jit
    def estimate_row(alpha, A, B, y, u, yn, delta, tiny, xh, err, An, Bn):
        """The estimator for one episode (eqs. 12-15): x_hat, e into ``xh``, ``err``, the
        updated estimates into ``An``, ``Bn`` (which may be ``A``, ``B``); (eps, excited)."""
        r, n, _ = A.shape
        m = B.shape[2]
        for row in range(n):  # the association of numpy's alpha @ (A @ x + B @ u)
            s = 0.0
            for i in range(r):
                ta = 0.0
                for c in range(n):
                    ta += A[i, row, c] * y[c]
                tb = 0.0
                for q in range(m):
                    tb += B[i, row, q] * u[q]
                s += alpha[i] * (ta + tb)
            xh[row] = s
            err[row] = s - yn[row]
        a2 = 0.0
        for i in range(r):
            a2 += alpha[i] * alpha[i]
        xx = 0.0
        for c in range(n):
            xx += y[c] * y[c]
        uu = 0.0
        for q in range(m):
            uu += u[q] * u[q]
        den = a2 * (xx + uu)
        exc = den > tiny
        eps = delta / den if exc else 0.0
        for i in range(r):
            g = eps * alpha[i]
            for row in range(n):
                for c in range(n):
                    An[i, row, c] = A[i, row, c] - g * (err[row] * y[c])
                for q in range(m):
                    Bn[i, row, q] = B[i, row, q] - g * (err[row] * u[q])
        return eps, exc

    @_jit
    def _estimate(alpha, A, B, Y, U, Yn, delta, tiny, xh, err, eps, exc, An, Bn):
        for e in range(A.shape[0]):
            eps[e], exc[e] = estimate_row(alpha[e], A[e], B[e], Y[e], U[e], Yn[e], delta[e],
                                          tiny, xh[e], err[e], An[e], Bn[e])


class CompiledController:
    """The compiled twin of one controller configuration (rule base + placer).

    Raises
    ------
    ConfigError
        numba is missing, or the rule base or placer has no compiled version.
    """

    def __init__(self, rules, placer):

        if numba is None:
            raise ConfigError("engine='numba' needs numba (pip install numba)")
        if type(placer) is not PolePlacer:
            raise ConfigError("engine='numba' compiles mjfuzzy's PolePlacer only; use "
                              "engine='numpy' with another placer")
        self.rules = CompiledRules(rules)
        self.placer = placer
        self.floor = float(WEIGHT_FLOOR)
        self.tiny = float(np.finfo(float).tiny)

    def controller(self, Y, A, B, Kprev, umax, limited):
        """alpha, vanished, K (previous gain where placement failed), ok, U."""
        # one C-contiguous layout: one compiled signature per kernel
        Y, A, B, Kprev, umax = (np.ascontiguousarray(a, dtype=float)
                                for a in (Y, A, B, Kprev, umax))
        E = Y.shape[0]
        r, n, m = A.shape[1], A.shape[2], B.shape[3]
        cr = self.rules
        alpha = np.empty((E, r))
        vanished = np.empty(E, np.bool_)
        _alpha(Y, cr.premises, cr.code, cr.par, cr.flips, cr.n_sets, cr.index, self.floor,
               alpha, vanished)
        K = np.empty((E, r, m, n))
        ok = np.zeros((E, r), np.bool_)
        cond = np.zeros((E, r))
        pl = self.placer
        if m == 1:
            _ackermann(A, B, pl._coeffs, pl.cond_max, K, ok, cond)
        else:
            fallback = np.zeros((E, r), np.bool_)
            _parametric(A, B, pl.poles, pl._F.astype(np.complex128), pl.cond_max,
                        -1.0 if pl.refine_cond is None else pl.refine_cond, K, ok, fallback,
                        cond)
            if fallback.any():
                e, i = np.nonzero(fallback)
                K[e, i], ok[e, i] = _numpy_rows(pl, A, B, e, i)
                cond[e, i] = 0.0  # the numpy placer verified them already
        pl.verify(A, B, K, ok, cond)  # the same check as the numpy engine
        Kout = np.empty_like(K)
        U = np.empty((E, m))
        _pdc(alpha, K, Kprev, ok, Y, -umax, umax, limited, Kout, U)
        return alpha, vanished, Kout, ok, U

    def estimator(self, alpha, A, B, Y, U, Yn, delta):
        """x_hat, e, eps, excited, A_next, B_next (eqs. 12-15)."""
        alpha, A, B, Y, U, Yn = (np.ascontiguousarray(a, dtype=float)
                                 for a in (alpha, A, B, Y, U, Yn))
        E, n = A.shape[0], A.shape[2]
        xh, err = np.empty((E, n)), np.empty((E, n))
        eps, exc = np.empty(E), np.empty(E, np.bool_)
        An, Bn = np.empty_like(A), np.empty_like(B)
        _estimate(alpha, A, B, Y, U, Yn, np.array(delta, dtype=float), self.tiny,
                  xh, err, eps, exc, An, Bn)
        return xh, err, eps, exc, An, Bn


def _numpy_rows(placer, A, B, e, i):
    """The numpy placer on single systems (episode e, rule i) of the stacks: one call on
    the episodes concerned (each system is placed on its own, so the results are those of
    separate calls)."""
    eu, back = np.unique(e, return_inverse=True)
    K1, ok1 = placer.gains(A[eu], B[eu])
    return K1[back, i], ok1[back, i]
