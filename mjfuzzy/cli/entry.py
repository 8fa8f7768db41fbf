"""The ``mjfuzzy`` entry point: the checks before a command, and its exit statuses.

Only the standard library is imported at module level: :func:`main` installs its SIGINT
handler first and imports numpy, MuJoCo and the commands under it, so a Ctrl-C at any
moment (during those imports too) is one line and exit 130. Called as the process's
entry (the console script, ``python -m mjfuzzy.cli``: ``argv`` None), it also guards the
process's own streams: a closed stdin, stdout or stderr, a stdout that cannot be written
(``/dev/full``), an encoding that lacks a character (``LC_ALL=C``), and a Ctrl-C that
arrives after the command finished, until the interpreter exits.
"""

from __future__ import annotations

import atexit
import os
import signal
import sys
import threading
import time

from .early import PENDING, is_the_command

__all__ = ["main"]


class _Interrupt:
    """SIGINT: remember it, then raise KeyboardInterrupt as Python does.

    A terminal's Ctrl-C also reaches ffmpeg, which may die first; the failure that then
    surfaces (a broken pipe, a RenderError) is still reported as the interruption. The
    ``seen`` flag also tells a KeyboardInterrupt that user code raised itself from a real
    signal (:func:`mjfuzzy.scenario.usercode.real_interrupt` reads it).
    """

    seen = False
    #: Set by :func:`main` once it has the interruption in hand (its one line is next).
    handled = False

    def __call__(self, signum, frame):
        first = not type(self).seen
        type(self).seen = True
        if first:  # a raise can be lost (see _watch): make sure one lands
            threading.Thread(target=_watch, name="mjfuzzy-sigint-watch", daemon=True).start()
        raise KeyboardInterrupt


def _watch(every: float = 0.05, tries: int = 200) -> None:
    """Send SIGINT again until :func:`main` has handled the first: the KeyboardInterrupt
    the handler raises is lost where Python cannot raise it (a weakref's callback, a
    ``__del__``, numba's ctypes callbacks) or where C code clears any error it meets, and
    the command would then run on as if no Ctrl-C had come."""
    for _ in range(tries):
        time.sleep(every)
        if _Interrupt.handled:
            return
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except OSError:
            return


class _Unraisable:
    """``sys.unraisablehook`` while the command runs: a Ctrl-C whose KeyboardInterrupt
    landed where Python cannot raise it (a weakref's callback, a ``__del__``: importlib's
    module locks have one) would be printed as "Exception ignored ... Traceback"; it is not
    printed, and :func:`_watch` sends it again until the command has it in hand. Anything
    else goes to the hook that was in place."""

    def __init__(self, previous):
        self.previous = previous

    def __call__(self, unraisable):
        if unraisable.exc_type is not None and issubclass(unraisable.exc_type,
                                                          KeyboardInterrupt) \
                and _Interrupt.seen:
            return  # (the watch sends it again: see _watch)
        self.previous(unraisable)


class _Late:
    """SIGINT once the command has finished (its results written, its output flushed),
    while the interpreter shuts down: one line, exit 130 at once (Python's own handler
    would raise where nothing catches it, and the process died silently)."""

    def __init__(self, prog: str, done: str):
        self.prog, self.done = prog, done

    def __call__(self, signum, frame):
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            sys.stdout.flush()
        except Exception:  # noqa: BLE001, S110 - exiting anyway; stdout may be the fault
            pass
        line = f"{self.prog}: interrupted after it had finished; {self.done}\n"
        os.write(2, line.encode("ascii", "backslashreplace"))
        os._exit(130)


class _StdoutFailed(Exception):
    """Standard output could not be written (``/dev/full``, an I/O error)."""


