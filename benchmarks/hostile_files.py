"""Hostile cases of issue 31, topic "files": bad values from the command line and from files,
``init``'s outputs and inputs, MUJOCO_GL, ``video`` of a copied scenario.

Run through ``benchmarks/hostile.py --topic files``. The flag/key pairs (one validator,
:mod:`mjfuzzy.scenario.validate`, for both): each bad value is tried as the flag and as the
scenario file's key (and the sweep file's, where it has the key); a case is met when the
command refuses in one line (exit 2) whose text holds the pair's common core and names the
flag (command line) or ``FILE: key`` (file).

=================  =======================  =========================
flag               scenario-file key        sweep-file key
=================  =======================  =========================
--noise            noise                    [axes] noise
--te (mjcf)        dt                       [plant] dt, [axes] plant_dt
(none)             delay                    [axes] delay
(none)             headline                 (the scenario file's)
--x0               x0
--delta            delta                    [axes] delta
--steps            steps                    steps
--seed             seed                     seed
--u-max            u_max                    [axes] u_max
--u-limits         [[inputs]] limits
--dead-zone        dead_zone
--substeps         [plant] substeps         [plant] substeps
--integrator       [plant] integrator       [plant] integrator
--controller       [controller] name        controller, [axes] controller
--rules            layout
=================  =======================  =========================
"""

from __future__ import annotations

import re
from pathlib import Path

from hostile import REPO, Case

PENDULUM = (REPO / "scenarios" / "pendulum.toml").read_text(encoding="utf-8")
TINY = ["--steps", "5", "--no-figures"]

ROBOT = """<mujoco model="robot">
  <option timestep="0.005"/>
  <worldbody>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.1"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" mass="MASS"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor" joint="hinge" gear="1" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
"""
MJCF = ["--plant", "mjcf", "--mjcf", "robot.xml", "--joints", "hinge", "--actuators", "motor",
        "--no-schedule"]


def _robot(tmp: Path, mass: str = "1") -> None:
    (tmp / "robot.xml").write_text(ROBOT.replace("MASS", mass), encoding="utf-8")


def _edit(key: str, value: str, text: str = PENDULUM) -> str:
    """The pendulum's file with ``key = value`` at the top level (replaced or added)."""
    pat = re.compile(rf"^{re.escape(key)} = .*$", re.M)
    if pat.search(text):
        return pat.sub(lambda _: f"{key} = {value}", text, count=1)
    return text.replace('name = "pendulum"', f'name = "pendulum"\n{key} = {value}', 1)


def _says(*parts: str):
    """A check: the first stderr line holds every part."""
    def check(tmp, o, state):
        first = o.lines[0] if o.lines else ""
        missing = [p for p in parts if p not in first]
        return f"does not say {missing}" if missing else None
    return check


def _pair(flag: str, key: str, label: str, cli_value: str | None, file_text,
          core: str, cli_args=None, file_args=None, setup=None, where: str = "f.toml",
          says_key: str | None = None) -> list[Case]:
    """The flag and the key with one bad value: two cases (one where the flag is None)."""
    out = []
    if cli_value is not None:
        args = (cli_args or (lambda v: ["run", "pendulum", f"{flag}={v}", *TINY]))(cli_value)
        out.append(Case(f"{flag} {label} (command line)", args, setup=setup,
                        check=_says(f"{flag}", core)))
    if file_text is not None:
        def make(tmp, text=file_text):
            if setup:
                setup(tmp)
            body = text(tmp) if callable(text) else text
            (tmp / where).write_text(body, encoding="utf-8")
        args = file_args or ["run", where, *TINY]
        out.append(Case(f"{where.split('.')[0]} file: {key} {label}", args, setup=make,
                        check=_says(f"{where}: {says_key or key}", core)))
    return out


