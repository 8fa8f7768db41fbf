"""Equality constraints (MuJoCo's joint, connect and weld couplings): the joints outside
the state are put where the constraints hold, ``init`` leaves the joints a constraint
pins out of the state and says why, and ``check`` refuses a point the chain cannot
reach, with its residual.

Catches: a closed chain reset with its passive joints at qpos0 (the constraint's residual
then acts as a spring: a gripper's "holding force" of thousands of N m), a twin finger
slaved by an equality put in the state, a four-bar's rocker called "a separate body",
velocities left inconsistent with the constraint, a batch whose episodes start off the
constraint, and a violated constraint that checks clean.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from mjfuzzy.cli import main
from mjfuzzy.onboard.init_file import scenario_text
from mjfuzzy.onboard.operating_checks import constraint_findings
from mjfuzzy.onboard.preflight import Finding
from mjfuzzy.plants.batch import MujocoBatch
from mjfuzzy.plants.constraints import equality_residual, movable_joints, pinned_joints
from mjfuzzy.plants.mjcf import JointMap, PlantSpec
from mjfuzzy.plants.mujoco_plant import MujocoPlant

ROBOTS = Path(__file__).resolve().parent / "robots"
FOUR_BAR, TWIN = ROBOTS / "four_bar.xml", ROBOTS / "twin_fingers.xml"


def _four_bar():
    return MujocoPlant(PlantSpec(FOUR_BAR, (JointMap("crank"),), ("drive",), 0.01))


@pytest.mark.parametrize("theta,omega", [(0.0, 0.0), (0.4, 0.0), (-0.9, 1.5), (2.0, -3.0),
                                         (3.0, 0.5)])
def test_a_four_bar_starts_closed_in_position_and_velocity(theta, omega):
    """The linkage is a parallelogram (crank = rocker = 0.2 m, coupler = ground = 0.4 m):
    by hand, the coupler turns by -theta and the rocker by theta, at -omega and omega; far
    from the reference pose too (the chain stays on its branch: no crossed assembly)."""
    plant = _four_bar()
    plant.reset(np.array([theta, omega]))
    d, m = plant.data, plant.model
    q = {n: d.qpos[m.jnt_qposadr[m.joint(n).id]] for n in ("crank", "coupler", "rocker")}
    v = {n: d.qvel[m.jnt_dofadr[m.joint(n).id]] for n in ("crank", "coupler", "rocker")}
    assert q["crank"] == theta
    assert q["coupler"] == pytest.approx(-theta, abs=1e-9)
    assert q["rocker"] == pytest.approx(theta, abs=1e-9)
    assert v["coupler"] == pytest.approx(-omega, abs=1e-5)
    assert v["rocker"] == pytest.approx(omega, abs=1e-5)
    assert np.max(np.abs(equality_residual(m, d))) < 1e-10


def test_a_batch_starts_every_episode_closed():
    plant = _four_bar()
    X0 = np.array([[0.1, 0.0], [-0.3, 0.0], [0.7, 0.0]])
    batch = MujocoBatch(plant, [plant.params] * 3)
    batch.reset(X0)
    m = plant.model
    coupler = m.jnt_qposadr[m.joint("coupler").id]
    np.testing.assert_allclose(batch._qpos[:, coupler], -X0[:, 0], atol=1e-9)


def test_which_joints_a_constraint_pins_and_a_model_without_any():
    m = mujoco.MjModel.from_xml_path(str(FOUR_BAR))
    pinned = {m.joint(j).name: why for j, why in pinned_joints(m).items()}
    assert set(pinned) == {"coupler", "rocker"}  # the connect takes 2 of the loop's 3 dofs
    assert "in the loop the equality 'connect loop' closes" in pinned["rocker"]
    sites = mujoco.MjModel.from_xml_path(str(ROBOTS / "four_bar_sites.xml"))
    assert {sites.joint(j).name for j in pinned_joints(sites)} == {"coupler", "rocker"}
    five = mujoco.MjModel.from_xml_path(str(ROBOTS / "five_bar.xml"))
    crank = five.joint("crank").id
    assert {five.joint(j).name for j in pinned_joints(five, keep=[crank])} == {"c2", "rocker"}
    t = mujoco.MjModel.from_xml_path(str(TWIN))
    assert {t.joint(j).name for j in pinned_joints(t)} == {"right"}
    plain = mujoco.MjModel.from_xml_path(str(ROBOTS / "arm2_servo.xml"))
    assert movable_joints(plain, [0]).size == 0 and pinned_joints(plain) == {}


def test_init_leaves_the_slaved_finger_out_and_the_gripper_settles(tmp_path, capsys):
    text = scenario_text(TWIN)
    line = next(ln for ln in text.splitlines() if ln.startswith("#   right "))
    assert "left out of the state: slaved to joint 'left' by the equality 'joint twin'" in line
    assert 'joint = "right"' not in text.split("[[inputs]]")[0].split("# Actuators")[-1]
    out = tmp_path / "g.toml"
    out.write_text(text)
    assert main(["check", str(out)]) == 0
    assert "ok: 0 error(s)" in capsys.readouterr().out
    assert main(["run", str(out), "--no-figures", "--out", str(tmp_path / "run")]) == 0
    assert "settled at k=" in capsys.readouterr().out
    qpos = np.load(tmp_path / "run" / "trajectory.npz")["qpos"]
    m = mujoco.MjModel.from_xml_path(str(TWIN))
    left, right = (m.jnt_qposadr[m.joint(n).id] for n in ("left", "right"))
    assert qpos[0, right] == pytest.approx(qpos[0, left], abs=1e-12)  # closed from the start
    assert np.max(np.abs(qpos[:, right] - qpos[:, left])) < 1e-3  # and by the physics after


def test_init_runs_a_four_bar_from_its_crank(tmp_path, capsys):
    text = scenario_text(FOUR_BAR)
    for joint in ("coupler", "rocker"):
        line = next(ln for ln in text.splitlines() if ln.startswith(f"#   {joint} "))
        assert "in the loop the equality 'connect loop' closes" in line
    out = tmp_path / "f.toml"
    out.write_text(text)
    assert main(["check", str(out)]) == 0
    said = capsys.readouterr().out
    assert "equality constraint(s) (connect loop) hold at x0 and every operating point" in said
    assert main(["run", str(out), "--no-figures", "--out", str(tmp_path / "run")]) == 0
    assert "settled at k=" in capsys.readouterr().out


def test_a_point_the_chain_cannot_close_is_an_error_with_its_residual():
    plant = MujocoPlant(PlantSpec(TWIN, (JointMap("left"), JointMap("right")), ("squeeze",),
                                  0.01))
    sc = SimpleNamespace(x0=[0.01, 0.0, 0.0, 0.0], x_ops=np.zeros((1, 4)))
    found = constraint_findings(sc, plant, Finding)
    assert [f.level for f in found] == ["error"]
    assert "at x0 the equality 'joint twin' is violated by 0.01 (m or rad)" in found[0].text


def test_a_five_bar_keeps_its_second_degree_of_freedom_in_the_state():
    """Bug: every hinge of a loop was pinned, whatever the loop's degrees of freedom: a
    five-bar's second one went uncontrolled (its rocker drifted to 3.44 rad). (init's
    draft on the five-bar is slow today: its balancing of the passive c1 projects the
    loop at every trial pose; the state choice is tested here.)"""
    from mjfuzzy.onboard.init_state import closed_joints
    from mjfuzzy.plants.inventory import state_joints

    model = mujoco.MjModel.from_xml_path(str(ROBOTS / "five_bar.xml"))
    joints, acts = state_joints(model)
    closed = closed_joints(model, acts)
    assert set(closed) == {"c2", "rocker"}
    assert {j.label for j in joints} - set(closed) == {"crank", "c1"}


def test_a_loop_closed_between_sites_is_traced_too(tmp_path, capsys):
    text = scenario_text(ROBOTS / "four_bar_sites.xml")
    out = tmp_path / "s.toml"
    out.write_text(text)
    assert main(["check", str(out)]) == 0
    assert "ok: 0 error(s)" in capsys.readouterr().out
