"""Per-rule pole placement, exact and fast enough to run every control step.

``K_i`` such that ``A_i - B_i K_i`` has the eigenvalues requested for rule i (paper §3.1,
eq. 7). python-control's ``place`` (Kautsky-Nichols-Van Dooren / Tits-Yang) costs
milliseconds per call (``python benchmarks/closed_loop.py``), far too slow for a law that
re-places every rule at every step, and it handles one system per call. The closed forms
here take stacks of systems (leading batch dimensions) and cost microseconds:

* single input (m = 1): Ackermann's formula ``K = e_n^T C^{-1} phi(A)``, with
  ``C = [b, Ab, ..., A^{n-1} b]`` and ``phi`` the desired characteristic polynomial. The
  gain is unique, so this is *the* answer; any multiplicity is allowed.
* multi input (m > 1): parametric eigenstructure assignment. For each pole ``lambda_j``
  pick a parameter ``f_j`` in R^m, set ``v_j = (A - lambda_j I)^{-1} B f_j`` and
  ``K = F V^{-1}``; then ``(A - B K) v_j = lambda_j v_j`` exactly. ``f_j`` cycles over the
  unit vectors, one per real pole or conjugate pair, so a conjugate pair gets conjugate
  eigenvectors and K is real; a pole may repeat up to m times.

Both are exact in exact arithmetic; numerically, the closed-loop eigenvalues match the
request to round-off times the conditioning of C or V. A pair whose C or V is singular or
has a condition number above ``cond_max`` (uncontrollable or nearly so) is reported as
failed instead of returning a huge or NaN gain.

Between ``verify_cond`` (1e7: a Te = 0.01 s cart-pole's controllability matrix is
conditioned ~1e6 at every step, and its gains are exact to ~1e-10) and ``cond_max`` the
gain is *verified*: the eigenvalues of
``A - B K`` are computed and each requested pole must have one within
:data:`PLACE_TOL` (``PLACE_TOL ** (1/k)`` for a pole of multiplicity k, whose
eigenvalues are that sensitive by nature). A gain that misses is recomputed by
``scipy.signal.place_poles`` (a slower, better-conditioned method); the better of the
two is kept if it meets the tolerance, otherwise the placement counts as failed (``ok``
False: the loop keeps the previous gain). The tolerance is not tighter because the
eigenvalues of a closed loop with closely spaced poles are themselves that sensitive:
even scipy's gain measures ~1e-6 off on such systems. Measured on Gymnasium's double
pendulum (controllability condition ~3e9): Ackermann's gain missed its poles by 2.4e-4;
verified, 1.3e-10.
"""

from __future__ import annotations

import numpy as np

from ..errors import PlacementError, PoleError, check_array

__all__ = ["validate_poles", "PolePlacer", "place_poles", "pole_error", "pole_errors",
           "PLACE_TOL"]

#: The largest distance from a requested pole to the nearest closed-loop eigenvalue that
#: a verified placement may leave (module docstring).
PLACE_TOL = 1e-5


def pole_errors(Acl, poles) -> np.ndarray:
    """How far the eigenvalues of each ``Acl`` are from its ``poles``: the largest, over
    the requested poles, of the distance to the nearest eigenvalue, each raised to the
    multiplicity k of its pole (so that it compares with ``PLACE_TOL`` for any k).

    Parameters
    ----------
    Acl : array_like, shape (..., n, n)
    poles : array_like, shape (..., n)

    Returns
    -------
    numpy.ndarray, shape (...)
    """
    ev = np.linalg.eigvals(np.asarray(Acl, float))  # (..., n)
    poles = np.asarray(poles, complex)
    dist = np.abs(ev[..., None, :] - poles[..., :, None]).min(axis=-1)  # (..., n_poles)
    mult = (np.abs(poles[..., :, None] - poles[..., None, :]) < 1e-12).sum(axis=-1)
    return (dist ** mult).max(axis=-1)


def pole_error(Acl, poles) -> float:
    """:func:`pole_errors` of one closed loop."""
    return float(pole_errors(Acl, poles))


