"""Issue 31, topic "files": every value the CLI refuses is refused from a file with the same
message, naming the flag or ``FILE: key``; init's own model, files it did not write, binary
and NaN-mass models, a large model; MUJOCO_GL that cannot work; video of a copied scenario.

The flag/key pairs are those of ``benchmarks/hostile_files.py`` (its table); each test here
tries one bad value both ways, in process (``mjfuzzy.cli.main``) where nothing but the
message is at stake, as a subprocess where the process matters (imports, MUJOCO_GL, a
progress bar on stderr).
"""

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import pytest

from mjfuzzy.cli import main
from mjfuzzy.errors import ConfigError, ModelError, RenderError
from mjfuzzy.onboard.init_file import written_by_init
from mjfuzzy.plants import gl
from mjfuzzy.plants.mjcf import MAX_TE, JointMap, PlantSpec, load_model
from mjfuzzy.scenario.validate import MAX_DT

ROOT = Path(__file__).resolve().parent.parent
PENDULUM = (ROOT / "scenarios" / "pendulum.toml").read_text(encoding="utf-8")
TINY = ["--steps", "5", "--no-figures"]
ROBOT = """<mujoco model="robot">
  <option timestep="0.005"/>
  <worldbody>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.1"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" mass="MASS"/>
    </body>
  </worldbody>
  <actuator><motor name="motor" joint="hinge" gear="1" ctrlrange="-20 20"/></actuator>
</mujoco>
"""
MJCF = ["--plant", "mjcf", "--mjcf", "robot.xml", "--joints", "hinge", "--actuators", "motor",
        "--no-schedule"]
ROBOT_FILE = ('name = "robot"\ndt = 0.01\nsteps = 50\nx0 = [0.1, 0.0]\n\n[plant]\n'
              'xml = "robot.xml"\nPLANT\n[[states]]\njoint = "hinge"\n\n[[inputs]]\n'
              'actuator = "motor"\n\n[membership]\n'
              'all = { type = "gaussian", center = 0.0, sigma = 1e3 }\n\n[[premises]]\n'
              'state = "hinge"\nsets = [{ name = "a", mf = "all" }]\n\n[layouts.origin]\n'
              'rules = [["a"]]\npoles = [0.9, 0.91]\n')


