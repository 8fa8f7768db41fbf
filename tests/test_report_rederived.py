"""A sweep's reported numbers, re-derived by hand from the store's per-episode arrays.

Every per-cell number a sweep's Dataset and report give (``CELL_VARS``, the paired
comparison of ``PAIRED_VARS``) is a reduction of the stored per-episode arrays; every
per-episode number (``EPISODE_VARS``) is a reduction of one run's arrays, which a replay of
the stored episode gives back. The tests below redo those reductions with plain numpy
and scipy on small sweeps built so that a plausible one-line bug in a reduction changes
the number (a median where a mean was meant, the paired reference taken by position, a
count of any failure where some failure was meant, a maximum over the wrong input
array); each test says which bugs it catches, and checks that its case holds what makes
the bug visible.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy import stats

from mjfuzzy import run_sweep
from mjfuzzy.studies.sweep import resolve
from mjfuzzy.studies.sweep.cell import cell_summary, episode_metrics, run_cell
from mjfuzzy.studies.sweep.replay import replay_episode, run_episode
from mjfuzzy.studies.sweep.report import PAIRED_VARS, saturated_cells
from mjfuzzy.studies.sweep.run import axes_meta
from mjfuzzy.studies.sweep.tables import paired_markdown

SETTLED, BOUNDED, DIVERGED, LIMIT = 0, 1, 2, 3


def sweep(tmp_path, name, spec):
    return run_sweep(spec, tmp_path / name, progress=False, report=False)


def values_of(ds, dim):
    return [v.item() if hasattr(v, "item") else v for v in ds[dim].values]


# ---------------------------------------------------------------- the paired comparison

PAIRED = {"scenario": "pendulum", "plant": "analytic", "steps": 100, "seeds": 6,
          "x0_spread": 1.0, "seed": 0}


def paired_by_hand(ref, other) -> dict:
    """The paired comparison of ``other`` against ``ref`` (settled flags, seed by seed)
    from its definition: the difference of the settled fractions, the discordant pairs,
    the exact McNemar p-value (a binomial test of the discordant split at 1/2)."""
    b = int(np.sum(ref & ~other))  # the reference settled, the other did not
    c = int(np.sum(~ref & other))
    return {"paired_settled_diff": float(np.mean(other)) - float(np.mean(ref)),
            "paired_discordant": b + c,
            "paired_p_value": 1.0 if b + c == 0 else stats.binomtest(b, b + c, 0.5).pvalue}


@pytest.mark.parametrize("order", [["adaptive", "lqr", "fixed"], ["lqr", "adaptive", "fixed"],
                                   ["fixed", "lqr", "adaptive"]])
def test_paired_difference_is_against_adaptive_whatever_the_axis_order(tmp_path, order):
    """Catches: the paired reference taken by its place on the controller axis (its first
    value, or its last) instead of ``adaptive`` (the documented reference when the axis
    has it), the difference taken the wrong way round (reference minus controller), and
    the pairs matched by anything but the seed.

    Re-derived from the stored ``status`` arrays alone: settled = status 0, paired seed
    by seed with adaptive's episodes of the cell with the same other axis values."""
    spec = dict(PAIRED, axes={"m": {"scale": [1.0, 3.0]}, "controller": list(order)})
    ds = sweep(tmp_path, "p", spec)
    assert values_of(ds, "controller") == order
    assert ds.attrs["paired_reference"] == "adaptive"
    for k in PAIRED_VARS:
        assert ds[k].dims == ds["status"].dims[:-1], k
    distinct = False
    for m in values_of(ds, "m"):
        ref = ds["status"].sel(m=m, controller="adaptive").values == SETTLED
        for name in order:
            mine = ds["status"].sel(m=m, controller=name).values == SETTLED
            want = paired_by_hand(ref, mine)
            got = {k: float(ds[k].sel(m=m, controller=name)) for k in want}
            assert got["paired_settled_diff"] == pytest.approx(want["paired_settled_diff"],
                                                               abs=1e-12), (m, name)
            assert got["paired_discordant"] == want["paired_discordant"], (m, name)
            assert got["paired_p_value"] == pytest.approx(want["paired_p_value"],
                                                          rel=1e-12), (m, name)
            if name == "adaptive":
                assert got == {"paired_settled_diff": 0.0, "paired_discordant": 0.0,
                               "paired_p_value": 1.0}
            distinct |= want["paired_discordant"] > 0
    # the case shows the reference: adaptive, lqr and fixed settle differently somewhere, so
    # any other reference (the axis's first or last value) moves the differences
    m = values_of(ds, "m")[-1]
    settled = {c: ds["status"].sel(m=m, controller=c).values == SETTLED for c in order}
    assert distinct
    assert not np.array_equal(settled["adaptive"], settled["lqr"])
    assert not np.array_equal(settled["adaptive"], settled["fixed"])
    assert not np.array_equal(settled["lqr"], settled["fixed"])
    # the report says the same reference, and marks adaptive's rows as it
    text = "\n".join(paired_markdown(ds, lambda vals: [str(v) for v in vals]))
    assert "Each controller against **adaptive**" in text
    rows = [r for r in text.splitlines() if r.startswith("| ") and "(reference)" in r]
    assert len(rows) == 2 and all("| adaptive |" in r for r in rows)


