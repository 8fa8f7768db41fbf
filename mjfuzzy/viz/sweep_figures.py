"""Figures of a sweep's Dataset (matplotlib, PNG): heatmaps over two axes, one panel per
value of a third, and line plots with quantile bands over one axis.

The Dataset is the one :func:`mjfuzzy.studies.sweep.run_sweep` returns: per-episode
variables over ``(axes..., seed)`` and per-cell ones (``settled_fraction``,
``median_settle_step``, ...) over the axes; a random design has one ``sample`` dimension
with the axes as coordinates along it (drawn as a scatter).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import warnings

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["heatmap", "line_plot", "scatter_plot", "paired_heatmap", "tick_labels",
           "LABELS"]

LABELS = {"settled_fraction": "settled fraction", "median_settle_step": "median settle step",
          "diverged_fraction": "diverged fraction", "worst_final_norm_x": "worst final |x|",
          "settle_step": "settle step", "final_norm_x": "final |x|",
          "median_rms_x": "median RMS |x|"}


def tick_labels(values, digits: int = 3) -> list[str]:
    """Axis values as text: numbers to ``digits`` significant digits, names as they are."""
    return [f"{v:.{digits}g}" if isinstance(v, (float, int, np.floating, np.integer))
            and not isinstance(v, bool) else str(v) for v in values]


def heatmap(ds, var: str, x: str, y: str, path, facet: str | None = None,
            title: str = "") -> Path:
    """``var`` over axes ``x`` (columns) and ``y`` (rows), one panel per value of
    ``facet``; any other axis is averaged over (named in the title)."""
    da = ds[var]
    others = [d for d in da.dims if d not in (x, y, facet)]
    if others:
        da = da.mean(others)
    facets = [None] if facet is None else list(ds[facet].values)
    fig, axes = plt.subplots(1, len(facets), figsize=(3.4 * len(facets) + 1.2, 3.4),
                             squeeze=False)
    fraction = var.endswith("fraction")
    vals = da.values.astype(float)
    vmin, vmax = (0.0, 1.0) if fraction else (np.nanmin(vals) if np.isfinite(vals).any()
                                              else 0.0,
                                              np.nanmax(vals) if np.isfinite(vals).any()
                                              else 1.0)
    cmap = plt.get_cmap("viridis" if fraction else "magma_r").with_extremes(bad="0.85")
    im = None
    for ax, f in zip(axes[0], facets, strict=True):
        part = da if f is None else da.sel({facet: f})
        Z = part.transpose(y, x).values.astype(float)
        im = ax.imshow(Z, origin="lower", aspect="auto", cmap=cmap, vmin=vmin, vmax=vmax)
        ax.set_xticks(range(Z.shape[1]), tick_labels(ds[x].values), rotation=45)
        ax.set_yticks(range(Z.shape[0]), tick_labels(ds[y].values))
        ax.set_xlabel(x)
        if ax is axes[0][0]:
            ax.set_ylabel(y)
        for (i, j), v in np.ndenumerate(Z):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.2g}" if fraction or abs(v) < 10 else f"{v:.0f}",
                        ha="center",
                        va="center", fontsize=7,
                        color="white" if (v - vmin) < 0.5 * (vmax - vmin) else "black")
            else:
                ax.text(j, i, "–", ha="center", va="center", fontsize=7, color="0.4")
        if f is not None:
            ax.set_title(f"{facet} = {tick_labels([f])[0]}", fontsize=9)
    fig.colorbar(im, ax=axes[0].tolist(), label=LABELS.get(var, var), shrink=0.9)
    return _finish(fig, title or LABELS.get(var, var), others, path, 10)


def _finish(fig, head: str, averaged, path, fontsize) -> Path:
    """Title (naming the axes averaged over), save and close a panel figure."""
    if averaged:
        head += f" (mean over {', '.join(averaged)})"
    fig.suptitle(head, fontsize=fontsize)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def line_plot(ds, axis: str, path, title: str = "") -> Path:
    """Over one axis: the settle step's median and 10-90% band over every settled
    episode of the other axes and seeds, and the settled fraction."""
    settle = ds["settle_step"].where(ds["status"] == 0).astype(float)
    settle = settle.stack(rest=[d for d in settle.dims if d != axis]).transpose(axis, "rest")
    vals = ds[axis].values
    xs = np.arange(len(vals)) if vals.dtype.kind in "OUS" else vals.astype(float)
    S = settle.values
    with np.errstate(all="ignore"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows: no settled run
            med = np.nanmedian(S, axis=1)
            lo, hi = np.nanpercentile(S, 10, axis=1), np.nanpercentile(S, 90, axis=1)
    frac = (ds["status"] == 0).mean([d for d in ds["status"].dims if d != axis]).values
    fig, ax = plt.subplots(figsize=(5.6, 3.4))
    ax.fill_between(xs, lo, hi, alpha=0.3, color="C0", label="10-90% of settled episodes")
    ax.plot(xs, med, "o-", color="C0", label="median settle step")
    ax.set_xlabel(axis)
    ax.set_ylabel("settle step k")
    if vals.dtype.kind in "OUS":
        ax.set_xticks(xs, tick_labels(vals))
    elif np.all(vals > 0) and vals.max() / vals.min() > 20:
        ax.set_xscale("log")
    ax2 = ax.twinx()
    ax2.plot(xs, frac, "s--", color="C3", label="settled fraction")
    ax2.set_ylim(-0.05, 1.05)
    ax2.set_ylabel("settled fraction", color="C3")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="best")
    ax.set_title(title or f"settling over {axis}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def scatter_plot(ds, var: str, x: str, y: str, path, title: str = "") -> Path:
    """A random design's cells at their (x, y) values, coloured by ``var``."""
    fig, ax = plt.subplots(figsize=(4.8, 3.8))
    v = ds[var].values.astype(float)
    fraction = var.endswith("fraction")
    sc = ax.scatter(ds[x].values, ds[y].values, c=v, cmap="viridis" if fraction else "magma_r",
                    vmin=0 if fraction else None, vmax=1 if fraction else None, s=28,
                    edgecolors="k", linewidths=0.3, plotnonfinite=True)
    fig.colorbar(sc, ax=ax, label=LABELS.get(var, var))
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(title or LABELS.get(var, var), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def paired_heatmap(ds, path, title: str = "") -> Path:
    """Each controller's paired difference of settled fraction against the reference
    (``ds.attrs["paired_reference"]``), one panel per controller, over the first two other
    axes (one row if there is one); a cell whose 95% interval includes 0 is hatched and
    its number shown in brackets (no evidence of a difference there)."""
    ref = ds.attrs.get("paired_reference", "adaptive")
    others = [d for d in ds["paired_settled_diff"].dims if d != "controller"]
    x = others[0] if others else None
    y = others[1] if len(others) > 1 else None
    rest = others[2:]
    names = [c for c in ds["controller"].values if str(c) != ref]
    fig, axes = plt.subplots(1, max(len(names), 1), figsize=(3.6 * max(len(names), 1) + 1.2,
                                                              3.4), squeeze=False)
    cmap = plt.get_cmap("RdBu").with_extremes(bad="0.85")
    im = None
    for ax, name in zip(axes[0], names, strict=False):
        def cut(var, name=name):
            da = ds[var].sel(controller=name)
            if rest:
                da = da.mean(rest)
            order = [d for d in (y, x) if d is not None]
            Z = da.transpose(*order).values.astype(float) if order else da.values[None, None]
            return Z if Z.ndim == 2 else Z[None, :]
        Z, lo, hi = cut("paired_settled_diff"), cut("paired_ci_low"), cut("paired_ci_high")
        im = ax.imshow(Z, origin="lower", aspect="auto", cmap=cmap, vmin=-1, vmax=1)
        for (i, j), v in np.ndenumerate(Z):
            if not np.isfinite(v):
                ax.text(j, i, "–", ha="center", va="center", fontsize=7, color="0.4")
                continue
            zero_inside = lo[i, j] <= 0 <= hi[i, j]
            if zero_inside:
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///",
                                           edgecolor="0.55", linewidth=0))
            ax.text(j, i, f"({v:+.2f})" if zero_inside else f"{v:+.2f}", ha="center",
                    va="center", fontsize=7, color="white" if abs(v) > 0.6 else "black")
        if x is not None:
            ax.set_xticks(range(Z.shape[1]), tick_labels(ds[x].values), rotation=45)
            ax.set_xlabel(x)
        if y is not None:
            ax.set_yticks(range(Z.shape[0]), tick_labels(ds[y].values))
            if ax is axes[0][0]:
                ax.set_ylabel(y)
        else:
            ax.set_yticks([])
        ax.set_title(f"{name} − {ref}", fontsize=9)
    if im is not None:
        fig.colorbar(im, ax=axes[0].tolist(), label="paired difference of settled fraction",
                     shrink=0.9)
    head = title or ("settled fraction against the " + ref + " controller on the same "
                     "episodes (hatched, bracketed: 95% interval includes 0)")
    return _finish(fig, head, rest, path, 9)
