"""The package's rooms import only downward:
ts, plants, output < scenario < loop < onboard < studies < cli, and viz (on ts, plants and
output only) < studies.

Checked on the source, so a lazy import inside a function is caught too."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "mjfuzzy"

_ABOVE = {  # what stands above each room (it may import none of them)
    "ts": ["plants", "output", "scenario", "loop", "onboard", "viz", "studies", "cli"],
    "plants": ["ts", "output", "scenario", "loop", "onboard", "viz", "studies", "cli"],
    "output": ["ts", "plants", "scenario", "loop", "onboard", "viz", "studies", "cli"],
    "scenario": ["loop", "onboard", "viz", "studies", "cli"],
    "loop": ["onboard", "viz", "studies", "cli"],
    "onboard": ["viz", "studies", "cli"],
    "viz": ["scenario", "loop", "onboard", "studies", "cli"],  # (it draws saved runs)
    "studies": ["cli"],
}
# What each room may not import: mjfuzzy subpackages (or third-party top-level modules).
FORBIDDEN = {room: {f"mjfuzzy.{a}" for a in above} for room, above in _ABOVE.items()}
FORBIDDEN["ts"] |= {"mujoco", "dm_control"}
FORBIDDEN["output"] |= {"mujoco", "dm_control", "numpy"}


def imported_modules(path: Path, text: str | None = None) -> set[str]:
    """Absolute names of every module ``path`` imports (relative imports resolved); its
    source is ``text`` where given."""
    rel = path.relative_to(PKG.parent).with_suffix("")
    package = list(rel.parts[:-1])
    names = set()
    for node in ast.walk(ast.parse(path.read_text() if text is None else text)):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
                names.add(mod)
                names.update(f"{mod}.{a.name}" for a in node.names)  # from . import x
            else:
                names.add(node.module)
    return names


def _violations(layer: str) -> list[str]:
    bad = []
    for path in sorted((PKG / layer).rglob("*.py")):
        for name in imported_modules(path):
            for f in FORBIDDEN[layer]:
                if name == f or name.startswith(f + "."):
                    bad.append(f"{path.relative_to(PKG)} imports {name}")
    return bad


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layer_imports_only_downward(layer):
    assert _violations(layer) == []


def test_the_checker_sees_relative_and_lazy_imports():
    # The checker itself: a function-level relative import two levels up is resolved.
    text = ("from .scenarios import Scenario\n"
            "def f():\n    from ..ts import estimator\n    from ..plants.base import Plant\n")
    names = imported_modules(PKG / "loop" / "example.py", text)
    assert {"mjfuzzy.loop.scenarios", "mjfuzzy.ts.estimator", "mjfuzzy.plants.base"} <= names


def test_every_module_lives_in_a_layer():
    top = sorted(p.name for p in PKG.glob("*.py"))
    assert top == ["__init__.py", "__main__.py", "_version.py", "errors.py"]
    rooms = sorted(p.name for p in PKG.iterdir() if (p / "__init__.py").is_file())
    assert rooms == sorted([*FORBIDDEN, "cli", "examples"])
    # the command line is the package on top (FORBIDDEN's "mjfuzzy.cli" covers its modules)
    assert (PKG / "cli" / "__init__.py").is_file() and (PKG / "cli" / "__main__.py").is_file()


def test_no_command_line_module_is_over_400_lines():
    sizes = {str(p.relative_to(PKG)): len(p.read_text().splitlines())
             for p in sorted((PKG / "cli").rglob("*.py"))}
    assert len(sizes) > 10  # the package was found: one module per command and more
    assert {name: n for name, n in sizes.items() if n > 400} == {}


def _module_graph() -> dict[str, set[str]]:
    """Every mjfuzzy module -> the mjfuzzy modules it imports (lazy imports included)."""
    mods = {}
    for p in PKG.rglob("*.py"):
        name = ".".join(p.relative_to(PKG.parent).with_suffix("").parts)
        mods[name.removesuffix(".__init__")] = p
    graph = {}
    for name, p in mods.items():
        deps = set()
        for imp in imported_modules(p):
            parts = imp.split(".")
            for k in range(len(parts), 0, -1):  # the longest prefix that is a module
                cand = ".".join(parts[:k])
                if cand in mods:
                    if cand != name:
                        deps.add(cand)
                    break
        graph[name] = deps
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_module_imports_itself_through_others():
    assert _cycles(_module_graph()) == []


def test_the_cycle_finder_finds_a_lazy_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]


#: Third-party modules a library function may import when called (each with the reason on
#: its line or the line above, starting "deferred:"): heavy, optional, or platform-bound.
DEFERRABLE = {"control", "scipy", "fcntl", "numpy", "dm_control", "xarray", "zarr", "dask",
              "distributed", "cvxpy", "mujoco", "OpenGL", "imageio_ffmpeg", "mediapy", "PIL",
              "matplotlib"}


def test_function_level_imports_only_defer_heavy_dependencies_and_say_why():
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        if path.relative_to(PKG).parts[0] in ("cli.py", "cli"):
            continue  # the commands import what they run when they run
        lines = path.read_text().splitlines()
        for node in ast.walk(ast.parse("\n".join(lines))):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for sub in ast.walk(node):
                if not isinstance(sub, ast.Import | ast.ImportFrom):
                    continue
                mod = sub.names[0].name if isinstance(sub, ast.Import) else sub.module or ""
                if isinstance(sub, ast.ImportFrom) and sub.level:
                    mod = "mjfuzzy"
                said = "deferred:" in lines[sub.end_lineno - 1]
                above = sub.lineno - 2  # or above it, over a block of imports
                while not said and above >= 0:
                    said = "deferred:" in lines[above]
                    if not lines[above].strip().startswith(("import ", "from ")):
                        break
                    above -= 1
                if mod.split(".")[0] not in DEFERRABLE or not said:
                    bad.append(f"{path.relative_to(PKG)}:{sub.lineno} {ast.unparse(sub)}")
    assert bad == []


#: The most lines a module of the package may have, and a class (the point past which one
#: reader no longer holds it; issue 32).
MAX_MODULE_LINES, MAX_CLASS_LINES = 600, 300


def _oversized(path: Path, text: str | None = None) -> list[str]:
    """``path``'s module if over MAX_MODULE_LINES, and each class over MAX_CLASS_LINES
    (nested ones too), as ``"PATH: N lines"`` / ``"PATH:CLASS N lines"``."""
    text = path.read_text() if text is None else text
    out = []
    n = len(text.splitlines())
    if n > MAX_MODULE_LINES:
        out.append(f"{path.name}: {n} lines")
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.ClassDef):
            size = node.end_lineno - node.lineno + 1
            if size > MAX_CLASS_LINES:
                out.append(f"{path.name}:{node.name} {size} lines")
    return out


def test_no_module_over_600_lines_and_no_class_over_300():
    paths = sorted(PKG.rglob("*.py"))
    assert len(paths) > 100  # the package was found
    assert [o for p in paths for o in _oversized(p)] == []


def test_the_size_check_sees_a_long_module_and_a_long_nested_class():
    body = "\n".join(f"        x{i} = {i}" for i in range(MAX_CLASS_LINES))
    text = f"class Outer:\n    class Inner:\n{body}\n" + "\n" * (MAX_MODULE_LINES - 300)
    assert len(text.splitlines()) == MAX_MODULE_LINES + 2
    assert _oversized(PKG / "example.py", text) == [
        f"example.py: {MAX_MODULE_LINES + 2} lines",
        f"example.py:Outer {MAX_CLASS_LINES + 2} lines",
        f"example.py:Inner {MAX_CLASS_LINES + 1} lines"]
    assert _oversized(PKG / "example.py", "class A:\n    x = 1\n") == []


def test_each_room_says_what_it_is_for_and_what_it_may_import():
    for room in sorted(FORBIDDEN):
        doc = ast.get_docstring(ast.parse((PKG / room / "__init__.py").read_text())) or ""
        assert len(doc) > 80, room  # what the room is for
        said = doc.replace("\n", " ")
        assert "Imports" in said and "test_layers.py" in said, room
        for above in _ABOVE[room]:  # names what it may not import, or does not name it
            assert f"Imports ``{above}``" not in said and f", ``{above}``," not in \
                said.split("never")[0], (room, above)


def test_the_architecture_picture_has_the_rooms_of_this_table():
    text = (PKG.parent / "docs" / "architecture.md").read_text()
    picture = text.split("<!-- rooms:", 1)[1].split("<!-- /rooms -->", 1)[0]
    drawn = set(re.findall(r"\b([a-z_]+)\b", picture.split("```text", 1)[1].split("```")[0]))
    rooms = {p.name for p in PKG.iterdir() if (p / "__init__.py").is_file()} - {"examples"}
    assert rooms <= drawn  # every room is in the picture
    # drawn top to bottom: a room stands above every room it may import
    order = [w for w in re.findall(r"\b([a-z_]+)\b", picture) if w in rooms]
    first = {room: order.index(room) for room in rooms}
    for room, above in _ABOVE.items():
        for other in rooms - set(above) - {room}:
            if other in _ABOVE and room in _ABOVE[other]:  # room may import other
                assert first[other] > first[room], (room, other)