def _robot_file(extra_top: str = "", extra_plant: str = ""):
    """A scenario file for robot.xml (as init writes it, shortened), with changes."""
    def text(tmp):
        return (f'name = "robot"\ndt = 0.01\nsteps = 50\nx0 = [0.1, 0.0]\n{extra_top}\n'
                f'[plant]\nxml = "robot.xml"\n{extra_plant}\n'
                '[[states]]\njoint = "hinge"\n\n[[inputs]]\nactuator = "motor"\n\n'
                '[membership]\nall = { type = "gaussian", center = 0.0, sigma = 1e3 }\n\n'
                '[[premises]]\nstate = "hinge"\nsets = [{ name = "a", mf = "all" }]\n\n'
                '[layouts.origin]\nrules = [["a"]]\npoles = [0.9, 0.91]\n')
    return text


def _sweep(body: str):
    def make(tmp):
        _robot(tmp)
        (tmp / "s.toml").write_text(body, encoding="utf-8")
    return make


FINITE0 = "must be a finite number >= 0"
DT = "must be a finite number in (0, 1] s"
POSITIVE = "must be a number > 0"

CASES: list[Case] = []
add = CASES.extend

# --- noise: nan, inf, negative
for label, v in (("nan", "nan"), ("inf", "inf"), ("negative", "-1")):
    add(_pair("--noise", "noise", label, v, _edit("noise", v), FINITE0))
# --- dt: --te (your own MJCF) and the file's dt
for label, v in (("1.2e29", "1.2e29"), ("0", "0"), ("negative", "-0.01"), ("nan", "nan")):
    add(_pair("--te", "dt", label, v, _edit("dt", v), DT, setup=_robot,
              cli_args=lambda v: ["run", "pendulum", *MJCF, f"--te={v}", *TINY]))
# --- delay (a file's key only; the CLI has no --delay): past the run, negative, fractional
for label, v in (("1e11 (past the run)", "1e11"), ("100000000000 (an integer)", "100000000000"),
                 ("negative", "-1"), ("fractional", "1.5"), ("300 (= steps)", "300")):
    add(_pair("--delay", "delay", label, None, _edit("delay", v), "must be a whole number >= 0"))
# --- headline: a name that is no parameter
add(_pair("--headline", "headline", "unknown name", None, _edit("headline", '["banana"]'),
          "not a parameter of the plant"))
# --- x0
for label, v in (("trailing comma", "0.3,0,"), ("doubled comma", "0.3,,0")):
    add(_pair("--x0", "x0", label, v, None, "no empty item"))
add(_pair("--x0", "x0", "nan", "0.3,nan", _edit("x0", "[0.3, nan]"), "must be finite numbers"))
add(_pair("--x0", "x0", "one value of two", "0.3", _edit("x0", "[0.3]"), "needs 2"))
# --- delta
for label, v in (("trailing comma", "1.5,200=0.5,"), ("doubled comma", "1.5,,200=0.5")):
    add(_pair("--delta", "delta", label, v, None, "must be a number in (0, 2) or a schedule"))
for label, v in (("2.5", "2.5"), ("nan", "nan"), ("0", "0")):
    add(_pair("--delta", "delta", label, v, _edit("delta", v),
              "delta must lie in the open interval (0, 2)", says_key="delta must"))
# --- steps, seed
for label, v in (("0", "0"), ("negative", "-5")):
    add(_pair("--steps", "steps", label, v, _edit("steps", v), "must be a whole number >= 1",
              cli_args=lambda v: ["run", "pendulum", f"--steps={v}", "--no-figures"],
              file_args=["run", "f.toml", "--no-figures"]))
add(_pair("--steps", "steps", "fractional", None, _edit("steps", "1.5"),
          "must be a whole number >= 1", file_args=["run", "f.toml", "--no-figures"]))
add(_pair("--seed", "seed", "negative", "-1", _edit("seed", "-1"), "must be a whole number >= 0"))
# --- u_max
for label, v in (("0", "0"), ("nan", "nan"), ("negative", "-1")):
    add(_pair("--u-max", "u_max", label, v, _edit("u_max", v), POSITIVE))
