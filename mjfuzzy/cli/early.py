"""The first thing the ``mjfuzzy`` command does: hold a Ctrl-C until :func:`main` can say
it in one line.

Imported by the package before anything else (``_signal``, Python's built-in C module, and
``sys`` are already loaded: this costs no time). When this process is the ``mjfuzzy``
command (the console script, ``python -m mjfuzzy.cli``, ``python -m mjfuzzy``), a SIGINT
that comes while the package and :mod:`.entry` import is only recorded;
:func:`mjfuzzy.cli.entry.main` then reports it (one line, exit 130). Anywhere else (a
program or a test that imports :mod:`mjfuzzy.cli`) nothing is installed.
"""

import _signal
import sys

__all__ = ["PENDING", "hold", "is_the_command"]


class _Pending:
    """A SIGINT handler that records the signal (``seen``) and returns."""

    seen = False

    def __call__(self, signum, frame):
        type(self).seen = True


PENDING = _Pending()


def is_the_command() -> bool:
    """Whether this process runs the ``mjfuzzy`` command (not a program importing it)."""
    argv0 = sys.argv[0] if sys.argv else ""
    if argv0 == "-m":  # python -m PACKAGE: runpy imports the package before it sets argv[0]
        orig = list(getattr(sys, "orig_argv", []))
        for i, arg in enumerate(orig[:-1]):
            if arg == "-m" and orig[i + 1] in ("mjfuzzy", "mjfuzzy.cli"):
                return True
        return any(arg in ("-mmjfuzzy", "-mmjfuzzy.cli") for arg in orig)
    name = argv0.replace("\\", "/").rsplit("/", 1)[-1]
    return name in ("mjfuzzy", "mjfuzzy.exe", "__main__.py") and (
        name != "__main__.py" or "/mjfuzzy/" in argv0.replace("\\", "/"))


def hold() -> None:
    """Install :data:`PENDING` as the SIGINT handler if this process is the command and
    Python's own handler is still in place (a program's own handler is left alone)."""
    if is_the_command() and _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler:
        try:
            _signal.signal(_signal.SIGINT, PENDING)
        except ValueError:  # not the main thread: the signal is not ours to take
            pass