def test_paired_outcomes_do_not_depend_on_the_controller_axis_order(tmp_path):
    """Catches: a controller's episodes built from its place on the axis (other starts or
    noise seeds when the order changes), so that the pairs no longer share x0 and noise,
    and a paired number stored at another controller's place."""
    a = sweep(tmp_path, "a", dict(PAIRED, axes={"m": {"scale": [3.0, 1.0]},
                                                "controller": ["adaptive", "lqr", "fixed"]}))
    b = sweep(tmp_path, "b", dict(PAIRED, axes={"m": {"scale": [3.0, 1.0]},
                                                "controller": ["lqr", "fixed", "adaptive"]}))
    for name in ("adaptive", "lqr", "fixed"):
        for var in ("status", "settle_step", "final_norm_x", *PAIRED_VARS):
            np.testing.assert_array_equal(a[var].sel(controller=name).values,
                                          b[var].sel(controller=name).values,
                                          err_msg=f"{name}: {var}")


@pytest.mark.parametrize("order", [["lqr", "fixed"], ["fixed", "lqr"]])
def test_without_adaptive_the_reference_is_the_axis_first_value(tmp_path, order):
    """Catches: a reference other than the documented fallback (the controller axis's
    first value where it lacks ``adaptive``), e.g. a fixed name or the last value."""
    spec = dict(PAIRED, axes={"m": {"scale": [1.0, 3.0]}, "controller": list(order)})
    ds = sweep(tmp_path, "p", spec)
    first, other = order
    assert ds.attrs["paired_reference"] == first
    for m in values_of(ds, "m"):
        ref = ds["status"].sel(m=m, controller=first).values == SETTLED
        mine = ds["status"].sel(m=m, controller=other).values == SETTLED
        want = paired_by_hand(ref, mine)
        assert float(ds["paired_settled_diff"].sel(m=m, controller=other)) == pytest.approx(
            want["paired_settled_diff"], abs=1e-12)
        assert float(ds["paired_settled_diff"].sel(m=m, controller=first)) == 0.0
    m = values_of(ds, "m")[-1]
    assert not np.array_equal(ds["status"].sel(m=m, controller="lqr").values == SETTLED,
                              ds["status"].sel(m=m, controller="fixed").values == SETTLED)


# ---------------------------------------------------------------- the saturated fraction

SATURATED = {"scenario": "pendulum", "plant": "analytic", "steps": 100, "seeds": 4,
             "x0_spread": 0.3, "seed": 0, "axes": {"u_max": [80.0]}}


