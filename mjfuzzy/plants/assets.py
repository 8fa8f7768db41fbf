"""Where the bundled MJCF models live, from a checkout or an installed package."""

from __future__ import annotations

from pathlib import Path

from ..errors import ModelError

__all__ = ["models_dir", "model_path"]

_PACKAGE = Path(__file__).resolve().parent.parent  # mjfuzzy/


def models_dir() -> Path:
    """The ``models/`` folder: inside the installed package (the wheel ships it as
    ``mjfuzzy/models``) or at the top of a checkout (editable installs, tests)."""
    for cand in (_PACKAGE / "models", _PACKAGE.parent / "models"):
        if (cand / "cartpole" / "cartpole.xml").is_file():
            return cand
    raise ModelError("the bundled models/ folder was not found next to the mjfuzzy package; "
                     "reinstall mjfuzzy (pip install .)")


def model_path(name: str, scene: bool = False) -> Path:
    """Path of a bundled model: ``model_path("arm")`` -> ``models/arm/arm.xml``."""
    folder = models_dir() / name
    path = folder / ("scene.xml" if scene else f"{name}.xml")
    if not path.is_file():
        known = sorted(p.name for p in models_dir().iterdir() if p.is_dir())
        raise ModelError(f"no bundled model {name!r}; known: {known}")
    return path
