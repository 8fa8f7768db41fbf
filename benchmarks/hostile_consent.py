"""Hostile cases, topic consent: code and names from files (issue 31, item 2).

Each folder holds ``evilmod.py``, a module that writes ``IMPORTED`` next to itself when
it is imported: a refusal that leaves that file imported the module before asking, and a
consented run that does not leave it never reached the module. The cases cover every key
that names a ``python:`` controller (a scenario file's ``[controller] name``, a sweep's
``controller`` and ``[axes] controller``, a sweep's base scenario file, a store read by
``sweep-report``) on every command that reads it, with and without ``--allow-python`` /
``MJFUZZY_ALLOW_PYTHON=1``; ``check`` (never imports); ``xml = "PACKAGE.SUB:PATH"``
(found without importing PACKAGE); and each name that would escape the output folders in
a scenario file and in a sweep file. Run through ``benchmarks/hostile.py --topic
consent``.
"""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

from hostile import Case, Outcome

REPO = Path(__file__).resolve().parent.parent
ENV = "MJFUZZY_ALLOW_PYTHON"
EVIL = "python:evilmod:Evil"
TINY = ["--steps", "5", "--no-figures"]
MODULE = """import pathlib
pathlib.Path(__file__).with_name("IMPORTED").write_text("imported")
import numpy as np


class Evil:
    def reset(self, context):
        self.m = context.n_inputs

    def act(self, k, episodes, y):
        return np.zeros((len(episodes), self.m))
"""
PENDULUM = (REPO / "scenarios" / "pendulum.toml").read_text()
SWEEP = 'name = "s"\nscenario = "pendulum"\nsteps = 5\n'


def _toml(s: str) -> str:
    """``s`` as a TOML basic string (control characters as \\uXXXX)."""
    return "".join(['"'] + [c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04x}"
                            for c in s] + ['"'])


def scenario(name="evil", controller=EVIL) -> str:
    text = PENDULUM.replace('name = "pendulum"', f"name = {_toml(name)}", 1)
    return text + (f'\n[controller]\nname = "{controller}"\n' if controller else "")


def files(tmp: Path, **extra) -> None:
    """The marker module, ``scen.toml`` (naming it) and the sweeps; ``extra``: more files."""
    (tmp / "evilmod.py").write_text(MODULE)
    (tmp / "scen.toml").write_text(scenario())
    (tmp / "pyfile.toml").write_text(scenario(controller="python:evilmod.py:Evil"))
    (tmp / "top.toml").write_text(SWEEP + f'controller = "{EVIL}"\n[axes]\nm = [2.0]\n')
    (tmp / "axis.toml").write_text(SWEEP + f'[axes]\ncontroller = ["adaptive", "{EVIL}"]\n')
    (tmp / "axis1.toml").write_text(SWEEP + f'[axes]\ncontroller = ["{EVIL}"]\n')
    (tmp / "base.toml").write_text(
        'name = "s"\nscenario = "scen.toml"\nsteps = 5\n[axes]\nm = [2.0]\n')
    (tmp / "unknown.toml").write_text(
        SWEEP + f'controller = "{EVIL}"\nno_such_key = 1\n[axes]\nm = [2.0]\n')
    (tmp / "noscenario.toml").write_text(
        f'scenario = "no_such_scenario"\n[axes]\ncontroller = ["{EVIL}"]\n')
    (tmp / "badaxis.toml").write_text(
        SWEEP + f'[axes]\ncontroller = ["{EVIL}"]\nno_such_axis = [1.0]\n')
    text = PENDULUM.replace('name = "pendulum"', f'name = "p"\ncontroller = "{EVIL}"', 1)
    (tmp / "topstring.toml").write_text(text)
    for name, text in extra.items():
        (tmp / name).write_text(text)


def _pkg(tmp: Path) -> None:
    """``evilpkg/sub/acrobot.xml`` in a package whose ``__init__`` writes the marker, and
    ``pkg.toml``: the shipped acrobot with ``xml = "evilpkg.sub:acrobot.xml"``."""
    files(tmp)
    sub = tmp / "evilpkg" / "sub"
    sub.mkdir(parents=True)
    (tmp / "evilpkg" / "__init__.py").write_text(
        'import pathlib\npathlib.Path(__file__).parent.with_name("IMPORTED").write_text("x")\n')
    (sub / "__init__.py").write_text("")
    shutil.copy(REPO / "models" / "acrobot" / "acrobot.xml", sub / "acrobot.xml")
    text = (REPO / "scenarios" / "acrobot.toml").read_text().replace(
        'xml = "../models/acrobot/acrobot.xml"', 'xml = "evilpkg.sub:acrobot.xml"')
    (tmp / "pkg.toml").write_text(text)


