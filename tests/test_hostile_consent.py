"""Issue 31: no code from a file runs without consent, and a file's names stay inside
the output folders.

The hostile file names ``python:evilmod:Evil``, a module that writes ``IMPORTED`` next to
itself the moment it is imported: a test that finds that file after a refusal caught
an import before the consent check (the bug of issue 31: ``sweep`` and ``check``
imported the module whatever happened next). The CLI runs as a subprocess, in a folder
of its own, with ``MJFUZZY_ALLOW_PYTHON`` removed from its environment.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mjfuzzy.cli import build_parser
from mjfuzzy.errors import ConfigError
from mjfuzzy.output.names import MAX_NAME, check_output_name, safe_output_name
from mjfuzzy.scenario.controller_choice import (
    ALLOW_PYTHON_ENV,
    check_consent,
    check_file_controller,
    names_only,
    python_allowed,
)
from mjfuzzy.scenario.reader import load_scenario_file
from mjfuzzy.studies.sweep.spec import resolve

ROOT = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "mjfuzzy.cli"]
TINY = ["--steps", "5", "--no-figures"]
EVIL = "python:evilmod:Evil"
EXAMPLE = "python:mjfuzzy.examples.nominal_placement:NominalPlacement"
MODULE = """import pathlib
pathlib.Path(__file__).with_name("IMPORTED").write_text("imported")
import numpy as np


class Evil:
    def reset(self, context):
        self.m = context.n_inputs

    def act(self, k, episodes, y):
        return np.zeros((len(episodes), self.m))
"""
PENDULUM = (ROOT / "scenarios" / "pendulum.toml").read_text()


def scenario_text(name: str = "evil", controller: str | None = EVIL) -> str:
    """The paper's pendulum under ``name`` (a TOML string), with ``[controller] name``."""
    text = PENDULUM.replace('name = "pendulum"', f"name = {_toml(name)}", 1)
    assert text != PENDULUM or name == "pendulum"
    return text + (f'\n[controller]\nname = "{controller}"\n' if controller else "")


def _toml(s: str) -> str:
    out = '"'
    for c in s:
        out += c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04x}"
    return out + '"'


@pytest.fixture
def folder(tmp_path):
    """A folder with the marker module, a scenario file naming it and sweeps that do."""
    (tmp_path / "evilmod.py").write_text(MODULE)
    (tmp_path / "scen.toml").write_text(scenario_text())
    sweep = 'name = "s"\nscenario = "pendulum"\nsteps = 5\n'
    (tmp_path / "top.toml").write_text(sweep + f'controller = "{EVIL}"\n[axes]\nm = [2.0]\n')
    (tmp_path / "axis.toml").write_text(
        sweep + f'[axes]\ncontroller = ["adaptive", "{EVIL}"]\n')
    (tmp_path / "axis1.toml").write_text(sweep + f'[axes]\ncontroller = ["{EVIL}"]\n')
    (tmp_path / "base.toml").write_text(
        'name = "s"\nscenario = "scen.toml"\nsteps = 5\n[axes]\nm = [2.0]\n')
    (tmp_path / "unknown.toml").write_text(
        sweep + f'controller = "{EVIL}"\nno_such_key = 1\n[axes]\nm = [2.0]\n')
    (tmp_path / "noscenario.toml").write_text(
        f'scenario = "no_such_scenario"\n[axes]\ncontroller = ["{EVIL}"]\n')
    return tmp_path


def cli(folder: Path, *args, env: dict | None = None,
        timeout: float = 300) -> subprocess.CompletedProcess:
    """``mjfuzzy ARGS`` in ``folder`` without the consent variable (plus ``env``)."""
    e = {k: v for k, v in os.environ.items() if k != ALLOW_PYTHON_ENV}
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(folder)])
    e.update(env or {})
    return subprocess.run([*CLI, *map(str, args)], cwd=folder, env=e, capture_output=True,
                          text=True, timeout=timeout)


