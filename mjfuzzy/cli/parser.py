"""The ``mjfuzzy`` argument parser: the top level and one subparser per command.

Each command module (``cmd_*.py``) adds its own subparser with ``add_command(sub)``;
:data:`COMMANDS` holds those functions in the order of ``mjfuzzy --help``
(imported by name, not as ``from . import cmd_run``: that would import this package
from inside it, a cycle tests/test_layers.py refuses).
"""

from __future__ import annotations

import argparse
import sys

from .._version import __version__
from .cmd_beyond import add_command as add_beyond
from .cmd_check import add_command as add_check
from .cmd_compare import add_command as add_compare
from .cmd_init import add_command as add_init
from .cmd_list import add_command as add_list
from .cmd_margin import add_command as add_margin
from .cmd_replay import add_command as add_replay
from .cmd_reproduce import add_command as add_reproduce
from .cmd_robots import add_command as add_robots
from .cmd_run import add_command as add_run
from .cmd_sweep import add_command as add_sweep
from .cmd_sweep_report import add_command as add_sweep_report
from .cmd_video import add_command as add_video

__all__ = ["COMMANDS", "build_parser"]

#: Each command module's ``add_command``, in the order ``mjfuzzy --help`` lists them.
COMMANDS = (add_list, add_run, add_init, add_check, add_video, add_compare, add_reproduce,
            add_beyond, add_robots, add_sweep, add_sweep_report, add_replay, add_margin)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse prints the usage block)
        sys.stderr.write(f"{self.prog}: error: {message} (see '{self.prog} --help')\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    """The ``mjfuzzy`` parser, every command's subparser included.

    Returns
    -------
    argparse.ArgumentParser
        A parser whose usage errors are one line on stderr and exit status 2; the
        parsed namespace's ``func`` runs the command (``func(args) -> int``) and
        ``command`` names it.
    """
    p = _Parser(prog="mjfuzzy", description="Indirect adaptive T-S fuzzy control of the paper's "
                "examples, on analytic and MuJoCo plants.")
    p.add_argument("--version", action="version", version=f"mjfuzzy {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True
    for add_command in COMMANDS:
        add_command(sub)
    return p
