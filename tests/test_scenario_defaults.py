"""Scenario-file and sweep values off the shipped path: the defaults of every omitted
optional key, a schedule without an explicit mode, a joint read with sign -1, and a
model-field scale other than 1 (each against the model itself or a hand computation)."""

from __future__ import annotations

import dm_control
import mujoco
import numpy as np
import pytest

from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.studies.sweep.cell import build_cell
from mjfuzzy.studies.sweep.run import axes_meta
from mjfuzzy.studies.sweep.spec import resolve

SUITE = f"{dm_control.__path__[0]}/suite"

MINIMAL = """
name = "minimal"
[plant]
xml = "{xml}"
substeps = 1
{masses}
[[states]]
joint = "hinge"
{state}
[[inputs]]
actuator = "torque"
[membership]
g = {{ type = "gaussian", center = 0.0, sigma = 1.0 }}
[[premises]]
state = "hinge"
sets = [{{ name = "zero", mf = "g", center = 0.0 }}]
[layouts.one]
rules = [["zero"]]
poles = [0.9, 0.8]
{extra}
"""


def _file(tmp_path, masses="", state="", extra=""):
    path = tmp_path / "minimal.toml"
    path.write_text(MINIMAL.format(xml=f"{SUITE}/pendulum.xml", masses=masses, state=state,
                                   extra=extra))
    return get_scenario(str(path))


def test_every_omitted_key_takes_its_documented_default(tmp_path):
    # catches: a default changed in the reader but not in docs/scenario-files.md
    sc = _file(tmp_path)
    assert (sc.dt, sc.steps, sc.delta, sc.x0) == (0.01, 500, 1.0, (0.0, 0.0))
    assert (sc.noise_std, sc.seed, sc.delay, sc.u_max, sc.u_limits) == (0.0, 0, 0, None, None)
    assert (sc.model, sc.eps_form, sc.dead_zone) == ("linear", "paper", 0.0)
    assert (sc.init, sc.A0, sc.schedule, sc.layout) == ("plant", None, {}, "one")
    assert (sc.controller, sc.estimates, sc.lqr_Q, sc.lqr_R) == ("adaptive", "nominal",
                                                                 None, None)
    assert sc.bounds is None  # the plant's own (none for this model)
    np.testing.assert_array_equal(sc.x_ops, [[0.0, 0.0]])
    np.testing.assert_array_equal(sc.u_ops, [[0.0]])


def test_a_schedule_without_a_mode_is_relative_on_an_xml_plant(tmp_path):
    # the bundled cart-pole's pole is 2 kg: "m = 3" without a mode means 3 x 2 kg
    # (catches: the default mode read as absolute for a model's own masses)
    from mjfuzzy.plants.assets import model_path

    text = MINIMAL.format(xml=model_path("cartpole"), masses='masses = { m = "pole" }',
                          state="", extra="[schedule]\nchange = [{ step = 5, m = 3.0 }]")
    text = text.replace('joint = "hinge"', 'joint = "pole_hinge"').replace(
        'state = "hinge"', 'state = "pole_hinge"').replace('"torque"', '"cart_force"')
    path = tmp_path / "cart.toml"
    path.write_text(text)
    sc = get_scenario(str(path))
    model = mujoco.MjModel.from_xml_path(str(model_path("cartpole")))
    own = float(model.body_mass[model.body("pole").id])
    assert own == 2.0 and sc.params.m == pytest.approx(own)
    assert sc.schedule == {5: {"m": pytest.approx(3.0 * own)}}


def test_a_schedule_without_a_mode_is_absolute_on_the_papers_models():
    # the paper's pendulum file gives its change (m = 4 kg) without a mode
    sc = get_scenario("pendulum")
    assert sc.schedule == {20: {"m": 4.0, "M": 11.0}}


def test_a_joint_with_sign_minus_one_and_an_offset(tmp_path):
    # x = sign (q - offset), and the plant writes q = offset + sign x (catches: a sign or
    # an offset dropped on the read or the write, against MuJoCo's own qpos)
    sc = _file(tmp_path, state="sign = -1\noffset = 0.25")
    plant = make_plant(sc, "mjcf")
    x = plant.reset(np.array([0.1, 0.5]))
    np.testing.assert_allclose(x, [0.1, 0.5])
    assert plant.data.qpos[0] == pytest.approx(0.25 - 0.1)
    assert plant.data.qvel[0] == pytest.approx(-0.5)
    # one step from the same physical state, read through the map and without it
    plain = make_plant(_file(tmp_path), "mjcf")
    plain.reset(np.array([0.15, -0.5]))
    np.testing.assert_allclose(plant.step(np.array([0.3])),
                               -(plain.step(np.array([0.3])) - [0.25, 0.0]), atol=1e-15)


def test_a_model_field_scale_other_than_one_multiplies_the_models_value():
    # catches: a scale read as an absolute value, or applied to another row
    spec = resolve({"scenario": "dmc_cartpole", "steps": 5, "seeds": 1,
                    "axes": {"actuator_gear:slide": {"scale": [0.5, 3.0]},
                             "dof_damping:hinge_1": {"scale": [7.0]}}})
    own = mujoco.MjModel.from_xml_path(f"{SUITE}/cartpole.xml")
    for g in (0.5, 3.0):
        _, proto = build_cell(spec.base, axes_meta(spec), {"actuator_gear:slide": g,
                                                          "dof_damping:hinge_1": 7.0})
        assert proto.model.actuator_gear[0, 0] == pytest.approx(g * own.actuator_gear[0, 0])
        dof = own.jnt_dofadr[own.joint("hinge_1").id]
        assert proto.model.dof_damping[dof] == pytest.approx(7.0 * own.dof_damping[dof])
        others = np.delete(proto.model.dof_damping, dof)
        np.testing.assert_array_equal(others, np.delete(own.dof_damping, dof))
