"""Onboarding figures against hand computations on small models (tests/robots/hand_*.xml):
the affine model's offsets, a forcerange-capped hold, init's Te, the operating point's
offset from a range's end, the start-in-range check with an offset and a sign, and the
share of the settle band below which ``check`` calls an unheld force negligible.

References are independent of the code under test: free fall under MuJoCo's Euler
integrator by hand, m g l, the multiple of the timestep nearest 0.01 s by brute force,
mid-range by hand, qpos = offset + sign x by hand, and the closed loop's steady offset
from hand-made A, B and Ackermann's formula. Each case sits next to the boundary it
guards, so that a plausible one-line bug moves it across.
"""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.loop.run_config import check_start, outside_ranges
from mjfuzzy.onboard.init_file import default_te, scenario_text
from mjfuzzy.onboard.init_state import range_offset
from mjfuzzy.onboard.preflight import NEGLIGIBLE, preflight
from mjfuzzy.plants.equilibrium import holding_input, is_held
from mjfuzzy.plants.inventory import joints_of
from mjfuzzy.plants.mjcf import JointMap, PlantSpec
from mjfuzzy.plants.mujoco_plant import MujocoPlant
from mjfuzzy.scenario.nominal import with_nominal
from mjfuzzy.scenario.reader import load_scenario_file
from mjfuzzy.scenario.registry import make_plant

ROBOTS = Path(__file__).parent / "robots"
G = 9.81


def _variant(tmp_path, src: str, name: str, *pairs) -> Path:
    """``tests/robots/SRC`` with each ``(old, new)`` replaced (each must be there), as
    ``tmp_path/NAME``."""
    text = (ROBOTS / src).read_text()
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text)
    return path


def _write(tmp_path, xml, name="s.toml", edit=None, **kw) -> Path:
    path = tmp_path / name
    text = scenario_text(xml, path, **kw)
    path.write_text(edit(text) if edit else text, encoding="utf-8")
    return path


def _ready(path):
    sc = load_scenario_file(path)
    plant = make_plant(sc, "mjcf")
    return with_nominal(sc, plant), plant


# ---------------------------------------------------- 1. the affine offsets, smooth map

def _free_fall(h: float, n: int) -> np.ndarray:
    """One Te = n h of free fall from rest under MuJoCo's (semi-implicit) Euler: v_k =
    -g h k, q_n = sum_k h v_k = -g h^2 n (n + 1) / 2."""
    return np.array([-G * h * h * n * (n + 1) / 2, -G * h * n])


def _without_hold(text: str) -> str:
    """init's affine file without ``[init] equilibrium = "hold"``: u_ops = 0, so the
    offsets are the map's own motion f(x_i, 0) - A_i x_i."""
    head, sep, _ = text.partition("\n[init]")
    assert sep and 'model = "affine"' in head
    return head + "\n"


def test_affine_offsets_come_from_the_smooth_map_not_the_frictional_one(tmp_path):
    """Catches: the affine model's offsets (``nominal_offset``, ``D0``) taken from the true
    plant's map (``plant.transition``) instead of the smooth one the local models come from
    (``local_map``: frictionloss left out), and ``local_offsets`` dropping ``A_i x_i`` at
    a rule away from the origin. The 2 kg block's frictionloss (30 N) beats its weight
    (19.62 N): the true plant barely creeps, the smooth one falls freely."""
    xml = ROBOTS / "hand_friction_slide.xml"
    path = _write(tmp_path, xml, rules=2, edit=_without_hold)
    sc, plant = _ready(path)
    assert sc.model == "affine" and not np.any(sc.u_ops)
    d = _free_fall(0.002, 5)  # hand: h = 0.002 s, 5 substeps of Te = 0.01 s
    assert np.allclose(sc.nominal_offset, d, rtol=1e-7, atol=1e-12)
    x_ops = np.asarray(sc.x_ops)
    assert len(x_ops) == 2 and np.any(x_ops[:, 0] != 0)  # a rule off the origin too
    # the block's fall is the same wherever it starts: every rule's offset is d
    assert np.allclose(sc.D0, np.broadcast_to(d, (2, 2)), rtol=1e-7, atol=1e-12)
    # the same from a second plant whose model has no frictionloss at all
    ref = mujoco.MjModel.from_xml_path(str(xml))
    ref.dof_frictionloss[:] = 0.0
    spec = PlantSpec(xml, (JointMap("z"),), ("push",), 0.01,
                     linearize={"frictionloss": "include"})
    free = MujocoPlant(spec, model=ref).transition(np.zeros(2), np.zeros(1))
    assert np.allclose(sc.nominal_offset, free, rtol=1e-9, atol=1e-12)
    # the model tells the two maps apart: the true one falls far less than d
    stuck = plant.transition(np.zeros(2), np.zeros(1))
    assert np.all(np.abs(stuck) < 0.2 * np.abs(d))


