"""The sweep's figures (mjfuzzy.viz.sweep_figures) and the time responses
(mjfuzzy.viz.responses), on small synthetic Datasets (no simulation).

What each test catches:

* ``test_every_figure_is_written_and_not_blank``: a figure function that raises on a
  sweep's Dataset (a controller axis, NaN cells, a random design), or writes an empty
  canvas (artists drawn into a figure other than the one saved, data all masked away);
* ``test_readable_text_colour_is_the_higher_wcag_contrast``: the text colour picked from
  gamma-encoded instead of linearised sRGB (mid greys 0.40-0.47 come out black), other
  luminance weights, the two colours swapped, the contrast ratio without its 0.05 flare
  term;
* ``test_heatmap_numbers_contrast_with_their_cells``: the text colour chosen by the value's
  position in the range (white on magma_r's pale low end) or from a colormap/norm other
  than the image's; a NaN cell's dash unreadable on the grey;
* ``test_paired_heatmap_numbers_contrast_with_their_cells``: the same on RdBu, hatched
  cells included (the old rule, white only where |v| > 0.6, reads at 3:1 on RdBu but is
  the worse of the two colours on the pale blues at +0.6 to +0.75);
* ``test_failing_controllers_are_marked``: the ``failing`` argument ignored, the marker on
  the wrong panel, the reference's failure not said in the figure's title;
* ``test_line_plot_has_one_line_per_controller_with_its_wilson_band``: one pooled line
  instead of one per controller, a band that is not the Wilson 95% interval (a normal
  approximation, a 90% level), episodes not run (status -1) counted as failures, the
  median settle step over every episode instead of the settled ones, controllers'
  colours repeated;
* ``test_line_plot_over_the_controller_axis_is_categorical``: controllers drawn as a line
  over positions without their names, or their error bars not the Wilson interval;
* ``test_time_responses_handle_a_nan_tail_and_many_inputs``: a crash (or a RuntimeWarning)
  on a run that diverged and is NaN afterwards, a controller's colour changing between
  panels, the status missing from the legend, twelve input lines instead of one
  max_j |u_j| line (with its label), no log axis for the state.
"""

from __future__ import annotations

import math
import warnings
from statistics import NormalDist

import matplotlib.image as mpimg
import matplotlib.pyplot as plt
import numpy as np
import pytest

xr = pytest.importorskip("xarray")

from mjfuzzy.viz import responses, sweep_figures  # noqa: E402
from mjfuzzy.viz.sweep_figures import (  # noqa: E402
    FAILS_NOMINAL,
    heatmap,
    line_plot,
    paired_heatmap,
    readable_text_colour,
    scatter_plot,
)

CONTROLLERS = ["adaptive", "fixed", "lqr"]
M = [0.5, 1.0, 2.0, 4.0]
U_MAX = [0.5, 1.0, 3.0]
SEEDS = 10


# ---- hand-computed WCAG 2 and Wilson (independent of the code under test)


def _channel(c: float) -> float:
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def _luminance(rgb) -> float:
    r, g, b = (_channel(float(c)) for c in rgb[:3])
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def _contrast(a, b) -> float:
    la, lb = sorted((_luminance(a), _luminance(b)), reverse=True)
    return (la + 0.05) / (lb + 0.05)


def _rgb(name):
    from matplotlib.colors import to_rgb

    return to_rgb(name)


def _wilson(k: int, n: int, conf: float = 0.95) -> tuple[float, float]:
    z = NormalDist().inv_cdf(0.5 + conf / 2)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


# ---- a synthetic sweep