def validate_poles(poles, n: int, m: int = 1) -> np.ndarray:
    """Check a pole set and return it ordered: each conjugate pair adjacent, then reals.

    Parameters
    ----------
    poles : array_like of complex, length n
    n : int
        State dimension.
    m : int
        Input dimension; for m > 1 a pole may repeat at most m times.

    Returns
    -------
    numpy.ndarray of complex, shape (n,)

    Raises
    ------
    PoleError
        Wrong count, a pole on or outside the unit circle, a complex pole without its
        conjugate, or a multiplicity above m (m > 1).
    """
    p = np.atleast_1d(np.asarray(poles, dtype=complex)).ravel()
    if p.size != n:
        raise PoleError(f"need {n} poles for a {n}-state system; got {p.size}: {p.tolist()}")
    if not np.all(np.isfinite(p)):
        raise PoleError(f"poles must be finite; got {p.tolist()}")
    if np.any(np.abs(p) >= 1.0):
        bad = p[np.abs(p) >= 1.0]
        raise PoleError(f"discrete-time poles must lie strictly inside the unit circle "
                        f"(|p| < 1); got {bad.tolist()}")
    tol = 1e-10
    real = p[np.abs(p.imag) <= tol].real.astype(complex)
    upper = p[p.imag > tol]
    lower = list(p[p.imag < -tol])
    ordered = []
    for z in upper:
        d = [abs(w - np.conj(z)) for w in lower]
        if not d or min(d) > tol * (1 + abs(z)):
            raise PoleError(f"complex poles must come in conjugate pairs; {z} has no conjugate "
                            f"in {p.tolist()}")
        lower.pop(int(np.argmin(d)))
        ordered += [z, np.conj(z)]
    if lower:
        raise PoleError(f"complex poles must come in conjugate pairs; {lower[0]} has no "
                        f"conjugate in {p.tolist()}")
    ordered += list(np.sort(real.real).astype(complex))
    out = np.asarray(ordered, dtype=complex)
    if m > 1:
        for z in out:
            mult = int(np.sum(np.abs(out - z) <= 1e-8 * (1 + abs(z))))
            if mult > m:
                raise PoleError(f"pole {z} repeats {mult} times; with {m} inputs a pole may "
                                f"repeat at most {m} times")
    return out