class _GuardedStdout:
    """The process's stdout, whose write errors (other than a closed pipe) are
    :class:`_StdoutFailed`, not an OSError a command could take for one of its files."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise _StdoutFailed(exc.strerror or str(exc)) from None

    def flush(self):
        try:
            return self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise _StdoutFailed(exc.strerror or str(exc)) from None

    def __getattr__(self, name):
        return getattr(self._stream, name)


class _State:
    """What the handlers need to know of the command as it goes."""

    def __init__(self, argv):
        self.argv = argv
        self.args = None
        self.running = False  # inside the command itself (after parsing)
        names = [a for a in argv if not a.startswith("-")]
        self.command = names[0] if names else None

    @property
    def prog(self) -> str:
        command = getattr(self.args, "command", None) or self.command
        return f"mjfuzzy {command}" if command else "mjfuzzy"

    @property
    def wrote(self) -> list:
        """What the command said it wrote, then every other target it moved into place
        (:mod:`mjfuzzy.output.locks` records them), each once."""
        wrote = list(getattr(self.args, "wrote", []) or [])
        locks = sys.modules.get("mjfuzzy.output.locks")  # imported by then, if it wrote
        for path in (locks._owned.get("written", []) if locks is not None else []):
            if str(path).rstrip("/") not in {str(w).rstrip("/") for w in wrote}:
                wrote.append(path)
        return wrote


def _devnull_on_closed_fds() -> set:
    """Open ``/dev/null`` on each of the fds 0, 1, 2 that is closed (so no file the
    command opens takes their number, and a child such as ffmpeg inherits no stranger);
    returns the ones that were closed."""
    closed = set()
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            closed.add(fd)
    for fd in sorted(closed):  # the lowest free number: fd itself
        got = os.open(os.devnull, os.O_RDWR)
        if got != fd:
            os.dup2(got, fd)
            os.close(got)
    if 2 in closed or sys.stderr is None:
        sys.stderr = open(os.devnull, "w")  # noqa: SIM115 - the process's, kept open
    return closed


def _degrading(stream):
    """``stream`` set to write a character its encoding lacks as an escape
    (``\\xa7``), not to fail (an ASCII locale)."""
    encoding = (getattr(stream, "encoding", None) or "").lower().replace("-", "")
    if encoding != "utf8" and hasattr(stream, "reconfigure"):
        try:
            stream.reconfigure(errors="backslashreplace")
        except Exception:  # noqa: BLE001, S110 - a stream that cannot be changed is kept
            pass
    return stream


def _kept(state: _State) -> str:
    wrote = state.wrote
    if state.command == "sweep" and state.args is not None:
        return "the cells stored so far are kept; rerun the same command to resume"
    if wrote:
        return (f"{', '.join(map(str, wrote))} had been written whole; nothing else was "
                "left under a final name")
    return "nothing was left under a final name"


def _done(state: _State) -> str:
    wrote = state.wrote
    if wrote:
        return f"{', '.join(map(str, wrote))} had been written whole"
    return "its output was complete"


#: The exit statuses, as ``mjfuzzy --help`` ends with them.
EXIT_STATUSES = ("exit status: 0 done (whatever the run's outcome); 1 check found an error; "
                 "2 bad input or a fault, one line on stderr (a user controller that raised, "
                 "exited or ran past --step-timeout; a full disk; a standard output that "
                 "cannot be written or is closed); 3 run --strict did not settle; 130 "
                 "interrupted (Ctrl-C at any moment: nothing partial is left under a final "
                 "name, and the line names what had been written whole); 141 the reader of "
                 "the output went away (mjfuzzy list | head)")

#: The status the command returned, for :func:`_last` (None: it did not return one).
_STATUS: list = [None]


def _last() -> None:
    """The last exit handler (registered first; they run in reverse): a Ctrl-C from here
    on is ignored, and once the command returned a status the process ends at once with it
    (its streams flushed): what is left of the interpreter's shutdown (tearing down
    numpy, MuJoCo, numba: a third of a second and more) writes nothing of the command's,
    and during it Python would reset a handler of its own to the default, so a Ctrl-C
    then killed the process silently."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    rc = _STATUS[0]
    if rc is None or not is_the_command():
        return
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001, S110 - exiting anyway; reported before if it was
            pass
    os._exit(rc if isinstance(rc, int) and 0 <= rc <= 255 else 1)