# --- input limits
for label, v, core in (("LO > HI", ("5:-5", "[5, -5]"), "needs LO < HI"),
                       ("nan", ("nan:5", "[nan, 5]"), "needs numbers LO < HI")):
    add(_pair("--u-limits", "[[inputs]] limits", label, v[0],
              PENDULUM + f"\n[[inputs]]\nlimits = {v[1]}\n", core,
              says_key="[[inputs]] 1 limits"))
# --- dead zone
for label, v in (("negative", "-1"), ("nan", "nan"), ("inf", "inf")):
    add(_pair("--dead-zone", "dead_zone", label, v, _edit("dead_zone", v), FINITE0))
# --- your own MJCF: substeps, integrator
add(_pair("--substeps", "[plant] substeps", "0", "0", _robot_file(extra_plant="substeps = 0"),
          "must be a whole number >= 1", setup=_robot, where="r.toml",
          cli_args=lambda v: ["run", "pendulum", *MJCF, f"--substeps={v}", *TINY]))
add(_pair("--integrator", "integrator", "unknown", "banana",
          _robot_file(extra_plant='integrator = "banana"'), "must be one of", setup=_robot,
          where="r.toml",
          cli_args=lambda v: ["run", "pendulum", *MJCF, f"--integrator={v}", *TINY]))
# --- controller, rule layout
add(_pair("--controller", "[controller] name", "unknown", "banana",
          PENDULUM + '\n[controller]\nname = "banana"\n', "unknown controller 'banana'",
          says_key="unknown controller"))
add(_pair("--rules", "layout", "unknown", "banana", _edit("layout", '"banana"'),
          "unknown rule layout 'banana'", says_key="unknown rule layout"))

# --- the sweep file's keys (the sweep helper's reader, the same validator)
SWEEP_HEAD = 'scenario = "pendulum"\nsteps = 5\n'
for label, axis, core in (("noise nan", "noise = [0.0, nan]", FINITE0),
                          ("noise inf", "noise = [0.0, inf]", FINITE0),
                          ("delay 1e11", "delay = [0, 1e11]", "must be a whole number >= 0"),
                          ("delay past the run", "delay = [0, 5]", "and < 5"),
                          ("u_max nan", "u_max = [nan, 1.0]", "u_max"),
                          ("delta 2.5", "delta = [1.0, 2.5]", "delta"),
                          ("controller unknown", 'controller = ["adaptive", "banana"]',
                           "unknown controller 'banana'")):
    CASES.append(Case(f"sweep file: [axes] {label}", ["sweep", "s.toml", "--out", "so"],
                      setup=_sweep(SWEEP_HEAD + f"[axes]\n{axis}\n"), check=_says(core)))
for label, axis, core in (("plant_dt 1.2e29", "plant_dt = [0.01, 1.2e29]", DT),):
    CASES.append(Case(f"sweep file: [axes] {label}", ["sweep", "s.toml", "--out", "so"],
                      setup=_sweep(SWEEP_HEAD + 'plant = "mujoco"\n' + f"[axes]\n{axis}\n"),
                      check=_says(core)))
_OWN = ('[plant]\nxml = "robot.xml"\njoints = ["hinge"]\nactuators = ["motor"]\n{}\n'
        '[axes]\n"body_mass:pole" = [1.0]\n')
for label, line, core in (("[plant] dt 1.2e29", "dt = 1.2e29", DT),
                          ("[plant] dt nan", "dt = nan", DT),
                          ("[plant] substeps 0", "substeps = 0", "must be a whole number >= 1"),
                          ("[plant] integrator unknown", 'integrator = "banana"',
                           "must be one of")):
    CASES.append(Case(f"sweep file: {label}", ["sweep", "s.toml", "--out", "so"],
                      setup=_sweep(SWEEP_HEAD + _OWN.format(line)), check=_says(core)))
