"""Unnamed joints, bodies and actuators round-trip: what ``mjfuzzy init`` writes for them
(``#K``, the K-th from 0), the scenario reader, the sweep's model-field axes and the error
lists accept and show.

Catches: a file ``init`` wrote that ``run`` cannot read back ("no joint named '#1'"), a
sweep axis on an unnamed actuator refused ("known: []"), and error lists that leave the
unnamed out.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import pytest

from mjfuzzy.cli import main
from mjfuzzy.errors import UnknownNameError
from mjfuzzy.plants.fields import resolve_field
from mjfuzzy.plants.mjcf import body_index, object_id, object_labels
from mjfuzzy.studies.sweep import resolve

ROBOT = Path(__file__).resolve().parent / "robots" / "unnamed_pole.xml"


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(ROBOT))


def test_init_writes_index_names_that_run_reads_back(tmp_path, capsys):
    out = tmp_path / "u.toml"
    assert main(["init", str(ROBOT), "--out", str(out)]) == 0
    text = out.read_text()
    assert 'joint = "#1"' in text  # the pole's unnamed hinge, in the state
    assert main(["run", str(out), "--no-figures", "--out", str(tmp_path / "run")]) == 0
    said = capsys.readouterr().out
    assert "settled at k=" in said, said


def test_every_kind_takes_its_index(model):
    assert object_labels(model, "joint") == ["cart", "#1"]
    assert object_labels(model, "body") == ["world", "#1", "#2"]
    assert object_labels(model, "actuator") == ["#0"]
    assert object_id(model, "joint", "#1") == 1 and body_index(model, "#2") == 2
    assert resolve_field(model, "actuator_gear:#0").row == 0
    assert resolve_field(model, "body_mass:#2").row == 2
    assert resolve_field(model, "dof_damping:#1").row == int(model.jnt_dofadr[1])


@pytest.mark.parametrize("text,says", [
    ("body_mass:#7", "the model has no body named '#7'"),
    ("body_mass:pole", "known: ['world', '#1', '#2'] (unnamed ones by index, #K)"),
    ("actuator_gear:motor", "known: ['#0']"),
])
def test_a_bad_name_lists_the_unnamed_by_index(model, text, says):
    with pytest.raises(UnknownNameError) as err:
        resolve_field(model, text)
    assert says in str(err.value)


def test_a_sweep_axis_names_an_unnamed_actuator(tmp_path):
    assert main(["init", str(ROBOT), "--out", str(tmp_path / "u.toml")]) == 0
    spec = resolve({"scenario": str(tmp_path / "u.toml"), "steps": 50, "seeds": 1,
                    "axes": {"actuator_gear:#0": {"scale": [0.5, 1.0]},
                             "body_mass:#2": [0.2, 0.4]}})
    assert [a.name for a in spec.axes] == ["actuator_gear:#0", "body_mass:#2"]


def test_an_index_past_the_end_says_how_many_there_are(model):
    with pytest.raises(UnknownNameError, match=r"no joint #5 in the model: it has 2 \(#0 to #1\)"):
        object_id(model, "joint", "#5")
