"""The version of the files users write, scenario files and sweep specs: ``format = N``.

Those files are an interface (``CHANGELOG.md``): a file states the format it was written
for, a file without the key is read as format 1 (every file written before the key
existed), and a file for a newer format than this mjfuzzy reads is refused in one line
before anything else in it is judged, so that its new keys are not reported as mistakes.
"""

from __future__ import annotations

from .._version import __version__
from ..errors import ConfigError

__all__ = ["FORMAT", "check_format", "check_not_a_sweep"]

#: The file format this version reads and writes.
FORMAT = 1


def check_format(raw: dict, what: str) -> int:
    """The ``format`` of a parsed file (1 where absent).

    Raises
    ------
    ConfigError
        ``format`` is not a whole number >= 1, or is newer than :data:`FORMAT`.
    """

    value = raw.get("format", 1)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{what}: format must be a whole number >= 1 (this mjfuzzy reads "
                          f"format = {FORMAT}); got {value!r}")
    if value > FORMAT:
        raise ConfigError(f"{what} is written for format = {value}, newer than mjfuzzy "
                          f"{__version__} reads (format = {FORMAT}): upgrade mjfuzzy (pip "
                          f"install -U mjfuzzy) or write the file for format = {FORMAT}")
    return value


def check_not_a_sweep(raw: dict, path) -> None:
    """Refuse a sweep file where a scenario file was meant (``check``, ``run``): its
    ``[axes]`` and ``scenario = ...`` say what it is, and ``mjfuzzy sweep`` runs it."""
    if isinstance(raw.get("axes"), dict) and "scenario" in raw:
        raise ConfigError(f"{path} is a sweep file (it has [axes] and scenario = ...), not a "
                          f"scenario file; run it with: mjfuzzy sweep {path}")
