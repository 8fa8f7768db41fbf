"""The numbers control engineers report, against hand computations and re-derived from a
run's saved arrays.

Catches: an integral over the wrong rows (a diverged run's inf counted, a step left out),
ITAE's time weight off by a step, overshoot measured on the same side as the start or
against the wrong scale, effort on the wrong u, the total variation's differences taken
over states instead of time, time saturated counting steps that were not clipped, and a
time to failure that forgets the censoring (a run that never failed given its length and
``failed`` False)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mjfuzzy import get_scenario, make_plant, simulate
from mjfuzzy.loop.performance import (
    PERFORMANCE_KEYS,
    effort,
    error_integrals,
    overshoot,
    total_variation,
)
from mjfuzzy.studies.sweep.cell import episode_metrics

X = np.array([[1.0, 0.0], [-0.5, 2.0], [0.25, -1.0], [np.inf, np.nan]])
U = np.array([[1.0, -1.0], [3.0, -1.0], [0.0, 2.0]])


def test_the_error_integrals_by_hand():
    got = error_integrals(X, 0.1)
    # the finite rows k = 0, 1, 2 (t = 0, 0.1, 0.2); the last row (inf) is left out
    assert got["ise"] == pytest.approx(0.1 * (1 + 0 + 0.25 + 4 + 0.0625 + 1), rel=1e-15)
    assert got["iae"] == pytest.approx(0.1 * (1 + 0 + 0.5 + 2 + 0.25 + 1), rel=1e-15)
    assert got["itae"] == pytest.approx(0.1 * (0 * 1 + 0.1 * 2.5 + 0.2 * 1.25), rel=1e-15)
    assert got["iae_per_state"] == pytest.approx([0.1 * 1.75, 0.1 * 3.0], rel=1e-15)
    assert got["ise_per_state"] == pytest.approx([0.1 * 1.3125, 0.1 * 5.0], rel=1e-15)
    assert got["itae_per_state"] == pytest.approx([0.1 * (0.05 + 0.05), 0.1 * (0.2 + 0.2)],
                                                  rel=1e-15)


def test_overshoot_is_the_swing_past_the_origin_as_a_share_of_the_start():
    assert overshoot(X) == [0.5, None]  # from 1 to -0.5; the second starts at 0
    assert overshoot(np.array([[-2.0], [-1.0], [0.5], [-0.1]])) == [0.25]
    assert overshoot(np.array([[1.0], [0.5], [0.1]])) == [0.0]  # never crosses


def test_effort_and_the_total_variation_by_hand():
    assert effort(U, 0.1) == pytest.approx(0.1 * (1 + 1 + 9 + 1 + 0 + 4), rel=1e-15)
    assert total_variation(U) == 2 + 0 + 3 + 3  # over time, summed over the inputs
    assert total_variation(U[:1]) == 0.0
    assert effort(np.vstack([U, [np.nan, 1.0]]), 0.1) == effort(U, 0.1)


def test_a_runs_metrics_re_derive_from_its_saved_arrays(tmp_path):
    sc = get_scenario("pendulum").replace(u_max=400.0)
    tr = simulate(sc, make_plant(sc, "mujoco"))
    folder = tr.save(tmp_path / "run")
    m = json.loads((folder / "summary.json").read_text())["metrics"]
    a = np.load(folder / "trajectory.npz")
    dt = 0.01
    assert set(PERFORMANCE_KEYS) <= set(m)
    assert m["iae"] == pytest.approx(dt * np.abs(a["x"]).sum(), rel=1e-13)
    assert m["ise"] == pytest.approx(dt * (a["x"] ** 2).sum(), rel=1e-13)
    t = np.arange(len(a["x"]))[:, None] * dt
    assert m["itae"] == pytest.approx(dt * (t * np.abs(a["x"])).sum(), rel=1e-13)
    assert m["effort"] == pytest.approx(dt * (a["u"] ** 2).sum(), rel=1e-13)
    assert m["tv_u"] == pytest.approx(np.abs(np.diff(a["u"], axis=0)).sum(), rel=1e-13)
    clipped = np.any(a["u_cmd"] != a["u"], axis=-1).sum()
    assert clipped > 0 and m["saturated_time"] == pytest.approx(clipped * dt, rel=1e-12)
    assert m["settle_time"] == pytest.approx(m["settle_step"] * dt)
    assert m["time_to_failure"] == pytest.approx(len(a["u"]) * dt) and m["failed"] is False
    x0 = a["x"][0, 0]
    assert m["overshoot"][0] == pytest.approx(max(0, np.max(-np.sign(x0) * a["x"][:, 0]))
                                              / abs(x0))


def test_a_diverged_run_fails_at_its_step_and_the_sweeps_numbers_are_the_runs():
    sc = get_scenario("pendulum").replace(x0=(1.5, 0.0), u_max=20.0)
    tr = simulate(sc, steps=300)
    m = tr.metrics()
    assert m["status"] == "diverged" and m["failed"] is True
    assert m["time_to_failure"] == pytest.approx(m["diverged_step"] * 0.01)
    assert np.isfinite(m["iae"])  # the non-finite last state left out
    row = episode_metrics(tr)
    assert row["iae"] == m["iae"] and row["effort"] == m["effort"]  # one definition