def test_hold_offsets_of_the_frictional_slide_are_its_weight(tmp_path):
    """Catches: the held affine model's offset not ``f(0, u0) - B u0`` at the holding input
    (e.g. ``B u0`` left out, or u0 taken as 0 in the offset while the rule holds u0): at
    the hold the block's weight m g = 19.62 N is carried by u0 and the offset is the free
    fall it cancels."""
    sc, _ = _ready(_write(tmp_path, ROBOTS / "hand_friction_slide.xml"))
    assert sc.equilibrium == "held"
    assert np.allclose(sc.u_ops, [[2 * G]], rtol=1e-9)  # hand: m g, motor of gear 1
    assert np.allclose(sc.origin_u, [2 * G], rtol=1e-9)
    d = _free_fall(0.002, 5)
    assert np.allclose(sc.nominal_offset, d, rtol=1e-7, atol=1e-12)
    assert np.allclose(sc.D0, [d], rtol=1e-7, atol=1e-12)


# ----------------------------------------------------------- 2. a forcerange-capped hold

MGL = 1.0 * G * 0.5  # the horizontal 1 kg mass 0.5 m out: 4.905 N m


def _hinge(xml) -> MujocoPlant:
    return MujocoPlant(PlantSpec(xml, (JointMap("hinge"),), ("drive",), 0.01))


def test_a_forcerange_below_m_g_l_leaves_the_difference_unheld():
    """Catches: the residual taken with the actuator's forcerange lifted (the hold then
    looks fine), or the cap compared in the wrong units (forcerange is the actuator's
    force, before its gear: the joint gets at most gear x 2 = 4 N m, not 2 N m): the
    holding input is m g l / gear = 2.4525 and 4.905 - 4 = 0.905 N m is left."""
    plant = _hinge(ROBOTS / "hand_capped_hinge.xml")
    eq = holding_input(plant, np.zeros(2))
    assert np.allclose(eq.needed, [MGL], rtol=1e-9)
    assert np.allclose(eq.u, [MGL / 2], rtol=1e-9)
    assert np.allclose(eq.residual, [MGL - 2 * 2], rtol=1e-9, atol=1e-12)
    assert not is_held(eq, plant._vadr)


def test_a_forcerange_above_m_g_l_holds(tmp_path):
    """Catches: a cap applied where it does not bind (the cap, 5 N m at the joint, is above
    m g l = 4.905 N m) or the gear applied twice to it: the hold is exact and init's file
    holds the origin with u = m g l / gear."""
    xml = _variant(tmp_path, "hand_capped_hinge.xml", "roomy.xml",
                   ('forcerange="-2 2"', 'forcerange="-2.5 2.5"'))
    plant = _hinge(xml)
    eq = holding_input(plant, np.zeros(2))
    assert np.allclose(eq.u, [MGL / 2], rtol=1e-9)
    assert np.abs(eq.residual).max() < 1e-9 and is_held(eq, plant._vadr)
    sc, _ = _ready(_write(tmp_path, xml))
    assert sc.equilibrium == "held" and np.allclose(sc.u_ops, [[MGL / 2]], rtol=1e-9)


def test_a_capped_position_servo_leaves_the_difference_unheld(tmp_path):
    """Catches: a servo's holding input or residual ignoring its forcerange: kp = 40 asks
    for u = m g l / kp, whose force 4.905 N m the cap of 4 N m clips to 4."""
    xml = _variant(tmp_path, "hand_capped_hinge.xml", "servo.xml",
                   ('<motor name="drive" joint="hinge" gear="2" ctrlrange="-10 10" '
                    'forcerange="-2 2"/>',
                    '<position name="drive" joint="hinge" kp="40" kv="1" gear="1" '
                    'ctrlrange="-10 10" forcerange="-4 4"/>'))
    plant = _hinge(xml)
    eq = holding_input(plant, np.zeros(2))
    assert np.allclose(eq.u, [MGL / 40], rtol=1e-9)
    assert np.allclose(eq.residual, [MGL - 4], rtol=1e-9, atol=1e-12)
    assert not is_held(eq, plant._vadr)