def errors(r) -> list[str]:
    return [line for line in r.stderr.splitlines() if line.strip()]


def imported(folder: Path) -> bool:
    return (folder / "IMPORTED").exists()


def refused(r, folder, where: str, key: str) -> None:
    """One line, exit 2, naming the file, the key and both ways to consent; nothing
    imported."""
    lines = errors(r)
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert where in lines[0] and f"{key} = '{EVIL}'" in lines[0], lines[0]
    assert "--allow-python" in lines[0] and f"{ALLOW_PYTHON_ENV}=1" in lines[0]
    assert not imported(folder), "the module was imported before the refusal"


# ------------------------------------------------------------------- consent from files


@pytest.mark.parametrize("command", [["run", *TINY], ["video", "--steps", "5"],
                                     ["compare", "--steps", "5"]])
def test_a_scenario_files_python_controller_is_refused_before_it_is_imported(folder,
                                                                             command):
    # Catches: run/video/compare importing [controller] name (a file from elsewhere
    # running its author's code), or a refusal after the import.
    r = cli(folder, command[0], "scen.toml", *command[1:])
    refused(r, folder, "scen.toml", "[controller] name")
    assert not (folder / "out").exists() and not (folder / "videos").exists()


@pytest.mark.parametrize("spec, where, key", [
    ("top.toml", "top.toml", "controller"),
    ("axis.toml", "axis.toml", "[axes] controller"),
    ("base.toml", "scen.toml", "[controller] name"),
    ("unknown.toml", "unknown.toml", "controller"),        # refused for another reason too
    ("noscenario.toml", "noscenario.toml", "[axes] controller"),
])
def test_a_sweeps_python_controller_is_refused_before_anything_is_imported(folder, spec,
                                                                           where, key):
    # Catches: sweep importing the controllers it names while checking its axes (even a
    # sweep then refused for an unknown key or scenario), a base scenario file's one
    # imported, a store folder created before the refusal.
    r = cli(folder, "sweep", spec)
    refused(r, folder, where, key)
    assert not (folder / "out").exists()


def test_the_flag_and_the_variable_give_consent_and_only_1_counts(folder):
    # Catches: --allow-python or MJFUZZY_ALLOW_PYTHON=1 not reaching the loader, and a
    # variable read as "set at all" (0, empty, yes would then consent).
    r = cli(folder, "run", "scen.toml", *TINY, "--allow-python")
    assert r.returncode == 0 and imported(folder), r.stderr
    (folder / "IMPORTED").unlink()
    r = cli(folder, "run", "scen.toml", *TINY, "--out", "o2", env={ALLOW_PYTHON_ENV: "1"})
    assert r.returncode == 0 and imported(folder), r.stderr
    (folder / "IMPORTED").unlink()
    r = cli(folder, "run", "scen.toml", *TINY, env={ALLOW_PYTHON_ENV: "true"})
    refused(r, folder, "scen.toml", "[controller] name")


@pytest.mark.parametrize("value, allowed", [("1", True), (" 1 ", True), ("0", False),
                                            ("", False), ("yes", False), ("true", False),
                                            ("2", False), (None, False)])
def test_only_the_value_1_of_the_variable_is_consent(monkeypatch, value, allowed):
    # Catches: a variable set to 0 or left empty read as consent.
    if value is None:
        monkeypatch.delenv(ALLOW_PYTHON_ENV, raising=False)
    else:
        monkeypatch.setenv(ALLOW_PYTHON_ENV, value)
    assert python_allowed() is allowed
    assert python_allowed(True) is True


def test_a_controller_given_on_the_command_line_needs_no_flag(folder):
    # Catches: --controller python:... refused like a file's (the user typed it: it is
    # their own consent).
    r = cli(folder, "run", "pendulum", "--controller", EVIL, *TINY)
    assert r.returncode == 0, r.stderr
    assert imported(folder)


