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
"""

from . import videos as _videos
from .entry import main
from .parser import build_parser
from .values import parse_delta, parse_floats

__all__ = ["build_parser", "main", "parse_delta", "parse_floats"]

#: The video helpers under their names from when the command line was one module. The
#: commands call them from here (:func:`mjfuzzy.cli.videos.patchable`), so replacing one
#: on this package reaches every command.
_prepare_video = _videos.prepare_video
_video_of = _videos.video_of
