"""Fair baselines: the LQR's default weights follow Bryson's rule, are recorded, and every
baseline runs on the affine model an `init` file may choose.

References: the rule computed by hand from the model's numbers (ctrlrange, x0, the
divergence bounds), python-control's ``place`` for the PDC's first command, scipy's
Riccati solver for the gain, the nominal plant's own one-period map for the affine
offset.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import control
import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.nominal import with_nominal
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.scenario.weights import bryson_scales, bryson_weights

ROBOTS = __import__("pathlib").Path(__file__).parent / "robots"


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "mjfuzzy", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_bryson_scales_by_hand():
    # catches: 1/x instead of 1/x^2, the bound used where the start is smaller, a
    # one-sided limit read from the wrong side, a zero start giving an infinite weight
    x_max, u_max = bryson_scales([0.0, -0.4, 0.1], [math.inf, 0.25, 3.0], [-2.0, -math.inf],
                                 [5.0, math.inf], u_first=[9.0, -7.0])
    np.testing.assert_array_equal(x_max, [0.4, 0.25, 0.4])
    np.testing.assert_array_equal(u_max, [2.0, 7.0])
    Q, R = bryson_weights([0.0, -0.4, 0.1], [math.inf, 0.25, 3.0], [-2.0, -math.inf],
                          [5.0, math.inf], u_first=[9.0, -7.0])
    np.testing.assert_allclose(Q, np.diag([1 / 0.16, 16.0, 1 / 0.16]), rtol=1e-15)
    np.testing.assert_allclose(R, np.diag([0.25, 1 / 49]), rtol=1e-15)
    x_max, u_max = bryson_scales([0.0, 0.0], [math.inf, math.inf], [-math.inf], [math.inf])
    np.testing.assert_array_equal(x_max, [1.0, 1.0])  # no scale at all: 1, not inf
    np.testing.assert_array_equal(u_max, [1.0])
    # a start so small its square underflows (a generated x0): weight 1, not inf
    x_max, _ = bryson_scales([1e-170, 0.0], [math.inf, math.inf], [-1.0], [1.0])
    np.testing.assert_array_equal(x_max, [1.0, 1.0])


def test_lqr_default_weights_are_brysons_and_recorded(tmp_path):
    # dm_control's cart-pole: x0 = (0, 0.2, 0, 0), ctrlrange +-1, the pole's bound pi/2:
    # x_max = 0.2 for every state, u_max = 1. Catches: identity still the default, the
    # weights not recorded (or recorded other than used), K from other weights.
    r = _cli("run", "dmc_cartpole", "--controller", "lqr", "--steps", "30", "--out", "o",
             "--no-figures", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    config = json.loads((tmp_path / "o" / "summary.json").read_text())["config"]
    Q, R = np.asarray(config["controller"]["Q"]), np.asarray(config["controller"]["R"])
    np.testing.assert_allclose(Q, np.eye(4) / 0.2 ** 2, rtol=1e-12)
    np.testing.assert_allclose(R, [[1.0]], rtol=1e-12)
    assert "Bryson" in config["choices"]["Q, R"]
    sc = get_scenario("dmc_cartpole")
    A, B = make_plant(sc, "mjcf").linearize(np.zeros(4), np.zeros(1))
    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(np.asarray(config["controller"]["K"])[0], K, rtol=1e-9)


def test_an_unlimited_input_takes_the_pdcs_first_command_as_its_scale():
    # The paper's pendulum has no input limit: u_max is |u(0)| of the PDC on the initial
    # estimates, re-derived with python-control's place. Catches: R = 1 (or 0) where
    # there is no limit, the command taken from the true plant instead of the estimates.
    sc = get_scenario("pendulum").replace(controller="lqr")
    nominal = with_nominal(sc, make_plant(sc, "analytic"))
    x0 = np.asarray(sc.x0)
    alpha, _ = sc.rules.alpha(x0)
    K = [control.place(np.asarray(nominal.A0)[i], np.asarray(nominal.B0)[i], sc.poles[i])
         for i in range(len(sc.poles))]
    u0 = -sum(a * Ki @ x0 for a, Ki in zip(alpha, K, strict=True))
    np.testing.assert_allclose(np.asarray(nominal.lqr_R), np.diag(1 / u0 ** 2), rtol=1e-8)
    np.testing.assert_allclose(np.asarray(nominal.lqr_Q), np.eye(2) / 0.3 ** 2, rtol=1e-12)


def test_identity_stays_available_by_writing_it(tmp_path):
    # catches: Bryson's rule overriding weights the file gives
    from mjfuzzy.scenario.reader import shipped_scenarios

    text = shipped_scenarios()["dmc_cartpole"].read_text()
    path = tmp_path / "identity.toml"
    path.write_text(text + '\n[controller]\nname = "lqr"\nQ = [1, 1, 1, 1]\nR = [1]\n')
    r = _cli("run", path, "--steps", "20", "--out", "o", "--no-figures", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    config = json.loads((tmp_path / "o" / "summary.json").read_text())["config"]
    np.testing.assert_array_equal(config["controller"]["Q"], np.eye(4))
    np.testing.assert_array_equal(config["controller"]["R"], [[1.0]])


@pytest.fixture(scope="module")
def affine_file(tmp_path_factory):
    """`mjfuzzy init` on a gravity-loaded 2-link arm: it chooses the affine model."""
    folder = tmp_path_factory.mktemp("affine")
    r = _cli("init", ROBOTS / "arm2_gravity.xml", "--out", "arm.toml", cwd=folder)
    assert r.returncode == 0, r.stderr
    path = folder / "arm.toml"
    assert 'model = "affine"' in path.read_text()
    return path


@pytest.mark.parametrize("name", ["fixed", "oracle", "lqr"])
def test_every_baseline_runs_on_an_init_written_affine_file(affine_file, name, tmp_path):
    # catches: a baseline refusing the affine model the file chose
    r = _cli("run", affine_file, "--controller", name, "--steps", "40", "--out", "o",
             "--no-figures", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["config"]["model"] == "affine" and s["config"]["controller"]["name"] == name


def test_the_affine_lqr_holds_the_origin_with_the_nominal_offsets_input(affine_file):
    # u = u_eq - K x with u_eq = -B^+ d, d = f(0, 0) of the nominal plant's one-period map
    # (gravity, here). Catches: no feedforward (the arm sags under gravity), the offset
    # taken from the true plant, the sign of u_eq.
    # The file holds its points (equilibrium = "hold"): the model is taken about u0, the
    # input that holds the origin, d = f(0, u0) - B u0.
    sc = get_scenario(str(affine_file)).replace(controller="lqr")
    plant = make_plant(sc, "mjcf")
    n = len(sc.x0)
    nominal = with_nominal(sc, plant)
    u0 = np.asarray(nominal.origin_u, float)
    A, B = plant.linearize(np.zeros(n), u0)
    d = np.asarray(plant.local_map(np.zeros((1, n)), u0[None]))[0] - B @ u0
    u_eq = -np.linalg.pinv(B) @ d
    assert np.linalg.norm(u_eq) > 1e-3  # gravity needs holding: the test has teeth
    tr = simulate(nominal, plant, steps=5, monitor="off")
    ctl = tr.config["controller"]
    np.testing.assert_allclose(ctl["u_eq"][0], u_eq, rtol=1e-9, atol=1e-12)
    K = np.asarray(ctl["K"])[0]
    np.testing.assert_allclose(tr.u_cmd, u_eq - tr.y[:-1] @ K.T, rtol=1e-10, atol=1e-12)


def test_bryson_input_scale_is_the_room_from_the_holding_input_by_hand():
    # on the affine model the LQR moves about u_eq: the room to the nearer limit is what
    # -K x can use before it is clipped (a position servo held at -1.58 in [-3.32, 0.174]
    # has 1.74 down and 1.754 up, not the 0.174 its limits have from 0). Catches: the limits
    # read from 0 on the affine model, the farther limit taken, a centre outside its
    # limits giving a negative scale.
    _, u_max = bryson_scales([0.1], [math.inf], [-3.32, -1.0, -1.0], [0.174, 1.0, 1.0],
                             u_first=[0.5, 0.5, 0.3], u_center=[-1.58, 0.25, 2.0])
    np.testing.assert_allclose(u_max, [3.32 - 1.58, 0.75, 0.3], rtol=1e-15)  # nearer: below
    _, u_zero = bryson_scales([0.1], [math.inf], [-3.32], [0.174])  # the linear model's
    np.testing.assert_array_equal(u_zero, [0.174])


def test_the_affine_lqrs_r_is_measured_from_its_holding_input(affine_file):
    # the weights an affine file's run uses are Bryson's about u_eq = -B^+ d (re-derived
    # here from the nominal plant and the input limits). Catches: with_weights ignoring
    # the offset, or a centre other than the LQR's own feedforward.
    sc = get_scenario(str(affine_file)).replace(controller="lqr")
    plant = make_plant(sc, "mjcf")
    n = len(sc.x0)
    nominal = with_nominal(sc, plant)
    u0 = np.asarray(nominal.origin_u, float)
    _, B = plant.linearize(np.zeros(n), u0)
    d = np.asarray(plant.local_map(np.zeros((1, n)), u0[None]))[0] - B @ u0
    u_eq = -np.linalg.pinv(B) @ d
    lo, hi = plant.input_limits()
    room = np.minimum(u_eq - lo, hi - u_eq)
    assert np.all(np.isfinite(room)) and np.all(room > 0)
    assert not np.allclose(room, np.minimum(-lo, hi))  # the centre matters here
    R = np.asarray(nominal.lqr_R)
    np.testing.assert_allclose(np.diag(R), 1 / room ** 2, rtol=1e-9)


@pytest.fixture(scope="module")
def capped_servo_file(tmp_path_factory):
    """`mjfuzzy init` on position servos whose force saturates at u = 0 (affine, hold)."""
    folder = tmp_path_factory.mktemp("capped")
    r = _cli("init", ROBOTS / "arm2_servo_capped.xml", "--out", "c.toml", cwd=folder)
    assert r.returncode == 0, r.stderr
    text = (folder / "c.toml").read_text()
    assert 'model = "affine"' in text and 'equilibrium = "hold"' in text
    return folder / "c.toml"


def test_the_affine_lqr_is_linearized_at_the_input_that_holds_the_origin(capped_servo_file):
    # at u = 0 both servos saturate (forcerange): the model linearized there has no input
    # gain. The LQR's model is the one at (0, u_hold), its offset f(0, u_hold) - B u_hold,
    # re-derived here with the plant's own holding input. Catches: the origin's model
    # taken at u = 0 (an uncontrollable LQR: the arm runs into its joint limit), the
    # offset left as f(0, u0) without - B u0 (the feedforward off by u_hold).
    from mjfuzzy.plants.equilibrium import holding_input

    sc = get_scenario(str(capped_servo_file)).replace(controller="lqr")
    plant = make_plant(sc, "mjcf")
    n, m = len(sc.x0), plant.n_inputs
    _, B_zero = plant.linearize(np.zeros(n), np.zeros(m))
    assert np.abs(B_zero).max() < 1e-12  # the trap: no gain at u = 0
    u_hold = holding_input(plant, np.zeros(n)).u
    A, B = plant.linearize(np.zeros(n), u_hold)
    d = np.asarray(plant.local_map(np.zeros((1, n)), u_hold[None]))[0] - B @ u_hold
    nominal = with_nominal(sc, plant)
    np.testing.assert_allclose(nominal.origin_u, u_hold, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(nominal.nominal_origin[1], B, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(nominal.nominal_offset, d, rtol=1e-9, atol=1e-12)
    tr = simulate(nominal, plant, steps=500, monitor="off")
    np.testing.assert_allclose(tr.config["controller"]["u_eq"][0], -np.linalg.pinv(B) @ d,
                               rtol=1e-9, atol=1e-12)
    assert tr.status == "ok" and np.abs(tr.y[-1]).max() < 0.01  # it holds the origin


def test_a_linear_scenario_keeps_the_origin_model_at_zero_input():
    # dm_control's cart-pole (the linear model): no holding input, the model at u = 0.
    # Catches: a holding input forced on every file.
    sc = get_scenario("dmc_cartpole").replace(controller="lqr")
    plant = make_plant(sc, "mjcf")
    nominal = with_nominal(sc, plant)
    assert nominal.model == "linear" and nominal.origin_u is None
    n, m = len(sc.x0), plant.n_inputs
    _, B = plant.linearize(np.zeros(n), np.zeros(m))
    np.testing.assert_array_equal(nominal.nominal_origin[1], B)