def test_check_and_init_name_the_capped_force_by_hand_figures():
    """Catches: check's and init's messages on a capped hold reporting another figure than
    the hand ones (4.905 N m needed, 0.905 N m left over), or a capped hold let through
    as an affine offset the loop could cancel."""
    xml = ROBOTS / "hand_capped_hinge.xml"
    findings = []
    text = scenario_text(xml, findings=findings)
    errors = [f for f in findings if f.level == "error" and f.topic == "equilibrium"]
    assert len(errors) == 1, [f.line() for f in findings]
    assert "needs generalized force [4.905]" in errors[0].text
    assert "no input within the input limits" in errors[0].text
    assert "finds problems" in text.splitlines()[1]
    with pytest.raises(ConfigError, match=r"needs generalized forces \[4\.905\].*"
                       r"left over: \[0\.905\]"):
        scenario_text(xml, affine=True)


# ------------------------------------------------------------------------- 3. init's Te

def _nearest_multiple(step: float, target: float = 0.01) -> float:
    """By brute force: the multiple k step (k >= 1) nearest target."""
    ks = np.arange(1, 1000)
    return float(ks[np.argmin(np.abs(ks * step - target))] * step)


@pytest.mark.parametrize("step, te", [
    (0.003, 0.009),    # 3.33 steps: rounds down (ceil would give 0.012)
    (0.0045, 0.009),   # 2.22: down
    (0.0035, 0.0105),  # 2.86: rounds up (floor would give 0.007)
    (0.006, 0.012),    # 1.67: up (floor would give 0.006)
    (0.0065, 0.013),   # 1.54: up
    (0.002, 0.01),     # divides it
    (0.03, 0.03),      # 0.33 rounds to 0: at least one timestep
])
def test_default_te_is_the_multiple_of_the_timestep_nearest_10_ms(step, te):
    """Catches: ``floor`` (or ``ceil``, or ``int``) for ``round`` in ``default_te``, and a
    lost "at least one timestep": the hand values and a brute-force search agree."""
    assert default_te(step) == pytest.approx(te, rel=1e-12)
    assert default_te(step) == pytest.approx(_nearest_multiple(step), rel=1e-12)


def test_default_te_at_a_tie_is_one_of_the_two_nearest():
    """Catches: a tie (0.004 s: 0.008 and 0.012 are both 2 ms from 0.01 s) resolved to
    something else than one of the two nearest multiples. Which one is not documented
    (Python's round goes to the even multiple: 2 x 0.004 = 0.008)."""
    te = default_te(0.004)
    assert min(abs(te - 0.008), abs(te - 0.012)) < 1e-15


@pytest.mark.parametrize("step, te, n", [("0.003", "0.009", 3), ("0.0035", "0.0105", 3)])
def test_init_writes_the_nearest_te_and_its_substeps(tmp_path, step, te, n):
    """Catches: init's file (its ``dt``, its header's substeps) or the plant built from it
    taking another Te than the multiple of the timestep nearest 0.01 s: 0.003 s rounds
    down to 3 steps, 0.0035 s up to 3 steps (floor would give 2)."""
    xml = _variant(tmp_path, "hand_range_slide.xml", "te.xml",
                   ('timestep="0.002"', f'timestep="{step}"'))
    path = _write(tmp_path, xml)
    text = path.read_text()
    assert re.search(r"^dt = (\S+)$", text, re.M).group(1) == te
    assert f"Te = {te} s = {n} x timestep." in text
    sc, plant = _ready(path)
    assert plant.substeps == n and sc.dt == pytest.approx(n * float(step), rel=1e-12)
    assert plant.model.opt.timestep == pytest.approx(float(step), rel=1e-12)


# --------------------------------------------------- 4. the offset from a range's end

def _slide_joint(lo: float, hi: float):
    text = (ROBOTS / "hand_range_slide.xml").read_text()
    text = text.replace('range="0.5 1.5"', f'range="{lo!r} {hi!r}"')
    return joints_of(mujoco.MjModel.from_xml_string(text))[0]


