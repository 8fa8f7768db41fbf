"""Disturbances: pushes on bodies, forces on joints, disturbances of the input and of the
measurement, against hand computations and against what MuJoCo holds.

Catches: a push applied for the wrong time or to the wrong body (the momentum change),
a force left on after its window or set one step late (read back from ``xfrc_applied`` /
``qfrc_applied`` at every step, on both batch plants), a profile off by a step or a
factor, an input disturbance the clip does not bound or that the estimator is told of, a
measurement disturbance that reaches the plant, white draws that depend on the
controller (unpaired), engines that disagree, and bad files or names that run anyway."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mjfuzzy import (
    get_scenario,
    load_scenario_file,
    make_plant,
    perturbed,
    simulate,
    simulate_batch,
)
from mjfuzzy.errors import ConfigError, UnknownNameError
from mjfuzzy.loop.batch import make_batch_plant
from mjfuzzy.loop.lockstep import run_lockstep
from mjfuzzy.onboard.init_file import scenario_text
from mjfuzzy.onboard.preflight import preflight
from mjfuzzy.plants.batch import MujocoBatch, SingleBatch
from mjfuzzy.scenario.disturbances import Disturbance, check_disturbance, profile
from mjfuzzy.studies.sweep import resolve
from mjfuzzy.studies.sweep.cell import build_cell

ROOT = Path(__file__).resolve().parent.parent
BALL = ROOT / "tests" / "robots" / "slide_ball.xml"
TE = 0.01


def _file(tmp_path, tables: str, name: str = "sb.toml") -> Path:
    """The slide-and-ball scenario ``mjfuzzy init`` writes, with ``tables`` appended."""
    p = tmp_path / name
    p.write_text(scenario_text(str(BALL), p) + "\n" + tables)
    return p


def _d(**kw) -> Disturbance:
    return check_disturbance(Disturbance(**kw), "test")


# ------------------------------------------------------------------ profiles by hand

def test_each_shape_by_hand():
    T = 12
    a = np.array([2.0, -1.0])
    imp = profile(_d(on="input", shape="impulse", start=3, size=(2.0, -1.0)), T, TE)
    assert np.array_equal(np.nonzero(imp.any(axis=1))[0], [3]) and np.array_equal(imp[3], a)
    step = profile(_d(on="input", shape="step", start=4, steps=3, size=(2.0, -1.0)), T, TE)
    assert np.array_equal(step[4:7], np.tile(a, (3, 1))) and not step[:4].any() \
        and not step[7:].any()
    bias = profile(_d(on="measurement", shape="bias", start=5, size=(2.0, -1.0)), T, TE)
    assert np.array_equal(bias[5:], np.tile(a, (T - 5, 1))) and not bias[:5].any()
    sine = profile(_d(on="input", shape="sine", start=2, size=(2.0, -1.0), freq=5.0,
                      phase=0.3), T, TE)
    t = (np.arange(2, T) - 2) * TE
    np.testing.assert_allclose(sine[2:], np.sin(2 * np.pi * 5 * t + 0.3)[:, None] * a,
                               rtol=0, atol=1e-15)
    drift = profile(_d(on="input", shape="drift", start=1, steps=4, size=(2.0, -1.0)), T, TE)
    np.testing.assert_allclose(drift[1:5], np.outer([0.01, 0.02, 0.03, 0.04], a),
                               rtol=1e-12, atol=0)
    assert not drift[5:].any()
    white = profile(_d(on="input", shape="white", start=6, size=(2.0, 0.5)), T, TE,
                    np.random.default_rng(7))
    np.testing.assert_array_equal(
        white[6:], np.random.default_rng(7).standard_normal((T - 6, 2)) * [2.0, 0.5])
    # a window past the run's end stops at the end; a body's force then torque
    body = profile(_d(on="body:b", shape="step", start=10, steps=50, torque=(0, 0, 1.5)),
                   T, TE)
    assert body.shape == (T, 6) and np.array_equal(body[10:, 5], [1.5, 1.5]) \
        and not body[:10].any() and not body[:, :5].any()


@pytest.mark.parametrize("kw, says", [
    (dict(on="hand", shape="step", size=(1.0,)), "on must be"),
    (dict(on="body:", shape="step", force=(1.0, 0, 0)), "on must be"),
    (dict(on="input", shape="square", size=(1.0,)), "shape must be one of"),
    (dict(on="input", shape="step", size=(0.0, 0.0)), "never acts"),
    (dict(on="input", shape="step", start=-1, size=(1.0,)), "start must be a whole number"),
    (dict(on="input", shape="step", steps=0, size=(1.0,)), "steps must be a whole number"),
    (dict(on="input", shape="step", force=(1.0, 0, 0)), "takes size"),
    (dict(on="body:b", shape="step", size=(1.0,)), "takes force and torque"),
    (dict(on="body:b", shape="step"), "needs force"),
    (dict(on="body:b", shape="step", force=(1.0, 0)), "needs 3 values"),
    (dict(on="input", shape="sine", size=(1.0,)), "freq > 0"),
    (dict(on="input", shape="white", size=(-1.0,)), "standard deviations"),
    (dict(on="input", shape="step", size=(float("nan"),)), "finite"),
])
def test_a_disturbance_that_cannot_act_is_refused_before_any_model(kw, says):
    with pytest.raises(ConfigError, match=says):
        check_disturbance(Disturbance(**kw), "[[disturbances]] 1")


# ------------------------------------------------------------------ on MuJoCo

def test_a_push_changes_a_free_bodys_momentum_by_the_impulse(tmp_path):
    # 3 N along x for one Te on the 2 kg ball (no gravity, no contact): an impulse of
    # 0.03 N s, so the ball drifts at 0.015 m/s after it and was still before it.
    F, mass = 3.0, 2.0
    p = _file(tmp_path, '[[disturbances]]\non = "body:ball"\nshape = "impulse"\nstart = 5\n'
                        f'force = [{F}, 0.0, 0.0]\n')
    sc = load_scenario_file(p)
    for engine in ("numpy", "numba"):
        tr = simulate(sc, make_plant(sc, "mjcf"), steps=40, engine=engine)
        x = tr.arrays["qpos"][:, 1]  # the ball's free joint: x first
        assert np.array_equal(x[:6], np.zeros(6)) or np.allclose(x[:6], x[0], atol=0)
        momentum = mass * (x[30] - x[20]) / (10 * TE)
        assert momentum == pytest.approx(F * TE, rel=1e-9)
        assert np.array_equal(tr.arrays["d"][5, :3], [F, 0, 0]) \
            and not np.delete(tr.arrays["d"][:, :3], 5, axis=0).any()
        assert tr.config["disturbance_channels"][0] == "body:ball fx"


def _reading(bplant, body, dof):
    """A batch plant whose step first reads back what MuJoCo holds in xfrc_applied[body]
    and qfrc_applied[dof] for the rows it steps."""
    seen = []
    step = bplant.step

    def reading(U, ids):
        if isinstance(bplant, MujocoBatch):
            x = bplant.batch.bind("xfrc_applied")[ids][:, body].copy()
            q = bplant.batch.bind("qfrc_applied")[ids][:, dof].copy()
        else:
            x, q = bplant.proto.data.xfrc_applied[body][None].copy(), \
                bplant.proto.data.qfrc_applied[dof][None].copy()
        seen.append((x, q))
        return step(U, ids)
    bplant.step = reading
    return seen


@pytest.mark.parametrize("kind", ["mujoco batch", "one plant"])
def test_mujoco_holds_each_force_at_the_steps_it_should_act_and_no_other(kind, tmp_path):
    p = _file(tmp_path, '[[disturbances]]\non = "joint:slide"\nshape = "sine"\nstart = 3\n'
                        'steps = 6\nsize = [2.0]\nfreq = 5.0\n\n'
                        '[[disturbances]]\non = "body:ball"\nshape = "step"\nstart = 4\n'
                        'steps = 2\nforce = [0.0, 1.0, 0.0]\ntorque = [0.0, 0.0, 0.5]\n')
    sc = load_scenario_file(p)
    eps = perturbed(sc, 2, 0.01) if kind == "mujoco batch" else [sc]
    bplant = make_batch_plant(eps, "mjcf") if kind == "mujoco batch" \
        else SingleBatch(make_plant(sc, "mjcf"))
    assert isinstance(bplant, MujocoBatch if kind == "mujoco batch" else SingleBatch)
    model = bplant.proto.model
    body, dof = model.body("ball").id, model.joint("slide").dofadr[0]
    seen = _reading(bplant, body, dof)
    T = 12
    run_lockstep(eps, bplant, steps=T, engine="numpy")
    k = np.arange(T)
    q_expect = np.where((k >= 3) & (k < 9), 2.0 * np.sin(2 * np.pi * 5.0 * (k - 3) * TE), 0)
    x_expect = np.zeros((T, 6))
    x_expect[4:6] = [0, 1.0, 0, 0, 0, 0.5]
    assert len(seen) == T
    for step, (x, q) in enumerate(seen):
        np.testing.assert_allclose(q, q_expect[step], rtol=0, atol=1e-15)
        np.testing.assert_array_equal(x, np.tile(x_expect[step], (len(eps), 1)))


def test_check_and_run_refuse_a_disturbance_that_never_reaches_the_plant(tmp_path):
    p = _file(tmp_path, '[[disturbances]]\non = "body:wheel"\nshape = "impulse"\n'
                        'force = [1.0, 0.0, 0.0]\n')
    sc = load_scenario_file(p)  # the file's form is fine; the model has no such body
    plant = make_plant(sc, "mjcf")
    with pytest.raises(UnknownNameError, match="no body named 'wheel'.*bodies: .*ball"):
        simulate(sc, plant, steps=5)
    refused = [f for f in preflight(sc, plant) if f.refuse]
    assert [f.topic for f in refused] == ["disturbances"] and "wheel" in refused[0].text
    # a joint's size of the wrong length, a push on an analytic plant, a window after the end
    bad = sc.replace(disturbances=(_d(on="joint:ball_free", shape="step", size=(1.0,)),))
    with pytest.raises(ConfigError, match="needs 6 values"):
        simulate(bad, plant, steps=5)
    pend = get_scenario("pendulum")
    with pytest.raises(ConfigError, match="MuJoCo plant"):
        simulate(pend.replace(disturbances=(_d(on="body:pole", shape="impulse",
                                               force=(1.0, 0, 0)),)), steps=5)
    with pytest.raises(ConfigError, match="after the run's last step"):
        simulate(pend.replace(disturbances=(_d(on="input", shape="impulse", start=9,
                                               size=(1.0,)),)), steps=5)


def test_the_command_line_refuses_it_in_one_line_and_writes_nothing(tmp_path):
    p = _file(tmp_path, '[[disturbances]]\non = "body:wheel"\nshape = "impulse"\n'
                        'force = [1.0, 0.0, 0.0]\n')
    out = tmp_path / "o"
    run = subprocess.run([sys.executable, "-m", "mjfuzzy", "run", str(p), "--out", str(out),
                          "--steps", "10"], capture_output=True, text=True)
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1
    assert "no body named 'wheel'" in run.stderr and not out.exists()
    check = subprocess.run([sys.executable, "-m", "mjfuzzy", "check", str(p)],
                           capture_output=True, text=True)
    assert check.returncode == 1 and "disturbances" in check.stdout + check.stderr
    late = _file(tmp_path, '[[disturbances]]\non = "input"\nshape = "step"\nstart = 900\n'
                           'size = [1.0]\n', "late.toml")
    run = subprocess.run([sys.executable, "-m", "mjfuzzy", "run", str(late), "--out",
                          str(out)], capture_output=True, text=True)
    assert run.returncode == 2 and "past the run's last step" in run.stderr \
        and len(run.stderr.strip().splitlines()) == 1 and not out.exists()


# ------------------------------------------------------------------ input and measurement

def test_the_input_disturbance_is_clipped_like_the_command_and_the_estimator_is_not_told():
    sc = get_scenario("pendulum").replace(u_max=60.0)
    dist = _d(on="input", shape="step", start=10, steps=20, size=(45.0,))
    for engine in ("numpy", "numba"):
        tr = simulate(sc.replace(disturbances=(dist,)), steps=60, engine=engine)
        u, ua, d = tr.arrays["u"][:, 0], tr.arrays["u_applied"][:, 0], tr.arrays["d"][:, 0]
        np.testing.assert_array_equal(ua, np.clip(u + d[:60], -60.0, 60.0))
        assert np.abs(ua - u)[10:30].max() > 0 and not (ua - u)[:10].any()
        assert (np.abs(ua) <= 60.0).all()
        # the estimator predicted with the command it computed, not the disturbed one
        A, B, al = tr.arrays["A_hat"], tr.arrays["B_hat"], tr.arrays["alpha"]
        k = 15
        xh = np.einsum("r,rij,j->i", al[k], A[k], tr.arrays["y"][k]) \
            + np.einsum("r,rij,j->i", al[k], B[k], tr.arrays["u"][k])
        np.testing.assert_allclose(tr.arrays["x_hat"][k + 1], xh, rtol=1e-12, atol=1e-12)


def test_a_measurement_disturbance_reaches_y_and_not_the_plant():
    sc = get_scenario("pendulum")
    dist = _d(on="measurement", shape="bias", start=0, size=(0.02, 0.0))
    tr = simulate(sc.replace(disturbances=(dist,)), steps=80)
    np.testing.assert_array_equal(tr.arrays["y"], tr.arrays["x"] + tr.arrays["d"])
    assert np.array_equal(tr.arrays["d"][:, 0], np.full(81, 0.02))
    # the plant's own step is untouched: the same x from the same x and u
    plant = make_plant(sc, "analytic")
    plant.reset(np.asarray(tr.arrays["x"][10]))  # (before the mass change at k = 20)
    np.testing.assert_allclose(plant.step(tr.arrays["u_applied"][10]), tr.arrays["x"][11],
                               rtol=1e-14, atol=1e-15)


def test_white_disturbances_are_the_same_for_every_controller_and_differ_by_seed():
    sc = get_scenario("pendulum").replace(disturbances=(
        _d(on="measurement", shape="white", size=(0.001, 0.002)),
        _d(on="input", shape="white", start=5, size=(3.0,))))
    runs = {c: simulate_batch(perturbed(sc.replace(controller=c), 3, 0.05), "analytic",
                              steps=50) for c in ("adaptive", "fixed", "lqr")}
    d = {c: b.arrays["d"] for c, b in runs.items()}
    assert d["adaptive"].shape == (3, 51, 3)
    for c in ("fixed", "lqr"):
        np.testing.assert_array_equal(d[c], d["adaptive"])  # paired: the same draws
    assert not np.array_equal(d["adaptive"][0], d["adaptive"][1])  # each episode its own
    assert runs["adaptive"].episode(0).config["disturbances"][1] == {
        "on": "input", "shape": "white", "start": 5, "steps": None, "size": [3.0]}


@pytest.mark.parametrize("name", ["pendulum", "arm"])
def test_both_engines_agree_with_disturbances(name):
    # Over 40 steps, as tests/test_engine_reference.py compares noisy loops: the adaptive
    # loop amplifies the engines' round-off about tenfold every few steps under noise.
    m = 1 if name == "pendulum" else 2
    sc = get_scenario(name).replace(disturbances=(
        _d(on="input", shape="sine", size=(20.0, -10.0)[:m], freq=2.0),
        _d(on="measurement", shape="white", size=(1e-4,) * (2 * m))))
    a, b = (simulate(sc, steps=40, engine=e) for e in ("numpy", "numba"))
    assert a.config["engine"] == "numpy" and b.config["engine"] == "numba"
    np.testing.assert_array_equal(a.arrays["d"], b.arrays["d"])
    for key in ("x", "y", "u", "u_applied"):
        scale = max(1.0, np.abs(a.arrays[key]).max())
        np.testing.assert_allclose(b.arrays[key], a.arrays[key], rtol=0, atol=1e-8 * scale,
                                   err_msg=key)


# ------------------------------------------------------------------ files and sweeps

def test_a_scenario_file_reads_its_disturbances_and_a_run_saves_them(tmp_path):
    p = _file(tmp_path, '[[disturbances]]\non = "input"\nshape = "sine"\nsize = [2]\n'
                        'freq = 1.5\nphase = "pi/2"\nstart = 3\nsteps = 4\n')
    sc = load_scenario_file(p)
    (d,) = sc.disturbances
    assert (d.on, d.shape, d.size, d.freq, d.start, d.steps) == \
        ("input", "sine", (2.0,), 1.5, 3, 4) and d.phase == pytest.approx(np.pi / 2)
    out = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "mjfuzzy", "run", str(p), "--out", str(out),
                    "--steps", "20", "--no-figures"], check=True, capture_output=True)
    folder = next(out.iterdir()) if not (out / "trajectory.npz").exists() else out
    arrays = np.load(folder / "trajectory.npz")
    assert arrays["d"].shape == (21, 1)
    np.testing.assert_allclose(arrays["d"][3:7, 0],
                               2 * np.sin(2 * np.pi * 1.5 * np.arange(4) * TE + np.pi / 2))


@pytest.mark.parametrize("toml, says", [
    ('on = "input"\nshape = "step"\n', "needs size"),
    ('on = "input"\nshape = "step"\nsize = [1]\nstart = 5000\n', "past the run's last step"),
    ('on = "input"\nshape = "step"\nsize = [1]\nkick = 2\n', "unknown key"),
    ('shape = "step"\nsize = [1]\n', "on"),
])
def test_a_bad_disturbance_table_is_one_line_naming_it(toml, says, tmp_path):
    with pytest.raises(ConfigError, match=says) as e:
        load_scenario_file(_file(tmp_path, "[[disturbances]]\n" + toml))
    assert "[[disturbances]] 1" in str(e.value) and "\n" not in str(e.value)


def test_a_sweep_scales_a_push_and_moves_its_start(tmp_path):
    p = _file(tmp_path, '[[disturbances]]\non = "body:ball"\nshape = "impulse"\nstart = 5\n'
                        'force = [3.0, 0.0, 0.0]\n')
    spec = resolve({"scenario": str(p), "steps": 30, "seeds": 1,
                    "axes": {"disturbances.0.force": {"scale": [0.0, 2.0]},
                             "disturbances.0.start": [5, 10]}})
    axes = {a.name: a for a in spec.axes}
    assert axes["disturbances.0.force"].values == (0.0, 2.0)
    # the nominal cell: no push at all, at the file's own start
    assert spec.nominal == {"disturbances.0.force": 0.0, "disturbances.0.start": 5}
    grow = resolve({"scenario": str(p), "steps": 30, "seeds": 1,
                    "axes": {"disturbances.0.force.0": [1.0, 2.0]}})
    assert grow.axes[0].values == (0.0, 1.0, 2.0) and grow.added  # 0 added, and said
    meta = {a.name: {"kind": a.kind, "scale": a.scale} for a in spec.axes}
    eps, _ = build_cell(spec.base, meta, {"disturbances.0.force": 2.0,
                                          "disturbances.0.start": 10})
    (d,) = eps[0].disturbances
    assert (d.force, d.start) == ((6.0, 0.0, 0.0), 10)
    eps0, _ = build_cell(spec.base, meta, {"disturbances.0.force": 0.0,
                                           "disturbances.0.start": 5})
    assert eps0[0].disturbances[0].force == (0.0, 0.0, 0.0)  # acts on nothing: allowed


@pytest.mark.parametrize("axis, value, says", [
    ("disturbances.1.force", {"scale": [1.0]}, "has 1 disturbance"),
    ("disturbances.0.size", {"scale": [1.0]}, "takes force and torque"),
    ("disturbances.0.force", [1.0, 2.0], "scale"),
    ("disturbances.0.force.3", [1.0], "channel 3"),
    ("disturbances.0.start", [40], "past the run"),
    ("disturbances.0.kick", [1.0], "FIELD one of"),
])
def test_a_bad_disturbance_axis_is_refused(axis, value, says, tmp_path):
    p = _file(tmp_path, '[[disturbances]]\non = "body:ball"\nshape = "impulse"\nstart = 5\n'
                        'force = [3.0, 0.0, 0.0]\n')
    with pytest.raises(ConfigError, match=says):
        resolve({"scenario": str(p), "steps": 30, "axes": {axis: value}})
