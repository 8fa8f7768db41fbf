"""Figures of a run (matplotlib, PNG), numbered as in the paper.

Pendulum: Fig. 2 (u), Fig. 3 (x1, x_hat1 and their error), Fig. 4 (x2, x_hat2, error).
Arm: Figs. 6-9 (x1..x4 with estimates and errors), Fig. 10 (u). Both: the stability
quantities over k. :func:`overlay` draws two runs on top of each other.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["paper_figures", "stability_figure", "state_figure", "input_figure", "overlay",
           "run_label", "ensemble_figure"]

FIG_NUMBERS = {"pendulum": {"states": (3, 4), "input": 2},
               "arm": {"states": (6, 7, 8, 9), "input": 10}}


def _save(fig, path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def run_label(tr) -> str:
    """``"arm/grid on arm-mujoco"``: scenario, rule layout and plant, from the run's config."""
    c = tr.config
    return f"{c['scenario']}/{c['layout']} on {c['plant']['name']}"


def _symlog_for(ax, values) -> None:
    """Symlog y axis whose linear band sits 6 decades below the peak: round-off after the
    transient (1e-35) draws as zero instead of being autoscaled into view."""
    finite = np.abs(values[np.isfinite(values)])
    peak = float(finite.max()) if finite.size else 0.0
    if peak > 0:
        ax.set_yscale("symlog", linthresh=max(peak * 1e-6, 1e-300))


#: Values beyond this magnitude are left out of a plot: matplotlib cannot place ticks near
#: the float limit (a run from x0 = (0, 1e308)). They stay in trajectory.npz.
DRAWABLE = 1e100


def _d(values):
    """``values`` with non-drawable magnitudes (> :data:`DRAWABLE`, inf) set to NaN."""
    v = np.asarray(values, float)
    with np.errstate(invalid="ignore"):
        return np.where(np.abs(v) <= DRAWABLE, v, np.nan)


def _k(tr):
    return np.arange(tr.x.shape[0])


def _mark_changes(ax, tr):
    for k in tr.config.get("schedule", {}):
        ax.axvline(int(k), color="0.6", ls=":", lw=1)


def state_figure(tr, i: int, path, number: int | None = None, name: str | None = None):
    """x_i and x_hat_i over k (a) and the error x_i - x_hat_i (b)."""
    k = _k(tr)
    label = name or tr.config["plant"]["states"][i]
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a.plot(k, _d(tr.x[:, i]), label=f"x{i + 1}", lw=1.6)
    a.plot(k, _d(tr.x_hat[:, i]), "--", label=f"x̂{i + 1}", lw=1.2)
    a.set_ylabel(label)
    a.legend(loc="best")
    a.grid(alpha=0.3)
    _mark_changes(a, tr)
    with np.errstate(invalid="ignore", over="ignore"):
        err = _d(tr.x[:, i] - tr.x_hat[:, i])
    b.plot(k, err, color="C3", lw=1.0)
    _symlog_for(b, err)
    b.set_ylabel(f"x{i + 1} - x̂{i + 1} (symlog)")
    b.set_xlabel("k")
    b.grid(alpha=0.3)
    _mark_changes(b, tr)
    title = f"Fig. {number}: " if number else ""
    fig.suptitle(f"{title}{run_label(tr)}: x{i + 1} and its estimate (a), error (b)")
    return _save(fig, path)


def input_figure(tr, path, number: int | None = None):
    """The control signal u(k)."""
    k = np.arange(tr.u.shape[0])
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for j in range(tr.u.shape[1]):
        ax.plot(k, _d(tr.u[:, j]), label=tr.config["plant"]["inputs"][j], lw=1.2)
    ax.set_xlabel("k")
    ax.set_ylabel("u")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    _mark_changes(ax, tr)
    title = f"Fig. {number}: " if number else ""
    ax.set_title(f"{title}{run_label(tr)}: control signal (symlog)")
    return _save(fig, path)


