"""Names that become part of an output path.

A scenario's ``name`` makes its default outputs (``out/NAME-PLANT``,
``videos/NAME-PLANT.mp4``, ``out/compare-NAME``) and a sweep's ``name`` the files
``--update-docs`` writes (``docs/sweep-NAME-*``). A name read from a file is therefore
one safe path component: a file from elsewhere cannot write outside those folders
(``name = "../../x"``) or hide its output (``name = ".x"``), and holds no wildcard
(``sweep --update-docs`` first removes the files ``docs/sweep-NAME-*``: ``name = "*"``
would remove every sweep's).
"""

from __future__ import annotations

from ..errors import ConfigError

__all__ = ["MAX_NAME", "check_output_name", "safe_output_name"]

#: The longest name (characters): the outputs add a prefix and a suffix to it.
MAX_NAME = 100

#: Characters a name may not hold: path separators and the wildcards of a glob.
_SEPARATORS, _WILDCARDS = "/\\", "*?[]"

_HOLDS = (f"a name is one file-name component of 1 to {MAX_NAME} printable characters, "
          "without '/', '\\', '*', '?', '[', ']', a leading '.' or control characters "
          "(e.g. \"my_robot\")")


def check_output_name(name, where: str) -> str:
    """``name`` if it is safe as one path component, else a one-line refusal.

    Parameters
    ----------
    name : object
        The name as read (a file's ``name``).
    where : str
        The file and key, e.g. ``"robot.toml: name"``.

    Returns
    -------
    str
        ``name``, unchanged.

    Raises
    ------
    ConfigError
        Not a string, empty, longer than :data:`MAX_NAME`, or holding ``/``, ``\\``, a
        leading ``.`` (``.`` and ``..`` included), NUL or any other non-printable
        character (a space is allowed).
    """
    if not isinstance(name, str):
        raise ConfigError(f"{where} must be a string; got {name!r}; {_HOLDS}")
    bad = None
    if not name.strip():
        bad = "is empty"
    elif len(name) > MAX_NAME:
        bad = f"is {len(name)} characters long"
    elif any(c in _SEPARATORS for c in name):
        bad = "holds a path separator"
    elif any(c in _WILDCARDS for c in name):
        bad = "holds a wildcard"
    elif name.startswith("."):
        bad = "starts with '.'"
    elif not all(c == " " or c.isprintable() for c in name):
        bad = "holds a control character"
    if bad is not None:
        shown = name if len(name) <= 60 else name[:57] + "..."
        raise ConfigError(f"{where} = {shown!r} {bad}: the name is part of output paths; "
                          f"{_HOLDS}")
    return name


def safe_output_name(text: str, default: str = "model") -> str:
    """``text`` made a name :func:`check_output_name` accepts: leading dots and spaces
    dropped, separators, wildcards and non-printable characters replaced by ``_``, cut to
    :data:`MAX_NAME`
    (``default`` where nothing is left); for a name mjfuzzy writes itself (``init``'s,
    from the model's file name)."""
    out = "".join(c if (c == " " or c.isprintable()) and c not in _SEPARATORS + _WILDCARDS
                  else "_" for c in str(text))
    out = out.lstrip(". ")[:MAX_NAME].rstrip()  # " . x" loses its dots and spaces too
    return out if out else default