def _sweep(controllers=True, seed=0):
    """A grid sweep's Dataset over (m, u_max[, controller], seed): statuses with every
    code (some cells not run), settle steps of the settled episodes, and the per-cell
    variables the figures draw, NaN where a cell has no settled episode."""
    rng = np.random.default_rng(seed)
    dims = ["m", "u_max"] + (["controller"] if controllers else [])
    coords = {"m": M, "u_max": U_MAX}
    if controllers:
        coords["controller"] = CONTROLLERS
    shape = tuple(len(coords[d]) for d in dims)
    # settling gets rarer with the mass; the last controller never settles at m = 4
    p_settle = np.broadcast_to(np.linspace(0.95, 0.15, len(M)).reshape(
        (-1,) + (1,) * (len(shape) - 1)), shape)
    u = rng.random(shape + (SEEDS,))
    status = np.where(u < p_settle[..., None], 0, rng.integers(1, 4, shape + (SEEDS,)))
    if controllers:
        status[-1, :, -1, :] = 2
        status[0, 0, 1, -3:] = -1  # three episodes not run
    else:
        status[0, 0, -3:] = -1
    status = status.astype(np.int8)
    settle = np.where(status == 0, rng.integers(20, 400, status.shape), -1).astype(np.int32)
    all_dims = dims + ["seed"]
    ds = xr.Dataset({"status": (all_dims, status), "settle_step": (all_dims, settle),
                     "iae": (all_dims, rng.random(status.shape)),
                     "effort": (all_dims, rng.random(status.shape))},
                    coords={**coords, "seed": np.arange(SEEDS)})
    run = status >= 0
    settled = status == 0
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        frac = settled.sum(-1) / run.sum(-1)
        med = np.nanmedian(np.where(settled, settle, np.nan), axis=-1)
    ds["settled_fraction"] = (dims, frac)
    ds["median_settle_step"] = (dims, med)  # NaN where nothing settled
    ds["diverged_fraction"] = (dims, (status == 2).sum(-1) / run.sum(-1))
    ds["median_rms_x"] = (dims, 10 ** rng.uniform(-3, 1, shape))
    if controllers:
        # differences over the whole range (RdBu dark at both ends, pale in the middle),
        # 0 for the reference
        diff = np.round(rng.uniform(-1, 1, shape), 2)
        diff[..., 0] = 0.0
        # interval half-widths: narrow (excludes 0 unless diff ~ 0) or wide (includes 0)
        half = np.where(rng.random(shape) < 0.4, 0.6, 0.05)
        ds["paired_settled_diff"] = (dims, diff)
        ds["paired_ci_low"] = (dims, diff - half)
        ds["paired_ci_high"] = (dims, diff + half)
        ds["paired_p_value"] = (dims, rng.random(shape))
        ds.attrs["paired_reference"] = "adaptive"
    return ds


def _random_design():
    rng = np.random.default_rng(3)
    n = 20
    return xr.Dataset({"settled_fraction": ("sample", rng.random(n)),
                       "median_settle_step": ("sample", rng.uniform(50, 300, n))},
                      coords={"m": ("sample", rng.uniform(0.5, 4, n)),
                              "u_max": ("sample", rng.uniform(0.5, 3, n))})


def _run(name, rate, status, stop=None, m=1, steps=150, dt=0.02):
    k = np.arange(steps + 1)[:, None]
    x = 0.1 * np.exp(rate * k * dt) * np.cos(0.3 * k * dt * np.arange(1, 5))
    u = -np.tanh(5 * x[:-1, :1] * np.arange(1, m + 1))
    if stop is not None:  # a diverged run: NaN after it stops (and an inf on the way)
        x[stop - 1, 0] = np.inf
        x[stop:] = np.nan
        u[stop - 1:] = np.nan
    return {"controller": name, "x": x, "u": u, "status": status}


def _panels(m=1):
    return [{"title": "nominal", "dt": 0.02, "band": 0.01,
             "runs": [_run("adaptive", -1.5, "settled", m=m), _run("fixed", -1.0, "settled", m=m),
                      _run("lqr", -0.4, "bounded", m=m)]},
            {"title": "worst cell", "dt": 0.02, "band": None,
             "runs": [_run("adaptive", -0.3, "settled", m=m),
                      _run("fixed", 2.0, "diverged", stop=90, m=m),
                      _run("lqr", 3.0, "diverged", stop=60, m=m)]}]


# ---- the tests


def _not_blank(path):
    """The PNG's pixels vary (a flat image has standard deviation 0; these figures have
    0.13-0.35) and some are coloured: empty axes, titles and ticks are black and grey
    only (0 coloured pixels), the data are drawn in colour (0.5-50% of the pixels)."""
    img = mpimg.imread(str(path))[..., :3]
    assert img.ndim == 3 and min(img.shape[:2]) > 100
    assert img.std() > 0.05, (path.name, img.std())
    coloured = (img.max(axis=-1) - img.min(axis=-1)) > 0.2
    assert coloured.mean() > 0.002, (path.name, coloured.mean())