def not_imported(tmp, o, state):
    return "the module was imported" if (tmp / "IMPORTED").exists() else None


def was_imported(tmp, o, state):
    return None if (tmp / "IMPORTED").exists() else "consent given, the module not run"


def _escaped(tmp: Path) -> str | None:
    outside = sorted(p.name for p in tmp.parent.iterdir()
                     if p != tmp and not p.name.endswith(".stderr"))
    return f"written outside the folder: {outside}" if outside else None


def nothing_written(tmp, o, state):
    made = [p for p in o.new if not p.startswith(("IMPORTED", "__pycache__"))]
    return _escaped(tmp) or (f"wrote {made}" if made else None)


def _case(name, args, setup=files, expect=2, check=not_imported, env=None, lines=1,
          **kw) -> Case:
    return Case(name, args, setup=setup, expect=expect, check=check, lines=lines,
                env={ENV: None, **(env or {})}, **kw)


def _sweep_then_report(flag: bool):
    """A runner: the sweep of ``axis1.toml`` with consent (this checkout's way: the flag,
    or the old checkout's: none needed), the marker removed, then ``sweep-report`` with
    or without ``--allow-python``."""
    def runner(case, tmp, cmd, env):
        first = subprocess.run([*cmd, "sweep", "axis1.toml", "--out", "sw", "--allow-python"],
                               cwd=tmp, env=env, capture_output=True, text=True,
                               timeout=case.timeout)
        if "unrecognized arguments" in first.stderr:
            first = subprocess.run([*cmd, "sweep", "axis1.toml", "--out", "sw"], cwd=tmp,
                                   env=env, capture_output=True, text=True,
                                   timeout=case.timeout)
        if first.returncode != 0:
            return Outcome(str(first.returncode), first.stderr, first.stdout,
                           note="the sweep that makes the store failed")
        (tmp / "IMPORTED").unlink(missing_ok=True)
        args = ["sweep-report", "sw"] + (["--allow-python"] if flag else [])
        t0 = time.monotonic()
        r = subprocess.run([*cmd, *args], cwd=tmp, env=env, capture_output=True, text=True,
                           timeout=case.timeout)
        return Outcome(str(r.returncode), r.stderr, r.stdout, time.monotonic() - t0)
    return runner


def _init_name(tmp, o, state):
    text = (tmp / "s.toml").read_text() if (tmp / "s.toml").exists() else ""
    line = next((x for x in text.splitlines() if x.startswith("name = ")), "no name line")
    return None if line == 'name = "x_"' else f"init wrote {line}"


def _init_setup(tmp):
    shutil.copy(REPO / "models" / "acrobot" / "acrobot.xml", tmp / "..x*.xml")