def test_median_saturated_fraction_is_the_median_of_the_episodes(tmp_path):
    """Catches: the cell's median saturated fraction computed as the mean (or the max, or
    the first episode's) of its episodes' saturated fractions, in the Dataset
    (``cell_stats``), in a cell's own summary (``cell_summary``/``run_cell``) or in the
    report's list of saturated cells (which flags a median above one half).

    The cell: an input limit of 80 on the pendulum, four starts of which one never
    saturates, so the median (> 1/2) and the mean (< 1/2) differ and fall on either side
    of the report's threshold."""
    ds = sweep(tmp_path, "s", SATURATED)
    limits = values_of(ds, "u_max")
    assert 80.0 in limits and np.inf in limits  # (the nominal cell added)
    for u_max in limits:
        sat = ds["saturated_fraction"].sel(u_max=u_max).values
        got = float(ds["median_saturated_fraction"].sel(u_max=u_max))
        assert got == np.median(sat), u_max
        status = ds["status"].sel(u_max=u_max).values
        summary = cell_summary(status, ds["settle_step"].sel(u_max=u_max).values,
                               ds["final_norm_x"].sel(u_max=u_max).values,
                               ds["rms_x"].sel(u_max=u_max).values, sat,
                               ds["iae"].sel(u_max=u_max).values,
                               ds["effort"].sel(u_max=u_max).values)
        assert summary["median_saturated_fraction"] == np.median(sat), u_max
    sat = ds["saturated_fraction"].sel(u_max=80.0).values
    # the case tells the median from the mean, and the report's threshold sees it
    assert np.median(sat) > 0.5 > np.mean(sat), sat
    assert np.min(sat) == 0.0 < np.max(sat)
    # the cell's own summary (as a worker returns it) says the same
    s = resolve(SATURATED)
    out = run_cell(s.base, axes_meta(s), {"u_max": 80.0})
    np.testing.assert_array_equal(out["saturated_fraction"], sat)
    assert out["median_saturated_fraction"] == np.median(sat)
    # the report's saturated cells: those whose median episode saturates at over 1/2
    flagged = saturated_cells(ds)
    assert [r["u_max"] for r in flagged] == [80.0]
    assert flagged[0]["median_saturated_fraction"] == np.median(sat)
    assert flagged[0]["nominal"] is False


# ---------------------------------------------------------------- placement failures

PLACEMENT = {"scenario": "gym_double_pendulum", "steps": 80, "seeds": 2, "seed": 0,
             "axes": {"delay": [2]}}


def test_placement_failures_count_steps_where_some_rule_failed(tmp_path):
    """Catches: ``placement_failures`` counting the steps where every rule failed (an
    ``.any()``/``.all()`` swap), the steps where the first rule failed, or the failed
    placements of all rules (a count of rule-steps, not of steps).

    The case: Gymnasium's double pendulum with an input delay of two periods, whose run
    fails to place one rule's gain at some steps but never both; the stored count is held
    against the replayed episode's ``placed`` array."""
    ds = sweep(tmp_path, "pl", PLACEMENT)
    tr, record = replay_episode(tmp_path / "pl", {"delay": 2}, None, 0)
    assert record["matches"], record["numbers"]
    placed = tr.placed
    some = ~placed.all(axis=-1)
    stored = int(ds["placement_failures"].sel(delay=2).values[0])
    assert stored == int(np.sum(some))
    # the case: some steps fail one rule and not the other, none fails both
    partial = some & placed.any(axis=-1)
    assert partial.sum() > 0 and not (~placed.any(axis=-1)).any()
    assert stored != int(np.sum(~placed.any(axis=-1)))  # steps where every rule failed
    assert stored != int(np.sum(~placed[:, 0]))  # steps where the first rule failed
    # the nominal cell (no delay) places every gain
    assert (ds["placement_failures"].sel(delay=0).values == 0).all()


