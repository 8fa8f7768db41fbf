"""Controllers as a layer (mjfuzzy.loop.controllers) and saturation you can see.

Each test names the bug it catches. References: scipy's Riccati solver for the LQR,
python-control's ``place`` for the example controller, the plant's own linearization
for the oracle, and the arrays re-derived for the saturation metrics.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from mjfuzzy.errors import ConfigError
from mjfuzzy.loop.batch import perturbed, simulate_batch
from mjfuzzy.loop.controllers import lqr_gain
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.nominal import with_nominal
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.scenario.weights import check_weights

EXAMPLE = "python:mjfuzzy.examples.nominal_placement:NominalPlacement"


def _run(sc, kind="analytic", steps=150, **kw):
    plant = make_plant(sc, kind)
    return simulate(with_nominal(sc, plant), plant, steps=steps, **kw)


def test_adaptive_is_the_default_and_updates_the_estimates():
    # catches: the default controller no longer adapting (A_hat constant)
    tr = _run(get_scenario("pendulum"), steps=60)
    assert tr.config["controller"]["name"] == "adaptive"
    assert np.abs(np.diff(tr.A_hat, axis=0)).max() > 0
    assert (tr.eps > 0).any()


@pytest.mark.parametrize("kind", ["analytic", "mujoco"])
def test_fixed_keeps_the_estimates_constant_and_skips_the_update(kind):
    # catches: 'fixed' as a tiny delta (A_hat drifting), or eps/delta still reported
    sc = get_scenario("pendulum").replace(controller="fixed")
    tr = _run(sc, kind, steps=120)
    assert np.array_equal(tr.A_hat, np.broadcast_to(tr.A_hat[0], tr.A_hat.shape))
    assert np.array_equal(tr.B_hat, np.broadcast_to(tr.B_hat[0], tr.B_hat.shape))
    assert np.array_equal(tr.A_hat[0], sc.A0)  # the scenario's (nominal) estimates
    assert (tr.eps == 0).all() and (tr.delta == 0).all()
    # the fixed model's own one-step prediction error is still reported (eq. 12)
    xh = np.einsum("kr,krij,kj->ki", tr.alpha, tr.A_hat[:-1], tr.y[:-1]) \
        + np.einsum("kr,krij,kj->ki", tr.alpha, tr.B_hat[:-1], tr.u)
    np.testing.assert_allclose(tr.x_hat[1:], xh, rtol=1e-12, atol=1e-15)


def test_oracle_equals_fixed_on_the_true_models_without_a_schedule():
    # catches: the oracle using the nominal (or the paper's) models instead of the truth
    sc = get_scenario("pendulum", None).replace(schedule={}, params=_heavier())
    oracle = _run(sc.replace(controller="oracle"), "mujoco", steps=100)
    fixed_true = _run(sc.replace(controller="fixed", estimates="true"), "mujoco", steps=100)
    for key in ("x", "u", "A_hat", "B_hat", "K"):
        np.testing.assert_array_equal(oracle.arrays[key], fixed_true.arrays[key])
    plant = make_plant(sc, "mujoco")
    A_true, B_true = plant.linearize(sc.x_ops, sc.u_ops)
    np.testing.assert_array_equal(oracle.A_hat[0], A_true)
    assert not np.allclose(oracle.A_hat[0], sc.A0)  # the paper's printed matrices


def _heavier():
    from mjfuzzy.plants import PendulumParams

    return PendulumParams(m=3.0)


@pytest.mark.parametrize("kind,engine", [("analytic", "numpy"), ("analytic", "auto"),
                                         ("mujoco", "auto")])
def test_oracle_follows_the_scheduled_change_at_once(kind, engine):
    # catches: the oracle keeping its k = 0 models after the plant's parameters change
    sc = get_scenario("pendulum").replace(controller="oracle")
    plant = make_plant(sc, kind)
    tr = _run(sc, kind, steps=60, engine=engine)
    (k, change), = sc.schedule.items()
    import dataclasses

    A_new, B_new = plant.linearize(sc.x_ops, sc.u_ops, dataclasses.replace(sc.params, **change))
    A_old, _ = plant.linearize(sc.x_ops, sc.u_ops, sc.params)
    np.testing.assert_array_equal(tr.A_hat[k - 1], A_old)
    np.testing.assert_array_equal(tr.A_hat[k + 1], A_new)
    np.testing.assert_array_equal(tr.B_hat[-1], B_new)
    # catches: the saved A_hat[k] still the old model at the change, while K[k] was placed
    # on the new one (V2 and the eq. 22 monitor at that step then used the wrong model)
    np.testing.assert_array_equal(tr.A_hat[k], A_new)
    np.testing.assert_array_equal(tr.B_hat[k], B_new)
    poles = np.asarray(sc.poles, complex)
    for step, (A, B) in ((k - 1, (A_old, plant.linearize(sc.x_ops, sc.u_ops, sc.params)[1])),
                         (k, (A_new, B_new))):
        for i in range(len(A)):  # K[step] places the model saved at that step
            eig = np.linalg.eigvals(A[i] - B[i] @ tr.K[step, i])
            np.testing.assert_allclose(np.sort_complex(eig), np.sort_complex(poles[i]),
                                       atol=1e-8)
    # the oracle's estimates are the true models at every step: V2 = 0 throughout
    assert np.all(tr.arrays["V2"] == 0.0)


@pytest.mark.parametrize("kind", ["analytic", "mujoco"])
def test_lqr_gain_is_scipys_and_the_command_is_minus_k_x(kind, tmp_path):
    # catches: a wrong LQR formula (e.g. P instead of K), Q/R swapped, or the gain taken
    # from the true plant instead of the nominal one
    path = _scenario_file(tmp_path, "[controller]\nname = \"lqr\"\nQ = [10.0, 1.0]\nR = [[0.5]]\n")
    sc = get_scenario(str(path))
    plant = make_plant(sc, kind)
    A, B = plant.linearize(np.zeros(2), np.zeros(1))
    Q, R = np.diag([10.0, 1.0]), np.array([[0.5]])
    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    tr = _run(sc, kind, steps=80)
    np.testing.assert_allclose(np.asarray(tr.config["controller"]["K"])[0], K, rtol=1e-10)
    np.testing.assert_allclose(tr.u_cmd, -(tr.y[:-1] @ K.T), rtol=1e-12, atol=1e-14)
    for key in ("alpha", "A_hat", "B_hat", "K", "e"):
        assert np.isnan(tr.arrays[key]).all(), key  # no T-S model: documented NaN
    assert tr.metrics()["cond22_rho_fraction"] is None  # no monitor


def test_lqr_uses_the_nominal_model_not_the_true_one():
    # catches: the LQR recomputed on the true plant in a mismatch experiment
    sc = get_scenario("pendulum").replace(controller="lqr", schedule={})
    nominal = make_plant(sc, "analytic")
    sc = with_nominal(sc, nominal)
    true_sc = sc.replace(params=_heavier())
    tr = simulate(true_sc, make_plant(true_sc, "analytic"), steps=20)
    A, B = nominal.linearize(np.zeros(2), np.zeros(1))
    Q, R = np.asarray(sc.lqr_Q), np.asarray(sc.lqr_R)  # Bryson's, fixed by with_nominal
    np.testing.assert_allclose(np.asarray(tr.config["controller"]["K"])[0],
                               lqr_gain(A, B, Q, R), rtol=1e-12)


def _scenario_file(tmp_path, extra: str):
    """The paper's pendulum file with ``extra`` appended (top-level keys, before any
    table, go first)."""
    from mjfuzzy.scenario.reader import shipped_scenarios

    text = shipped_scenarios()["pendulum"].read_text()
    path = tmp_path / "pend.toml"
    path.write_text(extra + "\n" + text if not extra.startswith("[") else text + "\n" + extra)
    return path


def test_the_example_user_controller_against_python_control():
    # catches: the user protocol mis-wired (rows not the episodes, no clipping, no reset)
    import control

    base = get_scenario("pendulum").replace(controller=EXAMPLE, u_max=800.0)
    plant = make_plant(base, "analytic")
    base = with_nominal(base, plant)
    episodes = perturbed(base, 5, 0.2, seed=3)
    episodes[2] = episodes[2].replace(x0=(1.5, 0.0))  # falls past the bound early
    bt = simulate_batch(episodes, "analytic", steps=120)
    A, B = plant.linearize(np.zeros(2), np.zeros(1))
    K = control.place(A, B, np.asarray(base.poles[0]))
    for i in range(len(episodes)):
        tr = bt.episode(i)
        np.testing.assert_allclose(tr.u_cmd, -(tr.y[:-1] @ K.T), rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(tr.u, np.clip(tr.u_cmd, -800.0, 800.0))
        single = simulate(episodes[i], make_plant(episodes[i], "analytic"), steps=120)
        np.testing.assert_array_equal(single.x, tr.x)  # the batch row is the single run
    assert bt.status[2] == "diverged" and bt.taken[2] < 120


def test_a_user_controller_from_a_file_keeps_state_per_episode(tmp_path):
    # catches: per-episode state indexed by the row's position among the running episodes
    # (after an episode stops, rows shift) instead of by the episode
    mod = tmp_path / "counting.py"
    mod.write_text(textwrap.dedent("""
        import numpy as np

        class Counting:
            def reset(self, context):
                self.calls = np.zeros(context.n_episodes, int)
                self.K = np.array([[-120.0, -8.0]])

            def act(self, k, episodes, y):
                self.calls[episodes] += 1
                # the command depends on the episode's own count and index: a row taken
                # for another episode shows at once
                return (self.calls[episodes] + 100 * episodes)[:, None] * 1e-5
    """))
    sc = get_scenario("pendulum").replace(controller=f"python:{mod}:Counting", schedule={})
    episodes = [sc.replace(x0=(0.1, 0.0)), sc.replace(x0=(1.5, 3.0)), sc.replace(x0=(0.2, 0.0))]
    bt = simulate_batch(episodes, "analytic", steps=40)
    assert bt.taken[1] < 40  # episode 1 diverges and drops out
    assert bt.taken[2] > bt.taken[1] + 1  # episode 2 runs on after the rows shifted
    for i in (0, 2):
        u = bt.episode(i).u_cmd[:, 0]
        np.testing.assert_allclose(u, 1e-5 * (np.arange(1, len(u) + 1) + 100 * i))


def test_u_cmd_differs_from_u_exactly_where_the_limit_clipped():
    # catches: u_cmd saved after the clipping, or saturated_fraction counting steps wrongly
    sc = get_scenario("pendulum").replace(u_max=600.0)
    tr = _run(sc, steps=150)
    clipped = np.abs(tr.u_cmd) > 600.0
    assert clipped.any() and not clipped.all()
    np.testing.assert_array_equal(tr.u_cmd != tr.u, clipped)
    np.testing.assert_array_equal(tr.u, np.clip(tr.u_cmd, -600.0, 600.0))
    m = tr.metrics()
    assert m["saturated_fraction"] == pytest.approx(np.mean(clipped.any(axis=-1)), abs=0)
    assert m["max_abs_u_cmd"] == np.abs(tr.u_cmd).max() > m["max_abs_u"] == 600.0


def test_saturated_fraction_counts_steps_not_inputs():
    # with two inputs clipped at different steps, the share of steps with any input
    # clipped is not the share of clipped entries (catches: the mean over both axes)
    sc = get_scenario("arm", "grid").replace(u_max=150.0)
    tr = _run(sc, steps=150)
    clipped = tr.u_cmd != tr.u
    per_step = np.mean(clipped.any(axis=-1))
    assert per_step != np.mean(clipped)
    assert tr.metrics()["saturated_fraction"] == pytest.approx(per_step, abs=0)


def test_u_applied_is_the_delayed_command():
    # catches: u_applied equal to u under an input delay (the delay invisible)
    sc = get_scenario("pendulum").replace(delay=2)
    tr = _run(sc, steps=40)
    np.testing.assert_array_equal(tr.u_applied[2:], tr.u[:-2])
    assert (tr.u_applied[:2] == 0).all()


def test_an_mjcf_ctrlrange_saturates_every_controller():
    # catches: a baseline controller bypassing the plant's own limits (an unfair comparison)
    sc = get_scenario("dmc_cartpole").replace(x0=(0.0, 0.3, 0.0, 0.0))
    for name in ("adaptive", "lqr", EXAMPLE):
        tr = _run(sc.replace(controller=name), "mjcf", steps=60)
        assert np.abs(tr.u).max() <= 1.0 and np.abs(tr.u_applied).max() <= 1.0
        assert tr.metrics()["saturated_fraction"] > 0, name
        assert tr.metrics()["max_abs_u_cmd"] > 1.0, name


def test_batch_aggregate_reports_saturation():
    # catches: the batch summary dropping the new metrics
    sc = get_scenario("pendulum").replace(u_max=600.0)
    bt = simulate_batch(perturbed(sc, 3, 0.02), "analytic", steps=60)
    a = bt.aggregate()
    fr = [m["saturated_fraction"] for m in bt.metrics()]
    assert a["median_saturated_fraction"] == pytest.approx(np.median(fr), abs=0)
    assert a["max_abs_u_cmd"] == max(m["max_abs_u_cmd"] for m in bt.metrics())


@pytest.mark.parametrize("Q,R,msg", [
    ([[1.0, 0.0]], None, "2x2"),
    ([1.0, 1.0, 1.0], None, "2x2"),
    ([[1.0, 2.0], [0.0, 1.0]], None, "symmetric"),
    ([-1.0, 1.0], None, "positive semidefinite"),
    (None, [0.0], "positive definite"),
    (None, [[1.0, 2.0]], "1x1"),
])
def test_bad_weights_are_one_line(Q, R, msg):
    with pytest.raises(ConfigError, match=msg):
        check_weights(Q, R, 2, 1)


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "mjfuzzy.cli", *args], capture_output=True,
                          text=True, cwd=cwd)


@pytest.mark.parametrize("args,msg", [
    (["--controller", "lqq"], "unknown controller 'lqq'"),
    (["--controller", "python:no_such_module_x:C"], "does not import"),
    (["--controller", "python:mjfuzzy.errors:ConfigErrorX"], "has no class"),
    (["--controller", "python:mjfuzzy.plants.base:ParamSchedule"], "lacks ['reset', 'act']"),
    (["--controller", "python:nocolon"], "python:MODULE:CLASS"),
    (["--estimates", "nominall"], "invalid choice"),
])
def test_bad_controller_input_is_one_line_exit_2_nothing_written(args, msg, tmp_path):
    r = _cli("run", "pendulum", "--steps", "5", "--out", "o", *args, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert msg in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("extra,msg", [
    ('estimates = "nominall"\n', "estimates must be one of"),
    ('[controller]\nname = "lqr"\nQ = [[1.0]]\n', "Q must be a finite 2x2"),
    ('[controller]\nname = "lqr"\nR = [-1.0]\n', "R must be positive definite"),
    ('[controller]\nnam = "lqr"\n', "unknown key(s) ['nam']"),
])
def test_bad_scenario_file_controller_is_one_line(extra, msg, tmp_path):
    path = _scenario_file(tmp_path, extra)
    r = _cli("run", str(path), "--steps", "5", "--out", "o", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert msg in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "o").exists()


def test_controller_and_estimates_are_recorded_in_the_config(tmp_path):
    r = _cli("run", "pendulum", "--steps", "20", "--controller", "fixed", "--estimates", "true",
             "--out", "o", "--no-figures", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    import json

    cfg = json.loads((tmp_path / "o" / "summary.json").read_text())["config"]
    assert cfg["controller"]["name"] == "fixed" and cfg["estimates"] == "true"
    assert cfg["choices"]["controller"] == "set by the user: fixed"


def test_episodes_run_under_a_baseline_controller(tmp_path):
    # catches: --controller dropped on the --episodes path
    r = _cli("run", "pendulum", "--steps", "60", "--episodes", "3", "--x0-spread", "0.05",
             "--controller", "lqr", "--out", "o", "--no-figures", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    import json

    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["config"]["controller"]["name"] == "lqr"
    assert all(e["max_abs_u_cmd"] is not None for e in s["episodes"])
    with np.load(tmp_path / "o" / "trajectory.npz") as z:
        assert z["u_cmd"].shape == (3, 60, 1) and np.isnan(z["A_hat"]).all()


@pytest.mark.parametrize("name", ["fixed", "oracle"])
def test_the_compiled_engine_runs_the_fixed_and_oracle_pdc(name):
    # catches: the numba path still updating the estimates of a non-adaptive PDC
    sc = get_scenario("arm", "grid").replace(controller=name, u_max=500.0)
    a = _run(sc, steps=150, engine="numpy")
    b = _run(sc, steps=150, engine="numba")
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(b.A_hat, a.A_hat)  # never updated: exactly the same


def test_controllers_outside_the_pdc_refuse_the_compiled_engine():
    sc = get_scenario("pendulum").replace(controller="lqr")
    with pytest.raises(ConfigError, match="runs on the numpy engine; drop --engine numba"):
        _run(sc, steps=5, engine="numba")
    assert _run(sc, steps=5).config["engine"] == "numpy"  # auto: the numpy engine


@pytest.mark.parametrize("args,stability", [
    (["dmc_cartpole", "--controller", "lqr", "--steps", "40"], False),
    (["pendulum", "--controller", EXAMPLE, "--steps", "40"], False),
    (["pendulum", "--monitor", "off", "--steps", "40"], False),
    (["pendulum", "--controller", "fixed", "--steps", "40"], True),
])
def test_runs_without_a_monitor_draw_their_figures(args, stability, tmp_path):
    # catches: the figures asking for the monitor's arrays a run does not have (a
    # traceback after the run, the results lost)
    r = _cli("run", *args, "--out", "o", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    names = {p.name for p in (tmp_path / "o").iterdir()}
    assert "summary.json" in names and any(n.endswith("_u.png") for n in names)
    assert ("stability.png" in names) == stability


def test_compare_under_a_baseline_controller(tmp_path):
    # catches: the comparison table asking for the monitor's sum where there is none
    r = _cli("compare", "pendulum", "--controller", "lqr", "--steps", "40", "--out", "c",
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "| x[1] (" in r.stdout and "sum_rho" not in r.stdout.split("| metric")[0]
