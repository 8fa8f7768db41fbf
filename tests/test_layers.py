"""The package's layers import only downward (ts < plants < loop < viz < studies < cli).

Checked on the source, so a lazy import inside a function is caught too."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "mjfuzzy"

# What each layer may not import: mjfuzzy subpackages (or third-party top-level modules).
FORBIDDEN = {
    "ts": {"mujoco", "dm_control", "mjfuzzy.plants", "mjfuzzy.loop", "mjfuzzy.viz",
           "mjfuzzy.studies", "mjfuzzy.cli"},
    "plants": {"mjfuzzy.ts", "mjfuzzy.loop", "mjfuzzy.viz", "mjfuzzy.studies", "mjfuzzy.cli"},
    "loop": {"mjfuzzy.viz", "mjfuzzy.studies", "mjfuzzy.cli"},
    "viz": {"mjfuzzy.studies", "mjfuzzy.cli"},
    "studies": {"mjfuzzy.cli"},
}


def imported_modules(path: Path) -> set[str]:
    """Absolute names of every module ``path`` imports (relative imports resolved)."""
    rel = path.relative_to(PKG.parent).with_suffix("")
    package = list(rel.parts[:-1])
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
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


def test_the_checker_sees_relative_and_lazy_imports(tmp_path):
    # The checker itself: a function-level relative import two levels up is resolved.
    src = PKG / "loop" / "simulate.py"
    names = imported_modules(src)
    assert "mjfuzzy.ts.estimator" in names and "mjfuzzy.plants.base" in names
    video = imported_modules(PKG / "viz" / "video.py")
    assert "mjfuzzy.plants.mujoco_models" in video  # imported inside a function


def test_every_module_lives_in_a_layer():
    top = sorted(p.name for p in PKG.glob("*.py"))
    assert top == ["__init__.py", "__main__.py", "cli.py", "errors.py"]
