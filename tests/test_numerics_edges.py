"""Numerics at the edges: the compiled engine's verification of ill-conditioned gains, the
pole error of a repeated pole, and the estimator's dead zone at exactly its width.

Catches: a compiled placement whose ill-conditioned gains skip the verification (Ackermann's
gain then misses its poles by ~1e-4 on Gymnasium's double pendulum), a repeated pole's
error measured without its multiplicity (a Jordan block's eigenvalues split by sqrt(eps)),
and a dead zone that updates at exactly its width, or never where the width is 0.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mjfuzzy.scenario.nominal import with_nominal
from mjfuzzy.scenario.reader import load_scenario_file
from mjfuzzy.scenario.registry import make_plant
from mjfuzzy.ts.estimator import dead_zone
from mjfuzzy.ts.placement import PLACE_TOL, PolePlacer, pole_error, pole_errors

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def double_pendulum():
    """Gymnasium's double pendulum's two local models (controllability condition ~3e9)."""
    sc = load_scenario_file(ROOT / "scenarios" / "gym_double_pendulum.toml")
    sc = with_nominal(sc, make_plant(sc, "mjcf"))
    return sc, np.asarray(sc.A0), np.asarray(sc.B0)


def test_ill_conditioned_gains_are_verified_on_both_engines(double_pendulum):
    kernels = pytest.importorskip("mjfuzzy.ts.kernels")
    sc, A, B = double_pendulum
    m = B.shape[-1]
    raw, _ = PolePlacer(sc.poles, m, verify_cond=np.inf).gains(A, B)  # never verified
    assert (pole_errors(A - B @ raw, PolePlacer(sc.poles, m).poles) > PLACE_TOL).any()
    K, ok = PolePlacer(sc.poles, m).gains(A, B)  # numpy: verified, re-placed by scipy
    assert ok.all() and (pole_errors(A - B @ K, PolePlacer(sc.poles, m).poles)
                         <= PLACE_TOL).all()
    cc = kernels.CompiledController(sc.rules, PolePlacer(sc.poles, m))
    y = np.zeros((1, A.shape[-1]))
    y[0, 1] = 0.01
    _, _, Kc, okc, _ = cc.controller(y, A[None], B[None], np.zeros((1,) + K.shape),
                                     np.full((1, m), np.inf), False)
    assert okc[0].tolist() == ok.tolist()
    np.testing.assert_allclose(Kc[0], K, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("eps", [1e-6, 1e-10])
def test_a_repeated_poles_error_counts_its_multiplicity(eps):
    """A Jordan block nudged by eps has eigenvalues 0.9 +- sqrt(eps): the double pole 0.9
    is missed by sqrt(eps), and its error (the distance to the power 2) is eps, by hand."""
    acl = np.array([[0.9, 1.0], [eps, 0.9]])
    assert pole_error(acl, [0.9, 0.9]) == pytest.approx(eps, rel=1e-6)
    assert pole_error(acl, [0.9 + np.sqrt(eps), 0.9 - np.sqrt(eps)]) < 1e-12
    # a simple pole's error is the distance itself
    assert pole_error(np.diag([0.9, 0.5]), [0.9 + 1e-3, 0.5]) == pytest.approx(1e-3)


def test_the_dead_zone_holds_at_exactly_its_width_and_updates_past_it():
    width = 0.1
    eps = np.array([0.7, 0.7, 0.7, 0.7])
    e = np.array([[0.1, -0.05], [-0.1, 0.0], [np.nextafter(0.1, 1.0), 0.0], [0.0, 0.2]])
    assert dead_zone(eps, e, width).tolist() == [0.0, 0.0, 0.7, 0.7]
    # width 0: the paper's law, an update even for a zero error
    assert dead_zone(eps, np.zeros((4, 2)), 0.0).tolist() == eps.tolist()
    # a width per row
    assert dead_zone(eps, e, np.array([0.1, 0.0, 0.2, 0.3])).tolist() == [0.0, 0.7, 0.0, 0.0]