for label, top, core in (("steps 0", 'scenario = "pendulum"\nsteps = 0\n',
                          "steps must be a whole number >= 1"),
                         ("seed negative", SWEEP_HEAD + "seed = -1\n",
                          "seed must be a whole number >= 0")):
    CASES.append(Case(f"sweep file: {label}", ["sweep", "s.toml", "--out", "so"],
                      setup=_sweep(top + "[axes]\nm = [1.0]\n"), check=_says(core)))


# ------------------------------------------------------------------------------ init

def _unchanged(name: str, text: str | None = None):
    """A check: ``name`` still holds what setup wrote (or ``text``)."""
    def check(tmp, o, state):
        now = (tmp / name).read_text(encoding="utf-8", errors="replace")
        want = text if text is not None else state
        return None if now == want else f"{name} was changed"
    return check


def _robot_kept(tmp):
    _robot(tmp)
    return (tmp / "robot.xml").read_text(encoding="utf-8")


def _notes(tmp):
    _robot(tmp)
    (tmp / "notes.toml").write_text("# my notes, not a scenario\n", encoding="utf-8")
    return "# my notes, not a scenario\n"


def _mjb(tmp):
    _robot(tmp)
    import mujoco  # deferred: the case's own input, made with MuJoCo

    mujoco.mj_saveModel(mujoco.MjModel.from_xml_path(str(tmp / "robot.xml")),
                        str(tmp / "robot.mjb"), None)


def _big(tmp, n: int = 1500):
    """A pendulum and ``n`` free boxes on a plane (1500 bodies: over a minute before)."""
    boxes = "".join(f'\n    <body name="b{i}" pos="{(i % 40) * 0.3:.2f} {(i // 40) * 0.3 + 2:.2f} '
                    '0.1"><freejoint/><geom type="box" size="0.05 0.05 0.05" mass="0.1"/></body>'
                    for i in range(n))
    (tmp / "big.xml").write_text(
        '<mujoco model="big"><option timestep="0.005"/><worldbody>'
        '<geom type="plane" size="20 20 0.1"/><body name="pole" pos="0 0 1">'
        '<joint name="hinge" type="hinge" axis="0 1 0" damping="0.1"/>'
        '<geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" mass="1"/></body>'
        f'{boxes}</worldbody><actuator><motor name="motor" joint="hinge" gear="1" '
        'ctrlrange="-20 20"/></actuator></mujoco>', encoding="utf-8")


def _big_done(tmp, o, state):
    if not (tmp / "big.toml").is_file():
        return "no big.toml"
    if "stage" not in o.stderr:
        return f"no progress on stderr ({o.secs:.0f} s)"
    return None


def _init_wrote(tmp):
    _robot(tmp)
    (tmp / "robot.toml").write_text("# Scenario file for robot.xml, written by `mjfuzzy init` "
                                    "on 2026-01-01.\nname = \"old\"\n", encoding="utf-8")


CASES += [
    Case("init robot.xml --out robot.xml (its own model)",
         ["init", "robot.xml", "--out", "robot.xml"], setup=_robot_kept,
         check=lambda t, o, s: _unchanged("robot.xml")(t, o, s) or _says("itself")(t, o, s)),
    Case("init robot.xml --out robot.xml --force (its own model)",
         ["init", "robot.xml", "--out", "robot.xml", "--force"], setup=_robot_kept,
         check=lambda t, o, s: _unchanged("robot.xml")(t, o, s) or _says("itself")(t, o, s)),
    Case("init robot.xml --out ./robot.xml --force (its own model, another spelling)",
         ["init", "robot.xml", "--out", "./robot.xml", "--force"], setup=_robot_kept,
         check=_unchanged("robot.xml")),
    Case("init --out FILE --force: FILE is not a scenario init wrote",
         ["init", "robot.xml", "--out", "notes.toml", "--force"], setup=_notes,
         check=lambda t, o, s: _unchanged("notes.toml")(t, o, s)
         or _says("not a scenario file mjfuzzy init")(t, o, s)),
    Case("init --out FILE --force: FILE is one init wrote (replaced)",
         ["init", "robot.xml", "--out", "robot.toml", "--force"], setup=_init_wrote,
         expect=0, lines=1, check=_says("wrote robot.toml")),
    Case("init robot.mjb (a binary model)", ["init", "robot.mjb"], setup=_mjb,
         check=_says("XML source")),
    Case("init --te 1.2e29", ["init", "robot.xml", "--te", "1.2e29"], setup=_robot,
         check=_says("--te", DT)),
]
for label, mass in (("nan", "nan"), ("inf", "inf"), ("negative", "-1"), ("NaN", "NaN")):
    CASES.append(Case(f"init: a model with mass=\"{mass}\" ({label})", ["init", "robot.xml"],
                      setup=lambda tmp, m=mass: _robot(tmp, m),
                      check=_says("body 'pole'", f'mass="{mass}"')))
