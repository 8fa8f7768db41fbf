"""Spectral radius and 2-norm of many small matrices, compiled: the stability monitor's
``lambda_i,max`` (eqs. 22, 25) for the compiled engine.

Why by hand: LAPACK's ``dgeev`` costs ~3.3 us on a 4x4 matrix here whether it is called
through numpy or directly from compiled code (balancing, workspace, and the general
driver's bookkeeping dominate at n = 4), and the monitor needs r^2 of them per step:
with the physics at ~25 us per episode-step the monitor cost more than the physics
(``python benchmarks/batch.py``). The algorithms below are LAPACK's own for small
matrices, written for n <= 8 without workspace: balancing by powers of 2 (``dgebal``,
exact), Householder reduction to Hessenberg form (``dgehrd``) and the Francis
double-shift QR iteration (``dlahqr``, as in EISPACK's ``hqr``); the 2-norm as the square
root of the largest eigenvalue of G^T G by cyclic Jacobi rotations (what numpy's
``eigvalsh`` path computes, to round-off). All are backward stable, so the results equal
numpy's to round-off of ||G|| (``tests/test_fast_engine.py``), not bit for bit. Each G is
scaled by a power of 2 first (exact), so neither G^T G nor the iteration overflows or
underflows. A matrix an iteration does not finish in 30 steps per eigenvalue is reported
(NaN) and left to numpy by the caller.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .kernels import cpu_threads, numba
from .stability import closed_loop_matrices, lambda_max

__all__ = ["spectral_radius", "norm2", "lambda_max_compiled", "numpy_lambda_max"]

if numba is not None:
    _jit = numba.njit(cache=True, nogil=True, error_model="numpy")

    @_jit
    def _balance(a):
        """Scale rows and columns of ``a`` (n, n) in place by powers of 2 (exact) until
        each row and column have comparable norms (Parlett-Reinsch, as ``dgebal``'s
        scaling); the eigenvalues are unchanged."""
        n = a.shape[0]
        radix = 2.0
        sqrdx = radix * radix
        done = False
        while not done:
            done = True
            for i in range(n):
                r = 0.0
                c = 0.0
                for j in range(n):
                    if j != i:
                        c += abs(a[j, i])
                        r += abs(a[i, j])
                if c != 0.0 and r != 0.0 and np.isfinite(c) and np.isfinite(r):
                    g = r / radix
                    f = 1.0
                    s = c + r
                    while c < g:
                        f *= radix
                        c *= sqrdx
                    g = r * radix
                    while c > g:
                        f /= radix
                        c /= sqrdx
                    if (c + r) / f < 0.95 * s:
                        done = False
                        g = 1.0 / f
                        for j in range(n):
                            a[i, j] *= g
                        for j in range(n):
                            a[j, i] *= f

    @_jit
    def _hessenberg(a, v):
        """Reduce ``a`` (n, n) in place to upper Hessenberg form by Householder
        reflections (similarity transforms); ``v``: (n,) work array."""
        n = a.shape[0]
        for k in range(n - 2):
            alpha = 0.0
            for i in range(k + 1, n):
                alpha += a[i, k] * a[i, k]
            if alpha == 0.0:
                continue
            alpha = np.sqrt(alpha)
            if a[k + 1, k] > 0:
                alpha = -alpha
            vn = 0.0
            for i in range(n):
                v[i] = 0.0
            v[k + 1] = a[k + 1, k] - alpha
            vn += v[k + 1] * v[k + 1]
            for i in range(k + 2, n):
                v[i] = a[i, k]
                vn += v[i] * v[i]
            if vn == 0.0:
                continue
            # a = H a H with H = I - 2 v v^T / (v^T v)
            for j in range(n):
                s = 0.0
                for i in range(k + 1, n):
                    s += v[i] * a[i, j]
                s = 2.0 * s / vn
                for i in range(k + 1, n):
                    a[i, j] -= s * v[i]
            for i in range(n):
                s = 0.0
                for j in range(k + 1, n):
                    s += a[i, j] * v[j]
                s = 2.0 * s / vn
                for j in range(k + 1, n):
                    a[i, j] -= s * v[j]
            for i in range(k + 2, n):
                a[i, k] = 0.0

    @_jit
    def _sign(a, b):
        return abs(a) if b >= 0.0 else -abs(a)

    @_jit
    def _hqr(a, wr, wi):
        """Eigenvalues of the upper Hessenberg ``a`` (destroyed) into ``wr``, ``wi`` by the
        Francis double-shift QR iteration; False if an eigenvalue took over 30
        iterations."""
        n = a.shape[0]
        anorm = 0.0
        for i in range(n):
            for j in range(max(i - 1, 0), n):
                anorm += abs(a[i, j])
        nn = n - 1
        t = 0.0
        p = q = r = x = y = z = w = 0.0
        while nn >= 0:
            its = 0
            while True:
                l = nn  # noqa: E741 (the algorithm's name)
                while l >= 1:
                    s = abs(a[l - 1, l - 1]) + abs(a[l, l])
                    if s == 0.0:
                        s = anorm
                    if abs(a[l, l - 1]) + s == s:
                        a[l, l - 1] = 0.0
                        break
                    l -= 1  # noqa: E741
                x = a[nn, nn]
                if l == nn:  # one root
                    wr[nn] = x + t
                    wi[nn] = 0.0
                    nn -= 1
                    break
                y = a[nn - 1, nn - 1]
                w = a[nn, nn - 1] * a[nn - 1, nn]
                if l == nn - 1:  # two roots
                    p = 0.5 * (y - x)
                    q = p * p + w
                    z = np.sqrt(abs(q))
                    x += t
                    if q >= 0.0:
                        z = p + _sign(z, p)
                        wr[nn - 1] = wr[nn] = x + z
                        if z != 0.0:
                            wr[nn] = x - w / z
                        wi[nn - 1] = wi[nn] = 0.0
                    else:
                        wr[nn - 1] = wr[nn] = x + p
                        wi[nn - 1] = -z
                        wi[nn] = z
                    nn -= 2
                    break
                if its == 30:
                    return False
                if its == 10 or its == 20:  # exceptional shift
                    t += x
                    for i in range(nn + 1):
                        a[i, i] -= x
                    s = abs(a[nn, nn - 1]) + abs(a[nn - 1, nn - 2])
                    y = x = 0.75 * s
                    w = -0.4375 * s * s
                its += 1
                m = nn - 2
                while m >= l:
                    z = a[m, m]
                    r = x - z
                    s = y - z
                    p = (r * s - w) / a[m + 1, m] + a[m, m + 1]
                    q = a[m + 1, m + 1] - z - r - s
                    r = a[m + 2, m + 1]
                    s = abs(p) + abs(q) + abs(r)
                    p /= s
                    q /= s
                    r /= s
                    if m == l:
                        break
                    u = abs(a[m, m - 1]) * (abs(q) + abs(r))
                    v = abs(p) * (abs(a[m - 1, m - 1]) + abs(z) + abs(a[m + 1, m + 1]))
                    if u + v == v:
                        break
                    m -= 1
                for i in range(m + 2, nn + 1):
                    a[i, i - 2] = 0.0
                    if i != m + 2:
                        a[i, i - 3] = 0.0
                k = m
                while k <= nn - 1:
                    if k != m:
                        p = a[k, k - 1]
                        q = a[k + 1, k - 1]
                        r = 0.0
                        if k != nn - 1:
                            r = a[k + 2, k - 1]
                        x = abs(p) + abs(q) + abs(r)
                        if x != 0.0:
                            p /= x
                            q /= x
                            r /= x
                    s = _sign(np.sqrt(p * p + q * q + r * r), p)
                    if s != 0.0:
                        if k == m:
                            if l != m:
                                a[k, k - 1] = -a[k, k - 1]
                        else:
                            a[k, k - 1] = -s * x
                        p += s
                        x = p / s
                        y = q / s
                        z = r / s
                        q /= p
                        r /= p
                        for j in range(k, nn + 1):
                            p = a[k, j] + q * a[k + 1, j]
                            if k != nn - 1:
                                p += r * a[k + 2, j]
                                a[k + 2, j] -= p * z
                            a[k + 1, j] -= p * y
                            a[k, j] -= p * x
                        mmin = nn if nn < k + 3 else k + 3
                        for i in range(l, mmin + 1):
                            p = x * a[i, k] + y * a[i, k + 1]
                            if k != nn - 1:
                                p += z * a[i, k + 2]
                                a[i, k + 2] -= p * r
                            a[i, k + 1] -= p * q
                            a[i, k] -= p
                    k += 1
        return True

    @_jit
    def _radius(a, v, wr, wi):
        """Spectral radius of ``a`` (destroyed); NaN if the QR iteration failed."""
        n = a.shape[0]
        if n == 1:
            return abs(a[0, 0])
        _balance(a)
        _hessenberg(a, v)
        if not _hqr(a, wr, wi):
            return np.nan
        best = 0.0
        for i in range(n):
            m = np.hypot(wr[i], wi[i])
            if m > best:
                best = m
        return best

    @_jit
    def _sym_max_eig(s, d, e, v):
        """Largest eigenvalue of the symmetric ``s`` (destroyed): Householder reduction to
        tridiagonal form, then the implicit QL iteration with Wilkinson shifts
        (``dsytrd`` + ``dsterf``'s algorithm; Numerical Recipes' tqli). d, e, v: (n,) work
        arrays. NaN if an eigenvalue took over 30 iterations."""
        n = s.shape[0]
        _hessenberg(s, v)  # symmetric in, tridiagonal out
        for i in range(n):
            d[i] = s[i, i]
            e[i] = s[i + 1, i] if i < n - 1 else 0.0
        for l in range(n):  # noqa: E741 (the algorithm's name)
            it = 0
            while True:
                m = l
                while m < n - 1:
                    dd = abs(d[m]) + abs(d[m + 1])
                    if abs(e[m]) + dd == dd:
                        break
                    m += 1
                if m == l:
                    break
                if it == 30:
                    return np.nan
                it += 1
                g = (d[l + 1] - d[l]) / (2.0 * e[l])
                r = np.hypot(g, 1.0)
                g = d[m] - d[l] + e[l] / (g + _sign(r, g))
                sn = 1.0
                c = 1.0
                p = 0.0
                i = m - 1
                underflow = False
                while i >= l:
                    f = sn * e[i]
                    b = c * e[i]
                    r = np.hypot(f, g)
                    e[i + 1] = r
                    if r == 0.0:
                        d[i + 1] -= p
                        e[m] = 0.0
                        underflow = True
                        break
                    sn = f / r
                    c = g / r
                    g = d[i + 1] - p
                    r = (d[i] - g) * sn + 2.0 * c * b
                    p = sn * r
                    d[i + 1] = g + p
                    g = c * r - b
                    i -= 1
                if underflow:
                    continue
                d[l] -= p
                e[l] = g
                e[m] = 0.0
        best = d[0]
        for i in range(1, n):
            if d[i] > best:
                best = d[i]
        return best

    @_jit
    def _lam_one(A, B, K, rho, nrm, G, W, S, v, wr, wi, d, off):
        """rho[i], nrm[i] of one step's G_ij = A_i - B_i K_j (A (r, n, n), B (r, n, m),
        K (r, m, n)): NaN where a G_ij is not finite; True (both NaN) if an iteration
        failed, for the caller to redo with numpy."""
        r, n, _ = A.shape
        m = B.shape[2]
        failed = False
        for i in range(r):
            best_r = 0.0
            best_n = 0.0
            bad = False
            fail = False
            for j in range(r):
                finite = True
                for a in range(n):
                    for b in range(n):
                        s = 0.0
                        for q in range(m):
                            s += B[i, a, q] * K[j, q, b]
                        g = A[i, a, b] - s
                        G[a, b] = g
                        finite = finite and np.isfinite(g)
                if not finite:
                    bad = True
                    continue
                # scaled by a power of 2 (exact) so that G^T G and the QR's sums neither
                # overflow nor underflow, as LAPACK rescales: the results are scaled back
                big = 0.0
                for a in range(n):
                    for b in range(n):
                        big = max(big, abs(G[a, b]))
                scale = 1.0 if big == 0.0 else 2.0 ** -np.floor(np.log2(big))
                for a in range(n):
                    for b in range(n):
                        W[a, b] = G[a, b] * scale
                for a in range(n):
                    for b in range(n):
                        s = 0.0
                        for q in range(n):
                            s += W[q, a] * W[q, b]
                        S[a, b] = s
                rad = _radius(W, v, wr, wi) / scale
                lam = _sym_max_eig(S, d, off, v)
                if rad != rad or lam != lam:
                    fail = True
                    continue
                if rad > best_r:
                    best_r = rad
                nr = np.sqrt(max(lam, 0.0)) / scale
                if nr > best_n:
                    best_n = nr
            rho[i] = np.nan if bad or fail else best_r
            nrm[i] = np.nan if bad or fail else best_n
            failed = failed or fail
        return failed

    @_jit
    def _lambda_max(A, B, K, taken, rho, nrm):
        """``rho``, ``nrm`` (E, T, r): max over j of the spectral radius and 2-norm of
        G_ij = A_i - B_i K_j (eq. 10) at every step t < taken[e]; NaN where a G_ij is not
        finite (as :func:`~mjfuzzy.ts.stability.lambda_max`), and rho NaN plus a True in
        the returned mask (E, T) where the QR iteration failed."""
        E, T, r, n, _ = A.shape
        G, W, S = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
        v, wr, wi, d, off = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        failed = np.zeros((E, T), np.bool_)
        for e in range(E):
            for t in range(T):
                if t >= taken[e]:
                    rho[e, t, :] = np.nan
                    nrm[e, t, :] = np.nan
                    continue
                failed[e, t] = _lam_one(A[e, t], B[e, t], K[e, t], rho[e, t], nrm[e, t], G,
                                        W, S, v, wr, wi, d, off)
        return failed

    @_jit
    def lambda_max_steps(A_s, B_s, K_s, t0, t1, rows, rho, nrm):
        """The same on the loop's time-first arrays (A_s (T+1, E, r, n, n), K_s (T, E, r,
        m, n)) for the steps t0 <= t < t1 of the episodes ``rows``, into rho, nrm (T, E,
        r); returns the (t1 - t0, E) mask of failed QR iterations. Steps an episode did not
        run are NaN in A_s, so they come out NaN."""
        E, n = A_s.shape[1], A_s.shape[3]
        G, W, S = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
        v, wr, wi, d, off = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        failed = np.zeros((t1 - t0, E), np.bool_)
        for t in range(t0, t1):
            for e in rows:
                failed[t - t0, e] = _lam_one(A_s[t, e], B_s[t, e], K_s[t, e], rho[t, e],
                                             nrm[t, e], G, W, S, v, wr, wi, d, off)
        return failed


def lambda_max_compiled(A, B, K, taken=None, threads: int | None = None):
    """:func:`~mjfuzzy.ts.stability.lambda_max` of ``G = A_i - B_i K_j`` without forming
    G, compiled: A (E, T, r, n, n), B (E, T, r, n, m), K (E, T, r, m, n).

    Steps ``t >= taken[e]`` are NaN. Where the QR iteration fails (not seen in the
    shipped scenarios) those G are passed to numpy. The steps are split in contiguous
    parts across ``threads`` (default: the CPUs this process may use); each result is
    computed alone, so they do not depend on the split.

    Returns
    -------
    rho, norm : numpy.ndarray, shape (E, T, r)
    """
    A, B, K = (np.ascontiguousarray(x, float) for x in (A, B, K))
    E, T = A.shape[:2]
    taken = np.full(E, T, np.int64) if taken is None else np.asarray(taken, np.int64)
    rho, nrm = np.empty(A.shape[:3]), np.empty(A.shape[:3])
    N = E * T
    flat = [x.reshape(N, 1, *x.shape[2:]) for x in (A, B, K)]
    # step t of episode e is valid where t < taken[e]: as one "episode" of one step each
    valid = (np.arange(T)[None, :] < taken[:, None]).reshape(N).astype(np.int64)
    outs = (rho.reshape(N, 1, -1), nrm.reshape(N, 1, -1))
    parts = cpu_threads() if threads is None else max(1, int(threads))
    parts = min(parts, max(1, N // 256))  # a hand-off costs ~100 us: >= 256 steps a part
    cuts = [N * t // parts for t in range(parts + 1)]

    def part(a, b):
        return _lambda_max(*(x[a:b] for x in flat), valid[a:b], *(o[a:b] for o in outs))
    if parts == 1:
        failed = part(0, N)
    else:
        with ThreadPoolExecutor(parts - 1) as pool:  # the first part on this thread
            futures = [pool.submit(part, cuts[t], cuts[t + 1]) for t in range(1, parts)]
            failed = np.concatenate([part(cuts[0], cuts[1])] + [f.result() for f in futures])
    failed = failed.reshape(E, T)
    if failed.any():
        e, t = np.nonzero(failed)
        rho[e, t], nrm[e, t] = numpy_lambda_max(A[e, t], B[e, t], K[e, t])
    return rho, nrm


def numpy_lambda_max(A, B, K):
    """The numpy monitor's rho, norm (:func:`~mjfuzzy.ts.stability.lambda_max`) of
    stacked steps A (..., r, n, n), B (..., r, n, m), K (..., r, m, n): where a compiled
    iteration failed."""

    with np.errstate(all="ignore"):
        return lambda_max(closed_loop_matrices(A, B, K))


def _each(M):
    """rho and norm of each matrix of a stack (..., n, n): ``lambda_max_compiled`` with
    B = 0 (so G = A)."""
    M = np.asarray(M, float)
    flat = M.reshape(-1, 1, 1, *M.shape[-2:])
    n, N = M.shape[-1], flat.shape[0]
    rho, nrm = lambda_max_compiled(flat, np.zeros((N, 1, 1, n, 1)), np.zeros((N, 1, 1, 1, n)))
    return rho.reshape(M.shape[:-2]), nrm.reshape(M.shape[:-2])


def spectral_radius(M) -> np.ndarray:
    """max |eig(M)| of each matrix of a stack (..., n, n), compiled (tests, benchmarks)."""
    return _each(M)[0]


def norm2(M) -> np.ndarray:
    """||M||_2 of each matrix of a stack (..., n, n), compiled (tests, benchmarks)."""
    return _each(M)[1]
