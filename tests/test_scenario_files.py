"""Scenario files (TOML): the paper's examples as files, any state and input size, the
shipped 4-state and underactuated scenarios, third-party models with their own limits,
and every bad file as one line with exit 2."""

from __future__ import annotations

import json
import re
from pathlib import Path

import dm_control
import mujoco
import numpy as np
import pytest

from mjfuzzy.cli import main
from mjfuzzy.errors import ConfigError, MjfuzzyError
from mjfuzzy.scenario.reader import load_scenario_file, parse_number, shipped_scenarios
from mjfuzzy.scenario.registry import get_scenario, make_plant

ROOT = Path(__file__).resolve().parent.parent
SUITE = Path(dm_control.__file__).parent / "suite"


def run(tmp_path, name, *args):
    out = tmp_path / name.replace("/", "_")
    assert main(["run", name, *args, "--no-figures", "--out", str(out)]) == 0
    z = np.load(out / "trajectory.npz")
    return {k: z[k] for k in z.files}, json.loads((out / "summary.json").read_text())


# ------------------------------------------------------------ the paper's examples as files

def test_pendulum_file_holds_the_papers_printed_values():
    sc = get_scenario("pendulum")
    # section 4.1 as printed: A_1, B_1, A_2, B_2 (B_2 = -0.29e-3) and p1 = 0.7 +- 0.0208i,
    # p2 = (0.8, 0.6); the change m = 4, M = 11 at k = 20 (section 4.1.3)
    np.testing.assert_array_equal(sc.A0, [[[1, 0.01], [0.1709, 1]], [[1, 0.01], [0.7685, 1]]])
    np.testing.assert_array_equal(sc.B0, [[[0], [-0.0018]], [[0], [-0.29e-3]]])
    assert sc.poles == ((0.7 + 0.0208j, 0.7 - 0.0208j), (0.8, 0.6))
    assert sc.schedule == {20: {"m": 4.0, "M": 11.0}} and sc.init == "paper"
    assert (sc.params.m, sc.params.M, sc.params.l, sc.params.g) == (2.0, 8.0, 0.5, 9.8)
    # the Wang-Tanaka pair: 'about 0' is a sigmoid band on [-pi/4, pi/4] of slope 7
    mu = sc.rules.sets[0][0].mf
    s = lambda v: 1 / (1 + np.exp(-v))  # noqa: E731
    for z in (0.0, 0.3, 1.0):
        assert mu(z) == pytest.approx(s(7 * (z + np.pi / 4)) * (1 - s(7 * (z - np.pi / 4))))
    assert sc.rules.sets[0][1].center == pytest.approx(88 * np.pi / 180)
    assert sc.bounds == (np.pi / 2, np.inf)


def test_arm_file_holds_the_papers_poles_and_both_layouts():
    pairs, grid = get_scenario("arm"), get_scenario("arm", "grid")
    p1 = (0.1 + 0.1j, 0.1 - 0.1j, 0.4 + 0.2j, 0.4 - 0.2j)
    p2 = (0.0016 + 0.3834j, 0.0016 - 0.3834j, -0.0022 + 0.5879j, -0.0022 - 0.5879j)
    assert pairs.poles == (p1, p2) and pairs.rules.rules == ((0, 0), (1, 1))
    assert grid.poles == (p1, p2, p2, p2) and grid.rules.n_rules == 4
    assert pairs.layouts == ("pairs", "grid") and pairs.schedule == {30: {"m1": 1.5, "m2": 1.5}}
    # init = analytic: the Euler model's Jacobians at q = (pi/4, pi/4) for rule 2
    plant = make_plant(pairs, "analytic")
    A, B = plant.linearize(np.array([np.pi / 4, np.pi / 4, 0, 0]), np.zeros(2))
    np.testing.assert_allclose(pairs.A0[1], A, atol=1e-12)
    np.testing.assert_allclose(pairs.B0[1], B, atol=1e-12)


def test_numbers_in_degrees_and_multiples_of_pi():
    assert parse_number("88 deg", "x") == np.deg2rad(88.0)
    assert parse_number("-pi/4", "x") == -np.pi / 4
    assert parse_number("3*pi/2", "x") == pytest.approx(1.5 * np.pi)
    assert parse_number("pi", "x") == np.pi and parse_number("-inf", "x") == -np.inf
    with pytest.raises(ConfigError, match="multiple of pi"):
        parse_number("pie", "x")