@pytest.mark.parametrize("name", ["heatmap_fraction", "heatmap_step", "heatmap_plain",
                                  "line_m", "line_u_max", "line_controller", "line_plain",
                                  "paired", "paired_failing", "scatter", "responses",
                                  "responses_12"])
def test_every_figure_is_written_and_not_blank(tmp_path, name):
    ds, plain = _sweep(), _sweep(controllers=False)
    path = tmp_path / f"{name}.png"
    draw = {
        "heatmap_fraction": lambda: heatmap(ds, "settled_fraction", "m", "u_max", path,
                                            facet="controller"),
        "heatmap_step": lambda: heatmap(ds, "median_settle_step", "m", "u_max", path,
                                        facet="controller"),
        "heatmap_plain": lambda: heatmap(plain, "median_rms_x", "m", "u_max", path),
        "line_m": lambda: line_plot(ds, "m", path),
        "line_u_max": lambda: line_plot(ds, "u_max", path, title="over u_max"),
        "line_controller": lambda: line_plot(ds, "controller", path),
        "line_plain": lambda: line_plot(plain, "m", path),
        "paired": lambda: paired_heatmap(ds, path),
        "paired_failing": lambda: paired_heatmap(ds, path, failing=("lqr", "adaptive")),
        "scatter": lambda: scatter_plot(_random_design(), "settled_fraction", "m", "u_max",
                                        path),
        "responses": lambda: responses.time_response_plot(_panels(), path, title="t"),
        "responses_12": lambda: responses.time_response_plot(_panels(m=12), path),
    }[name]
    before = plt.get_fignums()
    assert draw() == path
    assert plt.get_fignums() == before  # closed
    _not_blank(path)


def test_readable_text_colour_is_the_higher_wcag_contrast():
    # hand-computed: yellow L = 0.2126 + 0.7152 = 0.9278: black 19.6:1, white 1.07:1
    assert readable_text_colour((1.0, 1.0, 0.0, 1.0)) == "black"
    # dark purple (0.25, 0.0, 0.35): L ~ 0.0168 + 0.0072 = 0.024: white 14:1, black 1.5:1
    assert readable_text_colour((0.25, 0.0, 0.35, 1.0)) == "white"
    # grey 0.85: L = 0.694: black 14.9:1, white 1.41:1
    assert readable_text_colour((0.85, 0.85, 0.85)) == "black"
    assert readable_text_colour("0.85") == "black"
    # either side of the crossover L = sqrt(1.05 * 0.05) - 0.05 = 0.179 (grey ~0.463):
    # gamma-encoded values (0.45 > 0.179) would pick black for both
    assert readable_text_colour((0.45, 0.45, 0.45)) == "white"  # L = 0.175
    assert readable_text_colour((0.47, 0.47, 0.47)) == "black"  # L = 0.187
    # pure green reads black (L = 0.715), pure blue white (L = 0.072)
    assert readable_text_colour((0.0, 1.0, 0.0)) == "black"
    assert readable_text_colour((0.0, 0.0, 1.0)) == "white"
    rng = np.random.default_rng(7)
    for rgb in rng.random((300, 3)):
        black, white = _contrast(rgb, (0, 0, 0)), _contrast(rgb, (1, 1, 1))
        if abs(black - white) > 1e-9:
            assert readable_text_colour(tuple(rgb)) == ("black" if black > white else "white")


def _texts_contrast(fig, n_cells):
    """Each text written on an image cell of ``fig`` contrasts at least 3:1 with the
    cell's colour as the image maps it (the image's own colormap and norm; NaN: the 'bad'
    grey), and a number is in the better of black and white."""
    seen = 0
    for ax in fig.axes:
        if not ax.images:
            continue
        im = ax.images[0]
        colours = im.to_rgba(im.get_array())
        for t in ax.texts:
            j, i = (int(round(c)) for c in t.get_position())
            ratio = _contrast(_rgb(t.get_color()), colours[i, j])
            assert ratio >= 3.0, (t.get_text(), t.get_color(), colours[i, j], ratio)
            if t.get_text() != "–":  # a number: the better of black and white
                best = max(_contrast((0, 0, 0), colours[i, j]),
                           _contrast((1, 1, 1), colours[i, j]))
                assert ratio == pytest.approx(best), (t.get_text(), t.get_color())
            seen += 1
    plt.close(fig)
    assert seen == n_cells  # every cell has its text, and each was checked


