import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mjfuzzy.cli import main, parse_delta
from mjfuzzy.output.progress import DELAY_ENV

ROOT = Path(__file__).resolve().parent.parent


def _run(*args, cwd=None, env=None):
    return subprocess.run([sys.executable, "-m", "mjfuzzy.cli", *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd,
                          env=None if env is None else dict(os.environ, **env))


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "pendulum" in out and "arm" in out and "grid" in out and "analytic" in out


def test_run_writes_trajectory_summary_and_figures(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "arm", "--rules", "grid", "--steps", "80", "--delta", "1.5,40=0.5",
                 "--x0", "0.2,0.1,0,0", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["config"]["layout"] == "grid" and s["config"]["steps"] == 80
    assert s["config"]["delta"] == {"0": 1.5, "40": 0.5}
    assert s["config"]["x0"] == [0.2, 0.1, 0.0, 0.0]
    # the arm with the paper's law: bounded, but it never settles (gravity, see Findings)
    assert (s["metrics"]["status"], s["metrics"]["outcome"]) == ("bounded", "not settled")
    assert s["versions"]["numpy"] == np.__version__
    z = np.load(out / "trajectory.npz")
    for key in ("t", "x", "x_hat", "e", "u", "alpha", "A_hat", "B_hat", "K", "sum_rho", "V"):
        assert key in z.files
    assert z["alpha"].shape == (80, 4)
    np.testing.assert_array_equal(z["delta"][:40], 1.5)
    np.testing.assert_array_equal(z["delta"][40:], 0.5)
    # the saved summary's numbers are the saved arrays' (re-derived here)
    assert s["metrics"]["max_abs_u"] == float(np.abs(z["u"]).max())
    assert s["metrics"]["final_norm_x"] == pytest.approx(float(np.linalg.norm(z["x"][-1])))
    import matplotlib.image

    for name in ("fig06_x1.png", "fig09_x4.png", "fig10_u.png", "stability.png"):
        img = matplotlib.image.imread(out / name)  # a real picture, not an empty file
        assert img.shape[0] > 200 and img.shape[1] > 300 and img[..., :3].std() > 0.05


@pytest.mark.parametrize("args,msg", [
    (["run", "nosuch"], "unknown scenario"),
    (["run", "pendulum", "--delta", "2"], "(0, 2)"),
    (["run", "pendulum", "--delta", "abc"], "--delta"),
    (["run", "pendulum", "--x0", "0.1,0,0"], "--x0 needs 2"),
    (["run", "pendulum", "--rules", "grid"], "unknown rule layout"),
    (["run", "pendulum", "--plant", "nosuch"], "invalid choice"),
    (["run", "pendulum", "--steps", "0"], "--steps"),
    (["run", "pendulum", "--out", "/proc/forbidden"], "cannot write"),
    (["run"], "required"),
    (["frobnicate"], "invalid choice"),
    (["run", "pendulum", "--x0", "nan,0"], "--x0 must be finite"),
    (["run", "pendulum", "--x0", "0,inf"], "--x0 must be finite"),
    (["run", "pendulum", "--x0", "1e308,0"], "outside the run's bounds"),
    (["run", "pendulum", "--delta", "1,-5=0.5"], "steps must be >= 0"),
    (["run", "pendulum", "--delta", "1,5=0.5,5=0.4"], "step 5 twice"),
    (["run", "pendulum", "--delta", "1,5=2.5"], "(0, 2)"),
    (["run", "pendulum", "--noise", "nan"], "--noise"),
    (["video", "pendulum", "--gif", "--out", "v.mp4"], "--gif writes a gif"),
    (["video", "pendulum", "--out", "v.avi"], "must end in .mp4 or .gif"),
    (["run", "pendulum", "--video", "--size", "8x8"], "video size"),
    (["run", "pendulum", "--video", "--camera", "nosuch"], "camera"),
    (["run", "pendulum", "--certify", "0"], "--certify needs a period >= 1"),
    (["run", "pendulum", "--lmi-every", "10"], "--lmi-every applies to --design lmi"),
    (["run", "pendulum", "--lmi-rate", "0.9"], "--lmi-rate applies to --design lmi"),
    (["run", "pendulum", "--design", "lmi", "--lmi-rate", "1.5"], "decay rate must be in"),
    (["run", "pendulum", "--design", "lmi", "--lmi-every", "0"], "design period must be"),
    (["run", "pendulum", "--episodes", "2", "--certify", "10"], "drop it with --episodes"),
    (["run", "arm", "--model", "affine", "--engine", "numba"], "numpy engine"),
    (["run", "pendulum", "--model", "cubic"], "invalid choice"),
    (["run", "pendulum", "--dead-zone", "-1"], "--dead-zone must be"),
    (["run", "pendulum", "--eps-form", "regularized", "--engine", "numba"], "numpy engine"),
    (["check", str(Path(__file__).resolve().parents[1] / "sweeps" / "pendulum_mass.toml")],
     "is a sweep file (it has [axes] and scenario = ...), not a scenario file; run it "
     "with: mjfuzzy sweep"),
])
def test_bad_input_is_one_line_and_exit_2(args, msg, tmp_path):
    r = _run(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert msg in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []  # checked before any folder was created


def test_run_video_errors_name_the_video_option(tmp_path):
    (tmp_path / "videos").write_text("a file where the videos folder goes")
    r = _run("run", "pendulum", "--steps", "5", "--video", cwd=tmp_path)
    assert r.returncode == 2 and "--video" in r.stderr and "--out" not in r.stderr, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["videos"]


def test_version_and_list(capsys):
    from mjfuzzy import __version__

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"mjfuzzy {__version__}"
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for kind in ("analytic", "mujoco", "mjcf"):
        assert f"  {kind} " in out
    assert "m=2 kg, M=8 kg; from k=20: m=4 kg, M=11 kg" in out


def test_a_rerun_never_mixes_old_and_new_files(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "pendulum", "--steps", "5", "--out", str(out)]) == 0
    assert (out / "fig03_x1.png").exists()
    assert main(["run", "pendulum", "--steps", "7", "--no-figures", "--out", str(out)]) == 0
    assert not (out / "fig03_x1.png").exists()  # the old figures went with the old run
    assert json.loads((out / "summary.json").read_text())["config"]["steps"] == 7
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


@pytest.mark.timing  # waits on another process or the clock (.ci/run: beside busy ones)
@pytest.mark.slow
@pytest.mark.parametrize("args,out,wait_for", [
    (["run", "arm", "--steps", "400000", "--out", "o"], "o", "arm on arm-analytic:"),
    (["compare", "arm", "--steps", "400000", "--out", "o"], "o", "compare arm:"),
    (["reproduce", "--out", "o"], "o", "reproduce:"),
    (["video", "arm", "--steps", "6000", "--size", "160x120", "--out", "v.mp4"], "v.mp4",
     "rendering v.mp4:"),
])
def test_ctrl_c_exits_130_and_leaves_no_partial_file(tmp_path, args, out, wait_for):
    # Ctrl-C from a terminal signals the whole process group (ffmpeg included). The
    # signal goes once the work has begun: its progress bar, shown from the start
    # (MJFUZZY_PROGRESS_DELAY=0), says so, however slowly a loaded machine got there.
    err = tmp_path.parent / f"{tmp_path.name}.stderr"
    with open(err, "w") as f:
        proc = subprocess.Popen([sys.executable, "-m", "mjfuzzy.cli", *args], cwd=tmp_path,
                                stdout=subprocess.DEVNULL, stderr=f, text=True,
                                start_new_session=True, env=dict(os.environ, **{DELAY_ENV: "0"}))
    start = time.monotonic()
    while time.monotonic() - start < 240 and proc.poll() is None:
        time.sleep(0.2)
        if wait_for in err.read_text():
            break
    assert proc.poll() is None, "finished before it could be interrupted"
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=60) == 130
    lines = err.read_text().strip().splitlines()
    assert lines[-1] == f"mjfuzzy {args[0]}: interrupted; nothing was left under a final name"
    assert "Traceback" not in err.read_text()
    assert not (tmp_path / out).exists()
    left = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert left == [], left



def test_parse_delta():
    assert parse_delta("0.7") == 0.7
    assert parse_delta("1.5,200=0.5") == {0: 1.5, 200: 0.5}


@pytest.mark.slow
def test_reproduce_findings_survive_a_one_ulp_change_of_the_arm_estimates(regenerate):
    """What docs/findings.md publishes (and the README quotes) is what a last-bit change of
    the arm's initial estimates leaves alone (it moves the max |Delta u1| of the arm from
    12489 to 12552 N m, and the fragile starts' counts, which the page does not publish)."""
    from conftest import assert_same_page

    fresh, committed, _ = regenerate("reproduce", "findings.md", perturbed=True)
    assert_same_page(fresh, committed, "docs/findings.md", "mjfuzzy reproduce")


@pytest.mark.slow
def test_reproduce_writes_figures_a_report_and_the_readme_findings(regenerate):
    from conftest import assert_same_page

    # On the pinned floating-point path, as docs/findings.md was generated.
    fresh, committed, tmp_path = regenerate("reproduce", "findings.md")
    assert_same_page(fresh, committed, "docs/findings.md", "mjfuzzy reproduce")
    report = (tmp_path / "report.md").read_text()
    cells = [[c.strip() for c in line.strip().strip("|").split(" | ")]
             for line in report.splitlines() if line.startswith("| ")]

    def verdict(claim, run):
        (row,) = [c for c in cells if c[0].startswith(claim) and c[1] == run]
        return row[2]

    assert verdict("§4.1: the PDC controller stabilizes the pendulum",
                   "pendulum/paper on analytic") == "**held**"
    assert verdict("§4.2: the controller stabilizes the arm", "arm/pairs on mujoco") \
        == "**did NOT hold**"
    assert verdict("Diagnosis: the residual motion comes from gravity",
                   "arm/pairs on analytic, g = 0") == "**held**"
    assert verdict("Theorem, eq. (22)", "pendulum/paper on analytic") == "**did NOT hold**"
    assert "0.17294" in report  # the erratum, computed
    assert "Plants compared" in report and "compare-pendulum-paper.png" in report
    for d in ("pendulum-paper-analytic", "arm-pairs-analytic", "arm-grid-analytic",
              "pendulum-paper-mujoco", "arm-pairs-mujoco", "arm-grid-mujoco"):
        assert (tmp_path / d / "summary.json").is_file()
    for fig in ("fig02_u.png", "fig03_x1.png", "fig04_x2.png"):
        assert (tmp_path / "pendulum-paper-analytic" / fig).is_file()
        assert f"pendulum-paper-analytic/{fig}" in report
    for fig in ("fig06_x1.png", "fig07_x2.png", "fig08_x3.png", "fig09_x4.png", "fig10_u.png"):
        assert (tmp_path / "arm-pairs-analytic" / fig).is_file()


def test_run_on_mujoco_and_compare(tmp_path):
    assert main(["run", "arm", "--plant", "mujoco", "--steps", "60", "--no-figures",
                 "--out", str(tmp_path / "mj")]) == 0
    s = json.loads((tmp_path / "mj" / "summary.json").read_text())
    assert s["config"]["plant"]["name"] == "arm-mujoco"
    assert s["config"]["plant"]["integrator"] == "mjINT_RK4"
    assert main(["compare", "pendulum", "--steps", "80", "--out", str(tmp_path / "cmp")]) == 0
    table = json.loads((tmp_path / "cmp" / "comparison.json").read_text())
    assert table["steps_compared"] == 80
    dx = table["differences"]["x"][0]
    # re-derived from the two saved trajectories
    xa = np.load(tmp_path / "cmp" / "analytic" / "trajectory.npz")["x"][:, 0]
    xm = np.load(tmp_path / "cmp" / "mujoco" / "trajectory.npz")["x"][:, 0]
    assert dx["max"] == pytest.approx(np.abs(xm - xa).max(), rel=1e-12)
    assert dx["rms"] == pytest.approx(np.sqrt(np.mean((xm - xa) ** 2)), rel=1e-12)
    assert 0.005 < dx["max"] < 0.04  # close (0.02 rad measured), but not the same plant
    for f in ("comparison.md", "overlay.png", "analytic/trajectory.npz", "mujoco/summary.json"):
        assert (tmp_path / "cmp" / f).is_file()


@pytest.mark.parametrize("extra, msg", [
    (["--plant-spec", "spec.json", "--te", "0.02"], "drop ['--te']"),
    (["--plant-spec", "spec.json", "--mass", "m=pole_1"], "drop ['--mass']"),
    (["--mjcf", "DMC", "--joints", "hinge_1", "--actuators", "slide", "--mass",
      "m=pole_1,m=cart"], "maps 'm' twice"),
    (["--mjcf", "DMC", "--joints", "hinge_1", "--actuators", "slide", "--init", "paper"],
     "--init paper describes the paper's own model"),
])
def test_byo_options_are_not_silently_ignored(extra, msg, tmp_path):
    import dm_control

    xml = os.path.join(os.path.dirname(dm_control.__file__), "suite", "cartpole.xml")
    (tmp_path / "spec.json").write_text(json.dumps({"xml": xml, "joints": ["hinge_1"],
                                                    "actuators": ["slide"]}))
    args = [xml if a == "DMC" else a for a in extra]
    r = _run("run", "pendulum", "--plant", "mjcf", "--no-schedule", *args, cwd=tmp_path)
    assert r.returncode == 2 and msg in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.json"]


def test_bring_your_own_mjcf_from_the_cli(tmp_path):
    import os

    import dm_control

    xml = os.path.join(os.path.dirname(dm_control.__file__), "suite", "cartpole.xml")
    assert main(["run", "pendulum", "--plant", "mjcf", "--mjcf", xml, "--joints", "hinge_1",
                 "--actuators", "slide", "--mass", "m=pole_1,M=cart", "--x0", "0.02,0",
                 "--steps", "100", "--no-figures", "--out", str(tmp_path)]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["config"]["init"] == "plant" and s["config"]["plant"]["substeps"] == 1
    assert s["metrics"]["max_abs_u_applied"] <= 1.0


@pytest.mark.parametrize("args,msg", [
    (["run", "pendulum", "--plant", "mjcf"], "--plant-spec"),
    (["run", "pendulum", "--plant", "mjcf", "--mjcf", "/nonexistent.xml", "--joints", "a",
      "--actuators", "b"], "not found"),
    (["run", "pendulum", "--plant", "mjcf", "--mjcf", "models/arm/arm.xml", "--joints",
      "shoulder,elbow", "--actuators", "shoulder_torque"], "needs 2 states"),
    (["run", "pendulum", "--plant", "mjcf", "--mjcf", "models/arm/arm.xml", "--joints",
      "nope", "--actuators", "shoulder_torque"], "no joint named 'nope'"),
    (["run", "pendulum", "--plant", "mjcf", "--mjcf", "models/arm/arm.xml", "--joints",
      "shoulder", "--actuators", "shoulder_torque", "--substeps", "-1"], "substeps"),
    (["run", "arm", "--init", "paper"], "only for the pendulum"),
    (["run", "pendulum", "--mjcf", "x.xml"], "need --plant mjcf"),
])
def test_plant_bad_input_is_one_line_and_exit_2(args, msg):
    r = _run(*args)
    assert r.returncode == 2, r.stderr
    assert msg in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_malformed_xml_names_file_and_line(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco>\n<worldbody>\n<body>\n</worldbody>\n</mujoco>\n")
    r = _run("run", "pendulum", "--plant", "mjcf", "--mjcf", str(bad), "--joints", "a",
             "--actuators", "b")
    assert r.returncode == 2 and "bad.xml" in r.stderr and "Line number" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.timing  # waits on another process or the clock (.ci/run: beside busy ones)
@pytest.mark.slow
def test_long_run_shows_progress_line_by_line_in_a_log(tmp_path):
    # stderr is a pipe here, as in CI logs: one line per update, no carriage returns.
    # the bar from the start (MJFUZZY_PROGRESS_DELAY=0): a first line and a last one, on a
    # machine of any speed
    r = _run("run", "arm", "--steps", "40000", "--no-figures", "--out", str(tmp_path / "o"),
             env={DELAY_ENV: "0"})
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("arm on arm-analytic:")]
    assert "\r" not in r.stderr and len(lines) >= 2, r.stderr
    assert "40000/40000" in lines[-1] and "100%" in lines[-1]


@pytest.mark.timing  # waits on another process or the clock (.ci/run: beside busy ones)
def test_a_reader_that_closes_the_pipe_gets_no_traceback():
    # `mjfuzzy list | head -0`: the reader is gone before mjfuzzy writes anything
    proc = subprocess.Popen([sys.executable, "-m", "mjfuzzy.cli", "list"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    assert proc.returncode == 141
