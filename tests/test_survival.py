"""Survival of a sweep's episodes: Kaplan-Meier against a hand computation, the failure
and censoring times read from the store, and the report's panels against the store's
statuses.

Catches: censored episodes counted as failures (the curve falls to 0 where it should stay
up), failure times read from the steps taken instead of the divergence step, episodes not
run counted, and panels whose counts are not the cell's."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from mjfuzzy import open_sweep, run_sweep
from mjfuzzy.studies.sweep.survival import failure_times, kaplan_meier, survival_panels


def test_kaplan_meier_by_hand():
    # failures at 3, 5, 5; censored at 4, 10, 10: S(3) = 5/6, S(5) = 5/6 * (1 - 2/4)
    km = kaplan_meier([3, 4, 5, 5, 10, 10], [True, False, True, True, False, False])
    assert km["k"] == [0.0, 3.0, 4.0, 5.0, 10.0]
    np.testing.assert_allclose(km["S"], [1, 5 / 6, 5 / 6, 5 / 12, 5 / 12], rtol=1e-12)
    assert all(lo <= s <= hi for lo, s, hi in zip(km["low"], km["S"], km["high"],
                                                  strict=True))
    none = kaplan_meier([10, 10, 10], [False] * 3)
    assert none["S"] == [1.0, 1.0]


def test_failure_times_come_from_the_divergence_step_or_the_run_length():
    ds = xr.Dataset({
        "status": (("m", "seed"), np.array([[2, 0, 1, -1]], np.int8)),
        "diverged_step": (("m", "seed"), np.array([[17, -1, -1, -1]], np.int32)),
        "steps_taken": (("m", "seed"), np.array([[18, 100, 100, -1]], np.int32))})
    steps, failed = failure_times(ds, (0,))
    assert steps.tolist() == [17.0, 100.0, 100.0] and failed.tolist() == [True, False, False]


@pytest.mark.slow
def test_the_reports_panels_count_the_cells_failures(tmp_path):
    out = tmp_path / "s"
    run_sweep({"name": "surv", "scenario": "pendulum", "steps": 120, "seeds": 6,
               "x0_spread": 0.3, "axes": {"u_max": [8.0, 2000.0],
                                           "controller": ["adaptive", "lqr"]}}, out)
    ds = open_sweep(out)
    panels = survival_panels(ds)
    assert panels and panels[0]["title"].startswith("nominal cell")
    for panel in panels:
        u = float(panel["title"].split("u_max = ")[1].rstrip(")"))
        for c, km in panel["curves"].items():
            index = (list(ds["u_max"].values).index(u), list(ds["controller"].values).index(c))
            status = ds["status"].values[index]
            f = int((status == 2).sum())
            assert panel["failed"][c] == f and panel["episodes"][c] == 6
            # every failure comes before the run's end, where the rest are censored
            assert km["S"][-1] == pytest.approx((6 - f) / 6)
    assert any(n > 0 for p in panels for n in p["failed"].values())  # some episode failed