@pytest.mark.parametrize("var", ["settled_fraction", "diverged_fraction",
                                 "median_settle_step", "median_rms_x"])
def test_heatmap_numbers_contrast_with_their_cells(var):
    # viridis for the fractions, magma_r (pale at the low end) for the others; NaN cells
    ds = _sweep()
    assert np.isnan(ds[var].values).any() == (var == "median_settle_step")
    fig = sweep_figures._heatmap_figure(ds, var, "m", "u_max", facet="controller")
    cmaps = {ax.images[0].get_cmap().name for ax in fig.axes if ax.images}
    assert cmaps == {"viridis" if var.endswith("fraction") else "magma_r"}
    texts = {t.get_color() for ax in fig.axes for t in ax.texts}
    assert {"black", "white"} <= texts  # both kinds of cell were drawn
    _texts_contrast(fig, ds[var].size)


def test_paired_heatmap_numbers_contrast_with_their_cells():
    ds = _sweep()
    d = ds["paired_settled_diff"].values
    assert (np.abs(d) > 0.6).any() and (np.abs(d) < 0.3).any()
    fig = sweep_figures._paired_figure(ds)
    hatched = sum(1 for ax in fig.axes for p in ax.patches if p.get_hatch())
    assert hatched > 0
    _texts_contrast(fig, (len(CONTROLLERS) - 1) * len(M) * len(U_MAX))


def _red(colour) -> bool:
    r, g, b = _rgb(colour)
    return r > 0.7 and g < 0.3 and b < 0.3


def test_failing_controllers_are_marked():
    ds = _sweep()
    fig = sweep_figures._paired_figure(ds, failing=["lqr"])
    panels = [ax for ax in fig.axes if ax.images]
    titles = {ax.get_title().split(" − ")[0]: ax for ax in panels}
    assert set(titles) == {"fixed", "lqr"}
    assert FAILS_NOMINAL in titles["lqr"].get_title()
    assert FAILS_NOMINAL not in titles["fixed"].get_title()
    assert _red(titles["lqr"].title.get_color())
    assert all(_red(s.get_edgecolor()) for s in titles["lqr"].spines.values())
    assert not any(_red(s.get_edgecolor()) for s in titles["fixed"].spines.values())
    assert "reference" not in fig.get_suptitle()
    plt.close(fig)
    # the reference failing: said in the figure's title (it has no panel of its own)
    fig = sweep_figures._paired_figure(ds, title="custom", failing={"adaptive"})
    head = fig.get_suptitle()
    assert head.startswith("custom")
    assert ("the reference adaptive fails without any mismatch: its comparisons measure "
            "something else") in head
    assert not any(FAILS_NOMINAL in ax.get_title() for ax in fig.axes)
    plt.close(fig)


def _hand_pooled(ds, axis, controller=None):
    """Per value of ``axis``: (k settled, n run, settle steps of the settled)."""
    out = []
    for v in ds[axis].values:
        cut = ds.sel({axis: v})
        if controller is not None:
            cut = cut.sel(controller=controller)
        s, k = cut["status"].values.ravel(), cut["settle_step"].values.ravel()
        out.append((int((s == 0).sum()), int((s >= 0).sum()), k[s == 0]))
    return out


def _band(ax, colour):
    """The (x, y) vertices of the filled band of ``colour`` in ``ax``."""
    from matplotlib.colors import same_color

    bands = [c for c in ax.collections if same_color(c.get_facecolor()[0][:3], colour[:3])]
    assert len(bands) == 1
    return np.concatenate([p.vertices for p in bands[0].get_paths()])


