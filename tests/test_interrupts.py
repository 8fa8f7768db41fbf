"""A Ctrl-C that lands where Python cannot raise it (a weakref's callback or a ``__del__``:
importlib's module locks have one, so it happens during the imports) is sent again rather
than printed as "Exception ignored ... Traceback" and lost.

Catches: the hook swallowing the interrupt (the command then runs on), printing it, or
taking other unraisable errors for interrupts."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytestmark = pytest.mark.timing  # it waits on a helper thread

CODE = """
import signal, sys, time
from mjfuzzy.cli import entry
got = []
entry._Interrupt.seen = True  # the command's handler saw a real SIGINT
sys.unraisablehook = entry._Unraisable(lambda u: got.append("printed " + u.exc_type.__name__))
signal.signal(signal.SIGINT, lambda s, f: got.append("again"))
class Interrupted:
    def __del__(self):
        raise KeyboardInterrupt
class Broken:
    def __del__(self):
        raise ValueError("not an interrupt")
Interrupted()
t0 = time.monotonic()
while "again" not in got and time.monotonic() - t0 < 10:
    time.sleep(0.01)
Broken()
print(got)
"""


def test_an_interrupt_python_cannot_raise_is_sent_again_and_nothing_else_is():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True,
                         timeout=60, check=True)
    assert out.stdout.strip() == "['again', 'printed ValueError']", out.stdout + out.stderr
    assert "Traceback" not in out.stderr