@pytest.mark.parametrize("lo, hi, offset", [
    # the lower end: 0 lies 10.01%, exactly 10%, 9.99% of the width (10) above it
    (-1.001, 8.999, 0.0),
    (-1.0, 9.0, 0.0),
    (-0.999, 9.001, 4.001),
    # the upper end, the same below it
    (-8.999, 1.001, 0.0),
    (-9.0, 1.0, 0.0),
    (-9.001, 0.999, -4.001),
    # 0 at an end, or outside the range: mid-range
    (0.0, 1.0, 0.5),
    (0.5, 1.5, 1.0),
    (-2.0, -1.0, -1.5),
    # 0 well inside
    (-1.0, 1.0, 0.0),
])
def test_the_operating_point_moves_mid_range_within_10_percent_of_an_end(lo, hi, offset):
    """Catches: the 10% margin's comparison flipped (``<`` for ``<=``: 0 exactly 10% of
    the width from an end moves mid-range), a margin of another size or taken from one
    end's value instead of the width, or one end forgotten. At exactly 10% the code keeps
    0 (the docstring's "within 10%" does not say which way that edge goes)."""
    assert range_offset(_slide_joint(lo, hi)) == pytest.approx(offset, abs=1e-12)


def test_unlimited_joint_keeps_its_zero():
    """Catches: an unlimited joint (range None: an infinite width) given a NaN or infinite
    margin or "mid-range" offset."""
    model = mujoco.MjModel.from_xml_string(
        (ROBOTS / "hand_range_slide.xml").read_text().replace(' range="0.5 1.5"', ""))
    assert range_offset(joints_of(model)[0]) == 0.0


@pytest.mark.parametrize("lo, hi, offset", [(-0.999, 9.001, "4.0009999999999994"),
                                             (-1.001, 8.999, None)])
def test_init_writes_the_mid_range_offset_just_past_the_margin(tmp_path, lo, hi, offset):
    """Catches: init's file not carrying range_offset's choice: an offset line just past the
    margin (mid-range, by hand 4.001), none just inside it."""
    xml = _variant(tmp_path, "hand_range_slide.xml", "r.xml",
                   ('range="0.5 1.5"', f'range="{lo!r} {hi!r}"'))
    found = re.search(r"^offset = (\S+)", _write(tmp_path, xml).read_text(), re.M)
    assert (found and found.group(1)) == offset
    if offset is not None:
        assert float(offset) == pytest.approx(0.5 * (lo + hi), abs=1e-12)


# ------------------------------------------- 5. x0 in the range, with offset and sign -1

OFFSET = 1.3  # in the range [0.5, 1.5]; qpos = 1.3 - x


def _signed_file(tmp_path, x: float) -> Path:
    """init's file for the slide of range [0.5, 1.5] (offset 1.0 mid-range) with the
    state's offset moved to 1.3, sign -1 and x0 = [x, 0]."""
    def edit(text):
        text, k = re.subn(r"^offset = 1\.0 .*$", f"offset = {OFFSET!r}\nsign = -1", text,
                          flags=re.M)
        assert k == 1, text
        text, k = re.subn(r"^x0 = .*$", f"x0 = [{x!r}, 0.0]", text, flags=re.M)
        assert k == 1
        return text
    return _write(tmp_path, ROBOTS / "hand_range_slide.xml", f"signed_{x}.toml", edit=edit)


@pytest.mark.parametrize("x, inside", [
    (0.4, True),    # qpos 0.9; sign ignored 1.7, offset ignored -0.4: both outside
    (0.79, True),   # qpos 0.51, just inside the lower end
    (0.81, False),  # qpos 0.49, just outside it
    (-0.19, True),  # qpos 1.49, just inside the upper end
    (-0.21, False),  # qpos 1.51, just outside it
    (-0.3, False),  # qpos 1.6; sign ignored 1.0 would be inside
    (-1.0, False),  # qpos 2.3; offset ignored 1.0 would be inside
])
def test_x0_in_range_applies_the_offset_and_the_sign(tmp_path, x, inside):
    """Catches: the start-in-range check (``outside_ranges``: check's refusal,
    ``check_start``) testing x, offset + x or sign x against the range instead of qpos =
    offset + sign x: each start below is inside under exactly one of those readings."""
    sc, plant = _ready(_signed_file(tmp_path, x))
    jm = plant.spec.joints[0]
    assert (jm.offset, jm.sign) == (OFFSET, -1.0)
    q = OFFSET - x  # by hand
    assert (0.5 <= q <= 1.5) is inside
    bad = outside_ranges(plant, np.asarray(sc.x0, float))
    refused = [f for f in preflight(sc, plant) if f.topic == "range" and f.refuse]
    if inside:
        assert bad == [] and refused == []
        check_start(sc, plant)
    else:
        assert len(bad) == 1 and f"at qpos {q:.6g}," in bad[0]
        assert len(refused) == 1 and refused[0].level == "error"
        with pytest.raises(ConfigError, match=re.escape(f"at qpos {q:.6g},")):
            check_start(sc, plant)