def test_line_plot_has_one_line_per_controller_with_its_wilson_band():
    ds = _sweep()
    assert (ds["status"].values == -1).any()
    fig = sweep_figures._line_figure(ds, "m")
    top, bottom = fig.axes[:2]
    lines = {ln.get_label(): ln for ln in top.get_lines() if not ln.get_label().startswith("_")}
    assert sorted(lines) == CONTROLLERS
    assert len({tuple(ln.get_color()) if not isinstance(ln.get_color(), str)
                else ln.get_color() for ln in lines.values()}) == len(CONTROLLERS)
    assert [t.get_text() for t in top.get_legend().get_texts()] == CONTROLLERS
    checked = 0
    for name, line in lines.items():
        xs, ys = line.get_data()
        np.testing.assert_allclose(xs, M)
        verts = _band(top, _rgb(line.get_color()))
        med_line = [ln for ln in bottom.get_lines() if ln.get_label() == name]
        assert len(med_line) == 1
        for x, y, (k, n, steps) in zip(xs, ys, _hand_pooled(ds, "m", name), strict=True):
            assert y == pytest.approx(k / n)
            lo, hi = _wilson(k, n)
            at = verts[np.isclose(verts[:, 0], x), 1]
            assert at.min() == pytest.approx(lo, abs=1e-9)
            assert at.max() == pytest.approx(hi, abs=1e-9)
            med = med_line[0].get_ydata()[list(xs).index(x)]
            if k:
                assert med == pytest.approx(np.median(steps))
            else:
                assert np.isnan(med)
            checked += 1
    assert checked == len(CONTROLLERS) * len(M)
    plt.close(fig)
    # without a controller axis: one line over every episode
    plain = _sweep(controllers=False)
    fig = sweep_figures._line_figure(plain, "u_max")
    top = fig.axes[0]
    (line,) = top.get_lines()
    for y, (k, n, _) in zip(line.get_ydata(), _hand_pooled(plain, "u_max"), strict=True):
        assert y == pytest.approx(k / n)
    plt.close(fig)


def test_line_plot_over_the_controller_axis_is_categorical():
    ds = _sweep()
    fig = sweep_figures._line_figure(ds, "controller")
    top, bottom = fig.axes[:2]
    assert [t.get_text() for t in bottom.get_xticklabels()] == CONTROLLERS
    for i, (k, n, _) in enumerate(_hand_pooled(ds, "controller")):
        lo, hi = _wilson(k, n)
        bars = [c for c in top.containers if c.get_label() == CONTROLLERS[i]]
        assert len(bars) == 1
        point, _, (bar,) = bars[0].lines
        assert point.get_xdata()[0] == i
        assert point.get_ydata()[0] == pytest.approx(k / n)
        # the error bar: a vertical segment at x = i from lo to hi
        (seg,) = bar.get_segments()
        np.testing.assert_allclose(seg[:, 0], i)
        np.testing.assert_allclose(sorted(seg[:, 1]), [lo, hi], atol=1e-9)
    plt.close(fig)


def test_time_responses_handle_a_nan_tail_and_many_inputs(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        fig = responses._response_figure(_panels(m=12))
    axes = np.array(fig.axes).reshape(2, 2)
    for col in range(2):
        top, bottom = axes[0, col], axes[1, col]
        assert top.get_yscale() == "log"
        labels = [t.get_text() for t in top.get_legend().get_texts()]
        assert labels[:3] == (["adaptive (settled)", "fixed (settled)", "lqr (bounded)"]
                              if col == 0 else
                              ["adaptive (settled)", "fixed (diverged)", "lqr (diverged)"])
        assert len(bottom.get_lines()) == 3  # one max_j |u_j| line per run, not 12
        assert "12 inputs" in bottom.get_ylabel()
    # the same colour for each controller in both panels
    colours = [[ln.get_color() for ln in axes[0, c].get_lines()
                if not ln.get_label().startswith("_")][:3] for c in range(2)]
    assert colours[0] == colours[1] and len(set(map(str, colours[0]))) == 3
    # the diverged runs' lines stop where the run did (NaN after)
    fixed = [ln for ln in axes[0, 1].get_lines() if ln.get_label() == "fixed (diverged)"][0]
    y = np.asarray(fixed.get_ydata(), dtype=float)
    assert np.isfinite(y[:88]).all() and not np.isfinite(y[89:]).any()
    plt.close(fig)
    # two inputs: one line style per input
    fig = responses._response_figure(_panels(m=2))
    bottom = fig.axes[2]
    assert len(bottom.get_lines()) == 6
    assert {ln.get_linestyle() for ln in bottom.get_lines()} == {"-", "--"}
    plt.close(fig)
    path = responses.time_response_plot(_panels(m=2), tmp_path / "r.png", title="x")
    _not_blank(path)
    with pytest.raises(ValueError):
        responses.time_response_plot([], tmp_path / "none.png")