CASES.append(Case('check: a scenario whose model has mass="nan"', ["check", "r.toml"],
                  setup=lambda tmp: (_robot(tmp, "nan"), (tmp / "r.toml").write_text(
                      _robot_file()(tmp), encoding="utf-8")),
                  check=_says("body 'pole'", 'mass="nan"')))
CASES.append(Case('run --plant mjcf: a model with mass="nan"', ["run", "pendulum", *MJCF, *TINY],
                  setup=lambda tmp: _robot(tmp, "nan"), check=_says("body 'pole'")))
CASES.append(Case("init on a 1500-body model (progress on stderr, finishes)",
                  ["init", "big.xml", "--out", "big.toml"], setup=_big, expect=0, lines=None,
                  check=_big_done, timeout=300, env={"MJFUZZY_PROGRESS_DELAY": "0"}))

# ------------------------------------------------------------------------- MUJOCO_GL

_NO_DISPLAY = {"DISPLAY": None, "WAYLAND_DISPLAY": None}
for value, core in (("osmesa", "MUJOCO_GL='osmesa'"), ("glx", "MUJOCO_GL='glx'"),
                    ("glfw", "MUJOCO_GL='glfw'"), ("", "MUJOCO_GL=''"),
                    ("banana", "MUJOCO_GL='banana'"), ("off", "MUJOCO_GL='off'")):
    CASES.append(Case(f"MUJOCO_GL={value!r} without a display: video", ["video", "pendulum",
                                                                        "--steps", "5"],
                      env={**_NO_DISPLAY, "MUJOCO_GL": value}, check=_says(core, "egl")))
for value in ("osmesa", "glx"):
    CASES.append(Case(f"MUJOCO_GL={value!r} without a display: run --video",
                      ["run", "pendulum", "--video", *TINY],
                      env={**_NO_DISPLAY, "MUJOCO_GL": value},
                      check=_says(f"MUJOCO_GL='{value}'", "egl")))


# ------------------------------------------------------------------ video of a copy

def _copy(tmp, name="mypend"):
    (tmp / "copy.toml").write_text(PENDULUM.replace('name = "pendulum"', f'name = "{name}"'),
                                   encoding="utf-8")


def _video_made(tmp, o, state):
    return None if list((tmp / "videos").glob("*.mp4")) else "no video written"


CASES += [
    Case("video copy.toml (the pendulum's file under another name)",
         ["video", "copy.toml", "--steps", "5"], setup=_copy, expect=0, lines=None,
         check=_video_made, timeout=300),
    Case("video copy.toml (the arm's file under another name)",
         ["video", "copy.toml", "--steps", "5"],
         setup=lambda tmp: (tmp / "copy.toml").write_text(
             (REPO / "scenarios" / "arm.toml").read_text(encoding="utf-8").replace(
                 'name = "arm"', 'name = "myarm"'), encoding="utf-8"),
         expect=0, lines=None, check=_video_made, timeout=300),
]
