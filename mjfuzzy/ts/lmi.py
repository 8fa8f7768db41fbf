"""LMI stability certificates and LMI gain design for discrete-time PDC loops (beyond the
paper, which gives only the sufficient condition of eq. 22).

For frozen local models (A_i, B_i) and gains K_j, the PDC closed loop is
``x(k+1) = sum_i sum_j alpha_i alpha_j G_ij x(k)`` with ``G_ij = A_i - B_i K_j``. It is
quadratically stable (Tanaka & Wang, *Fuzzy Control Systems Design and Analysis*, 2001,
Thm. 2.2 and its relaxation) if one P > 0 satisfies

* ``G_ii' P G_ii - P < 0`` for every rule i, and
* ``H_ij' P H_ij - P <= 0`` with ``H_ij = (G_ij + G_ji) / 2`` for i < j, rules i and j
  active together;

and then ``V = x' P x`` falls by at least the factor ``rho^2`` per step when ``P - ...`` is
replaced by ``rho^2 P - ...``: :func:`certify` returns the smallest such rho (bisection over
feasibility problems, each linear in P). :func:`design_gains` finds gains with the same
conditions (the change of variables ``X = P^-1``, ``M_i = K_i X`` makes them linear; Schur
complements), for a decay rate rho or a disk of closed-loop poles.

Solved with cvxpy and Clarabel (interior point), SCS as the fallback. SDP solvers can
return inaccurate points, so every answer is re-checked here by eigenvalues
(``margin``: the smallest eigenvalue of the LMIs' matrices relative to ``||P||``); an
answer that fails the re-check is not a certificate.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError

__all__ = ["Certificate", "certify", "design_gains", "LmiDesigner", "SOLVERS",
           "closed_loop_pairs"]

#: Tried in order: Clarabel (interior point, cvxpy's default for SDPs), then SCS.
SOLVERS = ("CLARABEL", "SCS")
#: Strictness of ``... < 0``: the LMIs ask for ``>= EPS * I`` with ``P >= I``.
EPS = 1e-7
#: An answer whose re-checked eigenvalues fall below ``-RECHECK_TOL * ||P||`` is rejected.
RECHECK_TOL = 1e-8


@dataclass
class Certificate:
    """The outcome of :func:`certify`.

    Attributes
    ----------
    feasible : bool or None
        True: quadratic stability certified (rho < 1); False: the LMIs are infeasible;
        None: no solver gave an answer (see ``status``).
    rate : float or None
        Smallest rho found with ``V(k+1) <= rho^2 V(k)`` (to ``tol``); None if infeasible.
    margin : float
        Eigenvalue re-check at rho = 1: the smallest eigenvalue of P and of every
        ``P - G' P G`` relative to ``||P||`` (> 0 for a certificate), in the balanced
        coordinates the LMIs are solved in.
    solver : str
    seconds : float
    status : str
    P : numpy.ndarray or None
    """

    feasible: bool | None
    rate: float | None
    margin: float
    solver: str
    seconds: float
    status: str = "ok"
    P: np.ndarray | None = field(default=None, repr=False)


def closed_loop_pairs(A, B, K, active=None) -> list[np.ndarray]:
    """``G_ii`` for the active rules and ``(G_ij + G_ji) / 2`` for their pairs (i < j)."""
    A, B, K = np.asarray(A, float), np.asarray(B, float), np.asarray(K, float)
    r = A.shape[0]
    idx = list(range(r)) if active is None else [int(i) for i in np.nonzero(active)[0]]
    G = [[A[i] - B[i] @ K[j] for j in range(r)] for i in range(r)]
    out = [G[i][i] for i in idx]
    out += [(G[i][j] + G[j][i]) / 2 for a, i in enumerate(idx) for j in idx[a + 1:]]
    return out



def _solve(problem, solvers):

    import cvxpy as cp  # deferred: cvxpy: optional, ~1 s to import, only for LMI designs

    last = "no solver"
    for name in solvers:
        try:
            with warnings.catch_warnings():  # "may be inaccurate": the re-check decides
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=name)
        except (cp.error.SolverError, ArithmeticError, ValueError) as exc:
            last = f"{name}: {exc}"
            continue
        if problem.status in ("optimal", "optimal_inaccurate", "infeasible",
                              "infeasible_inaccurate"):
            return name, problem.status
        last = f"{name}: {problem.status}"
    return None, last


def _recheck(P, Gs, rho) -> float:
    eig = np.linalg.eigvalsh(P)
    scale, worst = float(eig[-1]), float(eig[0])
    for G in Gs:
        S = rho**2 * P - G.T @ P @ G
        worst = min(worst, float(np.linalg.eigvalsh(0.5 * (S + S.T))[0]))
    return worst / scale


def _feasible_at(Gs, rho, solvers):
    """P >= I with rho^2 P - G' P G >= EPS I for every G, or None."""
    import cvxpy as cp  # deferred: cvxpy: optional, ~1 s to import, only for LMI designs

    n = Gs[0].shape[0]
    P = cp.Variable((n, n), symmetric=True)
    cons = [P >> np.eye(n)]
    for G in Gs:
        S = rho**2 * P - G.T @ P @ G
        cons.append(0.5 * (S + S.T) >> EPS * np.eye(n))
    prob = cp.Problem(cp.Minimize(cp.trace(P)), cons)
    solver, status = _solve(prob, solvers)
    if solver is None:
        return None, status, None
    if status.startswith("infeasible") or P.value is None:
        return False, solver, None
    Pv = 0.5 * (P.value + P.value.T)
    return (_recheck(Pv, Gs, rho) > -RECHECK_TOL), solver, Pv


