"""A Ctrl-C whose KeyboardInterrupt is lost is sent again until the command has it: where
Python cannot raise it (a weakref's callback, a ``__del__``: importlib's module locks have
one, so it happens during the imports; numba's ctypes callbacks) or where C code clears
whatever error it meets, the command ran on as if no Ctrl-C had come (seen in
``.ci/run``'s rerun of the timing tests beside two busy processes).

Catches: a lost interrupt that stays lost, the watch going on after the command has the
interrupt in hand, the unraisable hook printing the interrupt or swallowing other errors."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytestmark = pytest.mark.timing  # it waits on the watch's thread

WATCH = """
import signal, time
from mjfuzzy.cli import entry
handler = entry._Interrupt()
signal.signal(signal.SIGINT, handler)
try:
    handler(signal.SIGINT, None)  # the first Ctrl-C: it starts the watch and raises
except KeyboardInterrupt:
    pass  # ... and C code swallows it
try:
    time.sleep(5)
    print("lost")
except KeyboardInterrupt:
    entry._Interrupt.handled = True  # what main does once it has it
    print("raised again")
try:
    time.sleep(0.5)
    print("quiet")
except KeyboardInterrupt:
    print("sent after it was handled")
"""

HOOK = """
import sys
from mjfuzzy.cli import entry
got = []
entry._Interrupt.seen = True  # the command's handler saw a real SIGINT
sys.unraisablehook = entry._Unraisable(lambda u: got.append(u.exc_type.__name__))
class Interrupted:
    def __del__(self):
        raise KeyboardInterrupt
class Broken:
    def __del__(self):
        raise ValueError("not an interrupt")
Interrupted()
Broken()
print(got)
"""


def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True)
    assert "Traceback" not in out.stderr, out.stderr
    return out.stdout.split()


def test_a_lost_interrupt_is_sent_again_until_it_is_handled_and_then_not():
    assert _run(WATCH) == ["raised", "again", "quiet"]


def test_the_hook_keeps_a_lost_interrupt_quiet_and_passes_anything_else_on():
    assert _run(HOOK) == ["['ValueError']"]
