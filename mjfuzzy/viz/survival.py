"""Survival curves of a sweep's cells: the share of episodes not failed (diverged) by step
k, per controller, Kaplan-Meier with its 95% band (episodes that never failed are censored
at the run's end)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["survival_plot"]


def survival_plot(panels, path) -> None:
    """One panel per cell (``panels``:
    :func:`mjfuzzy.studies.sweep.survival.survival_panels`), a step line and band per
    controller."""
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 3.8), squeeze=False,
                             sharey=True)
    for ax, panel in zip(axes[0], panels, strict=True):
        for i, (name, km) in enumerate(panel["curves"].items()):
            color = f"C{i}"
            label = f"{name} ({panel['failed'][name]} of {panel['episodes'][name]} failed)"
            ax.step(km["k"], km["S"], where="post", color=color, label=label)
            ax.fill_between(km["k"], km["low"], km["high"], step="post", color=color,
                            alpha=0.18, linewidth=0)
        ax.set_title(panel["title"], fontsize=9)
        ax.set_xlabel("step k")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    axes[0][0].set_ylabel("share not failed (Kaplan-Meier, 95%)")
    fig.suptitle("time to failure (diverged); censored at the run's end", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