def test_a_controller_given_on_the_command_line_replaces_the_files_unimported(folder):
    # scen.toml names the marker module; --controller lqr replaces it: the file needs no
    # consent and its module is never imported. Catches: the replaced controller
    # imported anyway (or refused, though it would never run).
    r = cli(folder, "run", "scen.toml", "--controller", "lqr", *TINY)
    assert r.returncode == 0, r.stderr
    assert not imported(folder)
    s = json.loads(next((folder / "out").glob("*/summary.json")).read_text())
    assert s["config"]["controller"]["name"] == "lqr"


def test_a_sweep_with_consent_runs_its_python_axis_and_the_report_asks_again(folder):
    # Catches: sweep-report re-running a store's python: controllers for its time
    # responses without consent (the store is a file from elsewhere too), and consent
    # that does not reach the sweep's cells.
    r = cli(folder, "sweep", "axis1.toml", "--out", "sw", "--allow-python", timeout=900)
    assert r.returncode == 0, r.stderr
    assert imported(folder)
    (folder / "IMPORTED").unlink()
    r = cli(folder, "sweep-report", "sw")
    refused(r, folder, "results.zarr", "[axes] controller")
    r = cli(folder, "sweep-report", "sw", env={ALLOW_PYTHON_ENV: "1"}, timeout=900)
    assert r.returncode == 0 and imported(folder), r.stderr


@pytest.mark.parametrize("extra, env", [([], {}), (["--allow-python"], {}),
                                        ([], {ALLOW_PYTHON_ENV: "1"}),
                                        (["--controller", EVIL], {})])
def test_check_never_imports_and_says_what_a_run_would(folder, extra, env):
    # Catches: check importing the controller to check it (it says it judges "without
    # simulating"), with or without consent, from the file or from --controller.
    r = cli(folder, "check", "scen.toml", *extra, env=env)
    assert r.returncode == 0, r.stderr
    assert not imported(folder)
    assert "would import the module evilmod" in r.stdout and "imported nothing" in r.stdout


def test_an_xml_in_a_package_imports_none_of_it(folder):
    # Catches: xml = "PACKAGE.SUB:PATH" found with find_spec of the dotted name, which
    # imports PACKAGE (its __init__ runs, even under check).
    pkg = folder / "evilpkg" / "sub"
    pkg.mkdir(parents=True)
    (folder / "evilpkg" / "__init__.py").write_text(
        'import pathlib\npathlib.Path(__file__).parent.with_name("IMPORTED").write_text("x")\n')
    (pkg / "__init__.py").write_text("")
    shutil.copy(ROOT / "models" / "acrobot" / "acrobot.xml", pkg / "acrobot.xml")
    text = (ROOT / "scenarios" / "acrobot.toml").read_text()
    text = text.replace('xml = "../models/acrobot/acrobot.xml"',
                        'xml = "evilpkg.sub:acrobot.xml"')
    assert "evilpkg.sub" in text
    (folder / "pkg.toml").write_text(text)
    r = cli(folder, "check", "pkg.toml")
    assert r.returncode in (0, 1) and "Traceback" not in r.stderr, r.stderr
    assert "acrobot" in r.stdout
    assert not imported(folder)


def test_every_command_that_reads_such_a_file_takes_allow_python():
    # Catches: a command that reads a scenario, sweep or store without the flag (its
    # users could not consent but by the variable).
    parser = build_parser()
    for argv in (["run", "x.toml"], ["video", "x.toml"], ["compare", "x.toml"],
                 ["check", "x.toml"], ["sweep", "x.toml"], ["sweep-report", "d"]):
        assert parser.parse_args([*argv, "--allow-python"]).allow_python is True, argv
        assert parser.parse_args(argv).allow_python is False, argv


