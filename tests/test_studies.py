"""The comparison table and the report's verdicts on hand-made trajectories, whose
answers are known without running anything."""

from __future__ import annotations

import numpy as np
import pytest

from mjfuzzy.loop.results import Trajectory
from mjfuzzy.studies.compare import difference_table
from mjfuzzy.studies.report import claims


def hand_made(x, u=None, status="ok", diverged=None, sum_rho=None, V23=None):
    """A Trajectory with the given states; everything else simple and known."""
    x = np.asarray(x, float)
    N = x.shape[0] - 1
    u = np.zeros((N, 1)) if u is None else np.asarray(u, float).reshape(N, 1)
    sum_rho = np.full(N, 0.5) if sum_rho is None else np.asarray(sum_rho, float)
    V23 = np.linspace(1.0, 0.5, N + 1) if V23 is None else np.asarray(V23, float)
    arrays = {"t": np.arange(N + 1) * 0.01, "x": x, "y": x, "x_hat": x,
              "e": np.full((N, x.shape[1]), 1e-3), "u": u, "u_applied": u,
              "placed": np.ones((N, 1), bool), "sum_rho": sum_rho, "sum_norm": sum_rho * 2,
              "V": V23 + np.linalg.norm(x, axis=1), "V2": V23, "V3": np.zeros(N + 1)}
    return Trajectory(arrays, {"dt": 0.01}, status, diverged, [])


def decaying(n=40, x0=0.3):
    x1 = x0 * 0.8 ** np.arange(n + 1)
    return np.stack([x1, np.zeros(n + 1)], axis=1)


def test_difference_table_by_hand():
    a = hand_made(decaying())
    xb = decaying()
    xb[:, 0] += 0.01 * np.sin(np.arange(41))  # a known difference on x1 only
    b = hand_made(xb, u=np.full(40, 2.0))
    t = difference_table(a, b)
    d = 0.01 * np.sin(np.arange(41))
    assert t["steps_compared"] == 40
    assert t["differences"]["x"][0]["max"] == pytest.approx(np.abs(d).max(), rel=1e-12)
    assert t["differences"]["x"][0]["rms"] == pytest.approx(np.sqrt(np.mean(d**2)), rel=1e-12)
    assert t["differences"]["x"][1] == {"max": 0.0, "rms": 0.0}
    assert t["differences"]["u"][0] == {"max": 2.0, "rms": 2.0}
    # a diverged, shorter run is compared over the steps both have
    short = hand_made(decaying(10), status="diverged", diverged=10)
    assert difference_table(a, short)["steps_compared"] == 10
    assert t["metrics"]["max_abs_u"] == [0.0, 2.0]


def verdicts(tr, scen="pendulum"):
    return {c["claim"].split(":")[0]: c["verdict"]
            for c in claims({(scen, "paper", "analytic"): tr})}


def test_the_reports_verdicts_follow_the_trajectory():
    good = verdicts(hand_made(decaying()))
    assert good["§4.1"] == "held"
    assert good["Theorem, eq. (22)"] == "held"  # sum_rho = 0.5 at every step
    assert good["Proof"] == "held"  # V2 + V3 falls at every step
    # it never gets within 2% of |x0| for good: not stabilized
    wobbly = decaying()
    wobbly[-1, 0] = 0.1
    assert verdicts(hand_made(wobbly))["§4.1"] == "did NOT hold"
    diverged = hand_made(decaying(), status="diverged", diverged=40)
    assert verdicts(diverged)["§4.1"] == "did NOT hold"
    once = np.full(40, 0.5)
    once[17] = 1.0  # eq. (22) fails at one step
    assert verdicts(hand_made(decaying(), sum_rho=once))["Theorem, eq. (22)"] == "did NOT hold"
    V23 = np.linspace(1.0, 0.5, 41)
    V23[30] = 2.0  # V2 + V3 rises once
    assert verdicts(hand_made(decaying(), V23=V23))["Proof"] == "did NOT hold"


def test_figures_drawn_by_the_pool_are_the_same_bytes(tmp_path):
    """reproduce draws figures in forked workers beside the simulations: the PNGs must
    equal the ones drawn in this process."""
    from mjfuzzy.loop.simulate import simulate
    from mjfuzzy.scenario.registry import get_scenario, make_plant
    from mjfuzzy.studies.reproduce import figure_pool
    from mjfuzzy.viz.figures import paper_figures

    sc = get_scenario("pendulum")
    tr = simulate(sc, make_plant(sc, "analytic"), steps=60)
    here = paper_figures(tr, tmp_path / "here")
    pool = figure_pool(2)
    if pool is None:
        pytest.skip("no fork on this platform")
    try:
        there = pool.submit(paper_figures, tr, tmp_path / "there").result(timeout=120)
    finally:
        pool.shutdown()
    assert [p.name for p in here] == [p.name for p in there]
    for a, b in zip(here, there, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