def test_outside_ranges_on_a_plant_with_offset_and_sign():
    """Catches: ``outside_ranges`` reading the joint's offset or sign from somewhere else
    than the plant's map (a plant built in code, no file)."""
    spec = PlantSpec(ROBOTS / "hand_range_slide.xml", (JointMap("x", OFFSET, -1.0),),
                     ("push",), 0.01)
    plant = MujocoPlant(spec)
    assert outside_ranges(plant, np.array([0.4, 0.0])) == []
    assert outside_ranges(plant, np.array([-0.3, 0.0]))  # qpos 1.6
    assert outside_ranges(plant, np.array([-1.0, 0.0]))  # qpos 2.3
    assert plant.reset(np.array([0.4, 0.0]))[0] == pytest.approx(0.4)
    assert plant.physics_qpos()[0] == pytest.approx(0.9, abs=1e-12)  # the same map


# ----------------------------------------- 6. the share of the band that is negligible

def _closed_loop_offset(poles, h: float, acc: float) -> float:
    """By hand: the unit block on a slide, one Euler step per Te = h: A = [[1, h], [0, 1]],
    B = [h^2, h]; the gain from Ackermann's formula; the steady offset
    ``max |(I - (A - B K))^-1 d|`` of d = [acc h^2 / 2, acc h] (check's documented
    measure)."""
    A = np.array([[1.0, h], [0.0, 1.0]])
    B = np.array([[h * h], [h]])
    p1, p2 = np.real(poles)
    phi = (A - p1 * np.eye(2)) @ (A - p2 * np.eye(2))
    K = np.array([[0.0, 1.0]]) @ np.linalg.solve(np.hstack([B, A @ B]), phi)
    d = np.array([acc * h * h / 2, acc * h])
    return float(np.max(np.abs(np.linalg.solve(np.eye(2) - (A - B @ K), d))))


def _gravity(tmp_path, g: float, name: str) -> Path:
    return _variant(tmp_path, "hand_gravity_slide.xml", name,
                    ('gravity="0 0 -9.81"', f'gravity="0 0 {-float(g)!r}"'))


def _origin_finding(sc, plant):
    found = [f for f in preflight(sc, plant) if f.topic == "equilibrium"]
    assert len(found) == 1, [f.line() for f in found]
    return found[0]


def test_check_calls_an_offset_negligible_just_below_a_tenth_of_the_band(tmp_path):
    """Catches: check's negligible share (``NEGLIGIBLE`` = 0.1 of the settle band) of
    another size (0.2, 1), compared against the band itself, or the offset measured
    otherwise than the documented ``|(I - A_cl)^-1 d|``: a gravity putting the closed
    loop's offset at 0.099 of the band is an equilibrium, one at 0.101 is not; init
    then writes the linear model for the first and the held affine one for the
    second."""
    assert NEGLIGIBLE == 0.1
    sc, plant = _ready(_write(tmp_path, _gravity(tmp_path, 1.0, "g1.xml"), "g1.toml",
                              affine=False))
    assert sc.dt == 0.01 and plant.substeps == 1
    band = 0.02 * float(np.max(np.abs(sc.x0)))  # the default settle tol x |x0|
    unit = _closed_loop_offset(sc.poles[0], sc.dt, -1.0)  # per m/s^2 of gravity
    f = _origin_finding(sc, plant)  # 1 m/s^2: far beyond it
    assert f.level == "error" and f"~{unit:.3g} off the point" in f.text
    for share, level in ((0.099, "note"), (0.101, "error")):
        g = share * band / unit
        xml = _gravity(tmp_path, g, f"g{share}.xml")
        sc, plant = _ready(_write(tmp_path, xml, f"g{share}.toml", affine=False))
        assert _closed_loop_offset(sc.poles[0], sc.dt, -g) == pytest.approx(share * band)
        f = _origin_finding(sc, plant)
        assert f.level == level, f.line()
        if level == "note":
            assert f"is an equilibrium (its unheld force would move the loop " \
                   f"~{share * band:.2g}, under 0.1 x the settle band)" in f.text
        else:
            assert "is not an equilibrium" in f.text
            assert f"{share:.3g} x the settle band {band:.3g}" in f.text
        text = scenario_text(xml)  # init's own choice of model
        assert ('model = "affine"' in text) is (level == "error")
        assert ('equilibrium = "hold"' in text) is (level == "error")
