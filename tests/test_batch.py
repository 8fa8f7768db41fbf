"""Batched closed loops: a batch of N equals N separate simulate calls; per-episode
parameters reach the physics; divergence is per episode; threads and order change
nothing; bad batches are one-line errors."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.loop.batch import make_batch_plant, perturbed, simulate_batch
from mjfuzzy.loop.results import aggregate
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.plants import PendulumParams
from mjfuzzy.plants.fidelity import reference_trajectory
from mjfuzzy.plants.mujoco_models import cartpole_plant
from mjfuzzy.scenario.registry import get_scenario, make_plant


def _max_diff(a, b, upto=None):
    worst = 0.0
    for key, va in a.arrays.items():
        vb = b.arrays[key]
        assert va.shape == vb.shape, key
        va, vb = (va, vb) if upto is None else (va[:upto], vb[:upto])
        if va.dtype == bool:
            assert np.array_equal(va, vb), key
            continue
        assert np.array_equal(np.isnan(va), np.isnan(vb)), key
        if va.size:
            worst = max(worst, float(np.nanmax(np.abs(va - vb), initial=0.0)))
    return worst


@pytest.mark.parametrize("kind", ["analytic", "mujoco"])
@pytest.mark.parametrize("name,layout", [("pendulum", "paper"), ("arm", "pairs"),
                                         ("arm", "grid")])
def test_a_batch_equals_separate_runs(name, layout, kind):
    sc = get_scenario(name, layout)
    # different starts, a different mass and schedule, delta, actuator limit and noise
    starts = perturbed(sc, 3, 0.02 if name == "pendulum" else 1e-3, seed=3)
    heavier = dataclasses.replace(sc.params, **{"m": 3.0} if name == "pendulum" else
                                  {"m2": 1.2})
    starts[1] = starts[1].replace(params=heavier, delta=0.7,
                                  schedule={15: dict(sc.schedule[next(iter(sc.schedule))])})
    starts[2] = starts[2].replace(u_max=2000.0, noise_std=1e-4, seed=11)
    steps = 300 if name == "pendulum" else 120
    batch = simulate_batch(starts, kind, steps=steps)
    for i, s in enumerate(starts):
        single = simulate(s, make_plant(s, kind), steps=steps)
        ep = batch.episode(i)
        assert (ep.status, ep.diverged_step) == (single.status, single.diverged_step)
        assert ep.events == single.events and ep.config == single.config
        if name == "pendulum":
            assert _max_diff(ep, single) <= 1e-12
        else:  # the arm's loop amplifies rounding: the bound is 50 steps
            assert _max_diff(ep, single, upto=51) <= 1e-12
        assert ep.metrics()["max_abs_u"] <= (2000.0 if i == 2 else np.inf)


def test_a_diverging_episode_stops_and_the_others_go_on():
    sc = get_scenario("pendulum")
    starts = [sc, sc.replace(x0=(1.2, 0.0), u_max=5.0), sc.replace(x0=(0.1, 0.0))]
    batch = simulate_batch(starts)
    assert batch.status == ["ok", "diverged", "ok"]
    k = batch.diverged[1]
    alone = simulate(starts[1])
    assert k == alone.diverged_step and batch.taken == [300, k, 300]
    assert np.isnan(batch.arrays["x"][1, k + 1:]).all()  # nothing after the divergence
    assert np.isfinite(batch.arrays["x"][1, :k + 1]).all()
    for i in (0, 2):
        assert _max_diff(batch.episode(i), simulate(starts[i])) == 0.0


def test_a_heavier_pole_reaches_the_physics():
    sc = get_scenario("pendulum").replace(schedule={})
    light, heavy = sc, sc.replace(params=PendulumParams(m=6.0))
    batch = simulate_batch([light, heavy], "mujoco", steps=5)
    bp = make_batch_plant([light, heavy], "mujoco")
    m_heavy = bp.batch.get_model(1)
    pole = m_heavy.body("pole").id
    assert m_heavy.body_mass[pole] == 6.0
    np.testing.assert_allclose(m_heavy.body_inertia[pole][:2], 6.0 * 1.0 ** 2 / 12)
    x, u = batch.arrays["x"], batch.arrays["u"]
    for i, p in ((0, light.params), (1, heavy.params)):
        # One MuJoCo Te step equals a fresh plant with that mass exactly, and the
        # continuous cart-pole with that mass (DOP853 over Te, the cart starting at rest)
        # to RK4's error at a 1783 N push (4e-8 measured); with the other mass it is far off.
        fresh = cartpole_plant(p)
        fresh.reset(x[i, 0])
        np.testing.assert_array_equal(fresh.step(u[i, 0]), x[i, 1])
        ode = {q.m: reference_trajectory("pendulum", q, [0.0, x[i, 0, 0]], [0.0, x[i, 0, 1]],
                                         [u[i, 0, 0], 0.0], sc.dt)[-1][[1, 3]]
               for q in (light.params, heavy.params)}
        other = light.params.m if i == 1 else heavy.params.m
        assert np.abs(ode[p.m] - x[i, 1]).max() < 1e-6 < 1e-3 < np.abs(ode[other] - x[i, 1]).max()


def test_threads_and_order_change_nothing():
    sc = get_scenario("arm")
    starts = perturbed(sc, 4, 1e-3, seed=5)
    runs = [simulate_batch(starts, "mujoco", steps=80, nthread=t) for t in (1, 2, 0)]
    for other in runs[1:]:
        for key, v in runs[0].arrays.items():
            assert np.array_equal(v, other.arrays[key], equal_nan=True), key
    flipped = simulate_batch(starts[::-1], "mujoco", steps=80, nthread=2)
    for i in range(4):
        assert _max_diff(flipped.episode(3 - i), runs[0].episode(i)) == 0.0


def test_monitor_summary_and_off():
    starts = perturbed(get_scenario("arm"), 3, 1e-3)
    full = simulate_batch(starts, steps=200)
    summ = simulate_batch(starts, steps=200, monitor="summary")
    off = simulate_batch(starts, steps=200, monitor="off")
    assert "sum_rho" in full.arrays and "sum_rho" not in summ.arrays
    assert "V" not in off.arrays
    assert summ.metrics() == full.metrics()  # the same numbers, without the arrays
    for m in off.metrics():
        assert m["cond22_rho_fraction"] is None and m["V_last"] is None
    for key, v in off.arrays.items():  # the loop itself is the same
        assert np.array_equal(v, full.arrays[key], equal_nan=True), key


def test_aggregate_from_episode_metrics():
    def m(settle, outcome, status, final, u):
        return {"settle_step": settle, "outcome": outcome, "status": status,
                "final_norm_x": final, "max_abs_u": u}
    ms = [m(10, "settled", "settled", 0.1, 3.0), m(None, "diverged", "diverged", 9.0, 5.0),
          m(30, "settled", "settled", 0.2, 1.0), m(None, "not settled", "bounded", 1.0, 2.0),
          m(50, "settled", "limit", 0.1, 1.0)]  # settled after a joint reached its range
    a = aggregate(ms)
    assert a["n"] == 5 and a["settled_fraction"] == 0.4 and a["diverged_fraction"] == 0.2
    assert a["limit_fraction"] == 0.2  # a limit run counts as limit, not as settled
    assert a["median_settle_step"] == 20.0 and a["p90_settle_step"] == 28.0
    assert a["worst_final_norm_x"] == 9.0 and a["max_abs_u"] == 5.0


def test_bad_batches_are_one_line_errors():
    sc = get_scenario("pendulum")
    with pytest.raises(ConfigError, match="at least 1 episode"):
        simulate_batch([])
    with pytest.raises(ConfigError, match="episodes must be >= 1"):
        perturbed(sc, 0, 0.1)
    with pytest.raises(ConfigError, match="another rule base"):
        simulate_batch([get_scenario("arm", "pairs"), get_scenario("arm", "grid")])
    with pytest.raises(ConfigError, match="episode 1: x0 must be finite"):
        simulate_batch([sc, sc.replace(x0=(np.nan, 0.0))])
    with pytest.raises(ConfigError, match="--x0-spread needs 1 or 2"):
        perturbed(sc, 2, [0.1, 0.1, 0.1])
    for states in ([2], [-1], [0.5]):  # was an IndexError (or a silent wrap-around)
        with pytest.raises(ConfigError, match=r"indices 0\.\.1 of x0"):
            perturbed(sc, 2, 0.1, states=states)


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "mjfuzzy.cli", *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


@pytest.mark.parametrize("args,msg", [
    (["--episodes", "0"], "--episodes must be >= 1"),
    (["--episodes", "3", "--x0-spread", "0.1,0.1,0.1"], "--x0-spread needs 1 or 2"),
    (["--episodes", "3", "--x0-spread", "-1"], "finite and >= 0"),
    (["--episodes", "3", "--x0-spread", "5"], "episode"),
    (["--episodes", "2", "--video"], "--video renders one run"),
])
def test_cli_bad_batches_exit_2(tmp_path, args, msg):
    r = _cli("run", "pendulum", *args, cwd=tmp_path)
    assert r.returncode == 2 and msg in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert list(tmp_path.iterdir()) == []


def test_cli_episodes_writes_the_episode_dimension_and_aggregate(tmp_path):
    r = _cli("run", "pendulum", "--plant", "mujoco", "--episodes", "5", "--x0-spread", "0.2",
             "--seed", "4", "--steps", "120", "--out", "o", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    z = np.load(tmp_path / "o" / "trajectory.npz")
    assert z["x"].shape == (5, 121, 2) and z["u"].shape == (5, 120, 1)
    assert len(s["episodes"]) == 5 and s["aggregate"]["n"] == 5
    # the starts are the seeded perturbation, and each episode's numbers are its own
    want = perturbed(get_scenario("pendulum"), 5, 0.2, seed=4)
    np.testing.assert_array_equal(z["x"][:, 0], [w.x0 for w in want])
    settle = [e["settle_step"] for e in s["episodes"]]
    assert s["aggregate"]["settled_fraction"] == sum(v is not None for v in settle) / 5
    assert [e["status"] for e in s["episodes"]] == ["settled" if v is not None else "bounded"
                                                   for v in settle]
    assert (tmp_path / "o" / "episodes.png").stat().st_size > 10_000


def test_a_batch_reads_mapped_joints_like_the_single_plant():
    """A joint map with an offset and a sign (x1 = -(q - 0.1)): the batch's state read
    and write must be the single plant's (MujocoBatch keeps its own copy of the map)."""
    from mjfuzzy.plants.assets import model_path
    from mjfuzzy.plants.mjcf import JointMap, PlantSpec
    from mjfuzzy.plants.mujoco_models import bind_cartpole
    from mjfuzzy.plants.mujoco_plant import MujocoPlant

    def plant():
        spec = PlantSpec(model_path("cartpole"), (JointMap("pole_hinge", offset=0.1,
                                                           sign=-1.0),), ("cart_force",))
        return MujocoPlant(spec, PendulumParams(), binding=bind_cartpole)
    sc = get_scenario("pendulum").replace(x0=(-0.2, 0.0))
    starts = perturbed(sc, 2, 0.02, seed=5)
    batch = simulate_batch(starts, plant(), steps=60)
    for i, s in enumerate(starts):
        single = simulate(s, plant(), steps=60)
        assert _max_diff(batch.episode(i), single) <= 1e-12
        # and the state is the mapped one: the hinge angle q = 0.1 - x1
        np.testing.assert_allclose(single.qpos[0, 1], 0.1 - s.x0[0], atol=1e-15)


