"""Figures of a sweep's Dataset (matplotlib, PNG): heatmaps over two axes, one panel per
value of a third, and line plots with interval bands over one axis (one line per
controller where the sweep has a ``controller`` axis).

The Dataset is the one :func:`mjfuzzy.studies.sweep.run_sweep` returns: per-episode
variables over ``(axes..., seed)`` and per-cell ones (``settled_fraction``,
``median_settle_step``, ...) over the axes; a random design has one ``sample`` dimension
with the axes as coordinates along it (drawn as a scatter).

Every number written on a coloured cell is black or white, whichever contrasts more with
that cell's colour (:func:`readable_text_colour`, WCAG 2 relative luminance).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["heatmap", "line_plot", "scatter_plot", "paired_heatmap", "tick_labels",
           "readable_text_colour", "LABELS", "FAILS_NOMINAL"]

LABELS = {"settled_fraction": "settled fraction", "median_settle_step": "median settle step",
          "diverged_fraction": "diverged fraction", "worst_final_norm_x": "worst final |x|",
          "settle_step": "settle step", "final_norm_x": "final |x|",
          "median_rms_x": "median RMS |x|"}

#: The suffix of a paired panel's title whose controller fails at the nominal cell.
FAILS_NOMINAL = "— fails without any mismatch"

#: Status code of a settled episode (mjfuzzy.studies.sweep.cell.STATUS_CODES; viz may not
#: import studies); a negative code is an episode not run.
_SETTLED = 0
_DPI = 110
_NAN_TEXT = "0.35"  # the dash of an empty cell, on the light-grey "bad" colour (contrast 5.6)


def tick_labels(values, digits: int = 3) -> list[str]:
    """Axis values as text: numbers to ``digits`` significant digits, names as they are."""
    return [f"{v:.{digits}g}" if isinstance(v, (float, int, np.floating, np.integer))
            and not isinstance(v, bool) else str(v) for v in values]


def _luminance(rgba) -> float:
    """WCAG 2 relative luminance of a colour (alpha composited over white)."""
    r, g, b, a = mcolors.to_rgba(rgba)
    rgb = np.array([r, g, b]) * a + (1.0 - a)  # over the white figure
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    return float(lin @ np.array([0.2126, 0.7152, 0.0722]))


def readable_text_colour(rgba) -> str:
    """``"black"`` or ``"white"``: whichever has the higher WCAG contrast ratio against
    a background of colour ``rgba``.

    Parameters
    ----------
    rgba : colour
        Any matplotlib colour: an RGB(A) tuple in [0, 1] (as a colormap returns), a name,
        a hex string or a grey level such as ``"0.85"``; a translucent one is taken over
        white.

    Returns
    -------
    str
        ``"black"`` where ``(L + 0.05) / 0.05 >= 1.05 / (L + 0.05)`` (``L``: the
        background's relative luminance), else ``"white"``.
    """
    lum = _luminance(rgba)
    return "black" if (lum + 0.05) / 0.05 >= 1.05 / (lum + 0.05) else "white"


def _cell_text(ax, im, j, i, v, text, fontsize=7):
    """``text`` centred on cell (row ``i``, column ``j``) of image ``im``, in the colour
    that reads best on that cell's colour (from the image's own colormap and norm)."""
    colour = readable_text_colour(im.to_rgba(v)) if np.isfinite(v) else _NAN_TEXT
    return ax.text(j, i, text, ha="center", va="center", fontsize=fontsize, color=colour)


def _heatmap_figure(ds, var, x, y, facet=None, title=""):
    """The heatmap's Figure, titled, not saved (:func:`heatmap`)."""
    da = ds[var]
    others = [d for d in da.dims if d not in (x, y, facet)]
    if others:
        da = da.mean(others)
    facets = [None] if facet is None else list(ds[facet].values)
    fig, axes = plt.subplots(1, len(facets), figsize=(3.4 * len(facets) + 1.2, 3.6),
                             squeeze=False, layout="constrained")
    fraction = var.endswith("fraction")
    vals = da.values.astype(float)
    finite = np.isfinite(vals).any()
    vmin, vmax = (0.0, 1.0) if fraction else (np.nanmin(vals) if finite else 0.0,
                                              np.nanmax(vals) if finite else 1.0)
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
            shown = ("–" if not np.isfinite(v) else
                     f"{v:.2g}" if fraction or abs(v) < 10 else f"{v:.0f}")
            _cell_text(ax, im, j, i, v, shown)
        if f is not None:
            ax.set_title(f"{facet} = {tick_labels([f])[0]}", fontsize=9)
    fig.colorbar(im, ax=axes[0].tolist(), label=LABELS.get(var, var), shrink=0.9)
    _title(fig, title or LABELS.get(var, var), others, 10)
    return fig


