"""The default engine (``auto``: the compiled loop where a run has one) against the numpy
reference, and the compiled monitor against numpy's eigenvalues.

What each test catches:

* the engine choice: ``auto`` compiling a run it cannot (affine, the robust estimator, an
  external controller, another placer) or recording the wrong engine;
* whole runs: a fused kernel that drops an event, a step, a settle step or a status
  (both paper examples, both plants, every shipped scenario file);
* the monitor: a wrong eigenvalue routine (radius, 2-norm) on the matrices that are hard
  for one (defective, badly scaled, complex pairs, not finite), and a pipeline whose split
  into chunks or threads changes a number;
* the batch's thread split and the placer's shortcuts (duplicate systems placed once,
  conjugate poles solved once) changing results bit for bit;
* Ctrl-C during numba's compile: held, then raised once.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.loop.batch import perturbed, simulate_batch
from mjfuzzy.loop.compiled import PARALLEL_ROWS, deferred_interrupt
from mjfuzzy.loop.lockstep import resolve_engine
from mjfuzzy.loop.results import monitor_summary
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.ts.eigen import lambda_max_compiled, lambda_max_steps, norm2, spectral_radius
from mjfuzzy.ts.placement import PolePlacer
from mjfuzzy.ts.stability import closed_loop_matrices, lambda_max

pytest.importorskip("numba")

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


# ----------------------------------------------------------------------- engine choice
def test_auto_compiles_what_it_can_and_records_which_ran():
    sc = get_scenario("pendulum")
    assert simulate(sc, steps=3).config["engine"] == "numba"
    assert simulate(sc, steps=3, engine="numpy").config["engine"] == "numpy"
    for changes in ({"model": "affine"}, {"eps_form": "regularized"}, {"dead_zone": 1e-6},
                    {"controller": "lqr"}):
        assert resolve_engine("auto", [sc.replace(**changes)]) == "numpy", changes
        with pytest.raises(ConfigError, match="drop --engine numba"):
            resolve_engine("numba", [sc.replace(**changes)])

    class Odd(PolePlacer):
        pass

    assert simulate(sc, steps=3, placer=Odd(sc.poles, 1)).config["engine"] == "numpy"
    with pytest.raises(ConfigError, match="engine must be one of"):
        resolve_engine("fortran", [sc])


# ----------------------------------------------------------------------- whole runs
def _same_run(a, b, atol_rel=1e-7, upto=None):
    """Same status, divergence, events (kinds and steps) and settle step; the arrays
    within ``atol_rel`` of their scale up to step ``upto``."""
    assert (a.status, a.diverged_step) == (b.status, b.diverged_step)
    assert [(e["kind"], e["k"], e["count"]) for e in a.events] == \
        [(e["kind"], e["k"], e["count"]) for e in b.events]
    ma, mb = a.metrics(), b.metrics()
    assert (ma["status"], ma["settle_step"]) == (mb["status"], mb["settle_step"])
    for key in ("x", "u", "K", "A_hat", "B_hat"):
        va, vb = a.arrays[key][:upto], b.arrays[key][:upto]
        scale = max(1.0, float(np.nanmax(np.abs(va))))
        np.testing.assert_allclose(vb, va, rtol=0, atol=atol_rel * scale, err_msg=key)


@pytest.mark.parametrize("kind", ["analytic", "mujoco"])
@pytest.mark.parametrize("name", ["pendulum", "arm"])
def test_the_default_engine_runs_the_paper_examples_as_the_reference(name, kind):
    sc = get_scenario(name)
    ref = simulate(sc, make_plant(sc, kind), engine="numpy", monitor="full")
    fast = simulate(sc, make_plant(sc, kind), monitor="full")
    assert fast.config["engine"] == "numba"
    # the arm's loop amplifies round-off after its mass change (its gains, near k = 47,
    # by 1e-9 a step); statuses, events and the settle step hold for the whole run
    _same_run(ref, fast, upto=None if name == "pendulum" else 40)
    for key in ("sum_rho", "sum_norm"):  # the compiled monitor on each engine's own run
        a, b = ref.arrays[key][:40], fast.arrays[key][:40]
        np.testing.assert_allclose(b, a, rtol=1e-9, err_msg=key)


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_file_keeps_its_outcome(path):
    from mjfuzzy.scenario.nominal import with_nominal
    from mjfuzzy.scenario.reader import load_scenario_file

    sc = load_scenario_file(path)
    kind = "mujoco" if sc.system in ("pendulum", "arm") else "mjcf"
    sc = with_nominal(sc, make_plant(sc, kind))  # as the CLI runs it

    def run(engine):
        plant = make_plant(sc, kind)
        return simulate(sc, plant, engine=engine, monitor="summary")
    ref, fast = run("numpy"), run("auto")
    ma, mb = ref.metrics(), fast.metrics()
    assert (ma["status"], ma["settle_step"], ma["diverged_step"]) == \
        (mb["status"], mb["settle_step"], mb["diverged_step"]), path.name
    # the events while the two runs are the same run: a loop a push has thrown into chaos
    # (dmc_cartpole_push: the adaptive law diverges) magnifies the engines' 1e-12 apart
    # until its placement failures fall on other steps
    xa, xb = ref.arrays["x"], fast.arrays["x"]
    n = min(len(xa), len(xb))
    with np.errstate(invalid="ignore"):
        apart = ~(np.abs(xa[:n] - xb[:n]) <= 1e-6 * (1 + np.abs(xa[:n])))
    upto = int(np.argmax(apart.any(axis=1))) if apart.any() else n
    assert [(e["kind"], e["k"]) for e in ref.events if e["k"] < upto] == \
        [(e["kind"], e["k"]) for e in fast.events if e["k"] < upto], upto
    for key in ("cond22_rho_fraction", "cond22_norm_fraction"):
        assert ma[key] == mb[key], key


# ----------------------------------------------------------------------- the monitor
def _hard_matrices():
    rng = np.random.default_rng(7)
    out = [np.eye(4) * 0.9 + 0.3 * rng.standard_normal((4, 4)) for _ in range(200)]
    out.append(np.diag([0.9, 0.9, 0.9, 0.9]) + np.diag([1.0, 1.0, 1.0], 1))  # Jordan block
    D = np.diag([1e-8, 1.0, 1e6, 2.0])
    D[0, 3] = 1e5
    out.append(D)  # badly scaled
    out.append(np.array([[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 0.5, 2], [0, 0, -2, 0.5]]))
    out.append(np.zeros((4, 4)))
    out.append(np.ones((4, 4)))  # rank one
    return np.stack(out).astype(float)


def test_compiled_radius_and_norm_equal_numpy():
    M = _hard_matrices()
    nrm = np.linalg.norm(M, 2, axis=(-2, -1))
    rho = np.abs(np.linalg.eigvals(M)).max(axis=-1)
    # backward stable: round-off of ||M||; a Jordan block's eigenvalue moves by eps^(1/4)
    tol = 1e-13 * np.maximum(nrm, 1.0)
    tol[200] = 1e-3
    assert (np.abs(spectral_radius(M) - rho) <= tol).all()
    np.testing.assert_allclose(norm2(M), nrm, rtol=1e-13, atol=1e-300)
    for n in (1, 2, 3, 6):  # other sizes
        S = np.random.default_rng(n).standard_normal((50, n, n))
        np.testing.assert_allclose(spectral_radius(S), np.abs(np.linalg.eigvals(S)).max(-1),
                                   rtol=1e-12)
        np.testing.assert_allclose(norm2(S), np.linalg.norm(S, 2, axis=(-2, -1)), rtol=1e-12)


def test_compiled_lambda_max_equals_the_numpy_monitor_with_nan_where_not_finite():
    rng = np.random.default_rng(3)
    E, T, r, n, m = 3, 40, 2, 4, 2
    A = np.eye(n) + 0.05 * rng.standard_normal((E, T, r, n, n))
    B = 0.1 * rng.standard_normal((E, T, r, n, m))
    K = rng.standard_normal((E, T, r, m, n))
    A[1, 5, 0, 0, 0] = np.nan
    K[2, 7, 1, 0, 0] = np.inf
    ref = lambda_max(closed_loop_matrices(A, B, K))
    taken = np.array([T, T, 30])
    got = lambda_max_compiled(A, B, K, taken=taken, threads=2)
    for a, b in zip(ref, got, strict=True):
        a = a.copy()
        a[2, 30:] = np.nan  # beyond what episode 2 ran
        np.testing.assert_allclose(b, a, rtol=1e-12, equal_nan=True)
    assert np.isnan(got[0][1, 5, 0]) and not np.isnan(got[0][1, 5, 1])


def test_the_monitor_pipeline_gives_the_same_bits_whatever_its_chunks():
    tr = simulate(get_scenario("arm"), steps=120, monitor="off")
    A = np.ascontiguousarray(np.moveaxis(tr.arrays["A_hat"][None], 0, 1))  # time first
    B = np.ascontiguousarray(np.moveaxis(tr.arrays["B_hat"][None], 0, 1))
    K = np.ascontiguousarray(np.moveaxis(tr.arrays["K"][None], 0, 1))
    outs = []
    for cuts in ([0, 120], [0, 7, 8, 64, 120]):
        rho, nrm = np.full((120, 1, 2), np.nan), np.full((120, 1, 2), np.nan)
        for t0, t1 in zip(cuts[:-1], cuts[1:], strict=True):
            lambda_max_steps(A, B, K, t0, t1, np.arange(1), rho, nrm)
        outs.append((rho, nrm))
    assert all(np.array_equal(a, b) for a, b in zip(*outs, strict=True))


def test_the_summary_is_the_full_monitor_summarized():
    sc = get_scenario("arm")
    full = simulate(sc, make_plant(sc, "mujoco"), monitor="full")
    summ = simulate(sc, make_plant(sc, "mujoco"), monitor="summary")
    t = full.n_steps
    direct = monitor_summary({k: full.arrays[k][:t + 1] if k.startswith("V")
                              else full.arrays[k][:t] for k in
                              ("sum_rho", "sum_norm", "V", "V2", "V3")})
    got = summ.metrics()
    for key, value in direct.items():
        assert got[key] == value, key


# ----------------------------------------------------------------------- bit for bit
def test_a_threaded_batch_equals_its_episodes_run_alone():
    sc = get_scenario("arm")
    starts = perturbed(sc, PARALLEL_ROWS + 3, 1e-3, seed=2, states=[0, 1])
    batch = simulate_batch(starts, "mujoco", steps=60, monitor="full", nthread=2)
    assert batch.configs[0]["engine"] == "numba"
    for i in (0, PARALLEL_ROWS // 2, PARALLEL_ROWS + 2):  # both threads' parts
        alone = simulate(starts[i], make_plant(starts[i], "mujoco"), steps=60, monitor="full")
        for key in ("x", "u", "K", "A_hat", "lam_rho", "lam_norm"):
            np.testing.assert_array_equal(batch.episode(i).arrays[key], alone.arrays[key],
                                          err_msg=key)


def test_the_placer_places_duplicate_systems_once_with_the_same_bits():
    sc = get_scenario("arm")
    placer = PolePlacer(sc.poles, 2)
    A0, B0 = np.asarray(sc.A0, float), np.asarray(sc.B0, float)
    A = np.stack([A0, A0 + 1e-3, A0])
    B = np.stack([B0, B0, B0])
    K, ok = placer.gains(A, B)
    for e in range(3):
        K1, ok1 = placer.gains(A[e][None], B[e][None])
        assert np.array_equal(K[e], K1[0]) and np.array_equal(ok[e], ok1[0])


# ----------------------------------------------------------------------- Ctrl-C
def test_ctrl_c_is_held_during_a_compile_and_raised_after():
    # Python's own handler, as in a terminal (a job started in the background with '&'
    # inherits SIGINT ignored, and deferred_interrupt then rightly leaves it alone)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        reached = []
        with pytest.raises(KeyboardInterrupt):
            with deferred_interrupt():
                os.kill(os.getpid(), signal.SIGINT)
                reached.append("after the signal")
        assert reached == ["after the signal"]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, old)


def test_compiled_monitor_scales_huge_and_tiny_matrices():
    # catches: G^T G overflowing (|G| > 1e77) or underflowing (|G| < 1e-77) to a norm of 0
    # or a wrong radius with no failure flagged (review of the first version)
    rng = np.random.default_rng(11)
    base = rng.standard_normal((6, 4, 4))
    for scale in (1e78, 1e150, 1e-80, 1e-170):
        M = base * scale
        np.testing.assert_allclose(norm2(M), np.linalg.norm(M, 2, axis=(-2, -1)), rtol=1e-12)
        np.testing.assert_allclose(spectral_radius(M), np.abs(np.linalg.eigvals(M)).max(-1),
                                   rtol=1e-11)
    S = base[:, :3, :3] * 1e100
    np.testing.assert_allclose(norm2(S), np.linalg.norm(S, 2, axis=(-2, -1)), rtol=1e-12)


def test_a_numpy_placement_that_overflows_stops_only_its_row(monkeypatch):
    # catches: a FloatingPointError in the numpy placer's fallback (finish) aborting the
    # whole batch instead of stopping that episode as an overflow, as the numpy loop does
    import mjfuzzy.loop.compiled as compiled

    sc = get_scenario("arm")
    starts = perturbed(sc, 3, 1e-3, seed=4, states=[0, 1])
    real = compiled._numpy_rows
    target = {}

    def flaky(placer, A, B, t, i):
        if target.get("A") is None:
            target["A"] = A[1].copy()  # the second flagged episode of the first call
        if any(np.array_equal(a, target["A"]) for a in A):
            raise FloatingPointError("overflow encountered in matmul")
        return real(placer, A, B, t, i)
    monkeypatch.setattr(compiled, "_numpy_rows", flaky)
    batch = simulate_batch(starts, "analytic", steps=15)  # all three need it at k = 11
    kinds = [[e["kind"] for e in ev] for ev in batch.events]
    hit = [i for i, k in enumerate(kinds) if "overflow" in k]
    assert len(hit) == 1, kinds
    ev = [e for e in batch.events[hit[0]] if e["kind"] == "overflow"][0]
    assert ev["detail"] == f"controller at k={ev['k']}: overflow encountered in matmul"
    assert batch.status[hit[0]] == "diverged" and batch.diverged[hit[0]] == ev["k"]
    for i in (i for i in range(3) if i != hit[0]):  # the others as if alone
        alone = simulate(starts[i], steps=15)
        np.testing.assert_array_equal(batch.episode(i).x, alone.x)


def test_ctrl_c_held_respects_an_ignored_or_custom_handler():
    old = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        with deferred_interrupt():  # ignored stays ignored
            os.kill(os.getpid(), signal.SIGINT)
        seen = []
        signal.signal(signal.SIGINT, lambda s, f: seen.append(s))
        with deferred_interrupt():
            os.kill(os.getpid(), signal.SIGINT)
            assert seen == []  # held
        assert seen == [signal.SIGINT]  # then given to the handler that was there
    finally:
        signal.signal(signal.SIGINT, old)
