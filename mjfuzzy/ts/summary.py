"""The summary monitor compiled: eq. 22 from cheap bounds on the spectral radius and
2-norm of G_ij, the exact ones (:mod:`mjfuzzy.ts.eigen`) computed only at the steps the
summary's numbers depend on; and the Lyapunov function of eqs. 16-21 summarized per
episode without its per-step arrays.

The summary keeps, of eq. 22's ``sum_i alpha_i lambda_i,max`` per step, only whether it
is < 1 and its maximum over the episode (:func:`~mjfuzzy.loop.results.monitor_summary`).
A step whose bounds put the sum clearly below 1 (or clearly at or above it), and whose
upper bound is clearly below the largest exact sum met so far in the episode, cannot
change either number, so it is counted from its bounds and not computed. Every other step
-- ambiguous, a new maximum candidate, non-finite -- is computed exactly by the same
routine as the full monitor, so the summary's numbers are the full monitor's, bit for bit,
as long as no computed eigenvalue is off its matrix's true one by more than the margin
below (``MARGIN`` of the bound plus ``ABS_MARGIN`` of ||G||_F: eigenvalues with a
condition number under ~1e6; a Jordan block is tested). In the arm's batch ~2-3% of the
steps are computed exactly, and the bounds cost ~1/10 of an exact radius
(``python benchmarks/batch.py``).

Bounds, for an n x n G (in exact arithmetic; each normalized square's Frobenius norm is
raised by ``4 n eps`` against rounding, so a product that cancels to 0 cannot make a
bound 0):

* ``||G||_2 <= min(||G||_F, sqrt(||G||_1 ||G||_inf))``; ``||G||_2 >=`` the largest row or
  column 2-norm;
* ``rho(G) <= ||G^N||_F^(1/N)`` for N = 2^7, from repeated normalized squaring
  (P_0 = G / f_0, P_{k+1} = P_k^2 / f_{k+1}, f_k = ||P_{k-1}^2||_F: ``||G^N||^(1/N) =
  prod_k f_k^(2^-k)``), which converges to rho as N grows (Gelfand);
* ``rho(G) >= (|tr G^N| / n)^(1/N)`` (|tr G^N| = |sum lambda^N| <= n rho^N), for
  N = 32, 64, 128, the largest taken.
"""

from __future__ import annotations

import numpy as np

from .eigen import _lam_one
from .kernels import numba

__all__ = ["summary_steps", "lyapunov_summary_steps", "MARGIN", "ABS_MARGIN", "SQUARINGS"]

#: Relative margin on a step's bounded sum before it is trusted.
MARGIN = 1e-3
#: Absolute margin, per unit of sum_i alpha_i max_j ||G_ij||_F.
ABS_MARGIN = 1e-8
#: Normalized squarings for the radius bounds (N = 2^SQUARINGS).
SQUARINGS = 7
#: 2^(j / 2^SQUARINGS), j = 0 .. 2^SQUARINGS - 1.
_ROOTS2 = 2.0 ** (np.arange(2 ** SQUARINGS) / 2 ** SQUARINGS)
#: Matrices bounded side by side (SIMD lanes): each one's squarings are a chain of
#: dependent steps, so one matrix alone leaves the CPU waiting (~250 ns a 4x4 alone,
#: ~90 ns each four at a time: ``python benchmarks/batch.py``).
LANES = 4
_EPS = 2.220446049250313e-16



