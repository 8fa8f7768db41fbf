"""``--update-docs``: publish a command's output into a checkout's docs/, on the pinned
floating-point path (``reproduce``, ``beyond``, ``robots``, ``sweep``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ..errors import ConfigError

__all__ = ["docs_run"]


def docs_run(args, writes: str) -> None:
    """``--update-docs``: check this is a checkout, then go on in a fresh process on the
    pinned floating-point path (the published numbers come from one path; numpy reads
    its dispatch settings only when it loads).

    Parameters
    ----------
    args : argparse.Namespace
        The command's options; ``args.argv`` is the command line rerun as
        ``python -m mjfuzzy.cli ...``.
    writes : str
        What the command will write, for the error outside a checkout.

    Raises
    ------
    ConfigError
        The current folder is not the top of an mjfuzzy checkout.

    Notes
    -----
    Off the pinned path this does not return: the process is replaced
    (:func:`os.execve`) by the same command on it.
    """
    # deferred: the numerics settings, only with --update-docs
    from ..studies.numerics import is_pinned, pinned_env

    if not Path("docs").is_dir() or not Path("README.md").is_file():
        raise ConfigError(f"--update-docs writes {writes}: run it from the top of an "
                          "mjfuzzy checkout")
    if not is_pinned():
        sys.stdout.flush()
        os.execve(sys.executable, [sys.executable, "-m", "mjfuzzy.cli", *args.argv],
                  pinned_env())
