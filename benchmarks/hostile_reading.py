"""Hostile cases of issue 31, topic "reading": input paths that are not files (a FIFO, a
device, a socket) and TOML nested past the parser's depth, for each command that reads
them. Run through ``benchmarks/hostile.py --topic reading``; the FIFO cases time out
(blocked on ``open``) where the code reads without checking.
"""

from __future__ import annotations

import os
import socket

from hostile import Case

DEEP = "a = " + "[" * 5000 + "]" * 5000 + "\n"


def _fifo(name):
    def setup(tmp):
        os.mkfifo(tmp / name)
    return setup


def _socket(name):
    def setup(tmp):
        s = socket.socket(socket.AF_UNIX)
        s.bind(str(tmp / name))
        return s  # kept open while the case runs
    return setup


def _deep(tmp):
    (tmp / "deep.toml").write_text(DEEP)


SWEEP_OUT = ["--out", "o", "--no-report"]
CASES = [
    Case("a FIFO as the scenario file: run", ["run", "s.toml", "--steps", "5"],
         setup=_fifo("s.toml"), timeout=60),
    Case("a FIFO as the scenario file: check", ["check", "s.toml"], setup=_fifo("s.toml"),
         timeout=60),
    Case("a FIFO as the scenario file: compare", ["compare", "s.toml", "--steps", "5"],
         setup=_fifo("s.toml"), timeout=60),
    Case("a FIFO as the scenario file: video", ["video", "s.toml", "--steps", "5"],
         setup=_fifo("s.toml"), timeout=60),
    Case("a FIFO as the sweep file", ["sweep", "s.toml", *SWEEP_OUT], setup=_fifo("s.toml"),
         timeout=60),
    Case("a FIFO as the MJCF model: init", ["init", "m.xml", "--out", "s.toml"],
         setup=_fifo("m.xml"), timeout=60),
    Case("/dev/zero as the scenario file: run", ["run", "/dev/zero", "--steps", "5"],
         timeout=60),
    Case("/dev/zero as the sweep file", ["sweep", "/dev/zero", *SWEEP_OUT], timeout=60),
    Case("/dev/null as the scenario file: check", ["check", "/dev/null"], timeout=60),
    Case("a socket as the scenario file: run", ["run", "s.toml", "--steps", "5"],
         setup=_socket("s.toml"), timeout=60),
    Case("TOML nested 5000 deep: run", ["run", "deep.toml", "--steps", "5"], setup=_deep),
    Case("TOML nested 5000 deep: check", ["check", "deep.toml"], setup=_deep),
    Case("TOML nested 5000 deep: sweep", ["sweep", "deep.toml", *SWEEP_OUT], setup=_deep),
]