def _make_bounds(N: int):
    """The lane-parallel bounds for n = N (N = 0: any n). With N fixed the compiler
    unrolls the 4x4 products (~2x faster, measured); numba caches each by its name."""

    def bounds(Gl, P, Q, out, buf, ib):
        """out[:, l] = (rho_lo, rho_hi, norm_lo, norm_hi, ||G||_F) of each lane's G
        (Gl (n, n, LANES), finite); P, Q (n, n, LANES), buf (LANES,) with its int64 view
        ib are work arrays. rho's bounds are NaN where a square cancels to 0 (the
        caller computes that G exactly)."""
        n = N if N else Gl.shape[0]
        E = np.zeros(LANES, np.int64)
        top = np.zeros(LANES)
        zero = np.zeros(LANES, np.bool_)
        for ll in range(LANES):  # the norm bounds and ||G||_F
            fro2 = 0.0
            c1 = 0.0
            cinf = 0.0
            big2 = 0.0
            for a in range(n):
                rs = 0.0
                r2 = 0.0
                cs = 0.0
                c2 = 0.0
                for b in range(n):
                    g = Gl[a, b, ll]
                    rs += abs(g)
                    r2 += g * g
                    h = Gl[b, a, ll]
                    cs += abs(h)
                    c2 += h * h
                fro2 += r2
                cinf = max(cinf, rs)
                c1 = max(c1, cs)
                big2 = max(big2, r2, c2)
            fro = np.sqrt(fro2)
            out[4, ll] = fro
            out[2, ll] = np.sqrt(big2)
            out[3, ll] = min(fro, np.sqrt(c1 * cinf))
            top[ll] = cinf
        # G^(2^k) = 2^E_k P_k, each square scaled by a power of 2 taken from the bits
        # of its largest entry (exact: no rounding from the scaling, no overflow, no
        # root until the end)
        for ll in range(LANES):
            buf[ll] = top[ll]
        for ll in range(LANES):
            ex = ((ib[ll] >> 52) & 0x7FF) - 1022
            zero[ll] = top[ll] == 0.0
            ex = 0 if zero[ll] else ex
            E[ll] = ex
            ib[ll] = (1023 - ex) << 52
        for a in range(n):
            for b in range(n):
                for ll in range(LANES):
                    P[a, b, ll] = Gl[a, b, ll] * buf[ll]
        for _k in range(SQUARINGS):
            for ll in range(LANES):
                top[ll] = 0.0
            for a in range(n):
                for b in range(n):
                    for ll in range(LANES):
                        Q[a, b, ll] = P[a, 0, ll] * P[0, b, ll]
                    for c in range(1, n):
                        for ll in range(LANES):
                            Q[a, b, ll] += P[a, c, ll] * P[c, b, ll]
                    for ll in range(LANES):
                        s = abs(Q[a, b, ll])
                        top[ll] = s if s > top[ll] else top[ll]
            for ll in range(LANES):
                buf[ll] = top[ll]
            for ll in range(LANES):
                ex = ((ib[ll] >> 52) & 0x7FF) - 1022
                zero[ll] = zero[ll] or top[ll] == 0.0
                ex = 0 if zero[ll] else ex
                E[ll] = 2 * E[ll] + ex
                ib[ll] = (1023 - ex) << 52
            for a in range(n):
                for b in range(n):
                    for ll in range(LANES):
                        P[a, b, ll] = Q[a, b, ll] * buf[ll]
        for ll in range(LANES):
            f2 = 0.0
            t = 0.0
            for a in range(n):
                t += P[a, a, ll]
                for b in range(n):
                    f2 += P[a, b, ll] * P[a, b, ll]
            # 2^(E / N) ||P||_F^(1/N) and 2^(E / N) (|tr P| / n)^(1/N), N = 2^SQUARINGS
            hi = np.sqrt(f2) + 4.0 * n * _EPS
            lo = abs(t) / n
            for _k in range(SQUARINGS):
                hi = np.sqrt(hi)
                lo = np.sqrt(lo)
            q = E[ll] >> SQUARINGS  # floor division, also for E < 0
            twos = _ROOTS2[E[ll] - (q << SQUARINGS)] * 2.0 ** q
            if out[4, ll] == 0.0:
                out[0, ll] = 0.0
                out[1, ll] = 0.0
            elif zero[ll]:
                out[0, ll] = np.nan
                out[1, ll] = np.nan
            else:
                out[0, ll] = lo * twos
                out[1, ll] = min(hi * twos, out[3, ll])

    bounds.__name__ = bounds.__qualname__ = f"_bounds_n{N}"
    return numba.njit(cache=True, nogil=True, error_model="numpy")(bounds)