def heatmap(ds, var: str, x: str, y: str, path, facet: str | None = None,
            title: str = "") -> Path:
    """``var`` over axes ``x`` (columns) and ``y`` (rows), one panel per value of
    ``facet``; any other axis is averaged over (named in the title). Each cell's number
    is in the text colour that reads best on that cell (:func:`readable_text_colour`)."""
    return _save(_heatmap_figure(ds, var, x, y, facet, title), path)


def _title(fig, head: str, averaged, fontsize, colour="black"):
    """The figure's title, naming the axes averaged over."""
    if averaged:
        head += f" (mean over {', '.join(averaged)})"
    fig.suptitle(head, fontsize=fontsize, color=colour)


def _save(fig, path) -> Path:
    """Save (PNG, tight) and close a figure."""
    fig.savefig(path, dpi=_DPI, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def _finish(fig, head: str, averaged, path, fontsize) -> Path:
    """Title (naming the axes averaged over), save and close a panel figure."""
    _title(fig, head, averaged, fontsize)
    return _save(fig, path)


# ---- line plots


def _codes(values) -> np.ndarray:
    """Integer codes (-1: none), also from a store read with NaN for missing values."""
    values = np.asarray(values)
    if values.dtype.kind == "f":
        values = np.where(np.isfinite(values), values, -1)
    return values.astype(np.int64)


def _wilson(k: int, n: int) -> tuple[float, float]:
    """Wilson score 95% interval of ``k / n`` (NaN, NaN with no episode)."""
    if n == 0:
        return (np.nan, np.nan)
    from scipy import stats  # deferred: scipy.stats ~0.3 s to import, only for line plots

    ci = stats.binomtest(int(k), int(n)).proportion_ci(method="wilson")
    return (float(ci.low), float(ci.high))


def _pooled(ds, axis: str, controller=None) -> dict:
    """Per value of ``axis`` (episodes of every other axis and seed pooled; only
    ``controller``'s where given): the settled fraction of the episodes run (status >= 0)
    with its Wilson 95% interval, and the median and 10-90% range of the settle step of
    the settled episodes."""
    status, settle = ds["status"], ds["settle_step"]
    if controller is not None:
        status = status.sel(controller=controller)
        settle = settle.sel(controller=controller)
    rest = [d for d in status.dims if d != axis]
    size = ds.sizes[axis]
    S = _codes(status.transpose(axis, *rest).values).reshape(size, -1)
    K = _codes(settle.transpose(axis, *rest).values).reshape(size, -1)
    out = {k: np.full(size, np.nan) for k in ("frac", "lo", "hi", "med", "p10", "p90")}
    out["n"] = np.zeros(size, dtype=int)
    for a in range(size):
        run, settled = S[a] >= 0, S[a] == _SETTLED
        n, k = int(run.sum()), int(settled.sum())
        out["n"][a] = n
        if n:
            out["frac"][a] = k / n
            out["lo"][a], out["hi"][a] = _wilson(k, n)
        if k:
            steps = K[a][settled].astype(float)
            out["med"][a] = np.median(steps)
            out["p10"][a], out["p90"][a] = np.percentile(steps, [10, 90])
    return out


def _positions(vals):
    """x positions of an axis's values and whether they are categories (names, or
    numbers with a non-finite one such as an unlimited input)."""
    if vals.dtype.kind in "OUSb" or not np.isfinite(vals.astype(float)).all():
        return np.arange(len(vals), dtype=float), True
    return vals.astype(float), False


def _controller_colours(names) -> dict:
    cmap = plt.get_cmap("tab10" if len(names) <= 10 else "tab20")
    return {n: cmap(i % cmap.N) for i, n in enumerate(names)}


def _line_figure(ds, axis: str, title: str = ""):
    """The line plot's Figure, not saved (:func:`line_plot`)."""
    vals = ds[axis].values
    controllers = ([str(c) for c in ds["controller"].values]
                   if "controller" in ds["status"].dims else [])
    rest = [d for d in ds["status"].dims if d != axis and d != "controller"]
    pooled = "pooled over " + (", ".join(d for d in rest if d != "seed") + " and "
                               if len(rest) > 1 else "") + "seeds"
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.0, 5.6), sharex=True,
                                      layout="constrained")
    top.set_ylabel("settled fraction\n(band: Wilson 95%)")
    bottom.set_ylabel("settle step k of settled\nepisodes (median, 10-90%)")
    top.set_ylim(-0.04, 1.04)
    if axis == "controller":
        top.set_ylabel("settled fraction\n(bars: Wilson 95%)")
        colours = _controller_colours(controllers)
        xs = np.arange(len(controllers), dtype=float)
        for x, name in zip(xs, controllers, strict=True):
            r = _pooled(ds.sel(controller=[name]), "controller")
            c = colours[name]
            if np.isfinite(r["frac"][0]):
                top.errorbar([x], r["frac"], yerr=[r["frac"] - r["lo"], r["hi"] - r["frac"]],
                             fmt="o", color=c, capsize=5, label=name)
            if np.isfinite(r["med"][0]):
                bottom.errorbar([x], r["med"], yerr=[r["med"] - r["p10"], r["p90"] - r["med"]],
                                fmt="s", color=c, capsize=5, label=name)
        bottom.set_xticks(xs, controllers)
        bottom.set_xlim(-0.5, len(controllers) - 0.5)
    else:
        xs, categories = _positions(vals)
        groups = controllers or [None]
        colours = _controller_colours(controllers) if controllers else {None: "C0"}
        for name in groups:
            r = _pooled(ds, axis, name)
            c = colours[name]
            label = name if name is not None else "all episodes"
            top.fill_between(xs, r["lo"], r["hi"], color=c, alpha=0.18, linewidth=0)
            top.plot(xs, r["frac"], "o-", color=c, label=label)
            bottom.fill_between(xs, r["p10"], r["p90"], color=c, alpha=0.18, linewidth=0)
            bottom.plot(xs, r["med"], "s-", color=c, label=label)
        if categories:
            bottom.set_xticks(xs, tick_labels(vals))
        elif np.all(xs > 0) and xs.max() / xs.min() > 20:
            bottom.set_xscale("log")
        if controllers:
            top.legend(fontsize=7, loc="best", title="controller", title_fontsize=7)
    bottom.set_xlabel(axis)
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.suptitle((title or f"settling over {axis}") + f" ({pooled})", fontsize=10)
    return fig


