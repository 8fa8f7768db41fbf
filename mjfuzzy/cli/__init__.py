"""Command line: a thin layer over the scenario registry (no logic of its own).

``mjfuzzy list | run SCENARIO | reproduce``; ``mjfuzzy COMMAND --help`` for options.
Usage and input errors print one line and exit with status 2.

The package:

* ``cmd_*.py``: one module per command, with ``add_command(sub)`` (its subparser) and the
  function that runs it (``cmd_run``, ...), which imports what it runs when it runs;
* :mod:`.options`: the option groups several commands share;
* :mod:`.build`: the scenario and plant those options describe;
* :mod:`.values`: option values that are more than one number (:func:`parse_floats`,
  :func:`parse_delta`);
* :mod:`.videos`, :mod:`.study`, :mod:`.update_docs`: what the video, study and
  ``--update-docs`` commands share;
* :mod:`.parser` (:func:`build_parser`) and :mod:`.entry` (:func:`main`: the exit
  statuses).

The top room: it may import every room below it, and nothing in the package imports it
but ``mjfuzzy/__main__.py`` (tests/test_layers.py checks it). A command imports what it
runs when it runs, so ``mjfuzzy --help`` and a refused input stay fast.
"""

from . import early as _early

_early.hold()  # first: a Ctrl-C from here on is one line (see mjfuzzy.cli.early)

from .entry import main  # noqa: E402 - the standard library only, after the hold

__all__ = ["build_parser", "main", "parse_delta", "parse_floats"]

#: The names this package gives, imported when first used (PEP 562), not on
#: ``import mjfuzzy.cli``: the console script imports this package before
#: :func:`main` has installed its SIGINT handler, and numpy, MuJoCo and the commands take
#: most of a second to import. ``_prepare_video`` and ``_video_of`` are the video helpers
#: under their names from when the command line was one module: the commands call them
#: from here (:func:`mjfuzzy.cli.videos.patchable`), so replacing one on this package
#: reaches every command.
_LAZY = {"build_parser": (".parser", "build_parser"), "parse_delta": (".values", "parse_delta"),
         "parse_floats": (".values", "parse_floats"),
         "_prepare_video": (".videos", "prepare_video"), "_video_of": (".videos", "video_of")}


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    # deferred: heavy (numpy, the commands), only once a name is asked for
    import importlib

    module, attr = _LAZY[name]
    value = getattr(importlib.import_module(module, __name__), attr)
    globals()[name] = value  # looked up once; a replacement (monkeypatch) then wins
    return value


def __dir__():
    return sorted([*globals(), *_LAZY])