def test_placement_failures_from_a_hand_built_placed_array():
    """Catches: the same count miscounted where one step fails both rules: counting rule
    failures (``sum(~placed)``) instead of steps, or steps where all rules failed.

    A real episode's Trajectory with its ``placed`` array replaced by a hand-built one,
    read by the sweep's own ``episode_metrics``."""
    s = resolve({"scenario": "pendulum", "plant": "analytic", "steps": 40, "seeds": 1,
                 "axes": {"delay": [0]}})
    tr, _ = run_episode(s.base, axes_meta(s), {"delay": 0}, 0)
    n = tr.n_steps
    assert tr.placed.shape == (n, 2) and tr.placed.all()
    placed = np.ones((n, 2), bool)
    placed[3] = (False, True)    # rule 1 failed
    placed[7] = (True, False)    # rule 2 failed
    placed[8] = (False, False)   # both failed: one step
    placed[9] = (False, False)
    placed[n - 1] = (True, False)
    fake = dataclasses.replace(tr, arrays={**tr.arrays, "placed": placed})
    assert episode_metrics(fake)["placement_failures"] == 5
    assert episode_metrics(tr)["placement_failures"] == 0


# ---------------------------------------------------------------- the input's maxima


def _largest_new_command(base_spec, delay):
    """An input limit between the largest |u_cmd| before the episode's last step and its
    last command's (which, with an input delay, never reaches the plant): with it only the
    last command is clipped, and the run is the unlimited one otherwise."""
    s = resolve(dict(base_spec, axes={"delay": [delay], "delta": [DELTA]}))
    tr, _ = run_episode(s.base, axes_meta(s), {"delay": delay, "delta": DELTA}, 0)
    a = np.abs(tr.u_cmd).max(axis=-1)
    before, last = float(a[:-1].max()), float(a[-1])
    assert last > 4 * before, (before, last)  # a diverging run: its last command is largest
    return float(np.sqrt(before * last))


#: The adaptation gain of the input tests: with it the delayed pendulum diverges within
#: a dozen steps, its commands growing to the end.
DELTA = 0.5


INPUTS = {"scenario": "pendulum", "plant": "analytic", "steps": 60, "seeds": 3,
          "x0_spread": 0.05, "seed": 0}


def test_max_abs_u_is_after_the_clip_and_max_abs_u_cmd_before_under_delay(tmp_path):
    """Catches: ``max_abs_u`` (the largest input after the clip to the limits) taken from
    the command before the clip (``u_cmd``) or from the delayed input the plant received
    (``u_applied``, which misses the last ``delay`` commands), ``max_abs_u_cmd`` taken
    after the clip, and ``saturated_fraction`` counting other steps than those where some
    input was clipped (``u_cmd != u``).

    Under an input delay of 1 and 2 periods with a limit of 50 (clipped at many steps), and
    with a limit that clips only the last command (which the delay keeps from the plant):
    there the three maxima (commanded, clipped, applied) all differ."""
    only_last = _largest_new_command(INPUTS, 1)
    spec = dict(INPUTS, axes={"delay": [1, 2], "delta": [DELTA], "u_max": [50.0, only_last]})
    ds = sweep(tmp_path, "u", spec)
    s = resolve(spec)
    for d in (1, 2):
        for u_max in (50.0, only_last):
            cell = {"delay": d, "delta": DELTA, "u_max": u_max}
            for seed in range(INPUTS["seeds"]):
                tr, _ = run_episode(s.base, axes_meta(s), cell, seed)  # as the replay runs it
                u, cmd, applied = tr.u, tr.u_cmd, tr.u_applied
                stored = {v: ds[v].sel(**cell, seed=seed).item() for v in
                          ("max_abs_u", "max_abs_u_cmd", "saturated_fraction", "steps_taken")}
                assert stored["steps_taken"] == tr.n_steps
                # the arrays are what they say: the clip of the command, delayed d periods
                np.testing.assert_array_equal(u, np.clip(cmd, -u_max, u_max))
                np.testing.assert_array_equal(applied[:d], 0.0)
                np.testing.assert_array_equal(applied[d:], u[:-d])
                assert stored["max_abs_u"] == np.max(np.abs(u)), (cell, seed)
                assert stored["max_abs_u_cmd"] == np.max(np.abs(cmd)), (cell, seed)
                assert stored["saturated_fraction"] == np.mean(np.any(cmd != u, axis=-1))
                assert stored["max_abs_u"] <= u_max
                if u_max == 50.0:  # clipped at many steps
                    assert stored["max_abs_u"] == u_max < stored["max_abs_u_cmd"]
                    assert np.sum(np.any(cmd != u, axis=-1)) > 1
    # the case that tells the clipped input from the applied one: delay 1, the limit that
    # clips only the last command; its replay (through the store) says the same
    cell = {"delay": 1, "delta": DELTA, "u_max": only_last}
    tr, record = replay_episode(tmp_path / "u", cell, None, 0)
    assert record["matches"], record["numbers"]
    stored = {v: ds[v].sel(**cell, seed=0).item() for v in
              ("max_abs_u", "max_abs_u_cmd", "saturated_fraction", "steps_taken")}
    clipped = np.any(tr.u_cmd != tr.u, axis=-1)
    assert clipped[-1] and not clipped[:-1].any()
    assert stored["saturated_fraction"] == 1 / stored["steps_taken"]
    assert np.max(np.abs(tr.u_applied)) < stored["max_abs_u"] == only_last \
        < stored["max_abs_u_cmd"]
    assert stored["max_abs_u"] == np.max(np.abs(tr.u))
    assert stored["max_abs_u_cmd"] == np.max(np.abs(tr.u_cmd))