def line_plot(ds, axis: str, path, title: str = "") -> Path:
    """Over one axis, the episodes of the other axes and seeds pooled: the settled
    fraction with its Wilson 95% interval (counting the episodes run, status >= 0) and, in
    a second panel, the median settle step of the settled episodes with their 10-90%
    range. With a ``controller`` dimension, one line (own colour, in the legend) per
    controller; over ``axis == "controller"`` the controllers are categories (points with
    error bars)."""
    return _save(_line_figure(ds, axis, title), path)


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
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return Path(path)


# ---- paired differences


def _paired_figure(ds, title="", failing=()):
    """The paired heatmap's Figure, titled, not saved (:func:`paired_heatmap`)."""
    ref = str(ds.attrs.get("paired_reference", "adaptive"))
    failing = {str(f) for f in failing}
    others = [d for d in ds["paired_settled_diff"].dims if d != "controller"]
    x = others[0] if others else None
    y = others[1] if len(others) > 1 else None
    rest = others[2:]
    names = [str(c) for c in ds["controller"].values if str(c) != ref]
    fig, axes = plt.subplots(1, max(len(names), 1), figsize=(3.6 * max(len(names), 1) + 1.2,
                                                              3.7), squeeze=False,
                             layout="constrained")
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
                _cell_text(ax, im, j, i, v, "–")
                continue
            zero_inside = lo[i, j] <= 0 <= hi[i, j]
            if zero_inside:
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///",
                                           edgecolor="0.55", linewidth=0))
            _cell_text(ax, im, j, i, v, f"({v:+.2f})" if zero_inside else f"{v:+.2f}")
        if x is not None:
            ax.set_xticks(range(Z.shape[1]), tick_labels(ds[x].values), rotation=45)
            ax.set_xlabel(x)
        else:
            ax.set_xticks([])
        if y is not None:
            ax.set_yticks(range(Z.shape[0]), tick_labels(ds[y].values))
            if ax is axes[0][0]:
                ax.set_ylabel(y)
        else:
            ax.set_yticks([])
        if name in failing:
            ax.set_title(f"{name} − {ref}\n{FAILS_NOMINAL}", fontsize=9, color="red")
            for spine in ax.spines.values():
                spine.set_edgecolor("red")
                spine.set_linewidth(3)
        else:
            ax.set_title(f"{name} − {ref}", fontsize=9)
    if im is not None:
        fig.colorbar(im, ax=axes[0].tolist(), label="paired difference of settled fraction",
                     shrink=0.9)
    head = title or ("settled fraction against the " + ref + " controller on the same "
                     "episodes (hatched, bracketed: 95% interval includes 0)")
    if rest:
        head += f" (mean over {', '.join(rest)})"
    if ref in failing:
        head += (f"\nthe reference {ref} fails without any mismatch: its comparisons "
                 "measure something else")
    _title(fig, head, (), 9, colour="red" if ref in failing else "black")
    return fig


def paired_heatmap(ds, path, title: str = "", failing=()) -> Path:
    """Each controller's paired difference of settled fraction against the reference
    (``ds.attrs["paired_reference"]``), one panel per controller, over the first two other
    axes (one row if there is one); a cell whose 95% interval includes 0 is hatched and
    its number shown in brackets (no evidence of a difference there).

    ``failing``: the names of the controllers that fail at the nominal cell (no mismatch);
    each one's panel has a red frame and its title says so (:data:`FAILS_NOMINAL`), and
    where the reference is one of them the figure's title says its comparisons measure
    something else."""
    return _save(_paired_figure(ds, title, failing), path)
