"""``mjfuzzy check``'s warnings on what the local models leave out near the rules
(:mod:`mjfuzzy.onboard.operating_checks`): a frictionloss the linear law cannot break inside
the settle band, and contacts at a rule's operating point.

The references are by hand: the force on the hinge of ``robots/hinge_friction.xml`` is
``band x gear x (|K_1| + |K_2|)`` with the gear (4) read off the file and the gain K
placed by scipy (for one input the gain that places two poles is unique), not by the
code under test; the contact cases are boxes placed so that their distance is known
exactly (0, inside the margin, in the gap beyond it, clear).
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import place_poles

from mjfuzzy.onboard.operating_checks import contact_findings, contacts_at, law_force_maps, stalls
from mjfuzzy.onboard.preflight import preflight
from mjfuzzy.scenario.nominal import with_nominal
from mjfuzzy.scenario.reader import load_scenario_file
from mjfuzzy.scenario.registry import make_plant

ROBOTS = Path(__file__).parent / "robots"
CLI = [sys.executable, "-m", "mjfuzzy.cli"]
GEAR = 4.0  # the gear of "drive" in robots/hinge_friction.xml
LOSS = 0.5  # its hinge's frictionloss

SCENARIO = """\
name = "{name}"
dt = 0.01
steps = {steps}
x0 = {x0}
settle = {settle}

[plant]
xml = "{xml}"

[linearize]
frictionloss = "{frictionloss}"

[[states]]
joint = "{joint}"
sign = {sign}
bound = 3

[[inputs]]
actuator = "{actuator}"

[membership]
everywhere = {{ type = "gaussian", center = 0.0, sigma = 1e3 }}

[[premises]]
state = "{joint}"
sets = [{{ name = "all", mf = "everywhere" }}]