class PolePlacer:
    """Closed-form pole placement for every rule of a T-S model.

    Parameters
    ----------
    poles : array_like, shape (r, n)
        Requested closed-loop poles of each rule.
    n_inputs : int
        Input dimension m.
    cond_max : float
        Largest condition number of C (m = 1) or V (m > 1) accepted.
    refine_cond : float or None
        m > 1 only: when V from the unit-vector parameters is worse conditioned than
        this, the parameters are re-chosen greedily for that system (slower, rare).
        ``None`` never refines.
    verify_cond : float
        Gains of systems conditioned worse than this are verified against
        :data:`PLACE_TOL` (module docstring).

    Notes
    -----
    Validation and the pole-dependent constants (characteristic polynomials, the
    parameter matrices F) are computed once here; :meth:`gains` is the per-step call.
    """

    def __init__(self, poles, n_inputs: int, cond_max: float = 1e12,
                 refine_cond: float | None = 1e5, verify_cond: float = 1e7):
        rows = [np.atleast_1d(np.asarray(p, dtype=complex)) for p in poles]
        n = rows[0].size
        self.n_states = n
        self.n_inputs = int(n_inputs)
        self.cond_max = float(cond_max)
        self.refine_cond = None if refine_cond is None else float(refine_cond)
        self.verify_cond = float(verify_cond)
        self.poles = np.stack([validate_poles(p, n, self.n_inputs) for p in rows])  # (r, n)
        self.n_rules = self.poles.shape[0]
        if self.n_inputs == 1:
            # Desired characteristic polynomial coefficients, real by conjugate closure.
            self._coeffs = np.stack([np.real(np.poly(p)) for p in self.poles])  # (r, n+1)
        else:
            F = np.zeros((self.n_rules, self.n_inputs, n))
            for i, p in enumerate(self.poles):
                group, j = 0, 0
                while j < n:
                    width = 2 if abs(p[j].imag) > 1e-10 else 1
                    F[i, group % self.n_inputs, j:j + width] = 1.0
                    group += 1
                    j += width
            self._F = F  # (r, m, n)
            self._lamI = self.poles[:, :, None, None] * np.eye(n)  # lambda_j I, (r, n, n, n)
        self._eye = np.eye(n)

    def describe(self) -> dict:
        """JSON-ready: how the gains are made."""
        return {"kind": "place", "method": "Ackermann" if self.n_inputs == 1 else
                "parametric eigenstructure assignment"}

    def gains(self, A, B):
        """Gains of every rule.

        Parameters
        ----------
        A : array_like, shape (..., r, n, n)
        B : array_like, shape (..., r, n, m)

        Returns
        -------
        K : numpy.ndarray, shape (..., r, m, n)
            Zero where placement failed.
        ok : numpy.ndarray of bool, shape (..., r)
            False where (A_i, B_i) was uncontrollable or too ill-conditioned.
        """
        n, m = self.n_states, self.n_inputs
        A = np.asarray(A, dtype=float)
        B = np.asarray(B, dtype=float)
        if A.shape[-3:] != (self.n_rules, n, n):
            check_array("A", A, (self.n_rules, n, n))
        if B.shape[-3:] != (self.n_rules, n, m):
            check_array("B", B, (self.n_rules, n, m))
        K, ok, cond = self._ackermann(A, B) if m == 1 else self._parametric(A, B)
        self.verify(A, B, K, ok, cond)
        return K, ok

    def verify(self, A, B, K, ok, cond) -> None:
        """Verify, in place, the gains of systems with ``cond > verify_cond`` (module
        docstring): re-placed by scipy where they miss by more than :data:`PLACE_TOL`,
        ``ok`` False where that misses too. The check is one batched eigenvalue call over
        the suspect systems; scipy runs only on the ones that miss."""
        suspect = ok & (np.asarray(cond) > self.verify_cond)
        if not suspect.any():
            return
        idx = np.nonzero(suspect)
        err = pole_errors(A[idx] - B[idx] @ K[idx], self.poles[idx[-1]])
        miss = err > PLACE_TOL
        if not miss.any():
            return
        # deferred: scipy's submodules: ~0.1-0.3 s each to import, only on this path
        from scipy.signal import place_poles as scipy_place

        for t in np.nonzero(miss)[0]:
            at = tuple(i[t] for i in idx)
            Ai, Bi, poles = A[at], B[at], self.poles[at[-1]]
            try:
                K2 = scipy_place(Ai, Bi, poles).gain_matrix
                err2 = pole_error(Ai - Bi @ K2, poles)
            except (ValueError, np.linalg.LinAlgError):  # e.g. a repeated pole, m = 1
                K2, err2 = None, np.inf
            if err2 < err[t]:  # the better of the two
                K[at], err[t] = K2, err2
            if err[t] > PLACE_TOL:
                K[at], ok[at] = 0.0, False

    def _inverse(self, M):
        """Inverse of every matrix of a stack and whether it is acceptably conditioned.

        The 1-norm condition number ``||M||_1 ||M^-1||_1`` comes for free with the
        inverse (``np.linalg.cond`` would add an SVD, three times the cost of the
        whole placement). Singular or non-finite matrices get a NaN or infinite
        condition number, which fails every ``cond < limit`` test.
        """
        try:
            Minv = np.linalg.inv(M)
        except np.linalg.LinAlgError:
            Minv = self._inv_each(M)
        with np.errstate(invalid="ignore", over="ignore"):
            cond = np.abs(M).sum(axis=-2).max(axis=-1) * np.abs(Minv).sum(axis=-2).max(axis=-1)
        return Minv, cond

    def _ackermann(self, A, B):
        n = self.n_states
        cols = [B[..., 0]]
        for _ in range(n - 1):
            cols.append(np.matmul(A, cols[-1][..., None])[..., 0])
        C = np.stack(cols, axis=-1)  # (..., r, n, n)
        Cinv, cond = self._inverse(C)
        ok = cond < self.cond_max  # NaN compares False
        # phi(A) by Horner: A^n + c1 A^(n-1) + ... + cn I
        c = self._coeffs
        P = A + c[:, 1, None, None] * self._eye
        for k in range(2, n + 1):
            P = np.matmul(P, A) + c[:, k, None, None] * self._eye
        K = np.matmul(Cinv[..., -1:, :], P)  # e_n^T C^-1 phi(A), (..., r, 1, n)
        return (*self._finish(K, ok), cond)

    def _parametric(self, A, B):
        lam = self.poles  # (r, n)
        Mlam = A[..., :, None, :, :] - self._lamI  # A - lambda_j I, (..., r, n, n, n)
        rhs = np.swapaxes(np.matmul(B, self._F), -1, -2)  # (..., r, n_poles, n): B f_j
        try:
            v = np.linalg.solve(Mlam, rhs[..., None])[..., 0]  # (..., r, n_poles, n)
        except np.linalg.LinAlgError:
            v = self._solve_each(Mlam, rhs)
        V = np.swapaxes(v, -1, -2)  # columns v_j
        Vinv, cond = self._inverse(V)
        ok = cond < self.cond_max
        K = np.real(np.matmul(self._F, Vinv))  # K = F V^-1
        if self.refine_cond is not None and not (cond < self.refine_cond).all():
            bad = ~(cond < self.refine_cond)
            cond = np.where(bad, np.inf, cond)  # refined: verify those
            done = {}  # a batch's episodes often share a system (their initial estimates)
            for idx in zip(*np.nonzero(bad), strict=True):
                key = (A[idx].tobytes(), B[idx].tobytes(), idx[-1])
                if key not in done:
                    done[key] = self._refined(A[idx], B[idx], lam[idx[-1]])
                K[idx], ok[idx] = done[key]
        return (*self._finish(K, ok), cond)

    def _refined(self, A, B, lam):
        """Parametric placement with a greedy choice of each eigenvector in its whole
        admissible set.

        Taken only when the unit-vector choice gives an eigenvector matrix V with
        condition number above ``refine_cond``, or none at all: when a requested pole
        equals an eigenvalue of A, ``A - lambda_j I`` is singular and
        ``(A - lambda_j I)^-1 B f_j`` does not exist, yet the pole can be placed. Every
        pair (v_j, f_j) with ``(A - lambda_j I) v_j = B f_j`` spans the kernel of
        ``[A - lambda_j I, -B]``, of dimension m wherever (A, B) passes the PBH test at
        lambda_j (an SVD gives it, singular or not). Each v_j is the vector of that set
        with the largest part orthogonal to the eigenvectors chosen so far (a one-pass
        cousin of Kautsky-Nichols-Van Dooren). Real poles get real pairs, a conjugate
        pair gets (v, conj v), so K stays real.
        """
        n, m = self.n_states, self.n_inputs
        cols_v, cols_f = [], []
        j = 0
        try:
            while j < n:
                S = np.concatenate([A - lam[j] * self._eye, -B], axis=1)
                complex_pole = abs(lam[j].imag) > 1e-10
                _, sv, Vh = np.linalg.svd(S if complex_pole else S.real)
                if sv[-1] <= 1e-12 * max(sv[0], 1e-300):  # PBH rank test fails at lambda_j
                    return np.zeros((m, n)), False
                N = Vh[n:].conj().T  # kernel basis, (n + m, m)
                Nv, Nf = N[:n], N[n:]
                if cols_v:
                    Q, _ = np.linalg.qr(np.stack(cols_v, axis=-1))
                    PW = Nv - Q @ (Q.conj().T @ Nv)
                else:
                    PW = Nv
                if complex_pole:
                    z = np.linalg.svd(PW)[2][0].conj()
                    v, f = Nv @ z, Nf @ z
                    cols_v += [v, v.conj()]
                    cols_f += [f, f.conj()]
                    j += 2
                else:
                    z = np.linalg.svd(np.vstack([PW.real, PW.imag]))[2][0]
                    cols_v.append((Nv @ z).astype(complex))
                    cols_f.append((Nf @ z).astype(complex))
                    j += 1
            Vinv, cond = self._inverse(np.stack(cols_v, axis=-1))
            K = np.real(np.stack(cols_f, axis=-1) @ Vinv)
        except np.linalg.LinAlgError:
            return np.zeros((m, n)), False
        return K, bool(cond < self.cond_max)

    @staticmethod
    def _inv_each(M):
        # Slow path, only when some matrix of the stack is exactly singular.
        out = np.full(M.shape, np.nan, dtype=np.result_type(M, float))
        for idx in np.ndindex(M.shape[:-2]):
            try:
                out[idx] = np.linalg.inv(M[idx])
            except np.linalg.LinAlgError:
                pass
        return out

    @staticmethod
    def _solve_each(M, rhs):
        # Slow path, only when some (A - lambda I) is exactly singular (pole = eig(A)).
        out = np.full(rhs.shape, np.nan, dtype=complex)
        for idx in np.ndindex(M.shape[:-2]):
            try:
                out[idx] = np.linalg.solve(M[idx], rhs[idx])
            except np.linalg.LinAlgError:
                pass
        return out

    @staticmethod
    def _finish(K, ok):
        if ok.all():
            return K, ok
        return np.where(ok[..., None, None], np.nan_to_num(K), 0.0), ok


def place_poles(A, B, poles, *, cond_max: float = 1e12) -> np.ndarray:
    """Gain ``K`` such that ``A - B K`` has the eigenvalues ``poles``.

    One system (A (n, n), B (n, m)) or a stack with leading batch dimensions, all with the
    same poles. Same algorithms as :class:`PolePlacer`.

    Raises
    ------
    PoleError
        Invalid poles (see :func:`validate_poles`).
    PlacementError
        Any system of the stack is uncontrollable or too ill-conditioned.
    """
    A = check_array("A", A, (-1, -1))
    n = A.shape[-1]
    A = check_array("A", A, (n, n))
    B = check_array("B", B, (n, -1))
    placer = PolePlacer([poles], B.shape[-1], cond_max=cond_max)
    K, ok = placer.gains(A[..., None, :, :], B[..., None, :, :])
    if not np.all(ok):
        raise PlacementError("(A, B) is uncontrollable or too ill-conditioned for pole "
                             f"placement (condition number above {cond_max:g}); check that "
                             "B is nonzero and the controllability matrix has full rank")
    return K[..., 0, :, :]