def _cli(*args, cwd, env=None, timeout=180):
    full = dict(os.environ, MUJOCO_GL="egl", MJFUZZY_PROGRESS_DELAY="inf")
    for k, v in (env or {}).items():
        if v is None:
            full.pop(k, None)
        else:
            full[k] = v
    return subprocess.run([sys.executable, "-m", "mjfuzzy.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd, env=full)


def _edit(key, value, text=PENDULUM):
    pat = re.compile(rf"^{re.escape(key)} = .*$", re.M)
    if pat.search(text):
        return pat.sub(lambda _: f"{key} = {value}", text, count=1)
    return text.replace('name = "pendulum"', f'name = "pendulum"\n{key} = {value}', 1)


def _refusal(capsys, args) -> str:
    """``main(args)`` refuses: exit 2, one line on stderr, which is returned."""
    rc = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, (args, rc, err)
    return err[0]


@pytest.fixture
def here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MJFUZZY_PROGRESS_DELAY", "inf")
    (tmp_path / "robot.xml").write_text(ROBOT.replace("MASS", "1"), encoding="utf-8")
    return tmp_path


# --------------------------------------------------------- one validator, both ways

#: (flag, value on the command line, the file's key = value, what both messages hold,
#: extra CLI args, the key as the file's message names it)
PAIRS = [
    ("--noise", "nan", ("noise", "nan"), "must be a finite number >= 0", (), "noise"),
    ("--noise", "inf", ("noise", "inf"), "must be a finite number >= 0", (), "noise"),
    ("--noise", "-1", ("noise", "-1"), "must be a finite number >= 0", (), "noise"),
    ("--te", "1.2e29", ("dt", "1.2e29"), "must be a finite number in (0, 1] s", MJCF, "dt"),
    ("--te", "nan", ("dt", "nan"), "must be a finite number in (0, 1] s", MJCF, "dt"),
    ("--te", "0", ("dt", "0"), "must be a finite number in (0, 1] s", MJCF, "dt"),
    ("--x0", "0.3,nan", ("x0", "[0.3, nan]"), "must be finite numbers", (), "x0"),
    ("--x0", "0.3", ("x0", "[0.3]"), "needs 2", (), "x0"),
    ("--delta", "2.5", ("delta", "2.5"), "delta must lie in the open interval (0, 2)", (),
     "delta"),
    ("--seed", "-1", ("seed", "-1"), "must be a whole number >= 0", (), "seed"),
    ("--u-max", "nan", ("u_max", "nan"), "must be a number > 0", (), "u_max"),
    ("--u-max", "0", ("u_max", "0"), "must be a number > 0", (), "u_max"),
    ("--dead-zone", "inf", ("dead_zone", "inf"), "must be a finite number >= 0", (),
     "dead_zone"),
    ("--rules", "banana", ("layout", '"banana"'), "unknown rule layout 'banana'", (), ""),
]


@pytest.mark.parametrize("flag,value,kv,core,extra,key", PAIRS,
                         ids=[f"{p[0]}={p[1]}" for p in PAIRS])
def test_the_cli_and_the_scenario_file_refuse_a_value_alike(here, capsys, flag, value, kv,
                                                            core, extra, key):
    """Bug: files accepted values the CLI refused (noise = nan ran with a NaN noise, dt =
    1.2e29 ran into 1e90, --te 1.2e29 passed the plant spec), or said it otherwise."""
    cli = _refusal(capsys, ["run", "pendulum", *extra, f"{flag}={value}", *TINY])
    assert flag in cli and core in cli, cli
    (here / "f.toml").write_text(_edit(*kv), encoding="utf-8")
    file = _refusal(capsys, ["run", "f.toml", *TINY])
    assert f"f.toml: {key}" in file and core in file, file
    assert flag not in file


@pytest.mark.parametrize("key,value", [("delay", "1e11"), ("delay", "100000000000"),
                                       ("delay", "-1"), ("delay", "1.5"),
                                       ("headline", '["banana"]')])
def test_file_only_keys_are_refused_naming_the_key(here, capsys, key, value):
    """Bug: delay = 100000000000 (past the run: no command ever arrives) and an unknown
    headline name ran with exit 0."""
    (here / "f.toml").write_text(_edit(key, value), encoding="utf-8")
    assert f"f.toml: {key}" in _refusal(capsys, ["run", "f.toml", *TINY])


@pytest.mark.parametrize("flag,value", [("--x0", "0.3,0,"), ("--x0", "0.3,,0"),
                                        ("--delta", "1.5,200=0.5,"),
                                        ("--delta", "1.5,,200=0.5")])
def test_a_comma_too_many_is_refused(here, capsys, flag, value):
    """Bug: --x0 0.3,0, (a forgotten number) ran as 0.3,0."""
    assert flag in _refusal(capsys, ["run", "pendulum", f"{flag}={value}", *TINY])


@pytest.mark.parametrize("flag,value,plant_line,core", [
    ("--substeps", "0", "substeps = 0", "must be a whole number >= 1"),
    ("--integrator", "banana", 'integrator = "banana"', "must be one of"),
])
def test_own_mjcf_options_and_plant_keys_alike(here, capsys, flag, value, plant_line, core):
    """Bug: --substeps 0 said "substeps must be a positive integer" and the file "[plant]
    substeps must be a whole number >= 1"; neither CLI message named its flag."""
    cli = _refusal(capsys, ["run", "pendulum", *MJCF, f"{flag}={value}", *TINY])
    assert flag in cli and core in cli
    (here / "r.toml").write_text(ROBOT_FILE.replace("PLANT", plant_line), encoding="utf-8")
    file = _refusal(capsys, ["run", "r.toml", *TINY])
    assert "r.toml: " in file and flag[2:] in file and core in file


def test_the_sweep_file_refuses_the_same_values(here, capsys):
    """Bug: a sweep's [plant] dt = 1.2e29 passed the plant spec (only dt > 0 was checked)."""
    own = ('scenario = "pendulum"\nsteps = 5\n[plant]\nxml = "robot.xml"\njoints = ["hinge"]\n'
           'actuators = ["motor"]\n{}\n[axes]\n"body_mass:pole" = [1.0]\n')
    for line, core in (("dt = 1.2e29", "must be a finite number in (0, 1] s"),
                       ("dt = nan", "must be a finite number in (0, 1] s"),
                       ("substeps = 0", "must be a whole number >= 1")):
        (here / "s.toml").write_text(own.format(line), encoding="utf-8")
        assert core in _refusal(capsys, ["sweep", "s.toml", "--out", "so"])
    (here / "s.toml").write_text('scenario = "pendulum"\nsteps = 5\n[axes]\nnoise = [0.0, nan]\n',
                                 encoding="utf-8")
    assert "must be a finite number >= 0" in _refusal(capsys, ["sweep", "s.toml", "--out", "so"])


def test_plant_spec_checks_dt_as_the_validator_does():
    """Bug: PlantSpec took dt = 1.2e29 and substeps = True; its bound must stay the
    validator's (the plants cannot import the loop, so the constant is kept twice)."""
    assert MAX_TE == MAX_DT
    ok = dict(xml="m.xml", joints=(JointMap("a"),), actuators=("b",))
    for bad in (1.2e29, float("nan"), 0.0, -0.01, True, "0.01"):
        with pytest.raises(ConfigError, match=r"dt must be a finite number in \(0, 1\] s"):
            PlantSpec(**ok, dt=bad)
    for bad in (0, -1, 1.5, True, float("nan")):
        with pytest.raises(ConfigError, match="substeps must be a whole number >= 1"):
            PlantSpec(**ok, substeps=bad)
    assert PlantSpec(**ok, dt=0.02, substeps=2.0).substeps == 2.0  # a whole float, as before


# ------------------------------------------------------------------------------ init

def test_init_refuses_its_own_model_even_with_force(here):
    """Bug: init robot.xml --out robot.xml --force replaced the model with a scenario
    pointing at itself and said "it runs unchanged"."""
    before = (here / "robot.xml").read_text()
    for args in (["--out", "robot.xml"], ["--out", "./robot.xml", "--force"]):
        r = _cli("init", "robot.xml", *args, cwd=here)
        assert r.returncode == 2 and len(r.stderr.splitlines()) == 1, r.stderr
        assert "itself" in r.stderr and "--force does not apply" in r.stderr
    (here / "link.xml").symlink_to("robot.xml")
    r = _cli("init", "link.xml", "--out", "robot.xml", "--force", cwd=here)
    assert r.returncode == 2 and "itself" in r.stderr
    assert (here / "robot.xml").read_text() == before


def test_init_force_replaces_only_a_file_init_wrote(here):
    """Bug: --force replaced any existing file (a user's notes)."""
    (here / "notes.toml").write_text("# mine\n")
    r = _cli("init", "robot.xml", "--out", "notes.toml", "--force", cwd=here)
    assert r.returncode == 2 and "not a scenario file mjfuzzy init wrote" in r.stderr
    assert (here / "notes.toml").read_text() == "# mine\n"
    assert _cli("init", "robot.xml", "--out", "robot.toml", cwd=here).returncode == 0
    assert written_by_init(here / "robot.toml")
    r = _cli("init", "robot.xml", "--out", "robot.toml", "--force", cwd=here)
    assert r.returncode == 0 and "wrote robot.toml" in r.stderr
    assert not written_by_init(here / "notes.toml") and not written_by_init(here / "none")


def test_init_of_a_binary_model_asks_for_the_xml(here, capsys):
    """Bug: init model.mjb said "XML parse error 8"."""
    mujoco.mj_saveModel(mujoco.MjModel.from_xml_path(str(here / "robot.xml")),
                        str(here / "robot.mjb"), None)
    (here / "renamed.xml").write_bytes((here / "robot.mjb").read_bytes())
    for name in ("robot.mjb", "renamed.xml"):
        line = _refusal(capsys, ["init", name])
        assert "binary" in line and "XML source" in line


@pytest.mark.parametrize("mass", ["nan", "NaN", "inf", "-inf", "-1"])
def test_a_non_finite_or_negative_mass_is_one_line_naming_the_body(here, capsys, mass):
    """Bug: mass="nan" compiled (MuJoCo reads it as not given: 0.66 kg from the density)
    and init wrote a file; inf and negative gave MuJoCo's text, naming no body."""
    (here / "robot.xml").write_text(ROBOT.replace("MASS", mass), encoding="utf-8")
    line = _refusal(capsys, ["init", "robot.xml"])
    assert "body 'pole'" in line and f'mass="{mass}"' in line
    with pytest.raises(ModelError, match="body 'pole'"):
        load_model(here / "robot.xml")


def test_nan_elsewhere_is_refused_and_an_infinite_range_is_not(here):
    """A NaN in any attribute is a default in disguise; an inf in a range may be meant."""
    text = ROBOT.replace("MASS", "1")
    (here / "a.xml").write_text(text.replace('damping="0.1"', 'damping="nan"'))
    with pytest.raises(ModelError, match="joint 'hinge'"):
        load_model(here / "a.xml")
    (here / "b.xml").write_text(text.replace('ctrlrange="-20 20"', 'ctrlrange="-inf inf"'))
    assert load_model(here / "b.xml").nu == 1


def test_load_model_gives_each_caller_its_own_copy(here):
    """The compiled model is kept (init compiled a model ten times), but callers change
    theirs (masses, integrator): each gets a copy, and an edited file is compiled anew."""
    a = load_model(here / "robot.xml")
    a.body_mass[1] = 99.0
    assert load_model(here / "robot.xml").body_mass[1] == 1.0
    time.sleep(0.01)
    (here / "robot.xml").write_text(ROBOT.replace("MASS", "2.5"), encoding="utf-8")
    assert load_model(here / "robot.xml").body_mass[1] == 2.5


def test_init_on_a_large_model_shows_progress_and_finishes(tmp_path):
    """Bug: init on a 1500-body model ran a minute or more (five on a loaded machine) with
    nothing on stderr: the model was compiled ten times."""
    boxes = "".join(f'<body name="b{i}" pos="{(i % 40) * 0.3:.2f} {(i // 40) * 0.3 + 2:.2f} '
                    '0.1"><freejoint/><geom type="box" size="0.05 0.05 0.05" mass="0.1"/></body>'
                    for i in range(1500))
    (tmp_path / "big.xml").write_text(
        '<mujoco><option timestep="0.005"/><worldbody><geom type="plane" size="20 20 0.1"/>'
        '<body name="pole" pos="0 0 1"><joint name="hinge" type="hinge" axis="0 1 0"/>'
        '<geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" mass="1"/></body>'
        f'{boxes}</worldbody><actuator><motor name="motor" joint="hinge" '
        'ctrlrange="-20 20"/></actuator></mujoco>')
    t0 = time.monotonic()
    r = _cli("init", "big.xml", "--out", "big.toml", cwd=tmp_path,
             env={"MJFUZZY_PROGRESS_DELAY": "0"}, timeout=240)
    assert r.returncode == 0 and (tmp_path / "big.toml").is_file(), r.stderr
    assert "init big.xml" in r.stderr and "stage" in r.stderr  # the bar, from the start
    assert time.monotonic() - t0 < 200


# --------------------------------------------------------------------------- MUJOCO_GL

@pytest.mark.parametrize("value,says", [
    ("glx", "no display is set"), ("glfw", "no display is set"), ("", "no display is set"),
    ("off", "turns MuJoCo's rendering off"),
])
def test_check_backend_refuses_what_cannot_render_here(monkeypatch, value, says):
    """Bug: MUJOCO_GL=glx without a display printed 4 GLFW warning lines, then the error."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("MUJOCO_GL", value)
    with pytest.raises(RenderError, match=says) as exc:
        gl.check_backend()
    assert f"MUJOCO_GL={value!r}" in str(exc.value) and "egl" in str(exc.value)
    monkeypatch.setenv("DISPLAY", ":0")
    if value != "off":
        gl.check_backend()  # a display: GLFW may work, nothing refused beforehand


def test_check_backend_refuses_osmesa_without_its_library(monkeypatch):
    """Bug: MUJOCO_GL=osmesa without OSMesa gave PyOpenGL's __del__ traceback first."""
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.setattr(gl, "_loadable", lambda names: False)
    with pytest.raises(RenderError, match="needs the libOSMesa.so library.*MUJOCO_GL=egl"):
        gl.check_backend()
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setattr(gl, "_loadable", lambda names: True)
    gl.check_backend()


@pytest.mark.parametrize("value", ["glx", "osmesa", "banana"])
def test_video_with_an_unusable_mujoco_gl_is_one_line(tmp_path, value):
    """One line naming MUJOCO_GL and egl, nothing from GLFW or PyOpenGL before it (osmesa
    is refused only where the machine lacks OSMesa)."""
    if value == "osmesa" and gl._loadable(gl._LIBRARIES["osmesa"]):
        pytest.skip("OSMesa is installed here: MUJOCO_GL=osmesa works")
    r = _cli("video", "pendulum", "--steps", "5", cwd=tmp_path,
             env={"MUJOCO_GL": value, "DISPLAY": None, "WAYLAND_DISPLAY": None})
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert f"MUJOCO_GL='{value}'" in lines[0] and "egl" in lines[0]


# ----------------------------------------------------------------- video of a copy

def test_video_of_a_copied_scenario_under_another_name(tmp_path):
    """Bug: the scene was chosen by the scenario's name ("pendulum" or else the arm), so a
    copy of the pendulum's file named "mypend" failed: TypeError: ArmParams ... 'm'."""
    (tmp_path / "copy.toml").write_text(PENDULUM.replace('name = "pendulum"', 'name = "mypend"'))
    r = _cli("video", "copy.toml", "--steps", "5", cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert (tmp_path / "videos" / "mypend-mujoco.mp4").stat().st_size > 0


def test_run_system_reads_the_config_then_the_parameters():
    """A saved run without a system (older runs) is told by its parameters' names."""
    from types import SimpleNamespace

    from mjfuzzy.viz.video import run_system

    def traj(**config):
        return SimpleNamespace(config=config)

    assert run_system(traj(system="pendulum", scenario="arm")) == "pendulum"
    assert run_system(traj(scenario="x", params={"m": 1, "M": 2, "l": 1, "g": 9.8})) == \
        "pendulum"
    assert run_system(traj(scenario="pendulum", params={"m1": 1, "L1": 1})) == "arm"
    with pytest.raises(ConfigError, match="neither the paper's pendulum nor its arm"):
        run_system(traj(scenario="x", params={"banana": 1}))


def test_build_shows_its_stages_only_when_asked(monkeypatch, capsys):
    """check on a large model had no progress: build(progress=True) draws a bar over the
    scenario, the plant and the nominal models (check asks for it); a run does not."""
    from mjfuzzy.cli.build import build
    from mjfuzzy.cli.parser import build_parser

    monkeypatch.setenv("MJFUZZY_PROGRESS_DELAY", "0")
    for progress in (True, False):
        args = build_parser().parse_args(["check", "pendulum"])
        build(args, preflight_run=False, progress=progress)
        err = capsys.readouterr().err
        assert ("reading pendulum" in err and "3/3" in err) == progress, err


def test_schedule_steps_are_checked_as_delta_s_are():
    """--delta 1.5,-3=0.5 is refused; the validator the file's delta table can call says
    the same (a file's { "-3" = 0.5 } still runs: scenario_file has yet to call it)."""
    from mjfuzzy.cli.values import parse_delta
    from mjfuzzy.scenario.validate import check_schedule_steps

    with pytest.raises(ConfigError, match=r"--delta schedule steps must be >= 0; got -3"):
        parse_delta("1.5,-3=0.5")
    with pytest.raises(ConfigError, match=r"^delta schedule steps must be >= 0; got -3$"):
        check_schedule_steps({0: 1.0, -3: 0.5}, "delta")
    check_schedule_steps({0: 1.0, 200: 0.5}, "delta")


@pytest.mark.parametrize("line, message", [
    ('delta = { "0" = 1.0, "-3" = 0.5 }', "delta schedule steps must be >= 0; got -3"),
    ('model = "afine"', "model must be one of ['linear', 'affine']; got 'afine'"),
    ("eps_form = 3", "eps_form must be one of ['paper', 'regularized']; got 3"),
])
def test_a_files_schedule_model_and_eps_form_are_refused_as_the_flags_are(tmp_path, line,
                                                                         message):
    # --delta 1.0,-3=0.5 is refused; the file's schedule with step -3 ran (exit 0); a bad
    # model or eps_form was refused without the file's name. Catches: either gap back.
    import re

    from mjfuzzy.errors import ConfigError
    from mjfuzzy.scenario.reader import load_scenario_file

    text = (Path(__file__).parents[1] / "scenarios" / "pendulum.toml").read_text()
    text = re.sub(r"(?m)^delta = .*\n", "", text)
    i = text.index("\n[")
    path = tmp_path / "s.toml"
    path.write_text(text[:i + 1] + line + "\n" + text[i + 1:])
    with pytest.raises(ConfigError) as info:
        load_scenario_file(path)
    assert str(info.value) == f"{path}: {message}"
