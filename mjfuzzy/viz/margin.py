"""A margin study's picture: the settled fraction at every value tried, per controller,
with its Wilson 95% interval, the target, and each breaking point's interval shaded."""

from __future__ import annotations

__all__ = ["margin_plot"]


def margin_plot(record: dict, path, log: bool) -> None:
    """Draw ``record`` (``margin.json``) into ``path``; ``log``: a log value axis (scale
    axes)."""
    # deferred: matplotlib (~0.3 s to import), only when a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: (as above)

    names = list(record["controllers"])
    fig, axes = plt.subplots(len(names), 1, figsize=(7.0, 2.4 * len(names) + 0.6),
                             squeeze=False, sharex=True)
    for i, (ax, name) in enumerate(zip(axes[:, 0], names, strict=True)):
        entry, color = record["controllers"][name], f"C{i}"
        rows = [entry["nominal"]] + [e for d in ("down", "up") if d in entry
                                     for e in entry[d]["evaluations"]]
        rows.sort(key=lambda r: r["value"])
        v = [r["value"] for r in rows]
        f = [r["settled"] / r["episodes"] for r in rows]
        lo = [r["settled"] / r["episodes"] - r["settled_ci"][0] for r in rows]
        hi = [r["settled_ci"][1] - r["settled"] / r["episodes"] for r in rows]
        ax.errorbar(v, f, yerr=[lo, hi], fmt="o", ms=3.5, color=color, capsize=2, lw=0.8,
                    label=f"{name}: settled (Wilson 95%)")
        ax.axhline(record["target"], color="0.35", ls=":", lw=1,
                   label=f"target {record['target']:g} (the lower bound must reach it)")
        ax.axvline(record["nominal"], color="0.5", lw=0.8)
        for d in ("down", "up"):
            br = entry.get(d)
            if br and br["first_fail"] is not None:
                a = br["first_fail"] if br["last_pass"] is None else br["last_pass"]
                ax.axvspan(min(a, br["first_fail"]), max(a, br["first_fail"]), color=color,
                           alpha=0.25, lw=0)
                ax.axvline(br["first_fail"], color=color, ls="--", lw=1)
        if log:
            ax.set_xscale("log")
        ax.set_ylim(-0.04, 1.04)
        ax.set_ylabel("settled")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    what = "scale" if record.get("scale") else "value"
    axes[-1, 0].set_xlabel(f"{record['axis']} ({what}; grey: nominal; dashed: the first "
                           "value that fails)", fontsize=9)
    fig.suptitle(f"breaking points along {record['axis']}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