def test_after_an_episode_ends_its_entries_are_nan():
    # provenance: eps and delta read 0 after an episode had stopped, as if it ran on
    sc = get_scenario("pendulum")
    batch = simulate_batch([sc, sc.replace(x0=(1.2, 0.0), u_max=5.0)], steps=100)
    k = batch.taken[1]
    assert k < 100
    for key in ("eps", "delta", "u", "u_cmd", "e", "alpha", "K", "x_hat", "x", "A_hat"):
        after = k + 1 if batch.arrays[key].shape[1] == 101 else k  # (T + 1) time points
        assert np.isnan(batch.arrays[key][1, after:]).all(), key
        assert np.isfinite(batch.arrays[key][0, 1:]).all(), key
    assert np.isfinite(batch.arrays["eps"][1, :k]).all()
    assert batch.arrays["placed"][1, k:].all() and batch.arrays["excited"][1, k:].all()


@pytest.mark.parametrize("engine", ["numpy", "auto"])
def test_every_float_array_is_nan_after_taken(engine):
    # catches: an array the loop or the monitor fills for every step of the batch (A_true
    # and B_true, taken from the parameter versions, were not NaN after an episode ended)
    sc = get_scenario("pendulum")
    batch = simulate_batch([sc, sc.replace(x0=(1.2, 0.0), u_max=5.0)], steps=100,
                           engine=engine, monitor="full")
    k = batch.taken[1]
    assert k < 100
    floats = [key for key, v in batch.arrays.items() if v.dtype.kind == "f"]
    assert {"A_true", "B_true", "V", "V2", "lam_rho", "sum_rho"} <= set(floats)
    for key in floats:
        v = batch.arrays[key]
        after = k + 1 if v.shape[1] == 101 else k  # (T + 1) time points or T steps
        assert np.isnan(v[1, after:]).all(), key
        assert not np.isnan(v[1, :after]).all(), key  # it had values before
    for key, v in batch.arrays.items():
        if v.dtype == bool:  # as documented: True after the end
            assert v[1, k:].all(), key
