"""MuJoCo's warnings, routed into Python logging and into the run's events.

Without a handler MuJoCo appends every warning to ``MUJOCO_LOG.TXT`` in the working
directory. Importing this module installs a handler (``mujoco.set_mju_user_warning``)
that logs the text on the ``mjfuzzy.mujoco`` logger and keeps the latest messages, so a
plant can put MuJoCo's own words into the event that ends a run.
"""

from __future__ import annotations

import collections
import logging

import mujoco

__all__ = ["LOGGER", "install", "take_messages"]

LOGGER = logging.getLogger("mjfuzzy.mujoco")
# No stray "MuJoCo: ..." lines on stderr (Python's last-resort handler): the texts reach
# the user through the run's events and errors; configure logging to see them live.
LOGGER.addHandler(logging.NullHandler())
_recent: collections.deque[str] = collections.deque(maxlen=32)


def _on_warning(message: str) -> None:
    text = " ".join(str(message).split())
    _recent.append(text)
    LOGGER.warning("MuJoCo: %s", text)


def install() -> None:
    """Route MuJoCo's warnings here (idempotent; called on import)."""
    mujoco.set_mju_user_warning(_on_warning)


def take_messages() -> list[str]:
    """The warning texts received since the last call, oldest first."""
    out = list(_recent)
    _recent.clear()
    return out


install()
