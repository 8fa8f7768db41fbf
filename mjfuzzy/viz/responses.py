"""Time responses of several controllers side by side (matplotlib, PNG): one column per
panel (e.g. a sweep's nominal cell and its worst cell, every controller from the same
start), the state's largest component on a log axis above and the inputs below."""

from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

__all__ = ["time_response_plot", "MAX_INPUT_LINES"]

#: Up to this many inputs each has its own line (style); beyond it, max_j |u_j| is drawn.
MAX_INPUT_LINES = 3
_STYLES = ("-", "--", ":")


def _finite(a) -> np.ndarray:
    """``a`` as a float array with every non-finite sample NaN (a gap in the line)."""
    a = np.array(a, dtype=float)
    a[~np.isfinite(a)] = np.nan
    return a


def _columns(a) -> np.ndarray:
    """A (steps, width) float array of a trajectory given as (steps,) or (steps, width)."""
    a = _finite(a)
    return a[:, None] if a.ndim == 1 else a.reshape(a.shape[0], -1)


def _state_norm(x) -> np.ndarray:
    """max_i |x_i(k)| per sample; NaN where any component is not finite or the norm is 0
    (neither has a place on a log axis)."""
    X = _columns(x)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        v = np.abs(X).max(axis=1) if X.shape[1] else np.full(X.shape[0], np.nan)
    v[~(v > 0)] = np.nan
    return v


def _last_finite(v) -> int | None:
    idx = np.flatnonzero(np.isfinite(v))
    return None if idx.size == 0 else int(idx[-1])


def time_response_plot(panels, path, title: str = "") -> Path:
    """Each panel's runs over time, one column per panel.

    Parameters
    ----------
    panels : list of dict
        ``{"title": str, "dt": float, "band": float | None, "runs": [run, ...]}``, each
        run ``{"controller": str, "x": (T+1, n) array, "u": (T, m) array, "status": str}``
        (``u`` and ``status`` may be left out). A controller has the same colour in every
        panel. Non-finite samples (a diverged run is NaN after it stops) are gaps; the
        last finite state of a run that ends early is marked with a cross.
    path : path-like
        The PNG to write.
    title : str
        The figure's title.

    Returns
    -------
    pathlib.Path
        ``path``.

    Notes
    -----
    Top row: max_i |x_i(k)| against t = k dt on a log axis, the settle band (where given)
    as a dashed line, a legend naming each run's controller and status. Bottom row: the
    inputs u_j(k) held over each period, one line style per input for up to
    :data:`MAX_INPUT_LINES` inputs, else max_j |u_j(k)| (as the axis label says).

    Raises
    ------
    ValueError
        If ``panels`` is empty.
    """
    fig = _response_figure(panels, title)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def _response_figure(panels, title=""):
    """The time responses' Figure, not saved (:func:`time_response_plot`)."""
    panels = list(panels)
    if not panels:
        raise ValueError("time_response_plot needs at least one panel")
    names = []
    for p in panels:
        for r in p.get("runs", ()):
            if str(r["controller"]) not in names:
                names.append(str(r["controller"]))
    cmap = plt.get_cmap("tab10" if len(names) <= 10 else "tab20")
    # the first controllers drawn wider, so that identical runs (all diverging the same
    # way under a saturated input) show as nested lines rather than the last one alone
    style = {n: (cmap(i % cmap.N), max(1.0, 2.8 - 0.6 * i)) for i, n in enumerate(names)}
    fig, axes = plt.subplots(2, len(panels), figsize=(4.6 * len(panels) + 0.6, 6.0),
                             squeeze=False, sharex="col", sharey="row",
                             layout="constrained")
    try:
        if _draw_panels(axes, panels, style):
            axes[0, 0].set_yscale("log")  # shared by the row
    except BaseException:
        plt.close(fig)  # a bad run (say, a 3-D state) leaves no figure open
        raise
    if title:
        fig.suptitle(title, fontsize=11)
    return fig


def _draw_panels(axes, panels, style) -> bool:
    """Draw each panel into its column of ``axes``; whether any state is positive (a
    log axis can show it)."""
    any_positive = False
    for col, p in enumerate(panels):
        top, bottom = axes[0, col], axes[1, col]
        dt = float(p.get("dt", 1.0))
        widths = [_columns(r["u"]).shape[1] for r in p.get("runs", ())
                  if r.get("u") is not None]
        m = max(widths, default=0)
        pooled = m > MAX_INPUT_LINES
        for r in p.get("runs", ()):
            name = str(r["controller"])
            c, lw = style[name]
            v = _state_norm(r["x"])
            t = np.arange(v.size) * dt
            status = r.get("status")
            label = f"{name} ({status})" if status else name
            top.plot(t, v, color=c, linewidth=lw, label=label)
            last = _last_finite(v)
            if last is not None:
                any_positive = True
                if last < v.size - 1:  # stopped early (diverged): where it was last seen
                    top.plot(t[last], v[last], "x", color=c, markersize=7, mew=2)
            if r.get("u") is None:
                continue
            U = _columns(r["u"])
            lw = max(0.9, lw - 0.8)  # steps: thinner
            tu = np.arange(U.shape[0]) * dt
            if pooled:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    bottom.plot(tu, np.abs(U).max(axis=1), color=c, linewidth=lw,
                                drawstyle="steps-post")
            else:
                for j in range(U.shape[1]):
                    bottom.plot(tu, U[:, j], color=c, linewidth=lw,
                                linestyle=_STYLES[j % len(_STYLES)], drawstyle="steps-post")
        band = p.get("band")
        if band is not None and np.isfinite(band) and band > 0:
            top.axhline(band, color="0.35", linestyle="--", linewidth=1.0,
                        label=f"settle band {band:.3g}")
        if 1 < m <= MAX_INPUT_LINES:
            bottom.legend(handles=[Line2D([], [], color="0.3", linestyle=_STYLES[j],
                                          label=f"$u_{{{j + 1}}}$") for j in range(m)],
                          fontsize=7, loc="best")
        top.set_title(str(p.get("title", "")), fontsize=10)
        top.legend(fontsize=7, loc="best")
        bottom.set_xlabel("t (s)")
        if col == 0:
            top.set_ylabel(r"$\mathrm{max}_i\,|x_i(k)|$")
        bottom.set_ylabel(rf"$\mathrm{{max}}_j\,|u_j(k)|$ over the {m} inputs" if pooled else
                          r"$u(k)$" if m <= 1 else r"$u_j(k)$")
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
    return any_positive
