import dataclasses
import json
import os
from pathlib import Path

import dm_control
import mujoco
import numpy as np
import pytest

from mjfuzzy.errors import ConfigError, ModelError, UnknownNameError
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.plants import ArmPlant, PendulumParams, PendulumPlant
from mjfuzzy.plants.assets import model_path, models_dir
from mjfuzzy.plants.mjcf import JointMap, PlantSpec, load_model, parse_joint_maps, parse_spec_file
from mjfuzzy.plants.mujoco_models import arm_plant, cartpole_plant
from mjfuzzy.scenario.byo import adapt_scenario, mjcf_plant
from mjfuzzy.scenario.registry import get_scenario, make_plant, with_init
from mjfuzzy.ts.placement import PolePlacer

DMC_CARTPOLE = Path(os.path.dirname(dm_control.__file__)) / "suite" / "cartpole.xml"


def test_models_are_found_and_name_everything():
    import mujoco

    assert (models_dir() / "arm" / "README.md").is_file()
    for name in ("cartpole", "arm"):
        for scene in (False, True):
            m = load_model(model_path(name, scene=scene))
            for kind, count in ((mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
                                (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
                                (mujoco.mjtObj.mjOBJ_BODY, m.nbody),
                                (mujoco.mjtObj.mjOBJ_CAMERA, m.ncam)):
                for i in range(1 if kind == mujoco.mjtObj.mjOBJ_BODY else 0, count):
                    assert mujoco.mj_id2name(m, kind, i), (name, kind, i)
            assert m.nkey >= 1 and m.key(0).name == "home"
            assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
            assert np.all(m.actuator_gear[:, 0] == 1) and not m.actuator_ctrllimited.any()
        assert load_model(model_path(name, scene=True)).ncam >= 1


@pytest.mark.parametrize("make_mj,make_an,x,u", [
    (cartpole_plant, PendulumPlant, [0.3, 0.1], [5.0]),
    (arm_plant, ArmPlant, [0.3, -0.2, 0.1, 0.2], [3.0, -1.0]),
])
def test_same_interface_and_close_to_the_euler_model(make_mj, make_an, x, u):
    mj, an = make_mj(), make_an()
    assert (mj.n_states, mj.n_inputs, mj.dt) == (an.n_states, an.n_inputs, an.dt)
    assert mj.substeps == 5 and mj.describe()["integrator"] == "mjINT_RK4"
    np.testing.assert_array_equal(mj.reset(x), x)
    an.reset(x)
    xm, xa = mj.step(u), an.step(u)
    assert 0 < np.max(np.abs(xm - xa)) < 1e-3  # O(Te^2) apart, not equal
    # the batched transition equals stepping the live plant
    np.testing.assert_allclose(mj.transition(np.asarray(x), np.asarray(u)), xm, atol=1e-14)


def test_signs_offsets_and_parameter_bindings():
    spec = PlantSpec(model_path("cartpole"), (JointMap("pole_hinge", offset=0.1, sign=-1.0),),
                     ("cart_force",))
    plant = mjcf_plant(spec)
    plant.reset([0.2, 0.5])
    assert plant.data.qpos[1] == pytest.approx(0.1 - 0.2)
    assert plant.data.qvel[1] == pytest.approx(-0.5)
    with pytest.raises(ConfigError, match="input_sign"):
        cartpole_plant(PendulumParams(input_sign=1.0))


def test_linearize_at_new_params_leaves_the_live_model_alone():
    plant = arm_plant()
    before = plant.model.body_mass.copy()
    A1, B1 = plant.linearize(np.zeros(4), np.zeros(2))
    A2, B2 = plant.linearize(np.zeros(4), np.zeros(2),
                             params=type(plant.params)(m1=1.5, m2=1.5))
    np.testing.assert_array_equal(plant.model.body_mass, before)
    assert not np.allclose(B1, B2)


@pytest.mark.parametrize("name", ["pendulum", "arm"])
def test_monitor_true_models_follow_the_schedule(name):
    # The monitor's A_true/B_true before a scheduled change are the plant's linearization
    # with the *initial* parameters (a fresh plant that never saw the change), after it
    # with the new ones; with --init plant, V2(0) = V3(0) = 0.
    sc = with_init(get_scenario(name), "plant")
    (k_sw, change), = sc.schedule.items()
    tr = simulate(sc, make_plant(sc, "mujoco"), steps=k_sw + 5)
    ops, u_ops = sc.rules.operating_points(), sc.u_ops
    A0, B0 = make_plant(sc, "mujoco").linearize(ops, u_ops)
    after = sc.replace(params=dataclasses.replace(sc.params, **change))
    A1, B1 = make_plant(after, "mujoco").linearize(ops, u_ops)
    assert not np.allclose(B0, B1, rtol=1e-3)  # the change is visible in the models
    for k in (0, k_sw - 1):
        np.testing.assert_allclose(tr.A_true[k], A0, rtol=0, atol=1e-9)
        np.testing.assert_allclose(tr.B_true[k], B0, rtol=0, atol=1e-12)
    for k in (k_sw, k_sw + 4):
        np.testing.assert_allclose(tr.A_true[k], A1, rtol=0, atol=1e-9)
        np.testing.assert_allclose(tr.B_true[k], B1, rtol=0, atol=1e-12)
    assert tr.V2[0] < 1e-20 and tr.V3[0] < 1e-20


def test_mujoco_warning_ends_the_run_as_diverged():
    plant = cartpole_plant()
    plant.reset([0.1, 0.0])
    with pytest.raises(FloatingPointError, match="BADCTRL"):
        plant.step([1e14])  # above mjMAXVAL: MuJoCo zeroes the control
    light = cartpole_plant(PendulumParams(m=1e-6, M=1e-6))
    light.reset([0.1, 0.0])
    with pytest.raises(FloatingPointError, match="BADQACC"):
        light.step([1e9])  # qacc ~ 1e15: MuJoCo resets the state

    class Huge(PolePlacer):
        def gains(self, A, B):
            K, ok = super().gains(A, B)
            return K * 1e12, ok

    sc = get_scenario("pendulum")
    tr = simulate(sc, make_plant(sc, "mujoco"), placer=Huge(sc.poles, 1))
    assert tr.status == "diverged" and tr.diverged_step == 1
    assert [e["kind"] for e in tr.events][-2:] == ["plant_error", "diverged"]


def test_mujoco_warnings_go_to_logging_and_events_not_to_a_log_file(tmp_path, monkeypatch,
                                                                      caplog):
    monkeypatch.chdir(tmp_path)
    plant = cartpole_plant()
    plant.reset([0.1, 0.0])
    with caplog.at_level("WARNING", logger="mjfuzzy.mujoco"), \
            pytest.raises(FloatingPointError, match="huge value in CTRL"):
        plant.step([1e14])
    assert any("huge value in CTRL" in r.getMessage() for r in caplog.records)
    sc = get_scenario("pendulum")

    class Huge(PolePlacer):
        def gains(self, A, B):
            K, ok = super().gains(A, B)
            return K * 1e12, ok

    tr = simulate(sc, make_plant(sc, "mujoco"), placer=Huge(sc.poles, 1))
    err = [e for e in tr.events if e["kind"] == "plant_error"]
    assert len(err) == 1 and "MuJoCo warning mjWARN_BADCTRL" in err[0]["detail"] \
        and "huge value in CTRL" in err[0]["detail"]
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT


def test_a_library_that_took_mujocos_warning_handler_does_not_hide_its_texts(caplog):
    """Bug: importing dm_control's wrapper (user code, a test) put dm_control's handler in
    place of ours, and MuJoCo's own words no longer reached the run's events."""
    import dm_control.mujoco  # noqa: F401 - installs its own handler at import

    mujoco.set_mju_user_warning(lambda text: None)  # any other library's, as well
    plant = cartpole_plant()  # a plant puts ours back
    plant.reset([0.1, 0.0])
    with caplog.at_level("WARNING", logger="mjfuzzy.mujoco"), \
            pytest.raises(FloatingPointError, match="huge value in CTRL"):
        plant.step([1e14])


@pytest.mark.parametrize("name", ["pendulum", "arm"])
def test_paper_scenarios_on_mujoco(name):
    sc = get_scenario(name)
    tr = simulate(sc, make_plant(sc, "mujoco"))
    assert tr.status == "ok"
    assert tr.config["plant"]["name"].endswith("mujoco")
    if name == "pendulum":
        assert tr.metrics()["settle_step"] is not None and tr.metrics()["final_norm_x"] < 1e-9
    else:  # the same gravity residual as on the Euler model: a small bounded motion
        assert np.max(np.abs(tr.x[-200:, :2])) < 0.01  # near q = 0 (0.001 rad measured)
        assert 0.03 < np.sqrt(np.mean(tr.x[-200:, 2:] ** 2)) < 0.3  # 0.089 rad/s measured


def test_estimator_can_start_from_the_mjcf_jacobians():
    """--init plant: A_hat(0), B_hat(0) are the MJCF's Te-step Jacobians. Checked against
    central differences taken here by stepping MuJoCo directly (``mj_step`` on a fresh
    MjData, the substeps of one Te; neither the plant's rollout nor its state map), at
    the upright equilibrium (rule 1's operating point)."""
    sc = with_init(get_scenario("pendulum"), "plant")
    plant = make_plant(sc, "mujoco")
    tr = simulate(sc, plant, steps=5)
    m = plant.model_for(sc.params)
    d = mujoco.MjData(m)
    hinge = m.joint("pole_hinge")

    def te_step(x, u):  # x = (hinge angle, hinge rate), cart at rest at 0
        mujoco.mj_resetData(m, d)
        d.qpos[hinge.qposadr[0]], d.qvel[hinge.dofadr[0]] = x
        d.ctrl[0] = u
        mujoco.mj_step(m, d, plant.substeps)
        return np.array([d.qpos[hinge.qposadr[0]], d.qvel[hinge.dofadr[0]]])
    h = 1e-6
    A = np.stack([(te_step(h * e, 0.0) - te_step(-h * e, 0.0)) / (2 * h)
                  for e in np.eye(2)], axis=1)
    B = ((te_step(np.zeros(2), h) - te_step(np.zeros(2), -h)) / (2 * h))[:, None]
    np.testing.assert_allclose(tr.A_hat[0, 0], A, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(tr.B_hat[0, 0], B, rtol=1e-6, atol=1e-12)
    assert not np.allclose(tr.A_hat[0, 0], [[1.0, 0.01], [0.1709, 1.0]])  # not the printed A_1


def test_bring_your_own_mjcf_dm_control_cartpole():
    # another package's cart-pole: RK4 at 0.01 s (one substep), gear 10, ctrlrange +-1
    spec = PlantSpec(DMC_CARTPOLE, (JointMap("hinge_1"),), ("slide",), 0.01,
                     masses={"m": "pole_1", "M": "cart"})
    plant = mjcf_plant(spec)
    assert plant.substeps == 1 and plant.params.m == pytest.approx(0.1)
    sc = adapt_scenario(get_scenario("pendulum").replace(x0=(0.02, 0.0)), plant)
    tr = simulate(sc, plant, steps=120)
    assert tr.status == "ok" and tr.metrics()["settle_step"] is not None
    # the command is clipped to the model's own ctrlrange (+-1), so the estimator learns
    # from what MuJoCo applies
    assert np.max(np.abs(tr.u)) == 1.0 and np.array_equal(tr.u, tr.u_applied)
    assert tr.config["plant_input_limits"] == [[-1.0, 1.0]]
    # the scheduled mass change reached the foreign model as the paper's ratio (m: 2 -> 4
    # kg doubles dm_control's 0.1 kg pole), with its inertia scaled alike
    pole = plant.model.body("pole_1").id
    assert plant.params.m == pytest.approx(0.2)
    assert plant.model.body_mass[pole] == pytest.approx(0.2)
    fresh = mjcf_plant(spec)
    np.testing.assert_allclose(plant.model.body_inertia[pole],
                               2.0 * fresh.model.body_inertia[pole])
    # --schedule-mode absolute imposes the paper's 4 kg instead
    plant = mjcf_plant(spec)
    sc = adapt_scenario(get_scenario("pendulum").replace(x0=(0.02, 0.0)), plant,
                        schedule_mode="absolute")
    assert sc.schedule == {20: {"m": 4.0, "M": 11.0}}
    with pytest.raises(ConfigError, match="--schedule-mode"):
        adapt_scenario(get_scenario("pendulum"), plant, schedule_mode="scaled")


def test_byo_bad_inputs(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        load_model(tmp_path / "missing.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco>\n<worldbody>\n<body>\n</worldbody></mujoco>")
    with pytest.raises(ModelError, match="bad.xml.*[Ll]ine"):
        load_model(bad)
    with pytest.raises(UnknownNameError, match="joints: \\['slider', 'hinge_1'\\]"):
        mjcf_plant(PlantSpec(DMC_CARTPOLE, (JointMap("nope"),), ("slide",)))
    with pytest.raises(UnknownNameError, match="actuators"):
        mjcf_plant(PlantSpec(DMC_CARTPOLE, (JointMap("hinge_1"),), ("nope",)))
    with pytest.raises(ConfigError, match="substeps"):
        PlantSpec(DMC_CARTPOLE, (JointMap("hinge_1"),), ("slide",), substeps=0)
    with pytest.raises(ConfigError, match="whole multiple"):
        mjcf_plant(PlantSpec(DMC_CARTPOLE, (JointMap("hinge_1"),), ("slide",), dt=0.015))
    plant = mjcf_plant(PlantSpec(DMC_CARTPOLE, (JointMap("hinge_1"),), ("slide",)))
    with pytest.raises(ConfigError, match="needs 4 states"):
        adapt_scenario(get_scenario("arm"), plant)
    with pytest.raises(ConfigError, match="--mass"):
        adapt_scenario(get_scenario("pendulum"), plant)
    with pytest.raises(ConfigError, match="NAME"):
        parse_joint_maps("a:b:c")


def test_plant_spec_file(tmp_path):
    f = tmp_path / "spec.json"
    f.write_text(json.dumps({"xml": str(DMC_CARTPOLE), "joints": [{"name": "hinge_1"}],
                             "actuators": ["slide"], "integrator": "Euler", "substeps": 4}))
    spec = parse_spec_file(f)
    plant = mjcf_plant(spec)
    assert plant.substeps == 4 and plant.model.opt.timestep == pytest.approx(0.0025)
    assert plant.describe()["integrator"] == "mjINT_EULER"
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(ConfigError, match="JSON"):
        parse_spec_file(tmp_path / "broken.json")


def test_mjspec_variants_follow_the_parameters():
    from mjfuzzy.plants import ArmParams
    from mjfuzzy.plants.mujoco_models import arm_variant, cartpole_variant

    m = cartpole_variant(PendulumParams(m=4.0, M=11.0, l=0.8))
    pole = m.body("pole").id
    assert m.body_mass[pole] == 4.0 and m.body_mass[m.body("cart").id] == 11.0
    np.testing.assert_allclose(m.body_ipos[pole], [0, 0, 0.8])
    np.testing.assert_allclose(m.body_inertia[pole][:2], 4.0 * 1.6**2 / 12)
    assert m.geom_size[m.geom("pole_rod").id][1] == pytest.approx(0.8)  # half length = l
    a = arm_variant(ArmParams(L1=1.3, L2=0.7, g=3.0), scene=True)
    np.testing.assert_allclose(a.body_pos[a.body("link2").id], [1.3, 0, 0])
    np.testing.assert_allclose(a.site_pos[a.site("tip").id], [0.7, 0, 0])
    assert a.opt.gravity[2] == -3.0 and a.ncam >= 1
    # the plant built from a variant has the same dynamics as the analytic model
    plant = cartpole_plant(PendulumParams(m=4.0, M=11.0, l=0.8))
    from mjfuzzy.plants.fidelity import mujoco_terms
    from mjfuzzy.plants.pendulum import pendulum_accel

    _, _, qacc = mujoco_terms(plant.model, [0.0, 0.3], [0.0, -0.5], ctrl=[7.0])
    assert qacc[1] == pytest.approx(pendulum_accel(0.3, -0.5, 7.0, plant.params), abs=1e-9)


def test_set_params_scales_the_pole_inertia_with_its_mass():
    """A uniform rod of mass m and length 2l: m (2l)^2 / 12 about its centre, by hand."""
    plant = cartpole_plant()
    pole = plant.model.body("pole").id
    np.testing.assert_allclose(plant.model.body_inertia[pole][:2], 2.0 * 1.0**2 / 12)
    plant.set_params(m=4.0, l=0.8)
    np.testing.assert_allclose(plant.model.body_inertia[pole][:2], 4.0 * 1.6**2 / 12)
    np.testing.assert_allclose(plant.model.body_ipos[pole], [0.0, 0.0, 0.8])
    # and the copy the monitor linearizes for other parameters carries its own
    other = plant.model_for(dataclasses.replace(plant.params, m=1.0, l=0.5))
    np.testing.assert_allclose(other.body_inertia[pole][:2], 1.0 * 1.0**2 / 12)


@pytest.mark.parametrize("raw, msg", [
    ({"xml": "x.xml", "joints": ["hinge_1"], "actuators": ["slide"], "te": 0.02},
     "unknown key(s) ['te']"),
    ({"xml": "x.xml", "joints": ["hinge_1"], "actuators": ["slide"], "mass": {"m": "p"}},
     "unknown key(s) ['mass']"),
    ({"xml": "x.xml", "joints": "hinge_1", "actuators": ["slide"]}, "joints must be a list"),
    ({"xml": "x.xml", "joints": ["hinge_1"], "actuators": "slide"}, "actuators must be a list"),
    ({"xml": "x.xml", "joints": ["hinge_1", "hinge_1"], "actuators": ["slide"]},
     "repeated: ['hinge_1']"),
    ({"xml": "x.xml", "joints": ["hinge_1"], "actuators": ["slide", "slide"]},
     "repeated: ['slide']"),
    ({"xml": "x.xml", "joints": ["hinge_1"], "actuators": ["slide"],
      "masses": {"m": "pole_1", "M": "pole_1"}}, "same body ['pole_1']"),
    ({"xml": "x.xml", "joints": ["hinge_1"], "actuators": ["slide"], "masses": ["pole_1"]},
     "masses must map"),
])
def test_strict_plant_specs(raw, msg, tmp_path):
    from mjfuzzy.plants.mjcf import parse_spec_file

    p = tmp_path / "spec.json"
    p.write_text(json.dumps(raw))
    with pytest.raises(ConfigError) as err:
        parse_spec_file(p)
    assert msg in str(err.value)


def test_unnamed_actuators_by_index():
    from mjfuzzy.plants.mjcf import actuator_indices

    m = cartpole_plant().model
    assert actuator_indices(m, ["#0"]).tolist() == [0]
    assert actuator_indices(m, ["cart_force"]).tolist() == [0]
    with pytest.raises(UnknownNameError, match="#0 to #0"):
        actuator_indices(m, ["#1"])
    with pytest.raises(ConfigError, match="twice"):
        actuator_indices(m, ["#0", "cart_force"])
    with pytest.raises(ConfigError, match="#K"):
        actuator_indices(m, ["#x"])
    # a spec by index drives the same actuator as by name
    from mjfuzzy.plants.assets import model_path

    by_index = mjcf_plant(PlantSpec(model_path("cartpole"), (JointMap("pole_hinge"),), ("#0",),
                                    masses={"m": "pole"}))
    by_name = mjcf_plant(PlantSpec(model_path("cartpole"), (JointMap("pole_hinge"),),
                                   ("cart_force",), masses={"m": "pole"}))
    by_index.reset(np.array([0.1, 0.0]))
    by_name.reset(np.array([0.1, 0.0]))
    np.testing.assert_array_equal(by_index.step(np.array([3.0])), by_name.step(np.array([3.0])))


def test_a_joint_reaching_its_range_is_status_limit_and_excursions_are_recorded(tmp_path):
    """dm_control's cart-pole from 0.3 rad: the cart, which is not in the state, travels
    1.74 m; with its rail narrowed to +-1.5 m it reaches the end, and the status says so."""
    import shutil

    from mjfuzzy.loop.results import describe_outcome

    xml = DMC_CARTPOLE.read_text().replace('range="-1.8 1.8"', 'range="-1.5 1.5"')
    assert 'range="-1.5 1.5"' in xml
    shutil.copytree(DMC_CARTPOLE.parent / "common", tmp_path / "common")
    narrow = tmp_path / "cartpole.xml"
    narrow.write_text(xml)
    plant = mjcf_plant(PlantSpec(narrow, (JointMap("hinge_1"),), ("slide",), 0.01))
    sc = adapt_scenario(get_scenario("pendulum").replace(x0=(0.3, 0.0)), plant,
                        keep_schedule=False)
    tr = simulate(sc, plant)
    m = tr.metrics()
    assert tr.status == "limit" and m["status"] == "limit" and m["outcome"] != "diverged"
    hits = [e for e in tr.events if e["kind"] == "joint_limit"]
    assert hits and "slider" in hits[0]["detail"]
    cart = tr.qpos[:, plant.model.joint("slider").qposadr[0]]
    assert np.abs(cart[hits[0]["k"]]) >= 1.5 * (1 - 2e-3)  # at the end of the rail then
    assert np.all(np.abs(cart[:hits[0]["k"]]) < 1.5 * (1 - 1e-3))  # and not before
    exc = m["unmapped_excursion"]
    assert exc == {"slider": pytest.approx(np.max(np.abs(cart - cart[0])))}
    assert describe_outcome(m).startswith("joint limit reached")
    # the full rail: the same run stays inside (1.74 m) and settles
    full = simulate(sc, mjcf_plant(PlantSpec(DMC_CARTPOLE, (JointMap("hinge_1"),),
                                             ("slide",), 0.01)))
    assert full.metrics()["status"] == "settled"
