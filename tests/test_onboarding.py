"""Issue 18: your own robot in minutes (``mjfuzzy init``, ``mjfuzzy check``), local models
that survive frictionloss and servos, equilibria, configurable settling, and messages
that name the cause.

References are independent of the code under test: hand formulas (gravity torques of a
two-link arm), MuJoCo's ``mj_inverse`` called here, python-control's controllability
matrix, and hand-made trajectories.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import control
import mujoco
import numpy as np
import pytest

from mjfuzzy.errors import ConfigError, ModelError
from mjfuzzy.loop.results import LEGACY_SETTLE, Trajectory, describe_outcome
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.onboard.init_file import bandwidth_poles, scenario_text
from mjfuzzy.onboard.preflight import pbh, preflight
from mjfuzzy.plants.equilibrium import holding_input, inverse_force
from mjfuzzy.plants.mjcf import JointMap, PlantSpec
from mjfuzzy.plants.mujoco_plant import MujocoPlant
from mjfuzzy.scenario.nominal import with_nominal
from mjfuzzy.scenario.reader import load_scenario_file, resolve_xml
from mjfuzzy.scenario.registry import make_plant
from mjfuzzy.scenario.settling import Settle, settle_from

ROBOTS = Path(__file__).parent / "robots"
CLI = [sys.executable, "-m", "mjfuzzy.cli"]


def _file(tmp_path, xml, **kw) -> Path:
    path = tmp_path / f"{Path(str(xml)).stem}.toml"
    path.write_text(scenario_text(xml, path, **kw), encoding="utf-8")
    return path


def _ready(path):
    sc = load_scenario_file(path)
    plant = make_plant(sc, "mjcf")
    return with_nominal(sc, plant), plant


def _arm(xml="arm2_friction.xml", **lin):
    spec = PlantSpec(ROBOTS / xml, (JointMap("shoulder"), JointMap("elbow")), ("m1", "m2"),
                     0.01, linearize=lin)
    return MujocoPlant(spec)


# --------------------------------------------------------------- init -> check -> run

#: Models the project does not ship: fully actuated in the state init picks, or with an
#: unstable unactuated pole that init puts into the state.
FOREIGN = ["dm_control:suite/reacher.xml", "dm_control:suite/point_mass.xml",
           "dm_control:suite/cartpole.xml", "gymnasium:envs/mujoco/assets/inverted_pendulum.xml",
           "dm_control:suite/manipulator.xml", "gymnasium:envs/mujoco/assets/reacher.xml",
           str(ROBOTS / "arm2_friction.xml"), str(ROBOTS / "arm2_gravity.xml"),
           str(ROBOTS / "arm2_servo.xml")]


@pytest.mark.slow
@pytest.mark.parametrize("model", FOREIGN)
def test_init_then_check_then_run_settles_inside_every_ctrlrange(tmp_path, model):
    xml = resolve_xml(model, tmp_path)
    path = _file(tmp_path, xml)
    sc, plant = _ready(path)
    errors = [f.line() for f in preflight(sc, plant) if f.level == "error"]
    assert errors == []
    tr = simulate(sc, plant, monitor="off")
    m = tr.metrics()
    assert m["status"] == "settled", describe_outcome(m)
    lo, hi = plant.input_limits()
    u = tr.arrays["u_applied"]
    assert (u >= lo - 1e-12).all() and (u <= hi + 1e-12).all()


def test_init_lists_every_joint_and_actuator_with_its_kind(tmp_path):
    text = scenario_text(ROBOTS / "arm2_servo.xml")
    model = mujoco.MjModel.from_xml_path(str(ROBOTS / "arm2_servo.xml"))
    for j in range(model.njnt):
        assert f"#   {model.joint(j).name}" in text
    assert text.count("position servo: u is a setpoint of the joint's position (rad or m)") == 2
    text = scenario_text(resolve_xml("dm_control:suite/finger.xml", Path(".")))
    assert "left out of the state: a separate body's (not in the actuated chain)" in text
    assert "frictionloss: left out of the local models" in text
    text = scenario_text(resolve_xml("dm_control:suite/point_mass.xml", Path(".")))
    assert "tendon 't1' over joints ['root_x']" in text
    assert 'xml = "dm_control:suite/point_mass.xml"' in text


def test_init_rules_grid_and_bandwidth_poles(tmp_path):
    path = _file(tmp_path, ROBOTS / "arm2_friction.xml", rules=3, bandwidth=2.0)
    sc = load_scenario_file(path)
    assert sc.rules.n_rules == 9
    centers = sorted({round(float(v), 9) for v in sc.x_ops[:, 0]})
    assert centers == [-2.0, 0.0, 2.0]  # the shoulder's range [-2, 2]
    expect = [np.exp(-2 * np.pi * 2.0 * (1 + 0.05 * j) * 0.01) for j in range(4)]
    assert np.allclose(np.sort(np.real(sc.poles[0])), np.sort(expect), atol=1e-6)
    with pytest.raises(ConfigError, match="gives 729 rules"):
        scenario_text(resolve_xml("dm_control:suite/manipulator.xml", Path(".")), rules=3)
    with pytest.raises(ConfigError, match="bandwidth"):
        bandwidth_poles(4, 0.0, 0.01)


def test_init_asks_for_the_affine_hold_where_gravity_acts():
    assert 'equilibrium = "hold"' in scenario_text(ROBOTS / "arm2_gravity.xml")
    assert 'equilibrium = "hold"' not in scenario_text(ROBOTS / "arm2_friction.xml")


# ------------------------------------------------------------------------ frictionloss

def test_frictionloss_is_left_out_of_the_local_models_by_default():
    A, B = _arm().linearize(np.zeros(4), np.zeros(2))
    Ai, Bi = _arm(frictionloss="include").linearize(np.zeros(4), np.zeros(2))
    # without it: the velocities persist (~1 - damping Te / inertia); with it a joint at
    # rest looks stuck: velocity terms ~0.4 and an input gain ~10x too small
    assert np.diag(A)[2:].min() > 0.85 and np.diag(Ai)[2:].max() < 0.5
    assert np.abs(B[2:]).max() > 5 * np.abs(Bi[2:]).max()
    # the smooth model is the true plant with frictionloss disabled, nothing else
    ref = mujoco.MjModel.from_xml_path(str(ROBOTS / "arm2_friction.xml"))
    for j in range(ref.nv):
        ref.dof_frictionloss[j] = 0.0
    spec = PlantSpec(ROBOTS / "arm2_friction.xml", (JointMap("shoulder"), JointMap("elbow")),
                     ("m1", "m2"), 0.01, linearize={"frictionloss": "include"})
    A_ref, B_ref = MujocoPlant(spec, model=ref).linearize(np.zeros(4), np.zeros(2))
    assert np.allclose(A, A_ref, atol=1e-9) and np.allclose(B, B_ref, atol=1e-9)


@pytest.mark.slow
def test_frictionloss_arm_settles_by_default_not_with_include(tmp_path):
    path = _file(tmp_path, ROBOTS / "arm2_friction.xml")
    sc, plant = _ready(path)
    assert simulate(sc, plant, monitor="off").metrics()["status"] == "settled"
    text = path.read_text().replace('frictionloss = "exclude"', 'frictionloss = "include"')
    inc = tmp_path / "include.toml"
    inc.write_text(text)
    sc, plant = _ready(inc)
    # with the gains of the stuck-joint model frozen the arm is thrown to a joint range
    m = simulate(sc.replace(controller="fixed"), plant, monitor="off").metrics()
    assert m["status"] != "settled", describe_outcome(m)


# ------------------------------------------------------------------------- equilibria

def test_holding_force_equals_mj_inverse_and_the_hand_formula():
    plant = _arm("arm2_gravity.xml")
    # hand formula: the horizontal arm's gravity torques (capsule COMs at the links'
    # middles; the elbow carries link 2's 0.6 kg at 0.2 m; the shoulder both links)
    g = 9.81
    tau = [g * (1.0 * 0.25 + 0.6 * (0.5 + 0.2)), g * 0.6 * 0.2]
    model = mujoco.MjModel.from_xml_path(str(ROBOTS / "arm2_gravity.xml"))
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS)
    data = mujoco.MjData(model)
    mujoco.mj_inverse(model, data)
    assert np.allclose(data.qfrc_inverse, tau, rtol=1e-9)
    assert np.allclose(inverse_force(plant, np.zeros(4)), data.qfrc_inverse, rtol=1e-12)
    eq = holding_input(plant, np.zeros(4))
    assert np.allclose(eq.u, np.asarray(tau) / 50.0, rtol=1e-9)  # motors of gear 50
    sc = load_scenario_file(_file_path(ROBOTS / "arm2_gravity.xml", linear=True))
    found = [f for f in preflight(with_nominal(sc, plant), plant)
             if f.topic == "equilibrium" and "origin" in f.text]
    assert found[0].level == "error" and f"{tau[0]:.4f}" in found[0].text
    assert "model = \"affine\"" in found[0].text


def _file_path(xml, linear=False) -> Path:
    import tempfile

    path = Path(tempfile.mkdtemp()) / "f.toml"
    text = scenario_text(xml, path, affine=False if linear else None)
    path.write_text(text)
    return path


def test_hold_sets_the_rules_inputs_and_refuses_what_the_limits_cannot_give(tmp_path):
    path = _file(tmp_path, ROBOTS / "arm2_gravity.xml")
    sc, plant = _ready(path)
    assert np.allclose(sc.u_ops[0], holding_input(plant, np.zeros(4)).u)
    text = path.read_text().replace("limits = [-1, 1]", "limits = [-0.05, 0.05]")
    tight = tmp_path / "tight.toml"
    tight.write_text(text)
    sc = load_scenario_file(tight)
    with pytest.raises(ConfigError, match="cannot give within the input limits"):
        with_nominal(sc, make_plant(sc, "mjcf"))
    text = path.read_text().replace('model = "affine"', "")
    bad = tmp_path / "linear_hold.toml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match="needs model = 'affine'"):
        load_scenario_file(bad)


def test_pbh_agrees_with_the_controllability_matrix():
    rng = np.random.default_rng(3)
    for _ in range(20):
        A, B = rng.normal(size=(4, 4)), rng.normal(size=(4, 1))
        ok, cond, _ = pbh(A, B)
        assert ok == (np.linalg.matrix_rank(control.ctrb(A, B)) == 4)
        assert np.isfinite(cond)
    A = np.diag([0.9, 0.8])
    ok, cond, lam = pbh(A, np.array([[1.0], [0.0]]))  # the second mode is not reached
    assert not ok and abs(lam - 0.8) < 1e-12


# --------------------------------------------------------------------- servos, check

def test_servo_kind_gain_and_bias_are_recorded():
    spec = PlantSpec(ROBOTS / "arm2_servo.xml", (JointMap("shoulder"), JointMap("elbow")),
                     ("p1", "p2"), 0.01)
    acts = MujocoPlant(spec).describe()["actuators"]
    assert [a["kind"] for a in acts] == ["position", "position"]
    assert acts[0]["gain"][0] == 40 and acts[0]["bias"][1:] == [-40, -2]


def _cli(*args, cwd):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, cwd=cwd)


def test_check_exits_1_on_an_error_0_when_clean_and_simulates_nothing(tmp_path):
    good = _file(tmp_path, ROBOTS / "arm2_friction.xml")
    r = _cli("check", str(good), cwd=tmp_path)
    assert r.returncode == 0 and "ok: 0 error(s)" in r.stdout, r.stdout + r.stderr
    assert "frictionloss" in r.stdout and "PBH condition" in r.stdout
    bad = _file_path(ROBOTS / "arm2_gravity.xml", linear=True)
    r = _cli("check", str(bad), cwd=tmp_path)
    assert r.returncode == 1 and "the origin is not an equilibrium" in r.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["arm2_friction.toml"])


def test_servo_that_inherited_a_motor_gear_is_named_not_uncontrollable(tmp_path):
    text = scenario_text(ROBOTS / "arm2_servo.xml", tmp_path / "s.toml")
    path = tmp_path / "s.toml"
    path.write_text(text.replace("arm2_servo.xml", "arm2_servo_gear.xml"))
    r = _cli("run", str(path), "--out", str(tmp_path / "o"), cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "arm2_servo_gear.xml" in lines[0] and "gear" in lines[0]
    assert "uncontrollable" not in lines[0] and not (tmp_path / "o").exists()


# ------------------------------------------------------------------ item 4's messages

def test_x0_outside_a_joint_range_is_refused(tmp_path):
    path = _file(tmp_path, ROBOTS / "arm2_friction.xml")
    r = _cli("run", str(path), "--x0", "2.5,0,0,0", "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "outside its range [-2, 2]" in r.stderr and "shoulder" in r.stderr
    assert not (tmp_path / "o").exists()


def test_a_model_without_actuators_says_so(tmp_path):
    jaco = resolve_xml("dm_control:third_party/kinova/jaco_arm.xml", tmp_path)
    with pytest.raises(ConfigError, match="has no actuators"):
        scenario_text(jaco)
    path = tmp_path / "jaco.toml"
    path.write_text(f'name = "j"\n[plant]\nxml = "{jaco}"\n[[states]]\njoint = "joint_2"\n'
                    '[[inputs]]\njoint = "joint_2"\n[membership]\na = { type = "gaussian", '
                    'center = 0.0, sigma = 1.0 }\n[[premises]]\nstate = "joint_2"\nsets = '
                    '[{ name = "a", mf = "a" }]\n[layouts.o]\nrules = [["a"]]\npoles = [0.9, '
                    '0.8]\n')
    with pytest.raises(ConfigError, match="no actuators at all") as err:
        load_scenario_file(path)
    assert str(path) in str(err.value) and "[[inputs]] 1" in str(err.value)


def test_joint_inputs_find_tendon_actuators(tmp_path):
    xml = resolve_xml("dm_control:suite/point_mass.xml", tmp_path)
    text = scenario_text(xml, tmp_path / "p.toml").replace('actuator = "t1"', 'joint = "root_x"')
    path = tmp_path / "p.toml"
    path.write_text(text)
    assert load_scenario_file(path).plant_spec.actuators[0] == "t1"


def test_limits_on_one_input_only_run_and_clip_that_input(tmp_path):
    text = scenario_text(ROBOTS / "arm2_friction.xml", tmp_path / "a.toml")
    lines = text.splitlines()
    second = [i for i, t in enumerate(lines) if t.startswith("limits = [")][1]
    del lines[second]  # the elbow's limits removed: only the shoulder's remain
    path = tmp_path / "a.toml"
    path.write_text("\n".join(lines).replace("limits = [-1, 1]", "limits = [-0.01, 0.01]"))
    sc, plant = _ready(path)
    assert np.isinf(sc.u_limits[1]).all()
    tr = simulate(sc, plant, steps=20, monitor="off")
    assert np.abs(tr.arrays["u"][:, 0]).max() <= 0.01 + 1e-15


def test_the_sweep_message_names_the_sweep_files_key_not_cli_flags():
    from mjfuzzy.scenario.byo import adapt_scenario
    from mjfuzzy.scenario.registry import get_scenario

    spec = PlantSpec(ROBOTS / "arm2_friction.xml", (JointMap("shoulder"), JointMap("elbow")),
                     ("m1", "m2"), 0.01)
    with pytest.raises(ConfigError) as err:
        adapt_scenario(get_scenario("arm"), MujocoPlant(spec), where="sweep")
    assert "masses = {" in str(err.value) and "--mass" not in str(err.value)


def test_limit_status_names_the_settle_step():
    m = {"outcome": "settled", "status": "limit", "settle_step": 34, "steps": 400,
         "final_norm_x": 0.0, "max_abs_u": 1.0, "settle_tolerance": 0.01}
    assert describe_outcome(m).startswith("joint limit reached, settled at k=34")


def test_nonfinite_physics_is_a_model_error_naming_the_file():
    spec = PlantSpec(ROBOTS / "arm2_servo_gear.xml", (JointMap("shoulder"), JointMap("elbow")),
                     ("p1", "p2"), 0.01)
    with pytest.raises(ModelError, match="arm2_servo_gear.xml: the physics became non-finite"):
        MujocoPlant(spec).linearize(np.zeros(4), np.zeros(2))


# -------------------------------------------------------------------------- settling

def _x(norms):
    return np.asarray([[v, 0.0] for v in norms])


def test_settle_hold_norm_and_scale_on_hand_made_trajectories():
    x = _x([1.0, 0.5, 0.1, 0.01, 0.01, 0.01])  # enters the 2% band (0.02) at k = 3
    assert Settle(hold=3).judge(x)["settle_step"] == 3
    late = Settle(hold=4).judge(x)
    assert late["settle_step"] is None and late["entered"] == 3 and late["held"] == 3
    assert Settle(hold=1).judge(_x([1.0, 0.5, 0.01]))["settle_step"] == 2  # the legacy rule
    # the 2-norm sees both entries: [0.015, 0.015] is inside the max band, not the 2-norm's
    y = np.array([[1.0, 0.0], [0.015, 0.015], [0.015, 0.015]])
    assert Settle(hold=1).judge(y)["settle_step"] == 1
    assert Settle(hold=1, norm="2").judge(y)["settle_step"] is None
    # absolute: the band is tol itself, whatever x(0) is
    assert Settle(tol=0.2, scale="absolute", hold=1).judge(_x([40.0, 0.5, 0.1]))[
        "settle_step"] == 2
    assert Settle().band(np.zeros(2)) == 1e-3
    with pytest.raises(ConfigError, match="hold"):
        settle_from({"hold": 0})
    with pytest.raises(ConfigError, match="unknown key"):
        settle_from({"tolerance": 0.1})
    assert settle_from({"norm": 2}).norm == "2"


def test_metrics_follow_the_recorded_settle_and_old_runs_keep_their_rule():
    x = _x([1.0, 0.5, 0.01, 0.01])
    arrays = {"x": x, "u": np.zeros((3, 1)), "e": np.zeros((3, 2))}
    new = Trajectory(arrays, {"settle": Settle(hold=5).describe()}).metrics()
    old = Trajectory(arrays, {}).metrics()
    assert new["settle_step"] is None and new["settle_entered"] == 2
    assert "held 2 of the 5 samples" in describe_outcome(new)
    assert old["settle_step"] == 2 and old["settle_hold"] == LEGACY_SETTLE.hold


def test_scenario_and_sweep_files_take_settle(tmp_path):
    path = _file(tmp_path, ROBOTS / "arm2_friction.xml")
    text = path.read_text().replace("hold = 10 }", "hold = 7 }")
    path.write_text(text)
    sc, plant = _ready(path)
    assert settle_from(sc.settle).hold == 7
    tr = simulate(sc, plant, steps=5, monitor="off")
    assert tr.config["settle"]["hold"] == 7
    from mjfuzzy.studies.sweep.spec import resolve

    sweep = tmp_path / "s.toml"
    sweep.write_text(f'scenario = "{path}"\nsteps = 5\nseeds = 1\nsettle = {{ tol = 0.1, '
                     'hold = 3 }\n[axes]\ndelay = [0, 1]\n')
    assert resolve(sweep).base["settle"]["tol"] == 0.1


def test_batch_and_sweep_starts_outside_a_range_are_refused(tmp_path):
    path = _file(tmp_path, ROBOTS / "arm2_friction.xml")
    r = _cli("run", str(path), "--episodes", "4", "--x0-spread", "2.0", "--out",
             str(tmp_path / "o"), cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "--x0-spread" in r.stderr and "outside its range" in r.stderr
    assert not (tmp_path / "o").exists()
    from mjfuzzy.studies.sweep.spec import resolve

    sweep = tmp_path / "s.toml"
    sweep.write_text(f'scenario = "{path}"\nsteps = 5\nseeds = 2\nx0_spread = 2.5\n'
                     '[axes]\ndelay = [0, 1]\n')
    with pytest.raises(ConfigError, match="x0 - x0_spread puts joint 'shoulder' at qpos -2.4"):
        resolve(sweep)


def test_python_dash_m_mjfuzzy_is_the_command(tmp_path):
    r = subprocess.run([sys.executable, "-m", "mjfuzzy", "--version"], capture_output=True,
                       text=True, cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.startswith("mjfuzzy ")


def test_unactuated_joints_of_the_chain_join_the_state_when_they_are_unstable():
    import re

    def joints(model):
        text = scenario_text(resolve_xml(model, Path(".")))
        return re.findall(r'^joint = "(\w+)"', text, flags=re.M)

    # a pole on an actuated cart: unstable upright, so in the state (else it falls)
    assert joints("dm_control:suite/cartpole.xml") == ["slider", "hinge_1"]
    assert joints("dm_control:suite/acrobot.xml") == ["shoulder", "elbow"]
    # separate bodies (reacher's target) and a manipulator's sprung fingertips: out
    assert joints("gymnasium:envs/mujoco/assets/reacher.xml") == ["joint0", "joint1"]
    assert "thumbtip" not in joints("dm_control:suite/manipulator.xml")


def test_the_holding_input_respects_each_actuators_range(tmp_path):
    spec = PlantSpec(ROBOTS / "slide_two_motors.xml", (JointMap("z"),), ("big", "small"), 0.01)
    eq = holding_input(MujocoPlant(spec), np.zeros(2))
    # hand: 2 kg x 9.81 = 19.62 N; the even split (9.81 each) exceeds the small motor's 5
    assert np.isclose(eq.u.sum(), 19.62) and -5 <= eq.u[1] <= 5 and eq.u[0] <= 100
    path = _file(tmp_path, ROBOTS / "slide_two_motors.xml")
    assert 'equilibrium = "hold"' in path.read_text()
    sc, plant = _ready(path)
    assert np.isclose(sc.u_ops[0].sum(), 19.62) and abs(sc.u_ops[0][1]) <= 5


def test_init_reports_what_check_finds_and_refuses_a_model_that_cannot_run(tmp_path):
    r = _cli("init", str(ROBOTS / "arm2_servo_gear.xml"), "--out", str(tmp_path / "s.toml"),
             cwd=tmp_path)
    assert r.returncode == 2 and "non-finite" in r.stderr and not (tmp_path / "s.toml").exists()
    r = _cli("init", str(ROBOTS / "arm2_friction.xml"), "--out", str(tmp_path),
             cwd=tmp_path)
    assert r.returncode == 2 and "is a folder" in r.stderr
    for bad, msg in ((["--premises", "shoulder"], "give --rules N"),
                     (["--rules", "2", "--premises", "shoulder,shoulder"], "twice"),
                     (["--te", "0.003"], "whole multiple")):
        r = _cli("init", str(ROBOTS / "arm2_friction.xml"), *bad, cwd=tmp_path)
        assert r.returncode == 2 and msg in r.stderr and len(r.stderr.splitlines()) == 1, bad
    r = _cli("check", str(ROBOTS / "arm2_friction.xml"), cwd=tmp_path)
    assert r.returncode == 2 and "mjfuzzy init" in r.stderr


def test_rules_grid_has_a_rule_at_the_origin_and_centers_inside_the_range(tmp_path):
    path = _file(tmp_path, resolve_xml("dm_control:suite/reacher.xml", tmp_path), rules=2)
    sc, plant = _ready(path)
    assert np.any(np.all(sc.x_ops == 0, axis=1))
    assert not [f for f in preflight(sc, plant) if f.topic == "range" and f.level != "note"]


def test_an_unactuated_pole_is_balanced_where_gravity_vanishes():
    import re

    text = scenario_text(resolve_xml("gymnasium:envs/mujoco/assets/inverted_pendulum.xml",
                                     Path(".")))
    off = float(re.search(r'joint = "hinge".*\noffset = (\S+)', text).group(1))
    # hand: the pole is drawn from (0, 0, 0) to (0.001, 0, 0.6): upright is -atan(1/600)
    assert off == pytest.approx(-np.arctan(0.001 / 0.6), abs=1e-12)


def test_check_warns_of_a_contact_at_the_origin(tmp_path):
    path = _file(tmp_path, resolve_xml("dm_control:suite/finger.xml", tmp_path))
    sc, plant = _ready(path)
    found = [f for f in preflight(sc, plant) if f.topic == "contacts"]
    assert found and found[0].level == "warning" and "fingertip" in found[0].text
    sc, plant = _ready(_file(tmp_path, resolve_xml("dm_control:suite/reacher.xml", tmp_path)))
    assert not [f for f in preflight(sc, plant) if f.topic == "contacts"]


# ------------------------------------------------------- review mends (forcerange, ...)

def _variant(tmp_path, src, name, *pairs) -> Path:
    text = (ROBOTS / src).read_text()
    for a, b in pairs:
        assert a in text
        text = text.replace(a, b)
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_holding_input_of_a_force_capped_servo_uses_its_gain(tmp_path):
    # the horizontal arm (gravity torques 6.5727, 1.1772 N m by hand) on position servos
    # with a forcerange above those torques: u = q + tau / kp at q = 0
    xml = _variant(tmp_path, "arm2_gravity.xml", "servo_fr.xml",
                   ('<motor name="m1" joint="shoulder"/>',
                    '<position name="m1" joint="shoulder" kp="40" kv="2" gear="1" '
                    'forcerange="-10 10"/>'),
                   ('<motor name="m2" joint="elbow"/>',
                    '<position name="m2" joint="elbow" kp="20" kv="1" gear="1" '
                    'forcerange="-5 5"/>'))
    plant = MujocoPlant(PlantSpec(xml, (JointMap("shoulder"), JointMap("elbow")),
                                  ("m1", "m2"), 0.01))
    eq = holding_input(plant, np.zeros(4))
    assert np.allclose(eq.u, [9.81 * 0.67 / 40, 9.81 * 0.12 / 20], rtol=1e-9)
    assert np.abs(eq.residual).max() < 1e-9


def test_check_errors_where_the_affine_offset_cannot_be_held(tmp_path):
    # gear 5 with ctrlrange +-1: 5 N m at most, 6.57 N m needed at the shoulder
    xml = _variant(tmp_path, "arm2_gravity.xml", "weak.xml",
                   ('<motor gear="50" ctrlrange="-1 1"/>', '<motor gear="5" ctrlrange="-1 1"/>'))
    findings = []
    text = scenario_text(xml, tmp_path / "w.toml", findings=findings)
    errors = [f for f in findings if f.level == "error" and f.topic == "equilibrium"]
    assert errors and "no input within the input limits" in errors[0].text
    assert "finds problems" in text.splitlines()[1]  # not "It runs unchanged"


def test_hold_with_limits_that_miss_the_ctrlrange_is_one_line(tmp_path):
    path = _file(tmp_path, ROBOTS / "arm2_gravity.xml")
    path.write_text(path.read_text().replace("limits = [-1, 1]", "limits = [2, 3]"))
    sc = load_scenario_file(path)
    with pytest.raises(ConfigError, match="no room"):
        with_nominal(sc, make_plant(sc, "mjcf"))


def test_model_fields_reach_the_local_models_after_a_linearization():
    from mjfuzzy.plants.fields import with_fields

    plant = _arm("arm2_gravity.xml")
    _, B1 = plant.linearize(np.zeros(4), np.zeros(2))  # fills the smooth-model cache
    with_fields(plant, {"actuator_gear:m1": 100.0})
    _, B2 = plant.linearize(np.zeros(4), np.zeros(2))
    assert np.allclose(B2[:, 0], 2 * B1[:, 0], rtol=1e-6)  # gear 50 -> 100
    assert plant.describe()["actuators"][0]["gear"] == 100.0


def test_simulate_refuses_a_hold_that_was_not_resolved(tmp_path):
    sc, plant = _ready(_file(tmp_path, ROBOTS / "arm2_gravity.xml"))
    raw = load_scenario_file(_file(tmp_path, ROBOTS / "arm2_gravity.xml"))
    assert raw.equilibrium == "hold" and sc.equilibrium == "held"
    with pytest.raises(ConfigError, match="with_nominal"):
        simulate(raw, make_plant(raw, "mjcf"), steps=2)


def test_init_writes_the_current_file_format(tmp_path):
    # catches: a file written by init without the format it was written for
    from mjfuzzy.scenario.fileformat import FORMAT

    text = _file_path(ROBOTS / "arm2_friction.xml").read_text()
    lines = [ln for ln in text.splitlines() if ln.startswith("format")]
    assert lines and lines[0].split("#")[0].strip() == f"format = {FORMAT}"