def test_every_shipped_file_loads_and_lists():
    names = list(shipped_scenarios())
    assert names[:2] == ["pendulum", "arm"]
    assert {"cartpole4", "acrobot", "dmc_cartpole", "dmc_pendulum", "dmc_acrobot",
            "dmc_reacher", "gym_inverted_pendulum", "gym_double_pendulum"} <= set(names)
    sizes = {n: (get_scenario(n).rules.n_states, get_scenario(n).u_ops.shape[-1])
             for n in names}
    assert sizes["cartpole4"] == (4, 1) and sizes["acrobot"] == (4, 1)
    assert sizes["dmc_reacher"] == (4, 2) and sizes["dmc_pendulum"] == (2, 1)
    assert sizes["gym_double_pendulum"] == (6, 1)


# ------------------------------------------------------------------ a file's own MJCF plant

def test_cartpole4_keeps_the_cart_inside_its_rail(tmp_path):
    z, s = run(tmp_path, "cartpole4")
    model = mujoco.MjModel.from_xml_path(str(ROOT / "models/cartpole_rail/cartpole_rail.xml"))
    rail = model.jnt_range[model.joint("cart_slide").id]
    lo, hi = model.actuator_ctrlrange[model.actuator("cart_force").id]
    assert s["metrics"]["status"] == "settled"
    assert rail[0] < z["x"][:, 0].min() and z["x"][:, 0].max() < rail[1]  # x is the cart
    assert z["qpos"][:, 0].max() < rail[1]  # MuJoCo's own cart position agrees
    assert not [e for e in s["events"] if e["kind"] == "joint_limit"]
    assert lo <= z["u_applied"].min() and z["u_applied"].max() <= hi
    assert s["config"]["plant"]["states"] == ["q x", "q theta", "qd x", "qd theta"]
    # the paper's change as ratios of the model's own masses (m 2 -> 4 kg, M 8 -> 11 kg)
    assert s["config"]["schedule"] == {"20": {"m": 4.0, "M": 11.0}}


def test_the_papers_two_state_law_runs_the_same_cart_into_its_stop(tmp_path):
    z, s = run(tmp_path, "pendulum", "--plant", "mjcf", "--mjcf",
               str(ROOT / "models/cartpole_rail/cartpole_rail.xml"), "--joints", "pole_hinge",
               "--actuators", "cart_force", "--mass", "m=pole,M=cart")
    assert s["metrics"]["status"] == "limit"
    limits = [e for e in s["events"] if e["kind"] == "joint_limit"]
    assert limits and "cart_slide" in limits[0]["detail"]
    assert np.abs(z["qpos"][:, 0]).max() >= 1.0 - 1e-3  # the cart reached the +-1 m stop