def certify(A, B, K, active=None, *, tol: float = 1e-3, solvers=SOLVERS) -> Certificate:
    """Decide the PDC quadratic stability LMIs for frozen models and gains.

    Parameters
    ----------
    A : array_like, shape (r, n, n)
    B : array_like, shape (r, n, m)
    K : array_like, shape (r, m, n)
    active : array_like of bool, shape (r,), optional
        Rules that can fire (default: all); pairs are taken among them.
    tol : float
        Precision of the decay rate's bisection.

    Returns
    -------
    Certificate
    """
    t0 = time.perf_counter()
    Gs = closed_loop_pairs(A, B, K, active)
    if not all(np.isfinite(G).all() for G in Gs):
        return Certificate(None, None, np.nan, "", time.perf_counter() - t0,
                           "non-finite models or gains")
    # Solved in balanced coordinates x = T z (T diagonal, powers of 2, so T^-1 G T is
    # exact): the arm's G have entries from 1e-3 to 5e2, and unbalanced the interior-point
    # iterations took up to 7 s and stopped short of the best rate (0.62 instead of
    # 0.448 at k = 100 of the arm run, python benchmarks/lmi.py). Feasibility and the
    # re-check are unchanged by the congruence P = T^-T P_z T^-1.
    T = _balance(Gs)
    Gs = [G * T[None, :] / T[:, None] for G in Gs]
    ok, solver, P = _feasible_at(Gs, 1.0, solvers)
    if ok is None:
        return Certificate(None, None, np.nan, "", time.perf_counter() - t0,
                           f"solver failed ({solver})")
    if not ok:
        return Certificate(False, None, np.nan if P is None else _recheck(P, Gs, 1.0), solver,
                           time.perf_counter() - t0, "infeasible")
    # A common V can contract no faster than the slowest single closed loop.
    lo = min(max(float(np.max(np.abs(np.linalg.eigvals(G)))) for G in Gs), 1.0)
    hi, best = 1.0, P
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        ok_mid, s_mid, P_mid = _feasible_at(Gs, mid, solvers)
        if ok_mid:
            hi, best, solver = mid, P_mid, s_mid
        else:
            lo = mid
    # the re-check at rho = 1 with the fastest P: P - G'PG >= (1 - rho^2) P > 0
    margin = _recheck(best, Gs, 1.0)
    P = best / T[:, None] / T[None, :]  # back to the original coordinates
    return Certificate(True, hi, margin, solver, time.perf_counter() - t0, "certified", P)


def _balance(Gs) -> np.ndarray:
    """Diagonal scaling (powers of 2) that balances the rows and columns of sum |G|."""
    # deferred: scipy's submodules: ~0.1-0.3 s each to import, only on this path
    from scipy.linalg import matrix_balance

    S = sum(np.abs(G) for G in Gs)
    if not S.any():
        return np.ones(S.shape[0])
    _, (scale, _) = matrix_balance(S, permute=False, separate=True)
    return np.asarray(scale, float)


