"""Progress of long work, through tqdm, shared by every long command.

On a terminal: one redrawn bar, shown only once the work has taken ``delay`` seconds
(short runs stay silent). Elsewhere (a log file, CI): the same text, one line per update,
at most every ``line_interval`` seconds and a last line at the end, instead of a bar
redrawn with carriage returns that a log would keep as one long line.
"""

from __future__ import annotations

import sys

from tqdm import tqdm

__all__ = ["progress_bar"]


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


def progress_bar(total: int, desc: str, unit: str = "step", *, stream=None, delay: float = 2.0,
                 line_interval: float = 2.0, enabled: bool = True, initial: int = 0) -> tqdm:
    """A tqdm bar for ``total`` units of work (use as a context manager, ``.update(n)``)."""
    stream = sys.stderr if stream is None else stream
    tty = hasattr(stream, "isatty") and stream.isatty()
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, disable=not enabled,
                leave=True,
                file=stream if tty else _Lines(stream), delay=delay,
                mininterval=0.2 if tty else line_interval, dynamic_ncols=tty,
                ncols=None if tty else 80, ascii=not tty)