[layouts.origin]
rules = [["all"]]
poles = [0.939101, 0.936156]
"""


def _variant(tmp_path, src, *pairs) -> Path:
    """A copy of ``robots/SRC`` with each ``(old, new)`` replaced (each must occur)."""
    text = (ROBOTS / src).read_text()
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"{src[:-4]}_{abs(hash(pairs)) % 10**8}.xml"
    path.write_text(text)
    return path


def _scenario(tmp_path, xml, joint="hinge", actuator="drive", x0=(0.1, 0.0),
              settle='{ tol = 0.02, norm = "max", scale = "x0", hold = 10 }', sign=1,
              frictionloss="exclude", steps=500) -> Path:
    path = tmp_path / f"{Path(xml).stem}.toml"
    path.write_text(SCENARIO.format(name=Path(xml).stem, xml=Path(xml).as_posix(),
                                    joint=joint, actuator=actuator, x0=list(x0),
                                    settle=settle, sign=sign, frictionloss=frictionloss,
                                    steps=steps), encoding="utf-8")
    return path


def _ready(path):
    sc = load_scenario_file(path)
    plant = make_plant(sc, "mjcf")
    return with_nominal(sc, plant), plant


def _gain(sc) -> np.ndarray:
    """The rule's gain (1, 2), placed by scipy on the scenario's A0, B0."""
    return place_poles(sc.A0[0], sc.B0[0], np.asarray(sc.poles[0])).gain_matrix


def _warnings(findings, topic):
    return [f for f in findings if f.topic == topic and f.level == "warning"]


def _cli(*args, cwd):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, cwd=cwd)


# ----------------------------------------------------------------------------- stiction

def test_the_law_s_force_in_the_band_and_the_stall_offset_match_the_hand_values(tmp_path):
    sc, plant = _ready(_scenario(tmp_path, ROBOTS / "hinge_friction.xml"))
    K = _gain(sc)[0]
    band = 0.02 * 0.1  # tol x max |x0|
    force = band * GEAR * (abs(K[0]) + abs(K[1]))  # gain 1: gear x u on the hinge
    offset = LOSS / (GEAR * abs(K[0]))
    (s,) = stalls(sc, plant)
    assert s.joint == "hinge" and s.frictionloss == LOSS and s.band == pytest.approx(band)
    assert s.force == pytest.approx(force, rel=1e-6)
    assert s.offset == pytest.approx(offset, rel=1e-6)
    (w,) = _warnings(preflight(sc, plant), "frictionloss")
    assert w.text.startswith(f"joint 'hinge': frictionloss 0.5 N m exceeds the {force:.3g} "
                             f"N m the linear law applies inside the settle band "
                             f"(|x|_max <= {band:.3g}")
    assert f"up to {offset:.3g} rad from the target" in w.text
    assert "stiction the local models leave out" in w.text and not w.refuse


def test_the_warning_holds_just_above_the_law_s_force_and_not_just_below(tmp_path):
    sc, plant = _ready(_scenario(tmp_path, ROBOTS / "hinge_friction.xml"))
    K = _gain(sc)[0]
    force = 0.02 * 0.1 * GEAR * (abs(K[0]) + abs(K[1]))
    for ratio, warned in ((1.1, True), (0.9, False)):
        xml = _variant(tmp_path, "hinge_friction.xml",
                       ('frictionloss="0.5"', f'frictionloss="{float(ratio * force)!r}"'))
        sc2, plant2 = _ready(_scenario(tmp_path, xml))
        assert bool(_warnings(preflight(sc2, plant2), "frictionloss")) is warned, ratio


def test_the_2_norm_band_takes_the_euclidean_norm_of_the_force_row(tmp_path):
    # the largest |w . x| over |x|_2 <= band is band |w|_2 (over the box: band |w|_1)
    sc, plant = _ready(_scenario(tmp_path, ROBOTS / "hinge_friction.xml",
                                 settle='{ tol = 0.02, norm = 2 }'))
    K = _gain(sc)[0]
    (s,) = stalls(sc, plant)
    assert s.force == pytest.approx(0.02 * 0.1 * GEAR * np.hypot(K[0], K[1]), rel=1e-6)


def test_no_frictionloss_no_warning(tmp_path):
    xml = _variant(tmp_path, "hinge_friction.xml", ('frictionloss="0.5"', 'frictionloss="0"'))
    sc, plant = _ready(_scenario(tmp_path, xml))
    assert stalls(sc, plant) == []
    assert not [f for f in preflight(sc, plant) if f.topic == "frictionloss"]


def test_a_position_servo_s_force_counts_its_gain_and_its_stiffness(tmp_path):
    # force = kp (u - gear q) - kv gear qdot on the actuator, gear x that on the hinge,
    # with u = -K x: W = -[kp gear^2 + gear kp K_1, kv gear^2 + gear kp K_2]
    kp, kv, gear = 3.0, 0.5, 2.0
    xml = _variant(tmp_path, "hinge_friction.xml",
                   ('<motor name="drive" joint="hinge" gear="4" ctrlrange="-10 10"/>',
                    f'<position name="drive" joint="hinge" gear="{gear}" kp="{kp}" '
                    f'kv="{kv}"/>'))
    sc, plant = _ready(_scenario(tmp_path, xml))
    K = _gain(sc)[0]
    W = law_force_maps(sc, plant)
    want = -np.array([kp * gear**2 + gear * kp * K[0], kv * gear**2 + gear * kp * K[1]])
    np.testing.assert_allclose(W[0, 0], want, rtol=1e-9)


def test_a_frictionloss_scenario_checks_with_exit_0_and_runs(tmp_path):
    path = _scenario(tmp_path, ROBOTS / "hinge_friction.xml", steps=60)
    r = _cli("check", str(path), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "warning frictionloss: joint 'hinge': frictionloss 0.5 N m exceeds" in r.stdout
    assert "ok: 0 error(s), 1 warning(s)" in r.stdout
    r = _cli("run", str(path), "--out", str(tmp_path / "out"), "--no-figures", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out" / "summary.json").is_file()


# ----------------------------------------------------------------------------- contacts

def test_a_box_resting_on_the_plane_at_the_operating_point_is_a_contact(tmp_path):
    path = _scenario(tmp_path, ROBOTS / "box_on_plane.xml", joint="lift", actuator="push",
                     x0=(0.05, 0.0))
    r = _cli("check", str(path), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    line = [t for t in r.stdout.splitlines() if "rule 1's operating point" in t]
    assert line == ["  warning contacts: at rule 1's operating point 1 geom pair(s) touch, "
                    "active or within their margin: 'floor'/'box' (distance 0): the local "
                    "models leave the contact out ([linearize] contacts = 'exclude') while "
                    "the true plant's contact makes and breaks as the state moves; expected "
                    "of a robot standing on the ground, otherwise move the point off the "
                    "contact"]
    lifted = _variant(tmp_path, "box_on_plane.xml", ('pos="0 0 0.25"', 'pos="0 0 0.5"'))
    sc, plant = _ready(_scenario(tmp_path, lifted, joint="lift", actuator="push",
                                 x0=(0.05, 0.0)))
    assert not _warnings(preflight(sc, plant), "contacts")


@pytest.mark.parametrize("sign", [1, -1])
def test_the_contact_is_looked_for_at_each_rule_s_operating_point(tmp_path, sign):
    # lifted by 0.25 m at qpos 0: clear at the origin, resting (distance 0) at qpos -0.25
    lifted = _variant(tmp_path, "box_on_plane.xml", ('pos="0 0 0.25"', 'pos="0 0 0.5"'))
    sc, plant = _ready(_scenario(tmp_path, lifted, joint="lift", actuator="push",
                                 x0=(0.05, 0.0), sign=sign))
    assert contacts_at(plant, [0.0, 0.0]) == {}
    down = [-0.25 * sign, 0.0]  # x = sign (qpos - offset)
    assert contacts_at(plant, down) == {("'floor'", "'box'"): 0.0}
    sc = dataclasses.replace(sc, ops_x=np.array([[0.0, 0.0], down, [0.1 * sign, 0.0], down]))
    (w,) = contact_findings(sc, plant, _Finding)
    assert w.text.startswith("at the operating points of rules [2, 4] 1 geom pair(s) touch")


def test_parts_that_just_touch_are_found_where_the_convex_collider_drops_them(tmp_path):
    # a cylinder standing on a box: at distance 0 and margin 0 MuJoCo's convex collider
    # gives no contact (a box on a plane it does give); the margin's raise finds it
    xml = _variant(tmp_path, "box_on_plane.xml",
                   ('<geom name="floor" type="plane" size="2 2 0.1"/>',
                    '<geom name="table" type="box" size="1 1 0.25" pos="0 0 -0.25"/>'),
                   ('<geom name="box" type="box" size="0.25 0.25 0.25" mass="1"/>',
                    '<geom name="can" type="cylinder" size="0.25 0.25" mass="1"/>'))
    sc, plant = _ready(_scenario(tmp_path, xml, joint="lift", actuator="push",
                                 x0=(0.05, 0.0)))
    assert contacts_at(plant, [0.0, 0.0]) == {("'can'", "'table'"): 0.0}
    assert _warnings(preflight(sc, plant), "contacts")


def test_a_contact_within_its_margin_counts_and_one_in_the_gap_beyond_does_not(tmp_path):
    # margin 0.02 + 0 = 0.02; gap 0.03: MuJoCo reports pairs up to 0.05 m apart, those
    # beyond the margin as inactive (exclude = 1), which are not a contact
    xml = _variant(tmp_path, "box_on_plane.xml",
                   ('<geom name="floor" type="plane" size="2 2 0.1"/>',
                    '<geom name="floor" type="plane" size="2 2 0.1" margin="0.02" '
                    'gap="0.03"/>'))
    sc, plant = _ready(_scenario(tmp_path, xml, joint="lift", actuator="push",
                                 x0=(0.05, 0.0)))
    found = contacts_at(plant, [0.015, 0.0])
    assert list(found) == [("'floor'", "'box'")]
    assert found[("'floor'", "'box'")] == pytest.approx(0.015, abs=1e-9)
    assert contacts_at(plant, [0.03, 0.0]) == {}


def test_an_unnamed_geom_is_named_by_its_body(tmp_path):
    xml = _variant(tmp_path, "box_on_plane.xml", ('<geom name="box" ', '<geom '))
    sc, plant = _ready(_scenario(tmp_path, xml, joint="lift", actuator="push",
                                 x0=(0.05, 0.0)))
    assert contacts_at(plant, [0.0, 0.0]) == {("'floor'", "body 'box'"): 0.0}


@dataclasses.dataclass(frozen=True)
class _Finding:
    level: str
    topic: str
    text: str