def design_gains(A, B, *, rate: float | None = None, disk: tuple | None = None,
                 active=None, solvers=SOLVERS):
    """PDC gains from the LMIs (change of variables X = P^-1, M_i = K_i X).

    Finds X >= I and M_i with, for every rule i (Schur complement of G' P G <= rho^2 P),
    ``[[rho^2 X, (A_i X - B_i M_i)'], [A_i X - B_i M_i, X]] >= 0``, the same with
    ``(A_i X - B_i M_j + A_j X - B_j M_i) / 2`` for the pairs, and, with ``disk = (c, d)``,
    each ``A_i - B_i K_i``'s eigenvalues in the disk of centre c and radius d
    (``[[d X, (G X - c X)'], [G X - c X, d X]] >= 0``); it minimizes a bound mu on
    ``||K_i||^2`` (``[[X, M_i'], [M_i, mu I]] >= 0``), so the gains stay moderate.

    Parameters
    ----------
    A : array_like, shape (r, n, n)
    B : array_like, shape (r, n, m)
    rate : float, optional
        Decay rate rho in (0, 1] (default 1: stability only).
    disk : (float, float), optional
        Centre and radius of the pole region of every rule's own loop.

    Returns
    -------
    K : numpy.ndarray, shape (r, m, n)
    ok : bool
        False where no solver found gains (K is then zeros).
    status : str
    """
    import cvxpy as cp  # deferred: cvxpy: optional, ~1 s to import, only for LMI designs

    A, B = np.asarray(A, float), np.asarray(B, float)
    r, n, m = B.shape
    rho = 1.0 if rate is None else float(rate)
    if not 0 < rho <= 1:
        raise ConfigError(f"the LMI decay rate must be in (0, 1]; got {rate}")
    X = cp.Variable((n, n), symmetric=True)
    M = [cp.Variable((m, n)) for _ in range(r)]
    mu = cp.Variable()
    idx = list(range(r)) if active is None else [int(i) for i in np.nonzero(active)[0]]
    I_n = np.eye(n)

    def schur(c2, GX):
        S = cp.bmat([[c2 * X, GX.T], [GX, X]])
        return 0.5 * (S + S.T) >> EPS * np.eye(2 * n)
    cons = [X >> I_n]
    for i in idx:
        GX = A[i] @ X - B[i] @ M[i]
        cons.append(schur(rho**2, GX))
        if disk is not None:
            c, d = float(disk[0]), float(disk[1])
            D = GX - c * X
            S = cp.bmat([[d * X, D.T], [D, d * X]])
            cons.append(0.5 * (S + S.T) >> EPS * np.eye(2 * n))
        S = cp.bmat([[X, M[i].T], [M[i], mu * np.eye(m)]])
        cons.append(0.5 * (S + S.T) >> 0)
    for a, i in enumerate(idx):
        for j in idx[a + 1:]:
            H = (A[i] @ X - B[i] @ M[j] + A[j] @ X - B[j] @ M[i]) / 2
            cons.append(schur(rho**2, H))
    prob = cp.Problem(cp.Minimize(mu), cons)
    solver, status = _solve(prob, solvers)
    if solver is None or status.startswith("infeasible") or X.value is None:
        return np.zeros((r, m, n)), False, status if solver is None else "infeasible"
    Xv = 0.5 * (X.value + X.value.T)
    Xinv = np.linalg.inv(Xv)
    K = np.stack([M[i].value @ Xinv for i in range(r)])
    return K, True, f"{solver}: {status}"


class LmiDesigner:
    """Drop-in for :class:`~mjfuzzy.ts.placement.PolePlacer`: PDC gains from
    :func:`design_gains`, recomputed every ``every`` calls (and after :meth:`invalidate`,
    which the loop calls at each parameter change), the last gains held in between.

    ``gains(A, B)`` takes leading batch dimensions (one LMI problem per episode).
    """

    def __init__(self, n_rules: int, n_inputs: int, *, every: int = 50,
                 rate: float | None = None, disk: tuple | None = None):
        if every < 1:
            raise ConfigError(f"the LMI design period must be >= 1 step; got {every}")
        if rate is not None and not 0 < rate <= 1:
            raise ConfigError(f"the LMI decay rate must be in (0, 1]; got {rate}")
        self.n_rules, self.n_inputs, self.every = n_rules, n_inputs, int(every)
        self.rate, self.disk = rate, disk
        self._calls = 0
        self._K = None
        self._ok = None
        self.designs = 0

    def describe(self) -> dict:
        """JSON-ready: how the gains are made."""
        return {"kind": "lmi", "every": self.every, "rate": self.rate,
                "disk": None if self.disk is None else list(self.disk),
                "designs": self.designs}

    def invalidate(self) -> None:
        """Recompute at the next call (a parameter change)."""
        self._calls = 0

    def gains(self, A, B):
        A, B = np.asarray(A, float), np.asarray(B, float)
        lead = A.shape[:-3]
        if self._K is None or self._calls % self.every == 0 or self._K.shape[:-3] != lead:
            K = np.zeros(lead + (self.n_rules, self.n_inputs, A.shape[-1]))
            ok = np.zeros(lead + (self.n_rules,), bool)
            for idx in np.ndindex(lead):
                k, good, _ = design_gains(A[idx], B[idx], rate=self.rate, disk=self.disk)
                K[idx], ok[idx] = k, good
            self._K, self._ok = K, ok
            self.designs += 1
        self._calls += 1
        return self._K.copy(), self._ok.copy()