def test_saturated_fraction_counts_steps_where_some_input_was_clipped(tmp_path):
    """Catches, on a plant with two inputs: ``saturated_fraction`` counting the steps where
    every input was clipped (``all`` for ``any``) or the clipped input-steps (a mean over
    inputs and steps), and ``max_abs_u_cmd`` taken over the first input only.

    The arm (two torques) under an input delay of 1 and a limit of 3000 on each torque,
    which clips one torque alone at some steps and both at others."""
    spec = {"scenario": "arm", "plant": "analytic", "steps": 60, "seeds": 2,
            "x0_spread": 0.01, "seed": 0, "axes": {"delay": [1], "u_max": [3000.0]}}
    ds = sweep(tmp_path, "arm", spec)
    cell = {"delay": 1, "u_max": 3000.0}
    for seed in range(spec["seeds"]):
        tr, record = replay_episode(tmp_path / "arm", cell, None, seed)
        assert record["matches"], record["numbers"]
        u, cmd = tr.u, tr.u_cmd
        clipped = cmd != u
        assert u.shape[-1] == 2
        np.testing.assert_array_equal(u, np.clip(cmd, -3000.0, 3000.0))
        np.testing.assert_array_equal(tr.u_applied[1:], u[:-1])
        stored = {v: ds[v].sel(**cell, seed=seed).item() for v in
                  ("saturated_fraction", "saturated_time", "max_abs_u", "max_abs_u_cmd")}
        some = float(np.mean(clipped.any(axis=-1)))
        assert stored["saturated_fraction"] == some
        assert stored["saturated_time"] == pytest.approx(
            0.01 * np.sum(clipped.any(axis=-1)), rel=1e-12)
        assert stored["max_abs_u"] == np.max(np.abs(u))
        assert stored["max_abs_u_cmd"] == np.max(np.abs(cmd))
        # the case: one torque alone is clipped at some steps
        assert float(np.mean(clipped.all(axis=-1))) < some
        assert float(np.mean(clipped)) < some
        assert np.max(np.abs(cmd[:, 0])) < stored["max_abs_u_cmd"]  # the largest: torque 2
    tops = [np.abs(ds["max_abs_u_cmd"].sel(**cell, seed=k).item()) for k in range(2)]
    assert all(t > 3000.0 for t in tops)


# ---------------------------------------------------------------- the other cell numbers

MIXED = {"scenario": "gym_inverted_pendulum", "steps": 150, "seeds": 8, "x0_spread": 0.8,
         "seed": 0, "axes": {"delay": [0]}}


def wilson(k, n):
    ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
    return ci.low, ci.high