def stability_figure(tr, path):
    """sum_i alpha_i lambda_i,max (eq. 22, both variants) and V, V1, V2 + V3 (eq. 18)."""
    k = np.arange(tr.u.shape[0])
    kk = _k(tr)
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    a.semilogy(k, _d(tr.sum_rho), label="Σ αᵢ max_j ρ(G_ij)")
    a.semilogy(k, _d(tr.sum_norm), label="Σ αᵢ max_j ‖G_ij‖₂")
    a.axhline(1.0, color="k", lw=1, ls="--", label="eq. (22) bound")
    if "lmi_k" in tr.arrays:  # --certify: the LMI certificate's rate beside eq. (22)
        ks, feas, rate = tr.lmi_k, tr.lmi_feasible, tr.lmi_rate
        a.plot(ks[feas == 1], rate[feas == 1], "o", color="C2", ms=4,
               label="LMI certificate: rate ρ (estimates)")
        if (feas != 1).any():
            a.plot(ks[feas != 1], np.ones((feas != 1).sum()), "x", color="C3", ms=6,
                   label="LMI: not certified (estimates)")
        if "lmi_true_feasible" in tr.arrays:
            tf = tr.lmi_true_feasible
            a.plot(ks[tf == 1], tr.lmi_true_rate[tf == 1], "^", color="C4", ms=4, mfc="none",
                   label="LMI: plant's own models certified")
    a.set_ylabel("eq. (22) sum")
    a.legend(loc="best", fontsize=8)
    a.grid(alpha=0.3, which="both")
    _mark_changes(a, tr)
    # Floor at 1e-12 of the peak: exact zeros (a perfect initial estimate) stay visible.
    floor = 1e-12 * max(float(np.nanmax(_d(tr.V))) if np.isfinite(_d(tr.V)).any() else 1.0,
                        1e-300)
    b.semilogy(kk, _d(np.maximum(tr.V, floor)), label="V = V1 + V2 + V3")
    b.semilogy(kk, _d(np.maximum(tr.V1, floor)), label="V1 = ‖x‖", lw=1)
    b.semilogy(kk, _d(np.maximum(tr.V2 + tr.V3, floor)), label="V2 + V3 (estimate errors)", lw=1)
    b.set_xlabel("k")
    b.set_ylabel("Lyapunov terms")
    b.legend(loc="best", fontsize=8)
    b.grid(alpha=0.3, which="both")
    _mark_changes(b, tr)
    fig.suptitle(f"{run_label(tr)}: stability monitor")
    return _save(fig, path)


def paper_figures(tr, out_dir) -> list[Path]:
    """Every figure of the paper for this run, plus the stability monitor where the run
    has its per-step arrays (not with ``--monitor summary``/``off``, nor for a controller
    without a T-S model)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    system = "arm" if tr.x.shape[1] == 4 else "pendulum"
    nums = FIG_NUMBERS[system]
    paths = [input_figure(tr, out / f"fig{nums['input']:02d}_u.png", nums["input"])]
    for i, num in enumerate(nums["states"]):
        paths.append(state_figure(tr, i, out / f"fig{num:02d}_x{i + 1}.png", num))
    if "sum_rho" in tr.arrays:  # the monitor's per-step arrays (--monitor full, a PDC law)
        paths.append(stability_figure(tr, out / "stability.png"))
    return paths


def overlay(trajs: dict, path, title: str = ""):
    """States and inputs of several runs ``{label: Trajectory}`` on shared axes."""
    first = next(iter(trajs.values()))
    n, m = first.x.shape[1], first.u.shape[1]
    fig, axes = plt.subplots(n + m, 1, figsize=(7, 1.8 * (n + m) + 0.8), sharex=True)
    for c, (label, tr) in enumerate(trajs.items()):
        k = _k(tr)
        for i in range(n):
            axes[i].plot(k, _d(tr.x[:, i]), color=f"C{c}", lw=1.4, label=f"{label} x")
            axes[i].plot(k, _d(tr.x_hat[:, i]), color=f"C{c}", lw=0.9, ls="--",
                         label=f"{label} x̂")
            axes[i].set_ylabel(first.config["plant"]["states"][i], fontsize=8)
        for j in range(m):
            axes[n + j].plot(np.arange(tr.u.shape[0]), _d(tr.u[:, j]), color=f"C{c}", lw=1.1,
                             label=label)
            axes[n + j].set_ylabel(first.config["plant"]["inputs"][j], fontsize=8)
            axes[n + j].set_yscale("symlog", linthresh=1.0)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=7, ncol=2)
    axes[-1].set_xlabel("k")
    fig.suptitle(title)
    return _save(fig, path)


def ensemble_figure(batch, path):
    """Every episode of a batch: each state over k (settled, not settled and diverged
    episodes in their own colours) and the settle steps."""
    eps = batch.episodes()
    ms = [tr.metrics() for tr in eps]
    n = eps[0].x.shape[1]
    colour = {"settled": "C2", "not settled": "C0", "diverged": "C3"}
    fig, axes = plt.subplots(n + 1, 1, figsize=(7, 1.7 * (n + 1) + 0.8))
    for tr, m in zip(eps, ms, strict=True):
        k = _k(tr)
        for i in range(n):
            axes[i].plot(k, _d(tr.x[:, i]), color=colour[m["outcome"]], lw=0.6, alpha=0.5)
    for i in range(n):
        axes[i].set_ylabel(eps[0].config["plant"]["states"][i], fontsize=8)
        axes[i].grid(alpha=0.3)
        _mark_changes(axes[i], eps[0])
    axes[n - 1].set_xlabel("k")
    settle = [m["settle_step"] for m in ms if m["settle_step"] is not None]
    counts = {o: sum(m["outcome"] == o for m in ms) for o in colour}
    ax = axes[n]
    if settle:
        ax.hist(settle, bins=min(30, max(5, len(set(settle)))), color="C2")
    ax.set_xlabel("settle step k")
    ax.set_ylabel("episodes")
    ax.set_title(", ".join(f"{v} {o}" for o, v in counts.items()), fontsize=9,
                 color="0.2")
    fig.suptitle(f"{len(eps)} episodes of {run_label(eps[0])}")
    return _save(fig, path)
