"""Keyframes: ``[plant] keyframe`` starts every episode from a ``<key>``'s pose, and
``mjfuzzy init --keyframe NAME`` takes the operating point from one (and lists the model's
keyframes in the file's header).

Catches: a keyframe read but not applied (the joints outside the state at qpos0), one
applied to the state joints over x0, a file without the key changed by another's, and
a keyframe the model lacks that runs anyway.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjfuzzy.cli import main
from mjfuzzy.errors import MjfuzzyError
from mjfuzzy.plants.mjcf import JointMap, PlantSpec
from mjfuzzy.plants.mujoco_plant import MujocoPlant

ROBOT = Path(__file__).resolve().parent / "robots" / "floating_base.xml"


def _plant(keyframe=None):
    return MujocoPlant(PlantSpec(ROBOT, (JointMap("arm"),), ("arm_motor",), 0.01,
                                 keyframe=keyframe))


def test_a_keyframe_is_where_the_joints_outside_the_state_start():
    model = mujoco.MjModel.from_xml_path(str(ROBOT))
    key = model.key_qpos[0]
    tail = int(model.jnt_qposadr[model.joint("tail").id])
    arm = int(model.jnt_qposadr[model.joint("arm").id])
    for keyframe in ("tail_out", "#0"):
        plant = _plant(keyframe)
        plant.reset(np.array([0.1, 0.0]))
        q = plant.data.qpos
        assert q[tail] == key[tail] == 0.5 and q[arm] == 0.1  # the state from x0
        np.testing.assert_array_equal(q[:7], key[:7])  # the base's pose
    plain = _plant()
    plain.reset(np.array([0.1, 0.0]))
    assert plain.data.qpos[tail] == 0.0  # no key: qpos0, as before


def test_a_keyframe_the_model_lacks_is_one_line():
    with pytest.raises(MjfuzzyError, match=r"no keyframe named 'home' in the model; "
                                           r"keyframes: \['tail_out'\]"):
        _plant("home")


def test_init_takes_the_operating_point_from_a_keyframe_and_the_run_starts_there(tmp_path,
                                                                               capsys):
    out = tmp_path / "k.toml"
    assert main(["init", str(ROBOT), "--keyframe", "tail_out", "--out", str(out)]) == 0
    text = out.read_text()
    assert "# Keyframes: tail_out; this file starts from 'tail_out'" in text
    assert 'keyframe = "tail_out"' in text
    assert "offset = 0.3" in text  # the arm's operating point: the key's qpos
    assert main(["run", str(out), "--plant", "mjcf", "--steps", "20", "--no-figures",
                 "--out", str(tmp_path / "run")]) == 0
    qpos = np.load(tmp_path / "run" / "trajectory.npz")["qpos"]
    model = mujoco.MjModel.from_xml_path(str(ROBOT))
    assert qpos[0, model.jnt_qposadr[model.joint("tail").id]] == 0.5
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["config"]["plant"]["spec"]["keyframe"] == "tail_out"
    plain = scenario = tmp_path / "p.toml"
    assert main(["init", str(ROBOT), "--out", str(plain)]) == 0
    scenario = plain.read_text()
    assert "keyframe =" not in scenario
    assert "(mjfuzzy init --keyframe NAME takes the operating point from one)" in scenario


def test_a_keyframe_in_a_file_that_the_model_lacks_is_refused(tmp_path, capsys):
    out = tmp_path / "k.toml"
    assert main(["init", str(ROBOT), "--keyframe", "tail_out", "--out", str(out)]) == 0
    out.write_text(out.read_text().replace('keyframe = "tail_out"', 'keyframe = "nope"'))
    capsys.readouterr()
    assert main(["check", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[plant] keyframe: no keyframe named 'nope'" in err[0], err


def test_a_keyframe_leaves_the_models_reference_pose_and_constants_alone():
    """Bug: the key was written into qpos0, from which MuJoCo measures joint equalities
    and (at mj_setConst) tendon and actuator lengths: a keyframe then moved a gripper's
    coupling. The plant writes the key's pose after each reset instead."""
    plain, keyed = _plant(), _plant("tail_out")
    np.testing.assert_array_equal(keyed.model.qpos0, plain.model.qpos0)
    keyed.set_params(**{f: getattr(keyed.params, f) for f in ()})  # (a no-op change)
    np.testing.assert_array_equal(keyed.model.actuator_length0, plain.model.actuator_length0)
