import io
import math
import time

import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.output.progress import DEFAULT_DELAY, DELAY_ENV, _default_delay, progress_bar

# they wait on other processes or on the clock: CI also runs them beside two busy
# processes (.ci/run, pytest -m timing)
pytestmark = pytest.mark.timing


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_not_a_terminal_gets_one_line_per_update():
    s = io.StringIO()
    with progress_bar(40, "sim", stream=s, delay=0, line_interval=0.02) as bar:
        for _ in range(40):
            time.sleep(0.002)
            bar.update(1)
    text = s.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert len(lines) >= 3 and all(line.startswith("sim:") for line in lines)
    assert "40/40" in lines[-1] and "100%" in lines[-1]
    assert max(len(line) for line in lines) <= 80


def test_a_terminal_gets_a_redrawn_bar():
    s = _Tty()
    with progress_bar(10, "sim", stream=s, delay=0) as bar:
        bar.update(10)
    assert "\r" in s.getvalue() and "10/10" in s.getvalue()


def test_short_work_is_silent():
    # a delay no machine reaches, however loaded: what is tested is that a bar waits
    for stream in (io.StringIO(), _Tty()):
        with progress_bar(10, "sim", stream=stream, delay=3600.0) as bar:
            bar.update(10)
        assert stream.getvalue() == ""


@pytest.mark.parametrize("value,shown", [("0", True), ("inf", False), ("3600", False)])
def test_the_environment_sets_the_default_delay(monkeypatch, value, shown):
    monkeypatch.setenv(DELAY_ENV, value)
    s = io.StringIO()
    with progress_bar(10, "sim", stream=s) as bar:
        bar.update(10)
    assert ("10/10" in s.getvalue()) is shown
    # an explicit delay is the caller's: the environment does not override it
    s = io.StringIO()
    with progress_bar(10, "sim", stream=s, delay=0) as bar:
        bar.update(10)
    assert "10/10" in s.getvalue()


def test_the_default_delay_and_bad_values(monkeypatch):
    monkeypatch.delenv(DELAY_ENV, raising=False)
    assert _default_delay() == DEFAULT_DELAY == 2.0
    monkeypatch.setenv(DELAY_ENV, " inf ")
    assert math.isinf(_default_delay())
    for bad in ("soon", "-1", "nan"):
        monkeypatch.setenv(DELAY_ENV, bad)
        with pytest.raises(ConfigError, match=f"{DELAY_ENV}=.*a number >= 0"):
            _default_delay()
