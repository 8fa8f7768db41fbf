"""LMI certificates along a run (``run --certify N``): at k = 0, every N steps and at
each parameter change, the PDC quadratic stability LMIs (:func:`mjfuzzy.ts.lmi.certify`)
for the frozen estimates A_hat(k), B_hat(k) and gains K(k), and, where the run kept the
monitor's arrays, for the plant's own local models A_true(k), B_true(k) with the same
gains. Computed after the run from its saved arrays; the loop is not changed.

Rules count as active at k where alpha_i(k) > 1e-6; pairs are taken among them. The
arrays (all starting with ``lmi_``) join the trajectory, and :func:`lmi_summary` the
metrics (``metrics.lmi`` in summary.json), including the steps where the certificate
and eq. (22)'s sum disagree.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..ts.lmi import certify

__all__ = ["certify_run", "lmi_summary", "certified_steps"]

ACTIVE = 1e-6


def certified_steps(n_steps: int, every: int, changes=()) -> np.ndarray:
    """k = 0, every ``every`` steps and each change step, below ``n_steps``."""
    if every < 1:
        raise ConfigError(f"--certify needs a period >= 1 step; got {every}")
    ks = set(range(0, n_steps, every)) | {int(k) for k in changes if 0 <= int(k) < n_steps}
    return np.array(sorted(ks), dtype=int)


def _code(c) -> int:
    return -1 if c.feasible is None else int(c.feasible)


def certify_run(traj, every: int, *, events: list | None = None) -> dict:
    """The ``lmi_*`` arrays of a run (see the module docstring).

    Returns
    -------
    dict
        ``lmi_k`` (steps), ``lmi_feasible`` (1 certified, 0 infeasible, -1 no answer),
        ``lmi_rate`` (NaN unless certified), ``lmi_margin``, ``lmi_seconds``,
        ``lmi_solver``, and ``lmi_true_feasible``, ``lmi_true_rate`` when the run has
        ``A_true``/``B_true``. A solver failure is an ``lmi_failed`` event, never an
        exception.
    """
    a = traj.arrays
    changes = [int(k) for k in traj.config.get("schedule", {})]
    ks = certified_steps(traj.n_steps, every, changes)
    truth = "A_true" in a
    out = {"lmi_k": ks, "lmi_feasible": np.zeros(ks.size, np.int8),
           "lmi_rate": np.full(ks.size, np.nan), "lmi_margin": np.full(ks.size, np.nan),
           "lmi_seconds": np.zeros(ks.size), "lmi_solver": np.zeros(ks.size, "<U10")}
    if truth:
        out["lmi_true_feasible"] = np.zeros(ks.size, np.int8)
        out["lmi_true_rate"] = np.full(ks.size, np.nan)
    for j, k in enumerate(ks):
        active = a["alpha"][k] > ACTIVE
        c = certify(a["A_hat"][k], a["B_hat"][k], a["K"][k], active)
        out["lmi_feasible"][j], out["lmi_margin"][j] = _code(c), c.margin
        out["lmi_rate"][j] = np.nan if c.rate is None else c.rate
        out["lmi_seconds"][j], out["lmi_solver"][j] = c.seconds, c.solver
        if c.feasible is None and events is not None:
            events.append({"k": int(k), "last_k": int(k), "count": 1, "kind": "lmi_failed",
                           "detail": f"estimates: {c.status}"})
        if truth:
            t = certify(a["A_true"][k], a["B_true"][k], a["K"][k], active)
            out["lmi_true_feasible"][j] = _code(t)
            out["lmi_true_rate"][j] = np.nan if t.rate is None else t.rate
            if t.feasible is None and events is not None:
                events.append({"k": int(k), "last_k": int(k), "count": 1,
                               "kind": "lmi_failed", "detail": f"true models: {t.status}"})
    return out


def lmi_summary(a: dict) -> dict | None:
    """``metrics.lmi``: how many steps were certified and where eq. (22) disagrees."""
    if "lmi_k" not in a:
        return None
    ks, feas = a["lmi_k"], a["lmi_feasible"]
    cond22 = a["sum_rho"][ks] < 1.0 if "sum_rho" in a else None
    out = {"steps": ks.tolist(), "certified": int((feas == 1).sum()),
           "infeasible": int((feas == 0).sum()), "no_answer": int((feas == -1).sum()),
           "best_rate": float(np.nanmin(a["lmi_rate"])) if (feas == 1).any() else None,
           "worst_rate": float(np.nanmax(a["lmi_rate"])) if (feas == 1).any() else None,
           "median_seconds": float(np.median(a["lmi_seconds"])) if ks.size else None}
    if cond22 is not None:
        cert = feas == 1
        out["certified_but_eq22_fails"] = ks[cert & ~cond22].tolist()
        out["eq22_holds_but_not_certified"] = ks[~cert & cond22].tolist()
    if "lmi_true_feasible" in a:
        out["true_models_certified"] = int((a["lmi_true_feasible"] == 1).sum())
    return out