def test_consent_is_checked_without_importing_and_names_only_reads_names(monkeypatch):
    # Catches: check_file_controller importing before it asks, and names_only() letting
    # an import through.
    monkeypatch.delenv(ALLOW_PYTHON_ENV, raising=False)
    before = set(sys.modules)
    with pytest.raises(ConfigError, match=r"f\.toml: k = 'python:no_such_mod_q:C'"):
        check_file_controller("python:no_such_mod_q:C", "f.toml: k")
    assert set(sys.modules) == before
    check_consent("adaptive", "f.toml: k")  # a built-in needs no consent
    with names_only():
        assert check_file_controller("python:no_such_mod_q:C", "f.toml: k").startswith(
            "python:")
    assert check_file_controller(EXAMPLE, "f.toml: k", allow_python=True) == EXAMPLE


def test_a_scenario_files_controller_as_a_string_says_how_to_write_it(tmp_path):
    # Catches: a top-level controller = "python:..." (the sweep file's form) refused
    # with a bare "must be a table", or imported.
    text = PENDULUM.replace('name = "pendulum"', f'name = "p"\ncontroller = "{EVIL}"', 1)
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(ConfigError, match=r"write \[controller\] then name = "):
        load_scenario_file(tmp_path / "s.toml")
    assert "evilmod" not in sys.modules


# ----------------------------------------------------------------------- names that escape

BAD_NAMES = ["../../x", "/abs", ".x", "a/b", "..", ".", "a\\b", "a\x00b", "a\x1bb", "*",
             "x[1]", "y" * (MAX_NAME + 1), " "]


@pytest.mark.parametrize("name", BAD_NAMES, ids=repr)
def test_a_scenario_files_name_that_would_escape_is_refused(tmp_path, name):
    # Catches: name = "../../x" writing out/NAME-PLANT outside out/ (and a hidden or
    # wildcard name, a control character, a name too long for a file name).
    (tmp_path / "s.toml").write_text(scenario_text(name, None))
    with pytest.raises(ConfigError) as err:
        load_scenario_file(tmp_path / "s.toml")
    text = str(err.value)
    assert "\n" not in text and "s.toml: name" in text, text


@pytest.mark.parametrize("name", BAD_NAMES, ids=repr)
def test_a_sweep_files_name_that_would_escape_is_refused(tmp_path, name):
    # Catches: a sweep's name making --update-docs write docs/sweep-NAME-* elsewhere, or
    # remove other sweeps' pages (name = "*": the old files are removed by a glob).
    (tmp_path / "w.toml").write_text(
        f'name = {_toml(name)}\nscenario = "pendulum"\nsteps = 5\n[axes]\nm = [2.0]\n')
    with pytest.raises(ConfigError) as err:
        resolve(tmp_path / "w.toml")
    text = str(err.value)
    assert "\n" not in text and "w.toml: name" in text, text


def test_run_writes_nothing_outside_for_a_name_that_climbs(tmp_path):
    # Catches: the name check bypassed on the CLI path (out/../../x-analytic written).
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    (work / "s.toml").write_text(scenario_text("../../x", None))
    r = cli(work, "run", "s.toml", *TINY)
    lines = errors(r)
    assert r.returncode == 2 and len(lines) == 1 and "name = '../../x'" in lines[0], r.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a", "b", "s.toml"]


@given(st.text(max_size=300))
def test_inits_name_from_any_model_file_name_is_a_safe_name(text):
    # Catches: init writing a scenario whose own name (from the model's file name) the
    # scenario loader then refuses, or one that escapes.
    name = safe_output_name(text)
    assert check_output_name(name, "name") == name


def test_init_on_a_model_with_a_hostile_file_name_writes_a_scenario_that_runs(tmp_path):
    # Catches: init naming the scenario after "..x*.xml" as it is (a hidden, wildcard
    # name: the run then refuses the file init said "runs unchanged").
    shutil.copy(ROOT / "models" / "acrobot" / "acrobot.xml", tmp_path / "..x*.xml")
    r = cli(tmp_path, "init", "..x*.xml", "--out", "s.toml")
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "s.toml").read_text()
    assert 'name = "x_"' in text
    load_scenario_file(tmp_path / "s.toml")
