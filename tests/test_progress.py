import io
import time

from mjfuzzy.loop.progress import progress_bar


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
    for stream in (io.StringIO(), _Tty()):
        with progress_bar(10, "sim", stream=stream, delay=2.0) as bar:
            bar.update(10)
        assert stream.getvalue() == ""
