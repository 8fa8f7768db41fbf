"""The default camera chosen from a model's geometry (mjfuzzy.viz.video.default_view), and the
limit column of a sweep report's worst-cells table."""

from __future__ import annotations

import json
import math
from pathlib import Path

import dm_control
import mujoco
import numpy as np
import pytest

from mjfuzzy.plants.mjcf import load_model
from mjfuzzy.viz.video import Renderer, bundled_scene, default_view, motion_plane
from mjfuzzy.viz.view import _reach

DMC = Path(dm_control.__file__).parent
REACHER = DMC / "suite" / "reacher.xml"
POINT_MASS = DMC / "suite" / "point_mass.xml"
JACO = DMC / "third_party" / "kinova" / "jaco_arm.xml"


def _forward_dir(view) -> np.ndarray:
    """The free camera's viewing direction (MuJoCo's convention for azimuth/elevation)."""
    az, el = np.radians(view.azimuth), np.radians(view.elevation)
    return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def _random_poses(model, n, seed=0):
    """``qpos0`` and ``n`` poses drawn uniformly in the joints' ranges (+-pi unlimited)."""
    rng = np.random.default_rng(seed)
    poses = [model.qpos0.copy()]
    for _ in range(n):
        q = model.qpos0.copy()
        for j in range(model.njnt):
            lo, hi = model.jnt_range[j] if model.jnt_limited[j] else (-np.pi, np.pi)
            q[model.jnt_qposadr[j]] = rng.uniform(lo, hi)
        poses.append(q)
    return poses


# ---------------------------------------------------------------- the view's angles

@pytest.mark.parametrize("xml", [REACHER, POINT_MASS], ids=["reacher", "point_mass"])
def test_top_down_models_are_seen_from_above(xml):
    """dm_control's reacher (hinges along gravity) and point mass (slides in x and y) move
    in the horizontal plane: seen from above, not edge-on from the side (catches: the old
    fixed side view, elevation -8, for every model)."""
    view = default_view(load_model(xml))
    assert view.motion == "horizontal"
    assert view.elevation <= -60
    assert view.track is None  # a fixed base, or slides with ranges: the camera stays put


@pytest.mark.parametrize("system", ["pendulum", "arm"])
def test_the_paper_models_keep_their_side_view(system):
    """The cart-pole and the arm move in the vertical x-z plane: a side view looking across
    it, exactly the camera the renderer had before (3.2 times the moving geoms' radius
    around body 1's subtree COM, raised by a quarter radius, azimuth 90, elevation -8),
    recomputed here from the old formula (catches: the paper's frames changing)."""
    model = load_model(bundled_scene(system))
    view = default_view(model)
    assert view.motion == "vertical" and view.elevation > -30
    assert abs(_forward_dir(view) @ [0.0, 1.0, 0.0]) > 0.95  # across the x-z plane
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    moving = model.body_weldid[model.geom_bodyid] != 0
    com = d.subtree_com[1]
    r = max(float(np.max(np.linalg.norm(d.geom_xpos[moving] - com, axis=-1)
                         + model.geom_rbound[moving])), 0.3)
    assert (view.azimuth, view.elevation, view.track) == (90.0, -8.0, 1)
    assert view.distance == pytest.approx(3.2 * r, rel=1e-12)
    np.testing.assert_allclose(view.lookat, com + [0.0, 0.0, 0.25 * r], rtol=0, atol=1e-12)


def _mjcf(body: str, gravity: str = "0 0 -9.81") -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(
        f'<mujoco><option gravity="{gravity}"/><worldbody>{body}</worldbody></mujoco>')


ARM2 = ('<body><joint type="hinge" axis="{a}"/><geom type="capsule" fromto="0 0 0 .5 0 0" '
        'size=".02"/><body pos=".5 0 0"><joint type="hinge" axis="{a}"/>'
        '<geom type="capsule" fromto="0 0 0 .4 0 0" size=".02"/></body></body>')


