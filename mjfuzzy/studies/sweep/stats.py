"""Statistics of a sweep's cells: confidence intervals and paired tests.

A sweep cell runs a few dozen episodes, so the fractions and medians in
:data:`~mjfuzzy.studies.sweep.cell.CELL_VARS` come with sizeable sampling error. This
module holds what puts numbers on that error:

* :func:`wilson_interval`: Wilson score interval of a binomial proportion (settled,
  diverged, limit fractions);
* :func:`bootstrap_median_interval`: seeded percentile-bootstrap interval of a median
  (the median settle step);
* :func:`mcnemar_exact`: exact McNemar test on paired binary outcomes;
* :func:`paired_difference`: difference of two paired proportions (controller B minus
  controller A on the same initial states and noise seeds) with the exact McNemar
  p-value, the exact conditional interval that inverts the same test (the significance
  mark and the interval never disagree), and Newcombe's hybrid score interval beside;
* :func:`exact_conditional_interval`, :func:`min_discordant`, :func:`seeds_needed`: that
  interval, the fewest discordant pairs that can reach significance at all, and how many
  seeds would at an observed split;
* :func:`cell_intervals`: the intervals of one cell's episodes, named as in
  :data:`INTERVAL_VARS` so that the store can declare them.

scipy.stats provides the binomial test, the Wilson interval and the bootstrap; only the
paired-proportion interval, which scipy lacks, is written here by hand.
"""

from __future__ import annotations

import math
import operator
import warnings

import numpy as np
from scipy import stats

from ...errors import ConfigError
from .cell import STATUS_CODES

__all__ = ["wilson_interval", "bootstrap_median_interval", "mcnemar_exact",
           "paired_difference", "cell_intervals", "INTERVAL_VARS", "ALPHA",
           "exact_conditional_interval", "min_discordant", "seeds_needed", "significant"]

#: The significance level of every mark in a report: p < ALPHA (95% intervals).
ALPHA = 0.05

#: Per-cell interval variables: name -> (dtype, fill value, meaning), as in ``CELL_VARS``.
INTERVAL_VARS = {
    "settled_ci_low": ("float64", np.nan, "lower end of the Wilson interval of the settled "
                                          "fraction (over the episodes run)"),
    "settled_ci_high": ("float64", np.nan, "upper end of the Wilson interval of the settled "
                                           "fraction (over the episodes run)"),
    "diverged_ci_low": ("float64", np.nan, "lower end of the Wilson interval of the diverged "
                                           "fraction (over the episodes run)"),
    "diverged_ci_high": ("float64", np.nan, "upper end of the Wilson interval of the diverged "
                                            "fraction (over the episodes run)"),
    "limit_ci_low": ("float64", np.nan, "lower end of the Wilson interval of the fraction in "
                                        "which a MuJoCo joint reached its range"),
    "limit_ci_high": ("float64", np.nan, "upper end of the Wilson interval of the fraction in "
                                         "which a MuJoCo joint reached its range"),
    "settle_step_ci_low": ("float64", np.nan, "lower end of the percentile-bootstrap interval "
                                              "of the median settle step of the settled ones"),
    "settle_step_ci_high": ("float64", np.nan, "upper end of the percentile-bootstrap "
                                               "interval of the median settle step of the "
                                               "settled ones"),
}

_SETTLED, _BOUNDED = STATUS_CODES["settled"], STATUS_CODES["bounded"]
_DIVERGED, _LIMIT, _NOT_RUN = STATUS_CODES["diverged"], STATUS_CODES["limit"], -1


def _count(name: str, value) -> int:
    """``value`` as a non-negative Python int, or :class:`ConfigError`."""
    if isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"{name} must be a non-negative integer count; got the bool {value!r}")
    try:
        out = operator.index(value)
    except TypeError:
        raise ConfigError(f"{name} must be a non-negative integer count; got {value!r} "
                          f"({type(value).__name__})") from None
    if out < 0:
        raise ConfigError(f"{name} must be a non-negative integer count; got {out}")
    return out


