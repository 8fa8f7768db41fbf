"""User code (a ``python:MODULE:CLASS`` controller): whatever it raises or however it
exits is reported as its own doing, and each call it gets has a time limit.

:func:`call` runs one call of the user's (its module's import, ``CLASS()``, ``reset``,
``act``, ``observe``) and turns what escapes it into one :class:`~mjfuzzy.errors.ConfigError`
naming the controller and the call: an exception, ``sys.exit(N)`` (which would otherwise
end mjfuzzy with the user's status: 0 with nothing written, or 3, "did not settle"), a
KeyboardInterrupt it raised itself (not a Ctrl-C: a real one still interrupts), or a call
that ran past the per-call limit.

The limit (:func:`step_limit`): ``--step-timeout SECONDS`` on the command line (which
calls :func:`set_step_limit`), else the environment variable ``MJFUZZY_STEP_TIMEOUT``,
else :data:`DEFAULT_STEP_TIMEOUT` (10 s); 0 turns it off. On the main thread it is a
SIGALRM timer (``signal.setitimer``), which also stops a ``time.sleep``; on another thread
(a sweep's Dask worker) a watchdog raises in that thread. Either way Python code is
stopped at its next bytecode: a call stuck inside C code that never returns (a huge
numpy operation) is stopped only when that code returns.
"""

from __future__ import annotations

import ctypes
import math
import os
import signal
import threading
import time

from ..errors import ConfigError, MjfuzzyError

__all__ = ["DEFAULT_STEP_TIMEOUT", "STEP_TIMEOUT_ENV", "StepTimeout", "call", "failure",
           "real_interrupt", "set_step_limit", "step_limit"]

#: The per-call limit on user code when nothing sets one, in seconds.
DEFAULT_STEP_TIMEOUT = 10.0
#: The environment variable that sets the limit (seconds; 0: none), below the CLI flag.
STEP_TIMEOUT_ENV = "MJFUZZY_STEP_TIMEOUT"
_LIMIT: list = [None]  # set_step_limit's value (None: the environment's, or the default)


class StepTimeout(BaseException):  # noqa: N818 - not an Exception: user code cannot catch it
    """A call of user code ran past the per-call limit (raised inside that call)."""


def check_limit(value, where: str = "--step-timeout") -> float:
    """``value`` as a limit in seconds (0: none).

    Raises
    ------
    ConfigError
        Not a number, negative, NaN or infinite.
    """
    try:
        seconds = float(value)
    except (TypeError, ValueError):
        seconds = math.nan
    if not math.isfinite(seconds) or seconds < 0 or isinstance(value, bool):
        raise ConfigError(f"{where} must be a number of seconds >= 0 (0: no limit); got "
                          f"{value!r}")
    return seconds


def set_step_limit(seconds) -> None:
    """Set the per-call limit on user code for this process (None: back to the
    environment's ``MJFUZZY_STEP_TIMEOUT``, or the default); the environment variable is
    set too, so the processes this one starts (Dask workers) keep it."""
    _LIMIT[0] = None if seconds is None else check_limit(seconds)
    if seconds is not None:
        os.environ[STEP_TIMEOUT_ENV] = repr(_LIMIT[0])


def step_limit() -> float:
    """The per-call limit on user code in seconds (0: none); see the module's docstring.

    Raises
    ------
    ConfigError
        ``MJFUZZY_STEP_TIMEOUT`` is set to something that is not a limit.
    """
    if _LIMIT[0] is not None:
        return _LIMIT[0]
    env = os.environ.get(STEP_TIMEOUT_ENV)
    if env is None or not env.strip():
        return DEFAULT_STEP_TIMEOUT
    return check_limit(env.strip(), STEP_TIMEOUT_ENV)


def real_interrupt() -> bool:
    """Whether a KeyboardInterrupt seen now comes from a real SIGINT: the mjfuzzy
    command's handler records one (``seen``); under any other handler it is taken as
    real."""
    seen = getattr(signal.getsignal(signal.SIGINT), "seen", None)
    return True if seen is None else bool(seen)