@pytest.mark.parametrize("body,gravity,kind,normal", [
    (ARM2.format(a="0 0 1"), "0 0 -9.81", "horizontal", "0 0 1"),
    (ARM2.format(a="0 0 1"), "0 0 0", "horizontal", "0 0 1"),
    (ARM2.format(a="0 1 0"), "0 0 -9.81", "vertical", "0 1 0"),
    (ARM2.format(a="1 0 0"), "0 0 -9.81", "vertical", "1 0 0"),
    (ARM2.format(a="1 0 1"), "0 0 -9.81", "spatial", None),  # a tilted plane
    # the camera's up is world z whatever the gravity: the view still looks along the axes
    (ARM2.format(a="1 0 0"), "-9.81 0 0", "vertical", "1 0 0"),
    (ARM2.format(a="0 0 1"), "-9.81 0 0", "horizontal", "0 0 1"),
    ('<body><joint type="slide" axis="0 0 1" range="-1 1"/><geom size=".1"/></body>',
     "0 0 -9.81", "vertical", None),
    ('<body><joint type="slide" axis="1 0 0" range="-1 1"/><joint type="slide" axis="0 1 0" '
     'range="-1 1"/><geom size=".1"/></body>', "0 0 -9.81", "horizontal", "0 0 1"),
    ('<body><joint type="slide" axis="1 0 0" range="-1 1"/><joint type="slide" axis="0 0 1" '
     'range="-1 1"/><geom size=".1"/></body>', "0 0 -9.81", "vertical", "0 1 0"),
    ('<body><joint type="slide" axis="1 0 0" range="-1 1"/><joint type="slide" axis="0 1 0" '
     'range="-1 1"/><joint type="slide" axis="0 0 1" range="-1 1"/><geom size=".1"/></body>',
     "0 0 -9.81", "spatial", None),
    ('<body><joint type="ball"/><geom type="capsule" fromto="0 0 0 .5 0 0" size=".02"/>'
     '</body>', "0 0 -9.81", "spatial", None),
])
def test_motion_plane_from_the_joint_axes(body, gravity, kind, normal):
    """Which plane the joints move the bodies in decides the view, and a planar motion is
    seen face-on: the camera looks along the plane's normal (catches: up taken from
    gravity though MuJoCo's free camera's up is +z, non-parallel hinges or three slides
    taken as planar, slides ignored)."""
    model = _mjcf(body, gravity)
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    assert motion_plane(model, d)[0] == kind
    view = default_view(model)
    assert view.motion == kind
    if kind != "spatial":
        assert view.elevation == {"horizontal": -90.0, "vertical": -8.0}[kind]
    if normal is not None:
        n = np.array([float(v) for v in normal.split()])
        assert abs(_forward_dir(view) @ n) > 0.95


def test_unbounded_bodies_are_followed():
    """A free body or a slide without a range can go anywhere: the camera follows body 1
    (the cart-pole's cart too), where a bounded reach gets a fixed camera."""
    free = _mjcf('<body pos="0 0 1"><freejoint/><geom size=".1"/></body>')
    assert default_view(free).track == 1
    rail = _mjcf('<body><joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 1 0"/>'
                 '<geom size=".1"/></body>')
    assert default_view(rail).motion == "horizontal" and default_view(rail).track == 1
    assert default_view(load_model(bundled_scene("pendulum"))).track == 1


# ---------------------------------------------------------------- the reach

@pytest.mark.parametrize("xml", [REACHER, POINT_MASS, JACO], ids=["reacher", "point_mass", "jaco"])
def test_reach_sphere_holds_every_pose(xml):
    """Every moving geom's bounding sphere stays inside the reach sphere in poses drawn over
    the joints' ranges (catches: a bound taken at qpos0 only, slide ranges left out)."""
    model = load_model(xml)
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    centre, radius = _reach(model, d)
    shown = (model.geom_bodyid != 0) & (model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE)
    worst = 0.0
    for q in _random_poses(model, 300):
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        far = np.linalg.norm(d.geom_xpos[shown] - centre, axis=-1) + model.geom_rbound[shown]
        worst = max(worst, float(far.max()))
    assert worst <= radius + 1e-9
    assert worst > 0.6 * radius  # and not a needlessly loose bound


def _extreme_poses(model, n=400):
    """qpos0 and the sampled poses that stretch the last body farthest along +-x, +-y, +-z
    and farthest from the base (where a camera too close clips the arm)."""
    d = mujoco.MjData(model)
    poses = _random_poses(model, n, seed=1)
    tips = []
    for q in poses:
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        tips.append(d.xpos[-1].copy())
    tips = np.array(tips)
    picks = {0} | {int(np.argmax(s * tips[:, i])) for i in range(3) for s in (1, -1)}
    picks.add(int(np.argmax(np.linalg.norm(tips, axis=-1))))  # the base is at 0
    return [poses[i] for i in sorted(picks)]


@pytest.mark.render
def test_jaco_is_fully_inside_the_frame():
    """dm_control's Kinova Jaco (a 3-D arm on a fixed base, black background) rendered
    through the Renderer's default camera in its most stretched poses: the robot shows
    and none of it touches the image border (catches: the old side camera at 3.2 times
    the radius around the COM, which clipped the stretched arm at the frame's edge)."""
    r = Renderer(JACO, (320, 240), "fast")
    try:
        assert r.view.motion == "spatial" and r.view.track is None
        for q in _extreme_poses(r.model):
            frame = r.frame(q)
            fg = frame.max(axis=-1) > 0  # the background is black (no skybox, no floor)
            assert fg.sum() > 300, "the robot is not in the frame"
            border = np.concatenate([fg[0], fg[-1], fg[:, 0], fg[:, -1]])
            assert not border.any(), f"the robot touches the border in pose {np.round(q, 2)}"
    finally:
        r.close()