def _quiet_stdout() -> None:
    """Point fd 1 at /dev/null, so Python's flush at exit cannot fail again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)


def main(argv=None) -> int:
    """Entry point of the ``mjfuzzy`` console script.

    Exit status: 0 done (whatever the run's outcome), 2 bad input or a fault (one line on
    stderr: a user controller that raised or exited, a stdout that cannot be written),
    3 ``run --strict`` and the run did not settle, 130 interrupted (Ctrl-C, at any moment;
    no partial file is left under a final name, and the line names what had been
    written whole), 141 the output's reader closed the pipe.

    Parameters
    ----------
    argv : list of str or None
        The arguments (None: ``sys.argv[1:]``, and this call is the process's entry: it
        also guards the process's streams and its exit, see the module's docstring).

    Returns
    -------
    int
        The exit status (``check`` also returns 1 when it finds an error).
    """
    process = argv is None
    locks = sys.modules.get("mjfuzzy.output.locks")
    if locks is not None:  # an earlier call's in this process
        locks._owned["written"] = []
    state = _State(list(sys.argv[1:] if argv is None else argv))
    _Interrupt.seen = _Interrupt.handled = False
    try:
        previous = signal.signal(signal.SIGINT, _Interrupt())
    except ValueError:  # not the main thread: the signal is not this call's to handle
        previous = None
    hook = sys.unraisablehook
    if previous is not None:
        sys.unraisablehook = _Unraisable(hook)
    rc = None
    try:
        if process and PENDING.seen:  # a Ctrl-C while the package was importing
            raise KeyboardInterrupt
        if process:
            # the last of the exit handlers (they run in reverse): see _last
            atexit.register(_last)
            if 1 in _devnull_on_closed_fds():
                sys.stderr.write(f"{state.prog}: error: standard output is closed; give "
                                 "it a file, a pipe or /dev/null (> /dev/null)\n")
                rc = 2
                return rc
            sys.stdout = _GuardedStdout(_degrading(sys.stdout))
            _degrading(sys.stderr)
        rc = _run(state)
        if process:
            _STATUS[0] = 0 if rc is None else rc
        return rc
    except BrokenPipeError:  # the reader went away (mjfuzzy list | head): no traceback
        _quiet_stdout()
        rc = 141  # 128 + SIGPIPE, as a shell reports a command killed by it
        return rc
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt) or _Interrupt.seen:
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C: the same line
            _Interrupt.handled = True
            _say(f"{state.prog}: interrupted; {_kept(state)}")
            rc = 130
            return rc
        if isinstance(exc, _StdoutFailed):
            _quiet_stdout()
            done = f"; {_done(state)}" if state.wrote else ""
            _say(f"{state.prog}: error: cannot write to standard output ({exc}){done}")
            rc = 2
            return rc
        if isinstance(exc, SystemExit) and state.running:  # not argparse's: code it ran
            _say(f"{state.prog}: error: code the command ran called sys.exit({exc.code!r}) "
                 "(user code: a controller or module of yours; mjfuzzy never exits so)")
            rc = 2
            return rc
        if _is_mjfuzzy_error(exc):
            _say(f"{state.prog}: error: {exc}")
            rc = 2
            return rc
        raise
    finally:
        if process and rc is not None:
            _STATUS[0] = rc
        if previous is not None:
            if not process:  # the caller's handler is back: no more of ours
                _Interrupt.handled = True
                signal.signal(signal.SIGINT, previous)
                sys.unraisablehook = hook
            elif rc in (None, 130):
                signal.signal(signal.SIGINT, signal.SIG_IGN)
            else:
                signal.signal(signal.SIGINT, _Late(state.prog, _done(state)))


def _say(line: str) -> None:
    try:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    except Exception:  # noqa: BLE001 - a stderr that fails: the raw fd, then nothing
        try:
            os.write(2, (line + "\n").encode("ascii", "backslashreplace"))
        except OSError:
            pass


def _is_mjfuzzy_error(exc) -> bool:
    errors = sys.modules.get("mjfuzzy.errors")  # imported by then, if it raised one
    return errors is not None and isinstance(exc, errors.MjfuzzyError)


def _run(state: _State) -> int:
    """Parse and run the command (the heavy imports happen here, under the handler)."""
    # deferred: numpy and MuJoCo, after the SIGINT handler (a Ctrl-C here is one line)
    from ..plants.gl import import_mujoco

    import_mujoco()  # every command imports MuJoCo: a MUJOCO_GL that cannot load is one line
    from .parser import build_parser

    parser = build_parser()
    if parser.epilog is None:
        parser.epilog = EXIT_STATUSES
    args = parser.parse_args(state.argv)
    args.argv = list(state.argv)
    state.args = args
    if getattr(args, "out", None) is not None and not str(args.out).strip():
        # an empty --out would fall back to the default folder, which was not asked for
        sys.stderr.write(f"mjfuzzy {args.command}: error: --out needs a folder or file name; "
                         f"got {args.out!r} (see 'mjfuzzy {args.command} --help')\n")
        return 2
    # deferred: the output claims (fcntl), only once a command runs
    from ..output.staging import owning
    from ..scenario import usercode

    limit = (usercode._LIMIT[0], os.environ.get(usercode.STEP_TIMEOUT_ENV))
    try:
        if getattr(args, "step_timeout", None) is not None:
            usercode.set_step_limit(usercode.check_limit(args.step_timeout))
        usercode.step_limit()  # a bad MJFUZZY_STEP_TIMEOUT: one line before anything runs
        state.running = True
        with owning(getattr(args, "wait", False), args.command):  # one writer per target
            rc = args.func(args)
        state.running = False
    finally:  # a call in-process (a test) leaves the limit as it found it
        usercode._LIMIT[0] = limit[0]
        if limit[1] is None:
            os.environ.pop(usercode.STEP_TIMEOUT_ENV, None)
        else:
            os.environ[usercode.STEP_TIMEOUT_ENV] = limit[1]
    sys.stdout.flush()  # a closed pipe fails here, inside the handler in main
    return rc
