"""The stable Python API: the names the package root hands on, exactly those the API
reference lists, each the very object its room defines; ``import mjfuzzy`` imports none
of them (nor numpy or MuJoCo); and the Python examples of the README and the docs run.

Catches: a name moved out of the root (a user's import breaks), a name documented but not
exported or exported but not documented, an alias that is a copy or a stale object, a
package face that imports the whole house (the CLI's start and its Ctrl-C), and an example
the README shows that no longer runs after a move."""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

import mjfuzzy

ROOT = Path(__file__).resolve().parent.parent


def _documented() -> list[str]:
    """The names in the API reference's table of the stable surface, in order."""
    text = (ROOT / "docs" / "reference" / "api.md").read_text()
    table = text.split("<!-- api:", 1)[1].split("<!-- /api -->", 1)[0]
    names = []
    for row in table.splitlines()[3:]:  # past the comment line, the header and |---|
        names += re.findall(r"`([A-Za-z_]+)`", row.split("|")[1])
    return names


def test_the_root_exports_exactly_the_documented_names():
    documented = _documented()
    assert len(documented) == len(set(documented)) >= 8
    assert mjfuzzy.__all__ == ["__version__", *mjfuzzy.API]
    assert sorted(mjfuzzy.API) == sorted(documented)
    # the issue's own list is in it
    assert {"get_scenario", "make_plant", "simulate", "simulate_batch", "run_sweep",
            "load_scenario_file", "Scenario", "Trajectory", "Controller"} <= set(documented)


@pytest.mark.parametrize("name", sorted(mjfuzzy.API))
def test_each_name_is_the_object_its_room_defines(name):
    module = importlib.import_module(mjfuzzy.API[name])
    ns = {}
    exec(f"from mjfuzzy import {name}", ns)  # the way users import it
    assert ns[name] is getattr(module, name) is getattr(mjfuzzy, name)
    assert ns[name].__module__ == module.__name__  # defined there, not handed on again
    # and every ::: entry of the reference's surface section names it from the root
    assert f"::: mjfuzzy.{name}" in (ROOT / "docs" / "reference" / "api.md").read_text() \
        or name in ("PendulumParams", "ArmParams")  # (dataclasses: their fields are the doc)


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        mjfuzzy.simulat  # noqa: B018
    with pytest.raises(ImportError):
        exec("from mjfuzzy import run_lockstep", {})  # internal: not handed on


def test_importing_the_package_imports_none_of_the_house():
    code = ("import sys, mjfuzzy; mods = [m for m in ('numpy', 'mujoco', 'mjfuzzy.loop', "
            "'mjfuzzy.scenario', 'mjfuzzy.studies') if m in sys.modules]; print(mods)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


def _python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


@pytest.mark.slow
@pytest.mark.parametrize("page", ["README.md", "docs/index.md", "docs/tutorial/pendulum.md",
                                  "docs/howto/batches.md", "docs/reference/api.md",
                                  "docs/howto/disturbances.md"])
def test_the_python_examples_of_the_readme_and_the_docs_run(page, tmp_path):
    blocks = [b for b in _python_blocks(ROOT / page) if "from mjfuzzy import" in b]
    assert blocks, page  # the page's example uses the stable surface
    for code in blocks:
        out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                             text=True, timeout=600)
        assert out.returncode == 0, out.stderr[-2000:]