if numba is not None:
    _bounds4 = _make_bounds(4)
    _bounds_any = _make_bounds(0)

    @numba.njit(cache=True, nogil=True, error_model="numpy")
    def summary_steps(A_s, B_s, K_s, alpha_s, t0, t1, rows, rho, nrm, exact, best, below):
        """The summary monitor's steps t0 <= t < t1 of the episodes ``rows`` on the loop's
        time-first arrays (A_s (T+1, E, r, n, n), B_s (T+1, E, r, n, m), K_s, alpha_s (T,
        E, ...)). Each episode's numbers depend on its own steps only, taken in order, so
        they do not depend on how the steps and episodes are split into calls.

        Where a step is computed exactly, ``rho[t, e]``, ``nrm[t, e]`` (r,) get its
        lambda_i,max (as :func:`~mjfuzzy.ts.eigen.lambda_max_steps`) and
        ``exact[t, e]`` is set; ``best[e]`` (2,) is the largest exact sum of eq. 22 so
        far (radius, norm); elsewhere ``below[t, e]`` (2,) is set where the bounds put
        the sum below 1. Returns the (t1 - t0, E) mask of failed QR iterations
        (exact steps, NaN: the caller redoes them with numpy)."""
        E, r, n = A_s.shape[1], A_s.shape[2], A_s.shape[3]
        m = B_s.shape[4]
        G, W, S = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
        v, wr, wi, d, off = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        Gl, P, Q = np.zeros((n, n, LANES)), np.empty((n, n, LANES)), np.empty((n, n, LANES))
        out = np.empty((5, LANES))
        buf = np.empty(LANES)
        ib = buf.view(np.int64)
        sums = np.empty(5)
        lam = np.empty((r, 5))
        which = np.empty(LANES, np.int64)
        failed = np.zeros((t1 - t0, E), np.bool_)
        for t in range(t0, t1):
            for e in rows:
                A, B, K, al = A_s[t, e], B_s[t, e], K_s[t, e], alpha_s[t, e]
                fine = True
                for i in range(r):
                    fine = fine and np.isfinite(al[i])
                    for c in range(5):
                        lam[i, c] = 0.0
                # the r^2 matrices G_ij, LANES at a time (the last group padded with 0)
                for g0 in range(0, r * r, LANES):
                    if not fine:
                        break
                    for ll in range(LANES):
                        p = g0 + ll
                        which[ll] = p // r if p < r * r else -1
                        if p >= r * r:
                            for a in range(n):
                                for b in range(n):
                                    Gl[a, b, ll] = 0.0
                            continue
                        i, j = p // r, p % r
                        for a in range(n):
                            for b in range(n):
                                s = 0.0
                                for q in range(m):
                                    s += B[i, a, q] * K[j, q, b]
                                g = A[i, a, b] - s
                                Gl[a, b, ll] = g
                                fine = fine and np.isfinite(g)
                    if not fine:
                        break
                    if n == 4:
                        _bounds4(Gl, P, Q, out, buf, ib)
                    else:
                        _bounds_any(Gl, P, Q, out, buf, ib)
                    for ll in range(LANES):
                        i = which[ll]
                        if i >= 0:
                            for c in range(5):
                                lam[i, c] = max(lam[i, c], out[c, ll])
                need = not fine
                if fine:
                    sums[:] = 0.0
                    for i in range(r):
                        for c in range(5):
                            sums[c] += al[i] * lam[i, c]
                    slack = ABS_MARGIN * sums[4]
                    for w in range(2):  # radius (bounds 0, 1), norm (2, 3)
                        lo = sums[2 * w] * (1.0 - MARGIN) - slack
                        hi = sums[2 * w + 1] * (1.0 + MARGIN) + slack
                        if (lo < 1.0 <= hi) or hi >= best[e, w] or not np.isfinite(hi):
                            need = True
                    if not need:
                        for w in range(2):
                            if sums[2 * w + 1] * (1.0 + MARGIN) + slack < 1.0:
                                below[t, e, w] = True
                if need:
                    exact[t, e] = True
                    fail = _lam_one(A, B, K, rho[t, e], nrm[t, e], G, W, S, v, wr, wi, d,
                                    off)
                    failed[t - t0, e] = fail
                    if not fail:
                        sr = 0.0
                        sn = 0.0
                        for i in range(r):
                            sr += al[i] * rho[t, e, i]
                            sn += al[i] * nrm[t, e, i]
                        if sr > best[e, 0]:  # NaN compares False: best stays
                            best[e, 0] = sr
                        if sn > best[e, 1]:
                            best[e, 1] = sn
        return failed

    @numba.njit(cache=True, nogil=True, error_model="numpy")
    def _pairwise(a, n):
        """numpy's sum of a[:n] (``add.reduce`` on a contiguous run: 8 accumulators from 8
        elements on, then the rest in turn), so that the result has numpy's bits."""
        if n < 8:
            res = 0.0
            for i in range(n):
                res += a[i]
            return res
        r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
        i = 8
        while i + 8 <= n:
            r0 += a[i]
            r1 += a[i + 1]
            r2 += a[i + 2]
            r3 += a[i + 3]
            r4 += a[i + 4]
            r5 += a[i + 5]
            r6 += a[i + 6]
            r7 += a[i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[i]
            i += 1
        return res

    @numba.njit(cache=True, nogil=True, error_model="numpy")
    def lyapunov_summary_steps(x_s, Ah_s, Bh_s, At, Bt, first, version, taken, out):
        """Per episode e, ``out[e] = (V_first, V_last, V23_increase_steps)`` of
        :func:`~mjfuzzy.loop.results.lyapunov_summary`, from the loop's time-first arrays
        (x_s (T+1, E, n), Ah_s (T+1, E, r, n, n), Bh_s (T+1, E, r, n, m)) and the true
        models ``At[first[e] + version[t, e]]``, ``Bt[...]`` (the episode's parameter
        versions stacked): V1, V2, V3 as :func:`~mjfuzzy.ts.stability.lyapunov_terms`
        computes them, bit for bit (the same sums in the same order), over t <=
        taken[e]."""
        T1, E, r, n = Ah_s.shape[0], Ah_s.shape[1], Ah_s.shape[2], Ah_s.shape[3]
        m = Bh_s.shape[4]
        na, nb = r * n * n, r * n * m
        da, db, dx = np.empty(na), np.empty(nb), np.empty(n)
        prev = np.empty(E)
        count = np.zeros(E)
        top = 0
        for e in range(E):
            top = max(top, taken[e])
        for t in range(min(top + 1, T1)):
            for e in range(E):
                if t > taken[e]:
                    continue
                Ah, Bh, x = Ah_s[t, e], Bh_s[t, e], x_s[t, e]
                v = first[e] + version[t, e]
                Atr, Btr = At[v], Bt[v]
                p = 0
                for i in range(r):
                    for a in range(n):
                        for b in range(n):
                            d = Ah[i, a, b] - Atr[i, a, b]
                            da[p] = d * d
                            p += 1
                p = 0
                for i in range(r):
                    for a in range(n):
                        for q in range(m):
                            d = Bh[i, a, q] - Btr[i, a, q]
                            db[p] = d * d
                            p += 1
                for a in range(n):
                    dx[a] = x[a] * x[a]
                V1 = np.sqrt(_pairwise(dx, n))
                V2 = _pairwise(da, na)
                V3 = _pairwise(db, nb)
                V23 = V2 + V3
                if t == 0:
                    out[e, 0] = V1 + V2 + V3
                elif V23 - prev[e] > 1e-12 * (1.0 + abs(prev[e])):
                    count[e] += 1.0
                prev[e] = V23
                if t == taken[e]:
                    out[e, 1] = V1 + V2 + V3
        for e in range(E):
            out[e, 2] = count[e]


def bounds(M):
    """(rho_lo, rho_hi, norm_lo, norm_hi) of each matrix of a stack (..., n, n), as the
    summary monitor bounds them (tests, benchmarks); NaN radius bounds where a square
    cancelled to 0."""
    M = np.asarray(M, float)
    n = M.shape[-1]
    flat = M.reshape(-1, n, n)
    fn = _bounds4 if n == 4 else _bounds_any
    Gl, P, Q = (np.zeros((n, n, LANES)) for _ in range(3))
    out, buf = np.empty((5, LANES)), np.empty(LANES)
    res = np.empty((len(flat), 4))
    for s in range(0, len(flat), LANES):
        part = flat[s:s + LANES]
        Gl[:] = 0.0
        Gl[..., :len(part)] = np.moveaxis(part, 0, -1)
        fn(Gl, P, Q, out, buf, buf.view(np.int64))
        res[s:s + len(part)] = out[:4, :len(part)].T
    return tuple(res[:, c].reshape(M.shape[:-2]) for c in range(4))