def test_cell_numbers_are_their_reductions_of_the_stored_episodes(tmp_path):
    """Catches, in ``cell_stats`` (the Dataset and the report) and in ``cell_summary``
    (a cell's own summary): the median or 90th percentile settle step taken over every
    episode (the unsettled ones' -1 included) or over the wrong percentile, the worst
    final |x| taken over the settled episodes only (or as a median or a minimum), the
    diverged fraction counting the episodes at a joint's range too (status >= 2), the
    limit fraction counting the diverged, a median of IAE, effort or RMS |x| taken as a
    mean, and the settled, diverged and limit intervals on other counts.

    The cell: Gymnasium's inverted pendulum from eight starts spread 0.8 around upright,
    whose episodes end in all four ways (settled, bounded, diverged, at the rail's end)."""
    ds = sweep(tmp_path, "mx", MIXED)
    at = {"delay": 0}
    status = ds["status"].sel(**at).values
    settle = ds["settle_step"].sel(**at).values
    final = ds["final_norm_x"].sel(**at).values
    n = status.size
    counts = {c: int(np.sum(status == c)) for c in (SETTLED, BOUNDED, DIVERGED, LIMIT)}
    assert all(counts.values()), counts  # every outcome occurs in the cell
    steps = settle[status == SETTLED].astype(float)
    assert (steps >= 0).all() and (settle[status != SETTLED] == -1).all()
    want = {
        "settled_fraction": counts[SETTLED] / n,
        "diverged_fraction": counts[DIVERGED] / n,
        "limit_fraction": counts[LIMIT] / n,
        "median_settle_step": float(np.median(steps)),
        "p90_settle_step": float(np.percentile(steps, 90)),
        "worst_final_norm_x": float(np.max(final)),
        "median_rms_x": float(np.median(ds["rms_x"].sel(**at).values)),
        "median_iae": float(np.median(ds["iae"].sel(**at).values)),
        "median_effort": float(np.median(ds["effort"].sel(**at).values)),
        "median_saturated_fraction": float(np.median(ds["saturated_fraction"].sel(**at)
                                                     .values)),
    }
    # by hand, independently of np.median/np.percentile: the sorted settle steps
    srt = np.sort(steps)
    half = (srt[(len(srt) - 1) // 2] + srt[len(srt) // 2]) / 2
    assert want["median_settle_step"] == half
    pos = 0.9 * (len(srt) - 1)
    lo = int(np.floor(pos))
    p90 = srt[lo] + (pos - lo) * (srt[min(lo + 1, len(srt) - 1)] - srt[lo])
    assert want["p90_settle_step"] == pytest.approx(p90, rel=1e-12)
    got = {k: float(ds[k].sel(**at)) for k in want}
    for k, v in want.items():
        assert got[k] == pytest.approx(v, rel=1e-12, abs=0.0), k
    summary = cell_summary(status, settle, final, ds["rms_x"].sel(**at).values,
                           ds["saturated_fraction"].sel(**at).values,
                           ds["iae"].sel(**at).values, ds["effort"].sel(**at).values)
    for k, v in want.items():
        assert summary[k] == pytest.approx(v, rel=1e-12, abs=0.0), f"cell_summary: {k}"
    for name, code in (("settled", SETTLED), ("diverged", DIVERGED), ("limit", LIMIT)):
        lo_, hi_ = wilson(counts[code], n)
        assert float(ds[f"{name}_ci_low"].sel(**at)) == pytest.approx(lo_, rel=1e-12)
        assert float(ds[f"{name}_ci_high"].sel(**at)) == pytest.approx(hi_, rel=1e-12)
    # the case tells each number from its plausible wrong twin
    assert np.median(settle) != want["median_settle_step"]
    assert np.percentile(settle, 90) != want["p90_settle_step"]
    assert np.percentile(steps, 10) != want["p90_settle_step"]
    assert np.max(final[status == SETTLED]) < want["worst_final_norm_x"]
    assert np.mean(status >= DIVERGED) != want["diverged_fraction"]
    for var in ("rms_x", "iae", "effort"):
        v = ds[var].sel(**at).values
        assert np.mean(v) != pytest.approx(np.median(v), rel=1e-6), var
    # the spec the store keeps is the one run (the cell is the one described above)
    assert json.loads(ds.attrs["spec"])["base"]["scenario"] == "gym_inverted_pendulum"
