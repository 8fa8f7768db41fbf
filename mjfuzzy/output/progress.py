"""Progress of long work, through tqdm, shared by every long command.

On a terminal: one redrawn bar, shown only once the work has taken ``delay`` seconds
(short runs stay silent). Elsewhere (a log file, CI): the same text, one line per update,
at most every ``line_interval`` seconds and a last line at the end, instead of a bar
redrawn with carriage returns that a log would keep as one long line.

The environment variable :data:`DELAY_ENV` (seconds, ``>= 0`` or ``inf``) replaces the
default ``delay``: ``0`` shows every bar from the start, ``inf`` none. Tests set it so that
what they see does not depend on how fast the machine runs.
"""

from __future__ import annotations

import math
import os
import sys

from tqdm import tqdm

from ..errors import ConfigError

__all__ = ["progress_bar", "DELAY_ENV", "DEFAULT_DELAY"]

#: Environment variable that replaces the default delay before a bar shows (seconds).
DELAY_ENV = "MJFUZZY_PROGRESS_DELAY"
#: Seconds of work before a bar shows, unless :data:`DELAY_ENV` says otherwise.
DEFAULT_DELAY = 2.0


def _default_delay() -> float:
    """:data:`DEFAULT_DELAY`, or :data:`DELAY_ENV` where it is set (ConfigError if it is not
    a number of seconds >= 0)."""
    text = os.environ.get(DELAY_ENV, "").strip()
    if not text:
        return DEFAULT_DELAY
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value >= 0:
        raise ConfigError(f"{DELAY_ENV}={text!r}: expected the seconds of work before a "
                          "progress bar shows (a number >= 0, or inf for never); unset it "
                          f"for the default {DEFAULT_DELAY:g} s")
    return value


class _Lines:
    """A stream for tqdm that ends every redraw with a newline (non-terminal output)."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, text: str) -> None:
        text = text.replace("\r", "").strip()
        if text:
            self.stream.write(text + "\n")

    def flush(self) -> None:
        self.stream.flush()


def progress_bar(total: int, desc: str, unit: str = "step", *, stream=None,
                 delay: float | None = None, line_interval: float = 2.0, enabled: bool = True,
                 initial: int = 0) -> tqdm:
    """A tqdm bar for ``total`` units of work (use as a context manager, ``.update(n)``).

    ``delay``: seconds of work before the bar shows (None: :data:`DEFAULT_DELAY`, or
    :data:`DELAY_ENV` where it is set).
    """
    stream = sys.stderr if stream is None else stream
    delay = _default_delay() if delay is None else delay
    if math.isinf(delay):  # never shows: tqdm would still time it
        enabled = False
    tty = hasattr(stream, "isatty") and stream.isatty()
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, disable=not enabled,
                leave=True,
                file=stream if tty else _Lines(stream), delay=delay,
                mininterval=0.2 if tty else line_interval, dynamic_ncols=tty,
                ncols=None if tty else 80, ascii=not tty)