def failure(name: str, what: str, exc: BaseException, limit: float | None = None):
    """The one-line :class:`ConfigError` for user code's ``exc`` in the call ``what``
    (e.g. ``"act() at k = 5"``); a real Ctrl-C is raised again, as it was."""
    if isinstance(exc, KeyboardInterrupt) and real_interrupt():
        raise exc
    head = f"controller {name!r}: {what}"
    if isinstance(exc, SystemExit):
        return ConfigError(f"{head} called sys.exit({exc.code!r}) (user code; a controller "
                           "must return, or raise an exception)")
    if isinstance(exc, KeyboardInterrupt):
        return ConfigError(f"{head} raised KeyboardInterrupt with no Ctrl-C (user code)")
    if isinstance(exc, StepTimeout):
        return ConfigError(f"{head} ran past the limit of {limit:g} s per call (user code; "
                           f"--step-timeout SECONDS or {STEP_TIMEOUT_ENV} sets it, 0 for "
                           "none)")
    return ConfigError(f"{head} failed ({type(exc).__name__}: {exc}) (user code)")


def call(name: str, what: str, fn, *args, limit: float | None = None):
    """``fn(*args)``, user code, under the per-call limit (``limit`` None: :func:`step_limit`).

    Raises
    ------
    ConfigError
        From :func:`failure`, for anything but an mjfuzzy error (raised as it is) and a
        real Ctrl-C (raised again).
    """
    limit = step_limit() if limit is None else limit
    try:
        with _Deadline(limit):
            return fn(*args)
    except MjfuzzyError:
        raise
    except BaseException as exc:  # noqa: BLE001 - user code: every way out is reported
        raise failure(name, what, exc, limit) from None


class _Deadline:
    """``with _Deadline(seconds):`` raises :class:`StepTimeout` in the block past
    ``seconds`` (0: never)."""

    def __init__(self, seconds: float):
        self.seconds = seconds
        self.armed = False
        self.previous = None
        self.watched = False

    def _alarm(self, signum, frame):
        if self.armed:
            self.armed = False
            raise StepTimeout

    def __enter__(self):
        if self.seconds <= 0:
            return self
        main = threading.current_thread() is threading.main_thread()
        if main and hasattr(signal, "setitimer") and signal.getitimer(signal.ITIMER_REAL)[0] == 0:
            self.previous = signal.signal(signal.SIGALRM, self._alarm)
            self.armed = True
            signal.setitimer(signal.ITIMER_REAL, self.seconds)
        else:  # another thread, or a timer of someone else's running: the watchdog
            self.watched = True
            _WATCHDOG.arm(self.seconds)
        return self

    def __exit__(self, *exc):
        if self.previous is not None:
            self.armed = False
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self.previous)
        elif self.watched and _WATCHDOG.disarm() and exc[0] is None:
            raise StepTimeout  # it fired as the call returned: past the limit all the same
        return False


class _Watchdog:
    """One daemon thread that raises :class:`StepTimeout` in a thread past its deadline
    (``PyThreadState_SetAsyncExc``)."""

    def __init__(self):
        self.cond = threading.Condition()
        self.deadlines: dict[int, float] = {}
        self.fired: set[int] = set()
        self.thread = None

    def arm(self, seconds: float) -> None:
        with self.cond:
            self.deadlines[threading.get_ident()] = time.monotonic() + seconds
            if self.thread is None or not self.thread.is_alive():
                self.thread = threading.Thread(target=self._watch, name="mjfuzzy-step-limit",
                                               daemon=True)
                self.thread.start()
            self.cond.notify()

    def disarm(self) -> bool:
        """Whether the deadline had passed (the pending exception, if not raised yet, is
        withdrawn)."""
        ident = threading.get_ident()
        with self.cond:
            self.deadlines.pop(ident, None)
            fired = ident in self.fired
            self.fired.discard(ident)
            if fired:
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(ident), None)
        return fired

    def _watch(self) -> None:
        with self.cond:
            while True:
                now = time.monotonic()
                for ident, end in list(self.deadlines.items()):
                    if end <= now:
                        del self.deadlines[ident]
                        self.fired.add(ident)
                        ctypes.pythonapi.PyThreadState_SetAsyncExc(
                            ctypes.c_ulong(ident), ctypes.py_object(StepTimeout))
                wait = min(self.deadlines.values(), default=now + 60) - now
                self.cond.wait(max(wait, 0.001))


_WATCHDOG = _Watchdog()