def _check_confidence(confidence) -> float:
    try:
        conf = float(confidence)
    except (TypeError, ValueError):
        conf = math.nan
    if not 0.0 < conf < 1.0:
        raise ConfigError(f"confidence must be a number strictly between 0 and 1 (e.g. 0.95); "
                          f"got {confidence!r}")
    return conf


def wilson_interval(k, n, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of the binomial proportion ``k / n``.

    Parameters
    ----------
    k : int
        Number of successes, ``0 <= k <= n``.
    n : int
        Number of trials, ``n >= 0``.
    confidence : float
        Confidence level, in (0, 1).

    Returns
    -------
    tuple of float
        ``(low, high)``; ``(nan, nan)`` when ``n == 0``.

    Raises
    ------
    ConfigError
        If ``k`` or ``n`` is not an integer, or not ``0 <= k <= n``, or ``confidence`` is
        not in (0, 1).
    """
    k, n = _count("k", k), _count("n", n)
    if k > n:
        raise ConfigError(f"k must satisfy 0 <= k <= n; got k={k} > n={n}")
    conf = _check_confidence(confidence)
    if n == 0:
        return (math.nan, math.nan)
    # scipy.stats.binomtest(...).proportion_ci(method="wilson"): the Wilson score interval
    # (Wilson 1927), without continuity correction.
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=conf, method="wilson")
    return (float(ci.low), float(ci.high))


def bootstrap_median_interval(values, seed, confidence: float = 0.95,
                              n_resamples: int = 2000) -> tuple[float, float]:
    """Seeded percentile-bootstrap interval of the median of ``values``.

    Parameters
    ----------
    values : array_like
        One-dimensional sample of finite numbers (e.g. the settle steps of a cell's
        settled episodes).
    seed : int or numpy.random.SeedSequence
        Seed of the resampling generator (``numpy.random.default_rng(seed)``); the same
        seed gives the same interval.
    confidence : float
        Confidence level, in (0, 1).
    n_resamples : int
        Number of bootstrap resamples (positive).

    Returns
    -------
    tuple of float
        ``(low, high)``; ``(nan, nan)`` for an empty sample, ``(v, v)`` when every value
        is ``v`` (a single value included).

    Raises
    ------
    ConfigError
        If ``values`` is not one-dimensional and finite, or ``confidence`` or
        ``n_resamples`` is out of range.

    Notes
    -----
    The percentile method is used rather than BCa: settle steps come in small samples
    with many ties, on which BCa's acceleration and bias-correction estimates degenerate
    (NaN ends and a ``DegenerateDataWarning``).
    """
    conf = _check_confidence(confidence)
    n_res = _count("n_resamples", n_resamples)
    if n_res == 0:
        raise ConfigError("n_resamples must be a positive integer (e.g. 2000); got 0")
    try:
        x = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"values must be a 1-D array of finite numbers; got {values!r}"
                          ) from None
    if x.ndim != 1:
        raise ConfigError(f"values must be a 1-D array of finite numbers; got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ConfigError("values must be a 1-D array of finite numbers; got NaN or inf in "
                          f"{x.size} values")
    if x.size == 0:
        return (math.nan, math.nan)
    if np.all(x == x[0]):
        # A constant sample (one value included): every resample's median is that value.
        # scipy would need >= 2 values and may warn (DegenerateDataWarning) on it.
        v = float(x[0])
        return (v, v)
    # scipy.stats.bootstrap, percentile method (see Notes).
    with warnings.catch_warnings():
        # No sample that reaches here is degenerate for the percentile method; should
        # scipy still flag one, its NaN ends are returned without a warning escaping.
        warnings.simplefilter("ignore", stats.DegenerateDataWarning)
        res = stats.bootstrap((x,), np.median, confidence_level=conf, n_resamples=n_res,
                              method="percentile", random_state=np.random.default_rng(seed))
    ci = res.confidence_interval
    return (float(ci.low), float(ci.high))


def mcnemar_exact(b, c) -> float:
    """Two-sided exact McNemar p-value from the discordant counts.

    Parameters
    ----------
    b, c : int
        Discordant pair counts (first True and second False; first False and second
        True).

    Returns
    -------
    float
        ``P`` of a split at least as uneven as ``b : c`` when each discordant pair goes
        either way with probability 1/2; 1.0 when ``b + c == 0``.

    Raises
    ------
    ConfigError
        If ``b`` or ``c`` is not a non-negative integer.
    """
    b, c = _count("b", b), _count("c", c)
    if b + c == 0:
        return 1.0
    # scipy.stats.binomtest: the exact McNemar test is the binomial test of b out of b + c
    # discordant pairs against p = 1/2.
    return float(stats.binomtest(b, b + c, 0.5).pvalue)


def significant(p_value, alpha: float = ALPHA) -> bool:
    """The one significance rule of the reports: the exact McNemar ``p < alpha``
    (equivalently, :func:`exact_conditional_interval` at ``1 - alpha`` excludes 0)."""
    return bool(np.isfinite(p_value) and p_value < alpha)


def exact_conditional_interval(b, c, n, confidence: float = 1 - ALPHA) -> tuple[float, float]:
    """Interval of the paired difference ``(c - b) / n`` that inverts the exact McNemar test.

    Conditional on the ``N = b + c`` discordant pairs (as the test is), ``c`` is binomial
    with ``pi``, the share of discordant pairs that favour the second controller; the
    difference is ``(N / n) (2 pi - 1)``. The Clopper-Pearson interval of ``pi`` (the
    binomial test's own, ``scipy.stats.binomtest(...).proportion_ci(method="exact")``)
    mapped through that line gives the interval. Under ``pi = 1/2`` the binomial is
    symmetric, so the two-sided exact test's p-value is twice its smaller tail and the
    interval excludes 0 exactly when ``p < 1 - confidence``: the mark and the interval
    are one test.

    Returns
    -------
    tuple of float
        ``(low, high)``; ``(0, 0)`` when no pair is discordant (the conditional interval
        has no width: nothing was seen to differ); ``(nan, nan)`` when ``n == 0``.

    Notes
    -----
    Conditioning on N leaves out the uncertainty of the discordance rate itself, so the
    interval is narrower than an unconditional one (Newcombe's, kept beside it) when N is
    small; its use is that its verdict is the test's.
    """
    b, c, n = _count("b", b), _count("c", c), _count("n", n)
    if b + c > n:
        raise ConfigError(f"b + c must be <= n; got b={b}, c={c}, n={n}")
    conf = _check_confidence(confidence)
    if n == 0:
        return (math.nan, math.nan)
    N = b + c
    if N == 0:
        return (0.0, 0.0)
    ci = stats.binomtest(c, N, 0.5).proportion_ci(confidence_level=conf, method="exact")
    scale = N / n
    return (scale * (2 * float(ci.low) - 1), scale * (2 * float(ci.high) - 1))


def min_discordant(alpha: float = ALPHA) -> int:
    """The fewest discordant pairs with which the exact McNemar test can reach
    ``p < alpha`` at all (every one going the same way: ``p = 2 / 2^N``): 6 at 0.05."""
    return int(math.floor(math.log2(2 / alpha))) + 1


def seeds_needed(b, c, n, alpha: float = ALPHA, cap: int = 100_000) -> int | None:
    """The fewest seeds (``>= n``) with which the observed split would reach ``p < alpha``:
    the discordant counts scaled by ``n' / n`` (rounded), searched by doubling and then
    bisection (p falls as the counts grow at a fixed split). None where no seeds would:
    no difference seen (``b == c``), or more than ``cap``."""
    b, c, n = _count("b", b), _count("c", c), _count("n", n)
    if b == c or n == 0:
        return None

    def reaches(k):
        return mcnemar_exact(round(b * k / n), round(c * k / n)) < alpha
    if reaches(n):
        return n
    hi = n
    while not reaches(hi):
        hi *= 2
        if hi > cap:
            return None
    lo = hi // 2  # reaches(lo) is False
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if reaches(mid) else (mid, hi)
    return hi


def _as_outcomes(name: str, value) -> np.ndarray:
    """``value`` as a 1-D bool array (0/1 numbers accepted), or :class:`ConfigError`."""
    arr = np.asarray(value)
    if arr.ndim != 1:
        raise ConfigError(f"{name} must be a 1-D array of booleans; got shape {arr.shape}")
    if arr.dtype == bool:
        return arr
    if arr.size and not (np.issubdtype(arr.dtype, np.number) and np.all((arr == 0) | (arr == 1))):
        raise ConfigError(f"{name} must be a 1-D array of booleans (or 0/1); got dtype "
                          f"{arr.dtype} with other values")
    return arr.astype(bool)


def paired_difference(first, second, confidence: float = 0.95) -> dict:
    """Difference of two paired proportions, ``mean(second) - mean(first)``.

    Parameters
    ----------
    first, second : array_like of bool, shape (n,)
        Paired outcomes: element ``i`` of both comes from the same episode setup (the same
        ``x0`` and noise seed) under two controllers.
    confidence : float
        Confidence level, in (0, 1).

    Returns
    -------
    dict
        ``n``, ``a`` (both True), ``b`` (first True, second False), ``c`` (first False,
        second True), ``d`` (both False) as int; ``diff`` = ``(c - b) / n``; ``p_value``,
        the exact McNemar p-value :func:`mcnemar_exact` ``(b, c)``; ``exact_low``,
        ``exact_high``, the interval that inverts that test
        (:func:`exact_conditional_interval`: it excludes 0 exactly when ``p < 1 -
        confidence``); ``ci_low``, ``ci_high``, Newcombe's hybrid score interval of
        ``diff`` (unconditional; it may exclude 0 where the test does not reject: 4 of 4
        discordant one way gives Newcombe [-1.00, -0.31] beside p = 0.125). For ``n ==
        0``: NaN ``diff`` and intervals, ``p_value`` 1.0.

    Raises
    ------
    ConfigError
        If the arrays are not 1-D booleans of the same length.

    Notes
    -----
    The interval is method 10 of Newcombe (1998), "Improved confidence intervals for the
    difference between binomial proportions based on paired data", Stat. Med. 17,
    2635-2650: the square-and-add (MOVER) combination of the Wilson intervals
    ``(l1, u1)``, ``(l2, u2)`` of the two marginal proportions ``p1 = mean(second)``,
    ``p2 = mean(first)``, corrected for their correlation by the phi coefficient
    ``phi = (a d - b c) / sqrt((a+b)(c+d)(a+c)(b+d))`` (0 where that denominator is 0),
    without continuity correction::

        low  = diff - sqrt((p1 - l1)^2 - 2 phi (p1 - l1)(u2 - p2) + (u2 - p2)^2)
        high = diff + sqrt((u1 - p1)^2 - 2 phi (u1 - p1)(p2 - l2) + (p2 - l2)^2)

    When every pair is concordant (``b == c == 0``) with ``a, d > 0``, phi is 1 and the
    interval is ``diff -+ |(u - p) - (p - l)|`` of the common Wilson interval: zero width
    when ``p == 1/2``, a known property of method 10.
    """
    x = _as_outcomes("first", first)
    y = _as_outcomes("second", second)
    if x.shape != y.shape:
        raise ConfigError(f"first and second must be paired outcomes of the same length; got "
                          f"{x.size} and {y.size}")
    conf = _check_confidence(confidence)
    n = int(x.size)
    a = int(np.count_nonzero(x & y))
    b = int(np.count_nonzero(x & ~y))
    c = int(np.count_nonzero(~x & y))
    d = n - a - b - c
    out = {"n": n, "a": a, "b": b, "c": c, "d": d, "p_value": mcnemar_exact(b, c)}
    out["exact_low"], out["exact_high"] = exact_conditional_interval(b, c, n, conf)
    if n == 0:
        out.update(diff=math.nan, ci_low=math.nan, ci_high=math.nan)
        return out
    # Written by hand: scipy has no interval for a difference of paired proportions.
    p1, p2 = (a + c) / n, (a + b) / n          # second's and first's proportions
    l1, u1 = wilson_interval(a + c, n, conf)
    l2, u2 = wilson_interval(a + b, n, conf)
    denom = float(a + b) * float(c + d) * float(a + c) * float(b + d)
    phi = 0.0 if denom == 0.0 else (float(a) * d - float(b) * c) / math.sqrt(denom)
    phi = min(1.0, max(-1.0, phi))             # guard rounding; |phi| <= 1 exactly
    diff = (c - b) / n
    dl1, du2 = p1 - l1, u2 - p2
    du1, dl2 = u1 - p1, p2 - l2
    delta = math.sqrt(max(0.0, dl1 * dl1 - 2.0 * phi * dl1 * du2 + du2 * du2))
    eps = math.sqrt(max(0.0, du1 * du1 - 2.0 * phi * du1 * dl2 + dl2 * dl2))
    out.update(diff=diff, ci_low=max(-1.0, diff - delta), ci_high=min(1.0, diff + eps))
    return out


def cell_intervals(status, settle_step, seed, confidence: float = 0.95) -> dict:
    """Confidence intervals of one sweep cell's statistics, keyed as :data:`INTERVAL_VARS`.

    Parameters
    ----------
    status : array_like of int, shape (n,)
        Episode status codes (``cell.STATUS_CODES``: 0 settled, 1 bounded, 2 diverged,
        3 limit; -1 not run). Episodes with -1 are left out of every statistic.
    settle_step : array_like of int, shape (n,)
        Episode settle steps (-1: never).
    seed : int or numpy.random.SeedSequence
        Seed of the bootstrap of the median settle step.
    confidence : float
        Confidence level, in (0, 1).

    Returns
    -------
    dict of str to float
        ``settled_ci_*``, ``diverged_ci_*``, ``limit_ci_*``: Wilson intervals of the counts
        of status 0, 2, 3 among the episodes run (NaN when none ran);
        ``settle_step_ci_*``: bootstrap interval of the median settle step over the settled
        episodes (NaN when none settled; a settled episode with settle step -1 is left
        out of it).

    Raises
    ------
    ConfigError
        If the arrays are not 1-D integers of the same length, or a status code is unknown.
    """
    st = np.asarray(status)
    ss = np.asarray(settle_step)
    for name, arr in (("status", st), ("settle_step", ss)):
        if arr.ndim != 1 or not (arr.size == 0 or np.issubdtype(arr.dtype, np.integer)):
            raise ConfigError(f"{name} must be a 1-D integer array; got dtype {arr.dtype}, "
                              f"shape {arr.shape}")
    if st.shape != ss.shape:
        raise ConfigError(f"status and settle_step must have one entry per episode; got "
                          f"lengths {st.size} and {ss.size}")
    known = (_NOT_RUN, _SETTLED, _BOUNDED, _DIVERGED, _LIMIT)
    bad = ~np.isin(st, known)
    if np.any(bad):
        raise ConfigError(f"status codes must be in {known}; got {np.unique(st[bad]).tolist()}")
    run = st != _NOT_RUN
    n_run = int(np.count_nonzero(run))
    out = {}
    for key, code in (("settled", _SETTLED), ("diverged", _DIVERGED), ("limit", _LIMIT)):
        lo, hi = wilson_interval(int(np.count_nonzero(st == code)), n_run, confidence)
        out[f"{key}_ci_low"], out[f"{key}_ci_high"] = lo, hi
    steps = ss[(st == _SETTLED) & (ss >= 0)]
    lo, hi = bootstrap_median_interval(steps, seed, confidence)
    out["settle_step_ci_low"], out["settle_step_ci_high"] = lo, hi
    return out
