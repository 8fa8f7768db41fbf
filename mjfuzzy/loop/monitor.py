"""The stability monitor of a finished (or running) lock-step run: the closed-loop
matrices' radius and 2-norm (eqs. 10, 22, 25), eq. 22's sum, and the Lyapunov function of
eqs. 16-21 against the plant's own local models with the parameters in force at each step;
per step (``monitor="full"``) or summarized per episode (``"summary"``).
"""

from __future__ import annotations

import numpy as np

from ..ts.eigen import lambda_max_compiled
from ..ts.stability import closed_loop_matrices, condition_22, lambda_max, lyapunov_terms
from ..ts.summary import lyapunov_summary_steps
from .results import PrunedLambda, cond22_summary, lyapunov_summary

__all__ = ["Truth", "monitor_arrays", "monitor_summaries"]


class Truth:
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


def monitor_arrays(a: dict, truth: Truth, taken, engine: str = "numpy",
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
    out = {"lam_rho": lam_rho, "lam_norm": lam_norm, "sum_rho": sum_rho,
           "sum_norm": sum_norm, **_lyapunov(a, truth, episodes)}
    # after an episode's end, NaN like every other array: the true models come from the
    # parameter versions, which run to T, and an episode stopped after the loop (a joint
    # outside the state) had its eigenvalues computed on past its end
    for j, t in enumerate(np.atleast_1d(taken)):  # (taken: of the episodes of ``a``)
        for v in out.values():
            v[j, int(t) + 1 if v.shape[1] == T + 1 else int(t):] = np.nan
    return out


def _lyapunov(a: dict, truth: Truth, episodes: slice) -> dict:
    """The Lyapunov terms V1, V2, V3, V of eqs. 16-21 of ``episodes``, and the true models
    they use."""
    T = a["u"].shape[1]
    A_true, B_true = truth.models(episodes, T)
    with np.errstate(all="ignore"):
        V1, V2, V3 = lyapunov_terms(a["x"], a["A_hat"], a["B_hat"], A_true, B_true)
    return {"V1": V1, "V2": V2, "V3": V3, "V": V1 + V2 + V3, "A_true": A_true, "B_true": B_true}


def monitor_summaries(a: dict, truth: Truth, taken, engine: str = "numpy",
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
        mon = monitor_arrays(part, truth, taken[s:s + chunk], engine, slice(s, s + chunk), lam)
        for j in range(mon["V"].shape[0]):
            t = int(taken[s + j])
            out.append({**cond22_summary(mon["sum_rho"][j, :t], mon["sum_norm"][j, :t]),
                        **lyapunov_summary(*(mon[k][j, :t + 1] for k in ("V", "V2", "V3")))})
    return out
