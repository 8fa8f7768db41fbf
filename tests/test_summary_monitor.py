"""The compiled summary monitor (:mod:`mjfuzzy.ts.summary`) against the full monitor.

The summary computes eq. 22's exact ``lambda_i,max`` only at the steps its numbers can
depend on and counts the others from bounds, and it sums the Lyapunov function in one
compiled pass. What each test catches:

* a bound that is not one (a radius or 2-norm outside [lo, hi]) for any size or scale,
  or on the matrices where Gelfand's sequence is slow (Jordan blocks, nilpotent, zero);
* a pruning rule that skips a step the share or the maximum depends on (plateaus and
  ties at the maximum, sums within the margin of 1, NaN steps, runs that stop early);
* a Lyapunov pass whose sums differ from numpy's by one bit (its count of increasing
  steps and V_last are compared exactly), or that reads the wrong parameter version;
* the whole loop: summary metrics that differ from the full monitor's on both examples,
  both plants, batches, a diverging batch and the shipped third-party scenarios.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mjfuzzy.loop.batch import perturbed, simulate_batch
from mjfuzzy.loop.results import MONITOR_METRICS, PrunedLambda, cond22_summary
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.nominal import with_nominal
from mjfuzzy.scenario.reader import load_scenario_file
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.ts.eigen import lambda_max_steps, norm2, spectral_radius
from mjfuzzy.ts.stability import lyapunov_terms

pytest.importorskip("numba")
from mjfuzzy.ts.summary import bounds, lyapunov_summary_steps, summary_steps  # noqa: E402

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def _bracketed(M):
    lo, hi, nlo, nhi = bounds(M)
    rho, nrm = spectral_radius(M), norm2(M)
    tol = 1e-12 * (1 + np.abs(M).max(axis=(-2, -1)))
    assert np.all(lo <= rho + tol) and np.all(hi >= rho - tol)
    assert np.all(nlo <= nrm + tol) and np.all(nhi >= nrm - tol)
    return lo, hi, rho


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7])
def test_the_bounds_bracket_the_radius_and_norm_at_every_size_and_scale(n):
    rng = np.random.default_rng(n)
    M = rng.standard_normal((400, n, n)) * 10.0 ** rng.uniform(-150, 150, (400, 1, 1))
    lo, hi, rho = _bracketed(M)
    assert np.median(hi / rho) < 1.01  # tight enough to prune: Gelfand with N = 128


def test_the_bounds_hold_where_the_power_sequence_is_slow_or_vanishes():
    J = np.diag(np.full(4, 0.9)) + np.diag(np.ones(3), 1)  # Jordan block: rho = 0.9
    N = np.diag(np.ones(3), 1)  # nilpotent: every square cancels to 0 at last
    rot = np.kron(np.eye(2), [[0.0, -1.1], [1.1, 0.0]])  # a complex pair, |lambda| = 1.1
    M = np.stack([J, 1e-5 * J + np.eye(4), N, rot, np.zeros((4, 4)), np.eye(4) * -2.0])
    lo, hi, nlo, nhi = bounds(M)
    ok = np.isfinite(hi)
    assert not ok[2]  # the nilpotent one is left to the exact routine
    assert (lo[4], hi[4]) == (0.0, 0.0)
    _bracketed(M[ok])
    assert hi[3] == pytest.approx(1.1, rel=1e-12) and hi[5] == pytest.approx(2.0, rel=1e-12)


def _time_first(*arrays):
    return [np.ascontiguousarray(np.moveaxis(a, 0, 1)) for a in arrays]


def _full_and_pruned(A, B, K, alpha, taken, chunks=(7, 64)):
    """cond22_summary of the full monitor and PrunedLambda.cond22, per episode."""
    E, T = K.shape[:2]
    As, Bs, Ks, als = _time_first(A, B, K, alpha)
    rho, nrm = np.full((T, E, 2), np.nan), np.full((T, E, 2), np.nan)
    lambda_max_steps(As, Bs, Ks, 0, T, np.arange(E), rho, nrm)
    rho, nrm = np.moveaxis(rho, 0, 1), np.moveaxis(nrm, 0, 1)
    prho, pnrm = np.full((T, E, 2), np.nan), np.full((T, E, 2), np.nan)
    exact, best = np.zeros((T, E), bool), np.full((E, 2), -np.inf)
    below = np.zeros((T, E, 2), bool)
    cuts = sorted({0, T, *[c for c in chunks if c < T]})
    # the episodes split in two calls per chunk, as a batch's lanes compute them
    parts = (np.arange(0, E, 2), np.arange(1, E, 2))
    for t0, t1 in zip(cuts[:-1], cuts[1:], strict=True):
        for rows in parts:
            assert not summary_steps(As, Bs, Ks, als, t0, t1, rows, prho, pnrm, exact, best,
                                     below).any()
    pl = PrunedLambda(np.moveaxis(prho, 0, 1), np.moveaxis(pnrm, 0, 1),
                      np.moveaxis(exact, 0, 1), np.moveaxis(below, 0, 1))
    for e in range(E):
        t = taken[e]
        with np.errstate(invalid="ignore"):
            full = cond22_summary(np.sum(alpha[e, :t] * rho[e, :t], axis=-1),
                                  np.sum(alpha[e, :t] * nrm[e, :t], axis=-1))
        yield full, pl.cond22(e, alpha[e], t), exact[:, e].mean()


def test_pruning_keeps_the_share_and_the_maximum_on_plateaus_ties_and_the_threshold():
    rng = np.random.default_rng(7)
    E, T, n, m = 6, 200, 4, 2
    base = np.diag([0.97, 0.9, 0.5, -0.3])
    A = np.broadcast_to(base, (E, T, 2, n, n)).copy()
    A += 1e-3 * rng.standard_normal((E, T, 2, n, n)).cumsum(axis=1) / np.sqrt(T)
    A[0, 50:] = A[0, 50]  # a plateau: every later step ties the maximum
    A[1] *= (1.0 / 0.97) * (1 + 1e-9 * rng.standard_normal((T, 1, 1, 1)))  # sums ~ 1
    A[2, 80] = np.nan  # a step that is not finite
    B = 1e-2 * rng.standard_normal((E, T, 2, n, m))
    K = rng.standard_normal((E, T, 2, m, n))
    K[3] *= 50.0  # non-normal G: norms >> radii
    alpha = rng.uniform(size=(E, T, 2))
    alpha /= alpha.sum(axis=-1, keepdims=True)
    taken = [T, T, T, T, 120, 0]
    shares = []
    for full, got, share in _full_and_pruned(A, B, K, alpha, taken):
        assert got == full
        shares.append(share)
    assert min(shares) < 0.2  # it does prune (all steps exact would pass trivially)


def test_the_lyapunov_pass_has_numpys_bits_and_reads_each_steps_version():
    rng = np.random.default_rng(3)
    E, T, r, n, m = 5, 40, 2, 4, 2
    x = rng.standard_normal((E, T + 1, n))
    Ah = rng.standard_normal((E, T + 1, r, n, n))
    Bh = rng.standard_normal((E, T + 1, r, n, m))
    tables = [rng.standard_normal((v, r, n, n)) for v in (1, 2, 3, 2, 1)]
    btables = [rng.standard_normal((v, r, n, m)) for v in (1, 2, 3, 2, 1)]
    version = np.zeros((T + 1, E), np.int32)
    version[10:, 1] = 1
    version[5:, 2], version[30:, 2] = 1, 2
    version[39:, 3] = 1
    taken = np.array([T, T, 25, T, 0])
    first = np.cumsum([0] + [len(t) for t in tables[:-1]]).astype(np.int64)
    out = np.empty((E, 3))
    lyapunov_summary_steps(*_time_first(x, Ah, Bh), np.concatenate(tables),
                           np.concatenate(btables), first, version, taken, out)
    for e in range(E):
        At = tables[e][version[:, e]]
        Bt = btables[e][version[:, e]]
        V1, V2, V3 = lyapunov_terms(x[e], Ah[e], Bh[e], At, Bt)
        V, V23 = (V1 + V2 + V3)[:taken[e] + 1], (V2 + V3)[:taken[e] + 1]
        inc = np.sum(np.diff(V23) > 1e-12 * (1 + np.abs(V23[:-1])))
        assert (out[e, 0], out[e, 1], out[e, 2]) == (V[0], V[-1], inc)


def _same_monitor_metrics(full, summ):
    for a, b in zip(full, summ, strict=True):
        for key in MONITOR_METRICS:
            assert a[key] == b[key], key


@pytest.mark.parametrize("name", ["pendulum", "arm"])
@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_the_loops_summary_is_its_full_monitor_summarized(name, plant):
    sc = get_scenario(name)
    full = simulate(sc, make_plant(sc, plant), monitor="full")
    summ = simulate(sc, make_plant(sc, plant), monitor="summary")
    assert summ.config["engine"] == "numba"
    _same_monitor_metrics([full.metrics()], [summ.metrics()])


def test_a_batch_with_diverging_episodes_keeps_its_summary():
    sc = get_scenario("pendulum")
    starts = perturbed(sc, 40, 1.2, seed=4, states=[0])
    full = simulate_batch(starts, "analytic", steps=300, monitor="full")
    summ = simulate_batch(starts, "analytic", steps=300, monitor="summary")
    assert "diverged" in {m["status"] for m in full.metrics()}
    assert len(set(full.taken)) > 1  # episodes stop at different steps
    _same_monitor_metrics(full.metrics(), summ.metrics())


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.stem)
def test_the_shipped_scenarios_keep_their_summaries(path):
    sc = load_scenario_file(path)
    kind = "mujoco" if sc.system in ("pendulum", "arm") else "mjcf"
    sc = with_nominal(sc, make_plant(sc, kind))  # as the CLI runs it
    full = simulate(sc, make_plant(sc, kind), steps=400, monitor="full")
    summ = simulate(sc, make_plant(sc, kind), steps=400, monitor="summary")
    _same_monitor_metrics([full.metrics()], [summ.metrics()])
