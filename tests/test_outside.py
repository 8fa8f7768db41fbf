"""Every failure counted (issue 29): bounds on every state written by ``init``, joints outside
the state that fail a run (``[[outside]]``), ``check`` and ``run`` that agree, first commands
the actuators can give, and statuses that partition every summary.

The reference for each "diverged at k" is re-derived from a second run of the same file
without the bound: the first saved step at which that run crosses the bound."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.loop.results import aggregate, partition_text, status_counts
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.onboard.init_file import scenario_text
from mjfuzzy.onboard.preflight import preflight
from mjfuzzy.plants.outside import tilt
from mjfuzzy.scenario.nominal import with_nominal
from mjfuzzy.scenario.registry import get_scenario, make_plant

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "tests" / "robots"


def _write(tmp_path, name, text):
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


def _init(tmp_path, xml, name=None, **kw):
    out = tmp_path / f"{name or Path(xml).stem}.toml"
    out.write_text(scenario_text(xml, out, **kw))
    return out


def _run(path, **changes):
    sc = get_scenario(str(path))
    if changes:
        sc = sc.replace(**changes)
    plant = make_plant(sc, "mjcf")
    return simulate(with_nominal(sc, plant), plant)


def _check(path):
    sc = get_scenario(str(path))
    plant = make_plant(sc, "mjcf")
    return preflight(with_nominal(sc, plant), plant)


def _without(text, pattern):
    return "\n".join(ln for ln in text.splitlines() if not re.match(pattern, ln)) + "\n"


def _no_outside(text, xml=None):
    """A scenario text without its [[outside]] tables (and with an absolute xml path)."""
    out, skip = [], False
    for ln in text.splitlines():
        if ln.startswith("[[outside]]"):
            skip = True
        elif ln.startswith("[") or ln.startswith("# No bound"):
            skip = False
        if not skip:
            out.append(ln)
    text = "\n".join(out) + "\n"
    return text if xml is None else text.replace(f'xml = "{Path(xml).name}"', f'xml = "{xml}"')


# ------------------------------------------------------------------ bounds on every state

def test_init_bounds_every_state_and_a_falling_pole_is_diverged(tmp_path):
    # catches: an unlimited unactuated hinge left without a bound (a fallen, spinning pole
    # then counted as bounded), a bound at the wrong step or on the wrong state
    path = _init(tmp_path, ROBOTS / "rotary_pendulum.xml")
    text = path.read_text()
    assert re.search(r'joint = "pole_hinge".*\n(?:.*\n)*?bound = "pi/2"', text)
    assert re.search(r'joint = "arm_hinge".*\n(?:.*\n)*?bound = "pi"', text)
    start = dict(x0=(0.0, 1.2, 0.0, 0.0), controller="fixed")  # beyond what +-0.5 N m holds
    fell = _run(path, **start)
    loose = _run(_write(tmp_path, "loose", _without(text, r"^(velocity_)?bound = ")), **start)
    assert loose.status == "ok" and loose.metrics()["status"] == "bounded"  # the old verdict
    assert np.abs(loose.x[:, 0]).max() > 10 * math.pi  # the arm spun many turns
    bounds = np.array([math.pi, math.pi / 2, 100 * math.pi, 50 * math.pi])
    k = int(np.argmax((np.abs(loose.x) > bounds).any(axis=1)))
    assert k > 0 and fell.status == "diverged" and fell.diverged_step == k
    np.testing.assert_array_equal(fell.x, loose.x[:k + 1])  # the same run up to there


def test_check_warns_on_a_position_without_a_finite_bound(tmp_path):
    path = _init(tmp_path, ROBOTS / "rotary_pendulum.xml")
    assert not [f for f in _check(path) if f.topic == "bounds" and f.level == "warning"]
    loose = _write(tmp_path, "loose", _without(path.read_text(), r"^bound = "))
    (w,) = [f for f in _check(loose) if f.topic == "bounds" and f.level == "warning"]
    assert "arm_hinge" in w.text and "pole_hinge" in w.text and "bound = " in w.text


def test_a_limited_joint_is_bounded_by_its_range(tmp_path):
    # a joint with a range cannot fall past it (it reaches it: the limit status), so no
    # warning where its file gives no bound; the unlimited one is named
    import gymnasium

    xml = Path(gymnasium.__file__).parent / "envs/mujoco/assets/inverted_double_pendulum.xml"
    loose = _write(tmp_path, "loose", _without(_init(tmp_path, xml).read_text(), r"^bound = "))
    (w,) = [f for f in _check(loose) if f.topic == "bounds" and f.level == "warning"]
    assert "'hinge'" in w.text and "'hinge2'" in w.text and "slider" not in w.text


# ------------------------------------------------------------------ joints outside the state

def test_a_fallen_base_is_diverged_naming_the_joint_while_the_state_settles(tmp_path):
    # catches: joints outside the state never checked (the fallen robot "settled"), the
    # stop at the wrong step, entries after it left in place
    path = ROBOTS / "floating_base.toml"
    text = path.read_text()
    free = _write(tmp_path, "free", _no_outside(text, ROBOTS / "floating_base.xml"))
    loose = _run(free)
    assert loose.metrics()["status"] == "settled"  # what a fallen robot counted as
    fell = _run(path)
    q = loose.arrays["qpos"]
    t = int(np.argmax(q[:, 2] < 0.7))  # the root's height (qpos z) below its min_height
    assert t > 0 and fell.status == "diverged" and fell.diverged_step == t
    m = fell.metrics()
    assert m["outside_state"].startswith("outside the state: root ") and \
        "below its min_height 0.7" in m["outside_state"]
    (ev,) = [e for e in fell.events if e["kind"] == "outside_state"]
    assert ev["k"] == t and all(e["k"] <= t for e in fell.events)
    np.testing.assert_array_equal(fell.x, loose.x[:t + 1])
    np.testing.assert_array_equal(fell.arrays["qpos"], q[:t + 1])


def test_a_swung_away_joint_outside_the_state_names_itself(tmp_path):
    text = (ROBOTS / "floating_base.toml").read_text().replace(
        'range = ["-pi/2", "pi/2"]', "range = [-1e-9, 1e-9]").replace(
        "min_height = 0.7", "min_height = -1.0")
    path = _write(tmp_path, "tight", text.replace(
        'xml = "floating_base.xml"', f'xml = "{ROBOTS / "floating_base.xml"}"'))
    tr = _run(path)
    assert tr.status == "diverged" and "outside the state: tail " in tr.metrics()["outside_state"]


def test_a_batch_stops_each_fallen_episode_and_nans_what_follows():
    from mjfuzzy.loop.batch import simulate_batch

    sc = get_scenario(str(ROBOTS / "floating_base.toml"))
    high = sc  # and one that starts its arm further off: same base, same fall
    b = simulate_batch([high, sc.replace(x0=(0.05, 0.0))], make_plant(sc, "mjcf"),
                       monitor="full")
    assert b.status == ["diverged", "diverged"] and b.taken[0] == b.taken[1] > 0
    t = b.taken[0]
    for key, v in b.arrays.items():
        after = t + 1 if v.shape[1] == b.arrays["x"].shape[1] else t
        if v.dtype.kind == "f":
            assert np.isnan(v[:, after:]).all(), key
        elif v.dtype == bool:
            assert v[:, after:].all(), key


def test_tilt_is_the_angle_of_the_body_z_axis_from_the_world_s():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, q)
        assert tilt(q) == pytest.approx(math.acos(np.clip(R[8], -1, 1)), abs=1e-12)
    assert tilt([1.0, 0, 0, 0]) == 0.0
    assert tilt([math.cos(math.pi / 8), math.sin(math.pi / 8), 0, 0]) == pytest.approx(
        math.pi / 4)


@pytest.mark.parametrize("table,msg", [
    ('joint = "nope"\nrange = [-1, 1]', "no joint named 'nope'"),
    ('joint = "arm"\nrange = [-1, 1]', "is a joint of the state"),
    ('joint = "root"\nrange = [-1, 1]', "free joint: bound it with min_height"),
    ('joint = "tail"\nmin_height = 0.5', "hinge or slide: bound it with range"),
    ('joint = "tail"\nrange = [1, -1]', "lo < hi"),
    ('joint = "root"\nmax_tilt = 0', "max_tilt must be > 0"),
    ('joint = "tail"\nrange = [-1, 1]\nheight = 2', "unknown key"),
    ('range = [-1, 1]', "joint"),
])
def test_bad_outside_tables_are_one_line(tmp_path, table, msg):
    text = _no_outside((ROBOTS / "floating_base.toml").read_text(), ROBOTS / "floating_base.xml")
    path = _write(tmp_path, "bad", text + f"\n[[outside]]\n{table}\n")
    r = subprocess.run([sys.executable, "-m", "mjfuzzy.cli", "run", str(path), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert msg in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()


def test_init_writes_outside_bounds_for_a_floating_base(tmp_path):
    path = _init(tmp_path, ROBOTS / "floating_base.xml")
    text = path.read_text()
    assert re.search(r'joint = "root"\nmin_height = 0.5\nmax_tilt = "pi/4"', text)
    assert re.search(r'joint = "tail"\nrange = \["-pi/2", "pi/2"\]', text)
    assert _run(path).status == "diverged"  # the base falls: what init's bounds show
    assert not [f for f in _check(path) if f.topic == "outside" and f.level == "warning"]
    free = _write(tmp_path, "free", _no_outside(text))
    (w,) = [f for f in _check(free) if f.topic == "outside" and f.level == "warning"]
    assert "['root', 'tail']" in w.text


def test_init_on_gymnasium_s_hopper_bounds_its_planar_base(tmp_path):
    import gymnasium

    xml = Path(gymnasium.__file__).parent / "envs/mujoco/assets/hopper.xml"
    path = _init(tmp_path, xml)
    text = path.read_text()
    # rootz starts at 1.25 m: fallen below half that; rooty: tipped past 45 degrees;
    # rootx (along the ground) is free to travel
    assert re.search(r'joint = "rootz"\nrange = \[0.625, "inf"\]', text)
    assert re.search(r'joint = "rooty"\nrange = \["-pi/4", "pi/4"\]', text)
    assert 'joint = "rootx"' not in text and "['rootx']" in text
    tr = _run(path)
    assert tr.status == "diverged" and "outside the state: root" in tr.metrics()["outside_state"]


def test_check_cannot_judge_a_floating_base_held_at_rest_and_run_agrees(tmp_path):
    # catches: check's "cannot settle there" from a model held still in the air (the
    # cheetah's base), which a run with the base free contradicted
    import dm_control

    xml = Path(dm_control.__file__).parent / "suite/cheetah.xml"
    path = _init(tmp_path, xml)
    found = _check(path)
    assert not [f for f in found if f.topic == "equilibrium" and f.level == "error"]
    (w,) = [f for f in found if f.topic == "base"]
    assert w.level == "warning" and "cannot judge" in w.text and "rootz" in w.text
    assert 'model = "affine"' not in path.read_text()  # init did not act on a guess


# ------------------------------------------------------------------ designs the actuators follow

def test_init_picks_poles_whose_first_command_fits_tight_limits(tmp_path):
    # catches: init's 1 Hz poles on a weak actuator (Gymnasium's inverted double pendulum,
    # ctrlrange +-1 at gear 500): a first command 2.6 x the limit, saturated from the start
    import control
    import gymnasium

    xml = Path(gymnasium.__file__).parent / "envs/mujoco/assets/inverted_double_pendulum.xml"
    path = _init(tmp_path, xml)
    text = path.read_text()
    hz = float(re.search(r"# Poles: ([0-9.]+) Hz: the fastest", text).group(1))
    assert 0.05 < hz < 1
    sc = get_scenario(str(path))
    plant = make_plant(sc, "mjcf")
    A, B = plant.linearize(np.zeros((1, 6)), np.zeros((1, 1)))
    K = control.acker(A[0], B[0], np.asarray(sc.poles)[0])  # python-control, independently
    u0 = -float(np.ravel(K) @ np.asarray(sc.x0))
    assert abs(u0) <= 1.0 + 1e-6  # within ctrlrange [-1, 1]
    faster = np.exp(-2 * np.pi * (1.02 * hz) * (1 + 0.05 * np.arange(6)) * sc.dt)
    K2 = control.acker(A[0], B[0], faster)
    assert abs(float(np.ravel(K2) @ np.asarray(sc.x0))) > 0.97  # it is near the fastest
    assert not [f for f in _check(path) if f.topic == "first command" and "PDC" in f.text
                and f.level == "warning"]
    one_hz = re.sub(r"^poles = \[.*$", "poles = [" + ", ".join(
        f"{math.exp(-2 * math.pi * (1 + 0.05 * k) * 0.01):.6f}" for k in range(6)) + "]",
        text, flags=re.M)
    (w,) = [f for f in _check(_write(tmp_path, "fast", one_hz))
            if f.topic == "first command" and "PDC" in f.text]
    ratio = float(re.search(r"([0-9.]+) x input 1's limit", w.text).group(1))
    assert w.level == "warning" and 2 < ratio < 4  # 2.6 measured


# ------------------------------------------------------------------ statuses partition

def _m(status, outcome=None, settle=None):
    return {"status": status, "outcome": outcome or {"settled": "settled", "diverged":
                                                     "diverged"}.get(status, "not settled"),
            "settle_step": settle, "final_norm_x": 1.0, "max_abs_u": 1.0}


def test_statuses_partition_every_batch_and_the_summary_says_so():
    ms = [_m("settled", settle=5), _m("bounded"), _m("diverged"), _m("limit"),
          _m("limit", "settled", 9), _m("settled", settle=7)]
    a = aggregate(ms)
    assert a["status_counts"] == {"settled": 2, "bounded": 1, "diverged": 1, "limit": 2}
    total = sum(a[f"{s}_fraction"] for s in ("settled", "bounded", "diverged", "limit"))
    assert total == pytest.approx(1.0)
    assert a["not_settled_fraction"] == pytest.approx(2 / 6)  # bounded + the unsettled limit
    text = partition_text(a["status_counts"])
    assert text == ("33% settled, 17% bounded but not settled, 17% diverged, 33% at a "
                    "joint's range (100% of 6 episodes)")
    assert "range" not in partition_text(status_counts(["settled", "bounded"]))
    with pytest.raises(ValueError, match="unknown run status 'ok'"):
        status_counts(["ok"])


def test_bad_progress_threshold_and_outside_are_config_errors():
    from mjfuzzy.plants.outside import OutsideBound

    with pytest.raises(ConfigError, match="must be a number"):
        OutsideBound("j", lo=float("nan"))