@pytest.mark.render
def test_reacher_is_rendered_from_above():
    """The reacher stretched along +x, +y and -x in turn: from above the arm's pixels (those
    that differ from both other poses) lie right of, above and left of the image centre
    (the base), at the same distance; a side view sees the +y arm end-on (catches the
    edge-on frame)."""
    r = Renderer(REACHER, (240, 240), "fast")
    try:
        frames = [r.frame(np.array([a, 0.0])).astype(int) for a in (0.0, np.pi / 2, np.pi)]
    finally:
        r.close()
    centre = np.array([119.5, 119.5])
    at = []
    for i, f in enumerate(frames):
        others = [g for k, g in enumerate(frames) if k != i]
        own = np.all([np.abs(f - g).sum(axis=-1) > 40 for g in others], axis=0)
        assert own.sum() > 100, i  # the arm in this pose shows
        ys, xs = np.nonzero(own)
        at.append(np.array([xs.mean(), ys.mean()]) - centre)  # image y grows downwards
    right, up, left = at
    assert right[0] > 30 and abs(right[1]) < 10
    assert up[1] < -30 and abs(up[0]) < 10
    assert left[0] < -30 and abs(left[1]) < 10
    lengths = [np.linalg.norm(v) for v in at]
    assert max(lengths) < 1.15 * min(lengths), lengths


# ---------------------------------------------------------------- the report's limit column

def _wilson(k, n, z=1.959963984540054):
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def test_worst_cells_table_has_the_limit_fraction_and_its_interval(tmp_path):
    """A small stored sweep whose episode statuses are then set by hand (some at status 3,
    a joint's range): the worst-cells table's limit column is the count of status 3 over
    the seeds, with its Wilson interval, counted here independently (catches: no limit
    column, the diverged or settled numbers under the limit header, columns shifted)."""
    from mjfuzzy.studies.sweep import run_sweep
    from mjfuzzy.studies.sweep.report import cell_stats, worst_cells, write_report

    spec = tmp_path / "s.toml"
    spec.write_text('scenario = "pendulum"\nplant = "analytic"\nsteps = 40\nseeds = 5\n'
                    'x0_spread = 0.05\n\n[axes]\nm = [1.0, 2.0, 3.0]\n')
    ds = run_sweep(spec, tmp_path / "out", progress=False, report=False)
    status = np.array([[0, 3, 3, 1, 2],     # m = 1: 1 settled, 2 at the limit, 1 diverged
                       [3, 3, 3, 3, 0],     # m = 2: 4 at the limit
                       [0, 0, 1, 0, 0]],    # m = 3: none at the limit
                      dtype=ds["status"].dtype)
    assert ds["status"].dims == ("m", "seed") and ds["status"].shape == status.shape
    ds = ds.copy()
    ds["status"].values[:] = status
    ds["settle_step"].values[:] = np.where(status == 0, 20, -1)
    ds = cell_stats(ds)
    rows = {r["m"]: r for r in worst_cells(ds)}
    write_report(ds, tmp_path / "report")
    text = (tmp_path / "report" / "report.md").read_text()
    table = [ln for ln in text.split("## Worst cells")[1].splitlines() if ln.startswith("|")]
    header = [c.strip() for c in table[0].strip("|").split("|")]
    assert header[:4] == ["m", "settled", "diverged", "limit"]
    assert len(table) == 2 + 3 and all(ln.count("|") == len(header) + 1 for ln in table)
    col = header.index("limit")
    seen = set()
    for line in table[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        m = float(cells[0])
        i = [1.0, 2.0, 3.0].index(m)
        k, n = int(np.sum(status[i] == 3)), status.shape[1]
        value, interval = cells[col].split(" ", 1)
        assert float(value) == pytest.approx(k / n, abs=0.005)
        lo, hi = (float(v) for v in interval.strip("[]").split(","))
        want = _wilson(k, n)
        assert (lo, hi) == (pytest.approx(want[0], abs=0.005), pytest.approx(want[1], abs=0.005))
        # the numbers worst_cells hands the table, unrounded
        assert rows[m]["limit_fraction"] == k / n
        assert rows[m]["limit_ci_low"] == pytest.approx(want[0], abs=1e-9)
        assert rows[m]["limit_ci_high"] == pytest.approx(want[1], abs=1e-9)
        # the neighbouring columns are still the settled and diverged fractions
        assert float(cells[header.index("settled")].split()[0]) == pytest.approx(
            np.mean(status[i] == 0), abs=0.005)
        assert float(cells[header.index("diverged")].split()[0]) == pytest.approx(
            np.mean(status[i] == 2), abs=0.005)
        seen.add(m)
    assert seen == {1.0, 2.0, 3.0}
    assert json.loads(ds.attrs["spec"])["axes"][0]["name"] == "m"
