"""MuJoCo's warnings, routed into Python logging and into the run's events.

Without a handler MuJoCo appends every warning to ``MUJOCO_LOG.TXT`` in the working
directory. Importing this module installs a handler (``mujoco.set_mju_user_warning``)
that logs the text on the ``mjfuzzy.mujoco`` logger and keeps the latest messages, so a
plant can put MuJoCo's own words into the event that ends a run.
"""

from __future__ import annotations

import collections
import logging
import threading

import mujoco

__all__ = ["LOGGER", "install", "take_messages"]

LOGGER = logging.getLogger("mjfuzzy.mujoco")
# No stray "MuJoCo: ..." lines on stderr (Python's last-resort handler): the texts reach
# the user through the run's events and errors; configure logging to see them live.
LOGGER.addHandler(logging.NullHandler())
_recent: collections.deque[str] = collections.deque(maxlen=32)
# the same texts per thread that raised them: a batch's lanes step on one thread each, and
# MuJoCo calls the handler on the thread that runs the simulation
_mine = threading.local()


def _own() -> collections.deque[str]:
    if not hasattr(_mine, "recent"):
        _mine.recent = collections.deque(maxlen=32)
    return _mine.recent


def _on_warning(message: str) -> None:
    text = " ".join(str(message).split())
    _recent.append(text)
    _own().append(text)
    LOGGER.warning("MuJoCo: %s", text)


def install() -> None:
    """Route MuJoCo's warnings here (idempotent; called on import)."""
    mujoco.set_mju_user_warning(_on_warning)


def take_messages(own_thread: bool = False) -> list[str]:
    """The warning texts received since the last call, oldest first; with ``own_thread``,
    only those raised on the calling thread (by simulations it ran itself: a one-thread
    batch, ``mj_step``), which other threads' calls then no longer take."""
    if own_thread:
        out = list(_own())
        _own().clear()
        for text in out:
            try:
                _recent.remove(text)
            except ValueError:  # taken by a call that took every thread's
                pass
        return out
    out = list(_recent)
    _recent.clear()
    _own().clear()
    return out


install()
