"""Tests of mjfuzzy.studies.sweep.stats: intervals and paired tests of a sweep's cells."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import stats as sst

from mjfuzzy.errors import ConfigError
from mjfuzzy.studies.sweep.cell import CELL_VARS
from mjfuzzy.studies.sweep.stats import (
    INTERVAL_VARS,
    bootstrap_median_interval,
    cell_intervals,
    mcnemar_exact,
    paired_difference,
    wilson_interval,
)


def _wilson_closed_form(k: int, n: int, conf: float = 0.95) -> tuple[float, float]:
    z = sst.norm.ppf(1 - (1 - conf) / 2)
    center = (k + z * z / 2) / (n + z * z)
    half = z * math.sqrt(k * (n - k) / n + z * z / 4) / (n + z * z)
    return center - half, center + half


# ---------------------------------------------------------------- Wilson


@pytest.mark.parametrize("n", [1, 2, 5, 10, 37, 100])
def test_wilson_matches_closed_form(n):
    # Catches a wrong method (Wald, Clopper-Pearson, continuity-corrected) or z.
    for k in range(n + 1):
        lo, hi = wilson_interval(k, n)
        ref_lo, ref_hi = _wilson_closed_form(k, n)
        assert lo == pytest.approx(ref_lo, abs=1e-12)
        assert hi == pytest.approx(ref_hi, abs=1e-12)
        assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_wilson_other_confidence_and_scipy():
    # Catches `confidence` being ignored (fixed at 0.95).
    for k, n in [(0, 7), (3, 7), (7, 7), (12, 40)]:
        ref = sst.binomtest(k, n).proportion_ci(confidence_level=0.8, method="wilson")
        assert wilson_interval(k, n, 0.8) == pytest.approx((ref.low, ref.high), abs=1e-14)
        assert wilson_interval(k, n, 0.8) == pytest.approx(_wilson_closed_form(k, n, 0.8))
        assert np.subtract(*wilson_interval(k, n, 0.8)) > np.subtract(*wilson_interval(k, n))


def test_wilson_empty_and_numpy_ints():
    # Catches n == 0 raising (division by zero) instead of NaN, and numpy ints refused.
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    assert wilson_interval(np.int64(2), np.int32(5)) == wilson_interval(2, 5)
    assert all(isinstance(v, float) for v in wilson_interval(np.int8(2), 5))


@pytest.mark.parametrize("k, n", [(6, 5), (1, -1), (-1, 3), (1.5, 3), (1, 3.0), ("1", 3),
                                  (True, 3)])
def test_wilson_bad_counts(k, n):
    # Catches invalid counts passed through to scipy (ValueError/TypeError) or accepted.
    with pytest.raises(ConfigError):
        wilson_interval(k, n)


@pytest.mark.parametrize("conf", [0.0, 1.0, 1.5, -0.1, float("nan")])
def test_wilson_bad_confidence(conf):
    # Catches an out-of-range confidence level reaching scipy.
    with pytest.raises(ConfigError):
        wilson_interval(1, 3, conf)


# ---------------------------------------------------------------- bootstrap


SPREAD = np.array([12, 15, 15, 18, 20, 21, 21, 21, 25, 30, 31, 40, 44, 52, 60])


def test_bootstrap_reproducible_from_seed():
    # Catches an unseeded (global or fresh) random generator.
    assert bootstrap_median_interval(SPREAD, 7) == bootstrap_median_interval(SPREAD, 7)
    assert bootstrap_median_interval(SPREAD, 7, n_resamples=500) == \
        bootstrap_median_interval(SPREAD, 7, n_resamples=500)


def test_bootstrap_seed_matters():
    # Catches the seed being ignored (a hard-coded generator).
    ivs = {bootstrap_median_interval(SPREAD, s, n_resamples=200) for s in range(8)}
    assert len(ivs) > 1


def test_bootstrap_contains_median_and_matches_scipy():
    # Catches a wrong statistic (mean) or method (basic, BCa) or unused confidence.
    lo, hi = bootstrap_median_interval(SPREAD, 3)
    assert lo <= np.median(SPREAD) <= hi
    assert SPREAD.min() <= lo < hi <= SPREAD.max()
    ref = sst.bootstrap((SPREAD.astype(float),), np.median, confidence_level=0.95,
                        n_resamples=2000, method="percentile",
                        random_state=np.random.default_rng(3)).confidence_interval
    assert (lo, hi) == (ref.low, ref.high)
    lo80, hi80 = bootstrap_median_interval(SPREAD, 3, confidence=0.8)
    assert lo <= lo80 <= hi80 <= hi and (lo80, hi80) != (lo, hi)


@pytest.mark.parametrize("values, expect", [([], None), ([17], 17.0), ([9, 9, 9, 9], 9.0),
                                            (np.full(40, 3, dtype=np.int32), 3.0)])
def test_bootstrap_degenerate_no_warning(values, expect):
    # Catches scipy's ValueError on < 2 values and warnings escaping on constant samples.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lo, hi = bootstrap_median_interval(values, 0)
    if expect is None:
        assert math.isnan(lo) and math.isnan(hi)
    else:
        assert (lo, hi) == (expect, expect)


def test_bootstrap_tie_heavy_no_warning():
    # Catches BCa (NaN ends and DegenerateDataWarning on tie-heavy settle steps).
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lo, hi = bootstrap_median_interval([40, 40, 40, 40, 40, 41], 1)
    assert 40.0 <= lo <= hi <= 41.0


@pytest.mark.parametrize("values", [[1.0, np.nan], [[1, 2], [3, 4]], ["a", "b"]])
def test_bootstrap_bad_values(values):
    # Catches NaN or a 2-D sample giving a silent, meaningless interval.
    with pytest.raises(ConfigError):
        bootstrap_median_interval(values, 0)


# ---------------------------------------------------------------- McNemar


def _mcnemar_hand(b: int, c: int) -> float:
    m = b + c
    tail = sum(math.comb(m, i) for i in range(min(b, c) + 1)) / 2**m
    return min(1.0, 2 * tail)


def test_mcnemar_hand_counts():
    # Catches a one-sided p-value, the chi-square approximation, or a wrong n.
    assert mcnemar_exact(1, 6) == pytest.approx(2 * 8 / 128, abs=1e-15)
    assert mcnemar_exact(1, 6) == pytest.approx(_mcnemar_hand(1, 6), abs=1e-15)
    assert mcnemar_exact(6, 1) == mcnemar_exact(1, 6)
    assert mcnemar_exact(0, 5) == pytest.approx(2 / 32, abs=1e-15)
    assert mcnemar_exact(3, 3) == 1.0
    assert mcnemar_exact(0, 0) == 1.0
    for b, c in [(2, 9), (4, 11), (10, 3), (0, 1)]:
        assert mcnemar_exact(b, c) == pytest.approx(_mcnemar_hand(b, c), rel=1e-12)


def test_mcnemar_bad_counts():
    # Catches negative or fractional counts accepted.
    for b, c in [(-1, 3), (1.5, 2), (2, None)]:
        with pytest.raises(ConfigError):
            mcnemar_exact(b, c)


# ---------------------------------------------------------------- paired difference


def test_paired_counts_and_sign():
    # Catches b/c swapped, a/d swapped, and diff oriented first - second.
    first = np.array([1, 1, 1, 0, 0, 0, 0, 1, 0, 0], dtype=bool)
    second = np.array([1, 0, 1, 1, 1, 1, 0, 1, 1, 0], dtype=bool)
    # pairs: (T,T) x3 -> a; (T,F) x1 -> b; (F,T) x4 -> c; (F,F) x2 -> d
    r = paired_difference(first, second)
    assert (r["n"], r["a"], r["b"], r["c"], r["d"]) == (10, 3, 1, 4, 2)
    assert r["diff"] == pytest.approx(0.3) == second.mean() - first.mean()
    assert r["ci_low"] <= r["diff"] <= r["ci_high"]
    assert -1.0 <= r["ci_low"] and r["ci_high"] <= 1.0
    assert r["p_value"] == pytest.approx(_mcnemar_hand(1, 4))
    s = paired_difference(second, first)
    assert s["diff"] == -r["diff"] and (s["b"], s["c"]) == (r["c"], r["b"])
    # Swapping the arms mirrors the interval (catches an orientation mix-up of the ends).
    assert (s["ci_low"], s["ci_high"]) == pytest.approx((-r["ci_high"], -r["ci_low"]))


def _newcombe10(a: int, b: int, c: int, d: int) -> tuple[float, float]:
    """Newcombe (1998) method 10 for p(second) - p(first), from the closed-form Wilson."""
    n = a + b + c + d
    p1, p2 = (a + c) / n, (a + b) / n
    l1, u1 = _wilson_closed_form(a + c, n)
    l2, u2 = _wilson_closed_form(a + b, n)
    den = (a + b) * (c + d) * (a + c) * (b + d)
    phi = (a * d - b * c) / math.sqrt(den) if den else 0.0
    lo = p1 - p2 - math.sqrt((p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2)
    hi = p1 - p2 + math.sqrt((u1 - p1) ** 2 - 2 * phi * (u1 - p1) * (p2 - l2) + (p2 - l2) ** 2)
    return lo, hi


def _pairs(a: int, b: int, c: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    first = np.array([True] * (a + b) + [False] * (c + d))
    second = np.array([True] * a + [False] * b + [True] * c + [False] * d)
    return first, second


@pytest.mark.parametrize("table", [(12, 5, 1, 2), (7, 0, 9, 4), (0, 3, 8, 0), (20, 1, 1, 0),
                                   (2, 14, 3, 31), (0, 0, 5, 5), (5, 5, 0, 0)])
def test_paired_newcombe_reference(table):
    # Catches a wrong combination of the Wilson ends (plain unpaired MOVER, phi sign, the
    # two marginals swapped, a continuity-corrected phi) against the formula of Newcombe
    # (1998, method 10) written here with the closed-form Wilson interval.
    r = paired_difference(*_pairs(*table))
    assert (r["a"], r["b"], r["c"], r["d"]) == table
    assert (r["ci_low"], r["ci_high"]) == pytest.approx(_newcombe10(*table), abs=1e-12)


@pytest.mark.parametrize("first, second", [
    ([True] * 8, [True] * 8),
    ([False] * 8, [False] * 8),
    ([True] * 3 + [False] * 9, [True] * 3 + [False] * 9),
    ([True, False] * 6, [True, False] * 6),
])
def test_paired_concordant_contains_zero(first, second):
    # Catches NaN (phi's denominator vanishes, or sqrt of a rounding-negative number) and
    # an interval shifted off 0. With a, d > 0 phi is 1 and method 10 may shrink to [0, 0]
    # (at p = 1/2): a known property of Newcombe's method 10, so 0 is allowed as an end.
    r = paired_difference(first, second)
    assert r["b"] == r["c"] == 0 and r["diff"] == 0.0 and r["p_value"] == 1.0
    assert r["ci_low"] <= 0.0 <= r["ci_high"]
    assert r["ci_low"] == pytest.approx(-r["ci_high"], abs=1e-15)


def test_paired_empty_and_bad_input():
    # Catches n == 0 dividing by zero, and mismatched or non-boolean arms accepted.
    r = paired_difference([], [])
    assert r["n"] == 0 and r["p_value"] == 1.0
    assert all(math.isnan(r[k]) for k in ("diff", "ci_low", "ci_high"))
    with pytest.raises(ConfigError):
        paired_difference([True, False], [True])
    with pytest.raises(ConfigError):
        paired_difference([0, 2], [1, 0])
    with pytest.raises(ConfigError):
        paired_difference([[True]], [[False]])


# Joint law of (first, second): P(T,T), P(T,F), P(F,T), P(F,F); true diff = 0.25 - 0.10.
JOINT = np.array([0.45, 0.10, 0.25, 0.20])


def _draw_pairs(rng, n):
    cells = rng.choice(4, size=n, p=JOINT)
    return np.isin(cells, (0, 1)), np.isin(cells, (0, 2))


def test_paired_coverage_by_simulation():
    # Catches an interval too narrow (e.g. phi sign flipped, wrong z) or far too wide.
    # The exact coverage of method 10 for this law and n = 60 (by enumerating all tables)
    # is 0.944; these 1000 seeded draws give 0.932.
    rng = np.random.default_rng(20240611)
    true = JOINT[2] - JOINT[1]
    hits = 0
    for _ in range(1000):
        f, s = _draw_pairs(rng, 60)
        r = paired_difference(f, s)
        hits += r["ci_low"] <= true <= r["ci_high"]
    assert 0.92 <= hits / 1000 <= 0.99


def test_paired_large_n_matches_wald():
    # Catches a wrong scale of the interval (variance of unpaired proportions, bad phi).
    rng = np.random.default_rng(5)
    n = 20000
    f, s = _draw_pairs(rng, n)
    r = paired_difference(f, s)
    b, c = r["b"], r["c"]
    half = 1.96 * math.sqrt(((b + c) / n - ((c - b) / n) ** 2) / n)
    width = r["ci_high"] - r["ci_low"]
    assert abs(width - 2 * half) / (2 * half) < 0.05
    assert abs(r["ci_low"] - (r["diff"] - half)) < 0.05 * 2 * half
    assert abs(r["ci_high"] - (r["diff"] + half)) < 0.05 * 2 * half


# ---------------------------------------------------------------- cell intervals


def test_cell_intervals_hand_counts():
    # Catches -1 (not run) entries counted in n, wrong status codes, or the bootstrap over
    # all episodes rather than the settled ones.
    status = np.array([0, 0, 0, 1, 2, 2, 3, -1, -1, 0, 1, -1], dtype=np.int8)
    settle = np.array([10, 12, 30, -1, -1, -1, -1, 5, -1, 14, -1, -1], dtype=np.int32)
    out = cell_intervals(status, settle, seed=11)
    assert set(out) == set(INTERVAL_VARS)
    n_run = 9
    assert (out["settled_ci_low"], out["settled_ci_high"]) == wilson_interval(4, n_run)
    assert (out["diverged_ci_low"], out["diverged_ci_high"]) == wilson_interval(2, n_run)
    assert (out["limit_ci_low"], out["limit_ci_high"]) == wilson_interval(1, n_run)
    assert (out["settle_step_ci_low"], out["settle_step_ci_high"]) == \
        bootstrap_median_interval([10, 12, 30, 14], 11)
    assert all(isinstance(v, float) for v in out.values())


def test_cell_intervals_empty_cells():
    # Catches a crash (or warnings) on a cell with nothing run or nothing settled.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = cell_intervals(np.full(5, -1), np.full(5, -1), seed=0)
        assert all(math.isnan(v) for v in out.values())
        out = cell_intervals(np.array([2, 2, 1]), np.array([-1, -1, -1]), seed=0)
    assert math.isnan(out["settle_step_ci_low"]) and math.isnan(out["settle_step_ci_high"])
    assert (out["settled_ci_low"], out["settled_ci_high"]) == wilson_interval(0, 3)
    assert out["settled_ci_low"] == 0.0


def test_cell_intervals_bad_input():
    # Catches mismatched lengths or unknown status codes accepted.
    with pytest.raises(ConfigError):
        cell_intervals(np.array([0, 1]), np.array([3]), seed=0)
    with pytest.raises(ConfigError):
        cell_intervals(np.array([0, 7]), np.array([3, 3]), seed=0)
    with pytest.raises(ConfigError):
        cell_intervals(np.array([0.0, 1.0]), np.array([3, 3]), seed=0)


def test_interval_vars_style():
    # Catches a missing name or an entry not shaped like CELL_VARS (dtype, fill, meaning).
    assert list(INTERVAL_VARS) == [f"{k}_ci_{e}" for k in ("settled", "diverged", "limit",
                                                           "settle_step")
                                   for e in ("low", "high")]
    shape = {type(v[0]) for v in CELL_VARS.values()}
    for dtype, fill, meaning in INTERVAL_VARS.values():
        assert {type(dtype)} == shape and dtype == "float64"
        assert math.isnan(fill) and isinstance(meaning, str) and meaning