def test_operating_points_from_the_file_set_the_initial_local_models(tmp_path):
    text = (ROOT / "scenarios/dmc_pendulum.toml").read_text()
    text = text.replace('poles = [0.94, 0.92]',
                        'poles = [0.94, 0.92]\nx_ops = [[0.0, 0.0], [0.3, 0.0]]\n'
                        'u_ops = [[0.0], [0.5]]')
    text = text.replace('dm_control:suite/pendulum.xml', str(SUITE / "pendulum.xml"))
    path = tmp_path / "ops.toml"
    path.write_text(text)
    sc = load_scenario_file(path)
    plant = make_plant(sc, "mjcf")
    z, s = run(tmp_path, str(path), "--steps", "3")
    A, B = plant.linearize(np.array([0.3, 0.0]), np.array([0.5]))
    np.testing.assert_allclose(z["A_hat"][0, 1], A, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(z["B_hat"][0, 1], B, rtol=1e-9, atol=1e-12)
    assert s["config"]["operating_points"] == [[0.0, 0.0], [0.3, 0.0]]
    assert s["config"]["input_operating_points"] == [[0.0], [0.5]]


def test_an_input_by_the_joint_it_drives():
    sc = get_scenario("dmc_acrobot")
    model = mujoco.MjModel.from_xml_path(str(SUITE / "acrobot.xml"))
    (name,) = sc.plant_spec.actuators
    aid = model.actuator(name).id  # its name, where the model gives one
    assert model.joint(int(model.actuator_trnid[aid, 0])).name == "elbow"


def test_an_unnamed_actuator_by_the_joint_it_drives(tmp_path):
    xml = tmp_path / "m.xml"
    xml.write_text((ROOT / "models/acrobot/acrobot.xml").read_text()
                   .replace(' name="elbow_torque"', ""))
    text = (ROOT / "scenarios/acrobot.toml").read_text().replace(
        "../models/acrobot/acrobot.xml", str(xml))
    (tmp_path / "a.toml").write_text(text)
    assert load_scenario_file(tmp_path / "a.toml").plant_spec.actuators == ("#0",)


# ------------------------------------------- third-party models with their own limits only

SUITE_CASES = ["dmc_cartpole", "dmc_pendulum", "dmc_acrobot", "dmc_reacher",
               "gym_inverted_pendulum", "gym_double_pendulum"]


@pytest.mark.parametrize("name", SUITE_CASES)
def test_suite_models_balance_within_their_own_ctrlrange(tmp_path, name):
    sc = get_scenario(name)
    assert sc.u_max is None and sc.u_limits is None  # no hand-set limit
    model = mujoco.MjModel.from_xml_path(str(sc.plant_spec.xml))
    ids = [int(a[1:]) if a.startswith("#") else model.actuator(a).id
           for a in sc.plant_spec.actuators]
    lo, hi = model.actuator_ctrlrange[ids].T
    z, s = run(tmp_path, name)
    assert s["metrics"]["status"] == "settled", s["metrics"]
    assert (lo <= z["u_applied"]).all() and (z["u_applied"] <= hi).all()
    # the estimator learns from what the plant applies: the command itself is clipped
    np.testing.assert_array_equal(z["u"], z["u_applied"])
    assert s["config"]["plant_input_limits"] == np.stack([lo, hi], axis=1).tolist()


def test_dmc_cartpole_keeps_its_cart_off_the_rail_ends(tmp_path):
    z, s = run(tmp_path, "dmc_cartpole")
    model = mujoco.MjModel.from_xml_path(str(SUITE / "cartpole.xml"))
    rail = model.jnt_range[model.joint("slider").id]
    assert rail[0] < z["x"][:, 0].min() and z["x"][:, 0].max() < rail[1]
    assert not [e for e in s["events"] if e["kind"] == "joint_limit"]


def test_a_joint_offset_moves_the_origin_to_the_models_own_upright(tmp_path):
    # Gymnasium draws its pole 0.001 m off vertical over 0.6 m: upright is qpos = -atan(...)
    z, s = run(tmp_path, "gym_inverted_pendulum")
    offset = -np.arctan(0.001 / 0.6)
    np.testing.assert_allclose(z["x"][:, 1], z["qpos"][:, 1] - offset, atol=1e-15)
    assert s["metrics"]["status"] == "settled"
    # with offset 0, x = 0 is no equilibrium of the model: the loop never settles there
    text = (ROOT / "scenarios/gym_inverted_pendulum.toml").read_text()
    text = text.replace("offset = -0.0016666651234593622", "offset = 0.0")
    (tmp_path / "zero.toml").write_text(text)
    _, s0 = run(tmp_path, str(tmp_path / "zero.toml"))
    assert s0["metrics"]["status"] != "settled"


def test_acrobot_settles_from_its_small_lean(tmp_path):
    z, s = run(tmp_path, "acrobot")
    assert s["metrics"]["status"] == "settled"
    assert np.abs(z["u_applied"]).max() <= 40.0


def test_a_sweep_over_a_scenario_file(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(f'scenario = "{ROOT / "scenarios/dmc_pendulum.toml"}"\nsteps = 60\n'
                    '[axes]\n"body_mass:pole" = [1.0, 1.1]\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "sw"), "--no-report"]) == 0
    import xarray as xr

    ds = xr.open_zarr(tmp_path / "sw" / "results.zarr")
    assert ds.sizes["body_mass:pole"] == 2 and np.isfinite(ds["max_abs_u"]).all()


# ----------------------------------------------------------------------------- bad files

BASE = (ROOT / "scenarios/dmc_pendulum.toml").read_text()

BAD_FILES = [
    ("", "colour = 1\n", "unknown key(s) ['colour']"),
    ('joint = "hinge"', 'joint = "hinge"\ncolour = 1', "[[states]] 1: unknown key(s)"),
    ('joint = "hinge"', 'joint = "hnge"', "no joint named 'hnge'"),
    ('actuator = "torque"', 'actuator = "torque"\nindex = 0', "exactly one of actuator"),
    ('actuator = "torque"', 'actuator = "#3"', "no actuator #3"),
    ('actuator = "torque"', 'joint = "nope"', "no joint named 'nope'"),
    ('actuator = "torque"', 'actuator = "torque"\nlimits = [1, -1]', "LO < HI"),
    ('type = "sigmoid_band"', 'type = "bell"', "unknown type 'bell'"),
    ('of = "about0"', 'of = "about1"', "complement of unknown function 'about1'"),
    ('slope = 7.0 }', 'slope = 7.0, sigma = 1 }', "unknown key(s) ['sigma']"),
    ('mf = "away"', 'mf = "awy"', "unknown membership function 'awy'"),
    ('rules = [["about 0"], ["tilted"]]', 'rules = [["about 0"], ["tilt"]]', "no set 'tilt'"),
    ('rules = [["about 0"], ["tilted"]]', 'rules = [["about 0"], ["about 0"]]',
     "appear more than once"),
    ("poles = [0.94, 0.92]", "poles = [0.94, 0.92, 0.9]", "need 2 poles"),
    ("poles = [0.94, 0.92]", "poles = [1.2, 0.92]", "inside the unit circle"),
    ("poles = [0.94, 0.92]", 'poles = ["0.9+0.1j", 0.92]', "conjugate pairs"),
    ("poles = [0.94, 0.92]", 'poles = ["fast", "slow"]', "unknown pole set 'fast'"),
    ("x0 = [0.1, 0.0]", "x0 = [0.1, 0.0, 0.0]", "x0 needs 2 entries"),
    ("x0 = [0.1, 0.0]", "x0 = [2.0, 0.0]", "outside the run's bounds"),
    ("dt = 0.02", "dt = 0.015", "not a whole multiple"),
    ("steps = 400", "steps = 0", "steps must be a whole number >= 1"),
    ("steps = 400", "steps = 400\ndelta = 2.5", "delta"),
    ("m = 1.2 }", "mass = 1.2 }", "unknown key(s) ['mass']"),
    ("m = 1.2 }", "m = -1.0 }", "must be > 0"),
    ('mode = "relative"', 'mode = "ratio"', "mode must be 'relative'"),
    ("[schedule]", '[init]\nfrom = "analytic"\n\n[schedule]', "needs the paper's models"),
    ("[schedule]", '[init]\nfrom = "matrices"\nA = [[1]]\nB = [[1]]\n\n[schedule]',
     "[init] A must be finite numbers of shape (2, 2, 2)"),
    ('xml = "dm_control:suite/pendulum.xml"', 'xml = "dm_control:suite/pendulum.xml"\n'
     'system = "pendulum"', "either system"),
    ('xml = "dm_control:suite/pendulum.xml"', 'xml = "nowhere.xml"', "MJCF file not found"),
    ('masses = { m = "pole" }', 'masses = { m = "pol" }', "no body named 'pol'"),
    ("[[premises]]", "[params]\nm = 1\n\n[[premises]]", "[params] sets the paper's"),
    ("[[premises]]\nstate = \"hinge\"", "[[premises]]\nstate = \"x9\"", "must name a position"),
    ("dt = 0.02", "dt = 0.02\nu_max = 0.5\n", None),  # fine alone: u_max, no limits
    ("actuator = \"torque\"", "actuator = \"torque\"\nlimits = [-1, 1]", None),
]


@pytest.mark.parametrize("old,new,msg", BAD_FILES)
def test_bad_file_is_one_line_and_exit_2(tmp_path, capsys, old, new, msg):
    assert old in BASE
    text = BASE.replace(old, new, 1) if old else new + BASE
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    rc = main(["run", str(path), "--steps", "2", "--no-figures", "--out", str(out)])
    err = capsys.readouterr().err
    if msg is None:  # the control cases: the same edit done right runs
        assert rc == 0, err
        return
    assert rc == 2 and msg in err and str(path) in err, err
    assert err.count("\n") == 1 and not out.exists()


BAD_MIXES = [
    (["dmc_pendulum", "--plant", "analytic"], "brings its own MJCF plant"),
    (["dmc_pendulum", "--mjcf", "x.xml"], "drop --plant mjcf --mjcf"),
    (["dmc_pendulum", "--init", "paper"], "describes the paper's own model"),
    (["dmc_pendulum", "--schedule-mode", "absolute"], "--schedule-mode"),
    (["pendulum", "--schedule-mode", "absolute"], "applies to --plant mjcf"),
    (["nowhere.toml"], "scenario file not found"),
    (["dmc_pendulum", "--rules", "grid"], "unknown rule layout 'grid'"),
]


@pytest.mark.parametrize("args,msg", BAD_MIXES)
def test_a_file_against_conflicting_flags(tmp_path, capsys, args, msg):
    rc = main(["run", *args, "--steps", "2", "--no-figures", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and err.count("\n") == 1, err


def test_not_toml(tmp_path, capsys):
    path = tmp_path / "x.toml"
    path.write_text("name = [")
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_a_sweep_stores_a_joint_reaching_its_range_as_limit(tmp_path):
    from mjfuzzy.studies.sweep.cell import STATUS_CODES

    rail = ROOT / "models/cartpole_rail/cartpole_rail.xml"
    spec = tmp_path / "s.toml"
    spec.write_text(f'scenario = "pendulum"\nsteps = 300\nseeds = 2\nx0_spread = 0.01\n'
                    f'plant = {{ xml = "{rail}", joints = ["pole_hinge"], '
                    'actuators = ["cart_force"], masses = { m = "pole", M = "cart" } }\n'
                    '[axes]\ndelta = [1.0]\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "sw"), "--no-report"]) == 0
    import xarray as xr

    ds = xr.open_zarr(tmp_path / "sw" / "results.zarr")
    assert (ds["status"].values == STATUS_CODES["limit"]).all()  # the cart hit its stop
    from mjfuzzy.studies.sweep.report import cell_stats

    stats = cell_stats(ds)
    assert stats["limit_fraction"].values.tolist() == [1.0]
    assert stats["settled_fraction"].values.tolist() == [0.0]


def test_robots_regenerates_docs_robots_md(regenerate):
    """docs/robots.md (which the README quotes) is what `mjfuzzy robots` publishes now, on the
    pinned floating-point path it was generated on."""
    from conftest import assert_same_page

    fresh, committed, _ = regenerate("robots", "robots.md")
    assert_same_page(fresh, committed, "docs/robots.md", "mjfuzzy robots")


def test_an_actuator_with_activation_dynamics_is_refused(tmp_path, capsys):
    xml = tmp_path / "m.xml"
    xml.write_text((ROOT / "models/acrobot/acrobot.xml").read_text().replace(
        '<motor name="elbow_torque" joint="elbow" gear="1" ctrlrange="-40 40"/>',
        '<general name="elbow_torque" joint="elbow" dyntype="filter" dynprm="0.05" '
        'ctrlrange="-40 40"/>'))
    text = (ROOT / "scenarios/acrobot.toml").read_text().replace(
        "../models/acrobot/acrobot.xml", str(xml))
    (tmp_path / "a.toml").write_text(text)
    rc = main(["run", str(tmp_path / "a.toml"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "activation dynamics (dyntype filter)" in err and err.count("\n") == 1


def test_format_1_is_the_default_and_a_newer_format_is_one_line(tmp_path):
    # catches: a file written for a later format read with its new keys as mistakes (or
    # silently half-read), and files without the key (all before it) no longer reading
    import subprocess
    import sys

    from mjfuzzy.scenario.fileformat import FORMAT

    text = shipped_scenarios()["pendulum"].read_text()
    plain = load_scenario_file(shipped_scenarios()["pendulum"])
    stated = tmp_path / "stated.toml"
    stated.write_text(f"format = {FORMAT}\n" + text)
    assert load_scenario_file(stated).summary() == plain.summary()
    newer = tmp_path / "newer.toml"
    newer.write_text(f"format = {FORMAT + 1}\nnew_key = 1\n" + text)
    r = subprocess.run([sys.executable, "-m", "mjfuzzy.cli", "run", str(newer), "--steps", "2",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert f"written for format = {FORMAT + 1}" in r.stderr and "upgrade mjfuzzy" in r.stderr
    assert not (tmp_path / "o").exists()
    for bad in ("0", '"1"', "1.5", "true"):
        p = tmp_path / "bad.toml"
        p.write_text(f"format = {bad}\n" + text)
        with pytest.raises(ConfigError, match="format must be a whole number >= 1"):
            load_scenario_file(p)


@pytest.mark.parametrize("old,new,msg", [
    ('about0 = { type = "sigmoid_band"', 'about0 = { type = [1]', "unknown type [1]"),
    ('system = "pendulum"', 'system = [1]', "system must be one of"),
    ('of = "about0"', 'of = [1]', "complement of unknown function [1]"),
    ('name = "pendulum"', 'name = "pendulum"\nlayout = [1]', "unknown rule layout [1]"),
])
def test_a_name_given_as_a_list_is_one_line(tmp_path, old, new, msg):
    # catches: a list where a name belongs reaching a dict lookup (TypeError: unhashable
    # type: 'list', a traceback) instead of the reader's message
    text = (ROOT / "scenarios" / "pendulum.toml").read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(MjfuzzyError, match=re.escape(msg)):  # the CLI's one line, exit 2
        load_scenario_file(path)
