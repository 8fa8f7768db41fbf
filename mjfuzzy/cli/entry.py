"""The ``mjfuzzy`` entry point: the checks before a command, and its exit statuses."""

from __future__ import annotations

import os
import signal
import sys

from ..errors import MjfuzzyError
from .parser import build_parser

__all__ = ["main"]


class _Interrupt:
    """SIGINT: remember it, then raise KeyboardInterrupt as Python does.

    A terminal's Ctrl-C also reaches ffmpeg, which may die first; the failure that then
    surfaces (a broken pipe, a RenderError) is still reported as the interruption.
    """

    seen = False

    def __call__(self, signum, frame):
        type(self).seen = True
        raise KeyboardInterrupt


def main(argv=None) -> int:
    """Entry point of the ``mjfuzzy`` console script.

    Exit status: 0 done (whatever the run's outcome), 2 bad input (one line on stderr),
    3 ``run --strict`` and the run did not settle, 130 interrupted (Ctrl-C; no partial
    file is left under a final name), 141 the output's reader closed the pipe.

    Parameters
    ----------
    argv : list of str or None
        The arguments (None: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status (``check`` also returns 1 when it finds an error).
    """
    try:  # every command imports MuJoCo: a MUJOCO_GL that cannot load is one line
        # deferred: MuJoCo under the MUJOCO_GL asked for, checked before anything else
        from ..plants.gl import import_mujoco

        import_mujoco()
    except MjfuzzyError as exc:
        sys.stderr.write(f"mjfuzzy: error: {exc}\n")
        return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    if getattr(args, "out", None) is not None and not str(args.out).strip():
        # an empty --out would fall back to the default folder, which was not asked for
        sys.stderr.write(f"mjfuzzy {args.command}: error: --out needs a folder or file name; "
                         f"got {args.out!r} (see 'mjfuzzy {args.command} --help')\n")
        return 2
    _Interrupt.seen = False
    previous = signal.signal(signal.SIGINT, _Interrupt())
    try:
        # deferred: the output claims (fcntl), only once a command runs
        from ..loop.outputs import owning

        with owning(getattr(args, "wait", False), args.command):  # one writer per target
            rc = args.func(args)
        sys.stdout.flush()  # a closed pipe fails here, inside the handler below
        return rc
    except BrokenPipeError:  # the reader went away (mjfuzzy list | head): no traceback
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # Python's flush at exit must not fail again
        return 141  # 128 + SIGPIPE, as a shell reports a command killed by it
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt) or _Interrupt.seen:
            wrote = getattr(args, "wrote", [])
            kept = ("the cells stored so far are kept; rerun the same command to resume"
                    if args.command == "sweep" else
                    f"{', '.join(map(str, wrote))} had been written whole; nothing else was "
                    "left under a final name" if wrote else
                    "nothing was left under a final name")
            sys.stderr.write(f"mjfuzzy {args.command}: interrupted; {kept}\n")
            return 130
        if isinstance(exc, MjfuzzyError):
            sys.stderr.write(f"mjfuzzy {args.command}: error: {exc}\n")
            return 2
        raise
    finally:
        signal.signal(signal.SIGINT, previous)