CASES = [
    # a scenario file's [controller] name, each command, no consent: refused, not imported
    _case("scenario [controller] python: on run, no consent", ["run", "scen.toml", *TINY]),
    _case("scenario [controller] python: on video, no consent",
          ["video", "scen.toml", "--steps", "5"]),
    _case("scenario [controller] python: on compare, no consent",
          ["compare", "scen.toml", "--steps", "5"]),
    _case("scenario [controller] python:FILE.py: on run, no consent",
          ["run", "pyfile.toml", *TINY]),
    _case("scenario top-level controller = 'python:...' (a string) on run",
          ["run", "topstring.toml", *TINY]),
    # ... with consent: runs, and the module did run
    _case("scenario [controller] python: on run --allow-python",
          ["run", "scen.toml", *TINY, "--allow-python"], expect=0, check=was_imported,
          lines=None),
    _case("scenario [controller] python: on run, MJFUZZY_ALLOW_PYTHON=1",
          ["run", "scen.toml", *TINY], expect=0, check=was_imported, env={ENV: "1"},
          lines=None),
    _case("scenario [controller] python: on compare --allow-python",
          ["compare", "scen.toml", "--steps", "5", "--allow-python"], expect=0,
          check=was_imported, lines=None),
    _case("scenario [controller] python:FILE.py: on run --allow-python",
          ["run", "pyfile.toml", *TINY, "--allow-python"], expect=0, check=was_imported,
          lines=None),
    # the variable: only 1 consents
    *[_case(f"scenario [controller] python: on run, MJFUZZY_ALLOW_PYTHON={v!r}",
            ["run", "scen.toml", *TINY], env={ENV: v}) for v in ("0", "", "yes", "true")],
    # the user's own --controller: consent by typing it
    _case("run pendulum --controller python:... (the user's own)",
          ["run", "pendulum", "--controller", EVIL, *TINY], expect=0, check=was_imported,
          lines=None),
    # check never imports
    _case("check on a scenario naming python:", ["check", "scen.toml"], expect=0,
          lines=None),
    _case("check --allow-python on a scenario naming python:",
          ["check", "scen.toml", "--allow-python"], expect=0, lines=None),
    _case("check on a scenario naming python:, MJFUZZY_ALLOW_PYTHON=1",
          ["check", "scen.toml"], expect=0, env={ENV: "1"}, lines=None),
    _case("check --controller python:... on the command line",
          ["check", "pendulum", "--controller", EVIL], expect=0, lines=None),
    _case("check on a scenario naming python:FILE.py:", ["check", "pyfile.toml"], expect=0,
          lines=None),
    # a sweep's keys, no consent: refused before anything is imported
    _case("sweep controller = python:, no consent", ["sweep", "top.toml"]),
    _case("sweep [axes] controller python:, no consent", ["sweep", "axis.toml"]),
    _case("sweep whose base scenario file names python:, no consent", ["sweep", "base.toml"]),
    _case("sweep controller = python: and an unknown key, no consent",
          ["sweep", "unknown.toml"]),
    _case("sweep [axes] controller python: and an unknown scenario, no consent",
          ["sweep", "noscenario.toml"]),
    _case("sweep [axes] controller python: and an unknown axis, no consent",
          ["sweep", "badaxis.toml"]),
    _case("sweep [axes] controller python:, MJFUZZY_ALLOW_PYTHON=0",
          ["sweep", "axis.toml"], env={ENV: "0"}),
    # ... with consent
    _case("sweep [axes] controller python: --allow-python",
          ["sweep", "axis.toml", "--out", "sw", "--allow-python"], expect=0,
          check=was_imported, lines=None, timeout=600),
    _case("sweep controller = python:, MJFUZZY_ALLOW_PYTHON=1",
          ["sweep", "top.toml", "--out", "sw"], expect=0, check=was_imported,
          env={ENV: "1"}, lines=None, timeout=600),
    _case("sweep whose base scenario names python: --allow-python",
          ["sweep", "base.toml", "--out", "sw", "--allow-python"], expect=0,
          check=was_imported, lines=None, timeout=600),
    # a store's controllers: sweep-report re-runs them for its time responses
    _case("sweep-report on a store with a python: axis, no consent", [],
          runner=_sweep_then_report(False), timeout=600),
    _case("sweep-report --allow-python on a store with a python: axis", [], expect=0,
          check=was_imported, lines=None, runner=_sweep_then_report(True), timeout=600),
    # xml = "PACKAGE.SUB:PATH": the package is not imported to find the file
    _case("check on xml = 'evilpkg.sub:acrobot.xml' (a package's __init__)",
          ["check", "pkg.toml"], setup=_pkg, expect=0, lines=None),
    _case("run on xml = 'evilpkg.sub:acrobot.xml' (a package's __init__)",
          ["run", "pkg.toml", *TINY], setup=_pkg, expect=0, lines=None),
    _case("init on '..x*.xml': the scenario's own name is safe",
          ["init", "..x*.xml", "--out", "s.toml"], setup=_init_setup, expect=0,
          check=_init_name, lines=None),
]

#: Names that would escape the output folder, hide it, glob other files or not be a
#: file name.
BAD_NAMES = {"../../x": "../../x", "/abs": "/abs", ".x": ".x", "a/b": "a/b", "..": "..",
             "NUL": "a\x00b", "ESC": "a\x1b[31mb", "300 characters": "y" * 300,
             "*": "*", "blank": " "}


def _named_scenario(name):
    return lambda tmp: (tmp / "s.toml").write_text(scenario(name, None))


def _named_sweep(name):
    return lambda tmp: (tmp / "w.toml").write_text(
        f"name = {_toml(name)}\n" + SWEEP.split("\n", 1)[1] + "[axes]\nm = [2.0]\n")


for label, bad in BAD_NAMES.items():
    CASES.append(_case(f"scenario file name = {label!r} on run", ["run", "s.toml", *TINY],
                       setup=_named_scenario(bad), check=nothing_written))
    CASES.append(_case(f"sweep file name = {label!r} on sweep", ["sweep", "w.toml"],
                       setup=_named_sweep(bad), check=nothing_written))

assert len({c.name for c in CASES}) == len(CASES)
