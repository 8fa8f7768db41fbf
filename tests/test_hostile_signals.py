"""Issue 31: Ctrl-C at any moment, user code that exits, raises or hangs, and standard
output that cannot be written.

Each test names the fault it catches. The CLI runs as the ``mjfuzzy`` command does (a
subprocess, with a timeout) where the process's own exit, signals or streams are what is
tested, and in-process (:func:`mjfuzzy.cli.main`) where only the message is.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mjfuzzy.cli import main
from mjfuzzy.errors import ConfigError
from mjfuzzy.scenario import usercode

CLI = [sys.executable, "-m", "mjfuzzy.cli"]
TINY = ["--steps", "5", "--no-figures"]
ROOT = Path(__file__).resolve().parents[1]
ACROBOT = ROOT / "models" / "acrobot" / "acrobot.xml"
PROGRESS = {"MJFUZZY_PROGRESS_DELAY": "0"}


def _lines(text: str) -> list[str]:
    """stderr's lines that are not progress bars."""
    return [line.strip() for line in re.split(r"[\r\n]+", text)
            if line.strip() and not re.search(r"\d+%\|", line)]


def _start(args, cwd, env=None, **kw):
    err = open(Path(cwd).parent / f"{Path(cwd).name}.err", "w+")  # noqa: SIM115
    proc = subprocess.Popen([*CLI, *map(str, args)], cwd=cwd, stderr=err,
                            stdout=kw.pop("stdout", subprocess.DEVNULL),
                            env={**os.environ, **(env or {})}, start_new_session=True, **kw)
    return proc, err


def _wait_for(proc, test, limit=240.0):
    """Poll ``test()`` until true (or the process ended, or ``limit`` passed)."""
    t0 = time.monotonic()
    while proc.poll() is None and time.monotonic() - t0 < limit:
        if test():
            return True
        time.sleep(0.01)
    return False


def _stderr(err) -> str:
    err.flush()
    err.seek(0)
    return err.read()


def _finish(proc, err, timeout=90):
    try:
        rc = proc.wait(timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    text = _stderr(err)
    err.close()
    assert "Traceback" not in text, text
    return rc, _lines(text)


def _mapped(pid) -> bool:
    try:
        maps = Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False
    return "numpy" in maps or "mujoco" in maps


# ---- Ctrl-C -----------------------------------------------------------------------------------


@pytest.mark.timing
@pytest.mark.parametrize("args", [["list"], ["run", "pendulum", *TINY, "--out", "o"],
                                  ["check", "pendulum"], ["run", "--help"]])
def test_ctrl_c_during_the_imports_is_one_line_not_a_traceback(tmp_path, args):
    """Bug: a SIGINT while numpy and MuJoCo imported (the first second) was a 26-32 line
    traceback. Sent once the process has mapped numpy's library, whatever the load."""
    proc, err = _start(args, tmp_path)
    assert _wait_for(proc, lambda: _mapped(proc.pid), 60), "never reached the imports"
    proc.send_signal(signal.SIGINT)
    rc, lines = _finish(proc, err)
    assert rc == 130 and lines == [f"mjfuzzy {args[0]}: interrupted; nothing was left under "
                                   "a final name"], lines
    assert os.listdir(tmp_path) == []


@pytest.mark.timing
@pytest.mark.parametrize("secs", [0.1, 0.3, 0.8])
def test_ctrl_c_at_any_early_moment_is_one_line(tmp_path, secs):
    """Bug: a Ctrl-C before the command's handler was in place killed it with a traceback.
    Sent ``secs`` after numpy's library is mapped (before that is the interpreter's own
    start-up, the package's code not yet running: Python's own KeyboardInterrupt). The
    command takes several seconds even on an idle machine (``init`` on the acrobot takes
    0.6 s in all, so at 0.8 s the signal could land after its last write, once a Ctrl-C
    is ignored by design)."""
    args = ["run", "pendulum", "--plant", "mujoco", "--episodes", "64", "--steps", "4000",
            "--no-figures", "--out", "o"]
    proc, err = _start(args, tmp_path)
    assert _wait_for(proc, lambda: _mapped(proc.pid), 60), "never reached the imports"
    time.sleep(secs)
    if proc.poll() is not None:
        pytest.skip("finished before the signal")
    proc.send_signal(signal.SIGINT)
    rc, lines = _finish(proc, err)
    assert rc == 130 and len(lines) <= 3 and lines[-1] == (
        "mjfuzzy run: interrupted; nothing was left under a final name"), lines
    assert os.listdir(tmp_path) == []


@pytest.mark.timing
@pytest.mark.parametrize("args,progress", [
    (["init", ACROBOT, "--out", "s.toml"], "init acrobot.xml:"),
    (["run", "pendulum", "--plant", "mujoco", "--episodes", "256", "--steps", "20000",
      "--no-figures", "--out", "o"], "pendulum on pendulum-mujoco:"),
])
def test_ctrl_c_mid_work_is_one_line_and_leaves_nothing(tmp_path, args, progress):
    """Mid-work (init's stages; a MuJoCo batch whose episodes run in lanes on threads):
    one line, exit 130, no partial file anywhere."""
    proc, err = _start(args, tmp_path, env=PROGRESS)
    assert _wait_for(proc, lambda: progress in _stderr(err)), _stderr(err)
    proc.send_signal(signal.SIGINT)
    rc, lines = _finish(proc, err)
    assert rc == 130 and lines[-1] == (f"mjfuzzy {args[0]}: interrupted; nothing was left "
                                       "under a final name"), lines
    assert os.listdir(tmp_path) == []


@pytest.mark.timing
def test_a_second_ctrl_c_during_the_cleanup_is_the_same_one_line(tmp_path):
    """Bug class: a second SIGINT while the first was being handled (the staging being
    removed) raised a KeyboardInterrupt out of the handler."""
    proc, err = _start(["run", "pendulum", "--steps", "200000", "--no-figures", "--out", "o"],
                       tmp_path, env=PROGRESS)
    assert _wait_for(proc, lambda: "pendulum on" in _stderr(err)), _stderr(err)
    for _ in range(3):
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        time.sleep(0.05)
    rc, lines = _finish(proc, err)
    assert rc == 130 and lines == ["mjfuzzy run: interrupted; nothing was left under a final "
                                   "name"], lines
    assert os.listdir(tmp_path) == []


LINGER = """import os, threading, time
def _linger(flag=os.environ["LINGER"]):
    end = time.monotonic() + 60
    while not os.path.exists(flag) and time.monotonic() < end:
        time.sleep(0.05)
threading.Thread(target=_linger).start()
"""


@pytest.mark.timing
@pytest.mark.parametrize("args,result,shown", [
    (["run", "pendulum", *TINY, "--out", "o"], "o/summary.json", "o/"),
    (["init", ACROBOT, "--out", "s.toml"], "s.toml", "s.toml"),
])
def test_ctrl_c_after_the_command_finished_says_what_was_written(tmp_path, args, result,
                                                                 shown):
    """Bug: a Ctrl-C once the result was written (the interpreter shutting down) killed the
    process silently (exit -2). Here a thread keeps the interpreter at its exit, as a slow
    teardown does; the signal goes once the result line is out."""
    rig, work = tmp_path / "rig", tmp_path / "work"
    rig.mkdir()
    work.mkdir()
    (rig / "sitecustomize.py").write_text(LINGER)
    flag = tmp_path / "done"
    env = {"LINGER": str(flag), "PYTHONPATH": os.pathsep.join(
        [str(ROOT), os.environ.get("PYTHONPATH", ""), str(rig)])}
    proc, err = _start(args, work, env=env, stdout=subprocess.PIPE)
    out = b""
    os.set_blocking(proc.stdout.fileno(), False)
    try:
        while b"wrote" not in out and "wrote" not in _stderr(err) and proc.poll() is None:
            time.sleep(0.02)
            out += proc.stdout.read() or b""
        time.sleep(0.3)  # the command returns; the thread holds the interpreter
        assert proc.poll() is None, _stderr(err)
        proc.send_signal(signal.SIGINT)
        rc, lines = _finish(proc, err, timeout=30)
    finally:
        flag.write_text("")
    assert rc == 130 and lines[-1] == (f"mjfuzzy {args[0]}: interrupted after it had "
                                       f"finished; {shown} had been written whole"), lines
    assert (work / result).is_file()


@pytest.mark.timing
def test_a_ctrl_c_right_after_the_result_line_is_never_a_silent_kill(tmp_path):
    """Bug: SIGINT 20-300 ms after 'wrote' killed the command silently (-2) during the
    interpreter's 0.6 s teardown; now it ends at once after its last exit handler."""
    for delay in (0.0, 0.05, 0.2):
        out_dir = tmp_path / f"o{delay}"
        proc, err = _start(["run", "pendulum", *TINY, "--out", out_dir], tmp_path,
                           stdout=subprocess.PIPE)
        out = b""
        while b"wrote" not in out and proc.poll() is None:
            out += proc.stdout.read1(4096)
        time.sleep(delay)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        rc, lines = _finish(proc, err)
        assert rc in (0, 130), (delay, rc, lines)
        if rc == 130:
            assert len(lines) == 1 and f"{out_dir}/ had been written whole" in lines[0], lines
        else:
            assert lines == [], lines
        assert (out_dir / "summary.json").is_file()


@pytest.mark.timing
def test_ctrl_c_while_user_code_sleeps_is_an_interruption(tmp_path):
    """A real Ctrl-C inside a user's act() is the user's interruption (130), not the
    user code's fault (2)."""
    (tmp_path / "ctrl.py").write_text(controller("act", "time.sleep(1000)"))
    proc, err = _start(["run", "pendulum", *TINY, "--controller", "python:ctrl.py:C",
                        "--out", "o"], tmp_path)
    assert _wait_for(proc, lambda: (tmp_path / "in_act").exists(), 120), _stderr(err)
    proc.send_signal(signal.SIGINT)
    rc, lines = _finish(proc, err)
    assert rc == 130 and lines == ["mjfuzzy run: interrupted; nothing was left under a final "
                                   "name"], lines


# ---- user code -----------------------------------------------------------------------------


def controller(where: str, stmt: str) -> str:
    """A controller module whose ``where`` (import, init, reset, act, observe) runs
    ``stmt``; act() first touches ``in_act`` beside the module."""
    body = dict.fromkeys(("import", "init", "reset", "act", "observe"), "pass")
    body[where] = stmt
    return f"""import pathlib, sys, time
import numpy as np
if True:
    {body['import']}


class C:
    def __init__(self):
        {body['init']}

    def reset(self, context):
        self.m = context.n_inputs
        {body['reset']}

    def act(self, k, episodes, y):
        pathlib.Path(__file__).with_name("in_act").touch()
        {body['act']}
        return np.zeros((len(episodes), self.m))

    def observe(self, k, episodes, y, u, y_next):
        {body['observe']}
"""


CALLS = {"import": "(on import)", "init": "C()", "reset": "reset()", "act": "act() at k = 0",
         "observe": "observe() at k = 0"}
KINDS = {"sys.exit(0)": "called sys.exit(0)", "sys.exit(3)": "called sys.exit(3)",
         "raise KeyboardInterrupt": "raised KeyboardInterrupt with no Ctrl-C",
         "raise ValueError('bad gain')": "(ValueError: bad gain)"}


def _user_run(tmp_path, capsys, where, stmt, *extra, command="run"):
    path = tmp_path / f"ctrl_{where}.py"
    path.write_text(controller(where, stmt))
    name = f"python:{path}:C"
    steps = ["--steps", "5"] if command == "compare" else TINY
    rc = main([command, "pendulum", *steps, "--controller", name, *extra,
               "--out", str(tmp_path / "o")])
    return rc, capsys.readouterr().err.strip().splitlines(), name


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("where", list(CALLS))
def test_user_code_that_exits_or_raises_is_one_line_naming_the_call(tmp_path, capsys, where,
                                                                    kind):
    """Bugs: sys.exit(0) in user code gave exit 0 with nothing written, sys.exit(3) the
    "did not settle" status, its own KeyboardInterrupt read as "interrupted", an
    exception in reset() a traceback."""
    rc, lines, name = _user_run(tmp_path, capsys, where, kind)
    lines = _lines("\n".join(lines))
    assert rc == 2 and len(lines) == 1, lines
    assert lines[0].startswith("mjfuzzy run: error: ") and f"controller {name!r}: " in lines[0]
    call = f"module {tmp_path / 'ctrl_import.py'}" if where == "import" else CALLS[where]
    assert call in lines[0] and KINDS[kind] in lines[0], lines
    assert "interrupted" not in lines[0], lines
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("where,stmt", [("act", "while True: pass"),
                                        ("observe", "time.sleep(1000)")])
def test_user_code_that_never_returns_meets_the_step_limit(tmp_path, capsys, where, stmt):
    """Bug: an act() that never returned hung the command forever."""
    t0 = time.monotonic()
    rc, lines, name = _user_run(tmp_path, capsys, where, stmt, "--step-timeout", "0.5")
    lines = _lines("\n".join(lines))
    assert rc == 2 and len(lines) == 1, lines
    assert f"{CALLS[where]} ran past the limit of 0.5 s per call" in lines[0], lines
    assert "--step-timeout SECONDS or MJFUZZY_STEP_TIMEOUT" in lines[0]
    assert time.monotonic() - t0 < 120
    assert usercode.step_limit() == usercode.DEFAULT_STEP_TIMEOUT  # not left set


def test_the_environment_sets_the_step_limit_for_compare(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv(usercode.STEP_TIMEOUT_ENV, "0.5")
    rc, lines, _ = _user_run(tmp_path, capsys, "act", "while True: pass", command="compare")
    assert rc == 2 and "act() at k = 0 ran past the limit of 0.5 s" in lines[-1], lines


@pytest.mark.parametrize("flag,env", [("-1", None), ("nan", None), ("inf", None),
                                      ("1e400", None), (None, "-1"), (None, "nan"),
                                      (None, "soon")])
def test_step_limits_that_are_no_number_of_seconds_are_refused(tmp_path, capsys, monkeypatch,
                                                               flag, env):
    if env is not None:
        monkeypatch.setenv(usercode.STEP_TIMEOUT_ENV, env)
    args = ["run", "pendulum", *TINY, "--out", str(tmp_path / "o")]
    rc = main(args + (["--step-timeout", flag] if flag else []))
    lines = capsys.readouterr().err.strip().splitlines()
    where = "--step-timeout" if flag else "MJFUZZY_STEP_TIMEOUT"
    assert rc == 2 and lines == [f"mjfuzzy run: error: {where} must be a number of seconds "
                                 f">= 0 (0: no limit); got {lines[0].split('got ')[-1]}"], lines
    assert os.listdir(tmp_path) == []


def test_the_step_limit_is_in_the_help(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--step-timeout SECONDS" in text and "$MJFUZZY_STEP_TIMEOUT, else 10" in text


def test_the_step_limit_holds_on_another_thread():
    """A sweep's Dask worker runs cells on threads, where SIGALRM cannot reach: the
    watchdog stops the call there."""
    got = []

    def spin():
        while True:
            pass

    def work(fn):
        try:
            usercode.call("python:x:C", "act() at k = 3", fn, limit=0.3)
        except ConfigError as exc:
            got.append(str(exc))

    # a Python loop is stopped at its next bytecode; a C call (sleep) once it returns
    for fn in (spin, lambda: time.sleep(1.0)):
        t = threading.Thread(target=work, args=(fn,))
        t.start()
        t.join(20)
    assert got == 2 * ["controller 'python:x:C': act() at k = 3 ran past the limit of 0.3 s "
                       "per call (user code; --step-timeout SECONDS or MJFUZZY_STEP_TIMEOUT "
                       "sets it, 0 for none)"]


@pytest.mark.parametrize("where,stmt,rc_was", [("import", "sys.exit(0)", 0),
                                               ("act", "sys.exit(3)", 3)])
def test_a_user_exit_is_never_the_commands_own_status(tmp_path, where, stmt, rc_was):
    """The process's status, not main()'s: 0 (nothing written) and 3 (did not settle)
    were the user's own codes."""
    (tmp_path / "ctrl.py").write_text(controller(where, stmt))
    proc, err = _start(["run", "pendulum", *TINY, "--controller", "python:ctrl.py:C",
                        "--out", "o"], tmp_path)
    rc, lines = _finish(proc, err)
    assert rc == 2 and rc != rc_was and len(lines) == 1, lines
    assert f"called {stmt}" in lines[0] and "python:ctrl.py:C" in lines[0], lines
    assert not (tmp_path / "o").exists()


# ---- standard output -------------------------------------------------------------------------


def _run(args, cwd, env=None, stdout=None, shell_tail=""):
    argv = [*CLI, *map(str, args)]
    if shell_tail:
        argv = ["sh", "-c", f'exec "$@" {shell_tail}', "sh", *argv]
    return subprocess.run(argv, cwd=cwd, stdout=stdout, stderr=subprocess.PIPE, text=True,
                          env={**os.environ, **(env or {})}, timeout=300)


@pytest.mark.parametrize("args", [["list"], ["--version"], ["check", "pendulum"]])
def test_a_stdout_that_cannot_be_written_is_one_line(tmp_path, args):
    """Bug: ``> /dev/full`` was a traceback (OSError: No space left on device)."""
    with open("/dev/full", "w") as full:
        r = _run(args, tmp_path, stdout=full)
    prog = f"mjfuzzy {args[0]}" if not args[0].startswith("-") else "mjfuzzy"
    assert r.returncode == 2 and _lines(r.stderr) == [
        f"{prog}: error: cannot write to standard output (No space left on device)"], r.stderr


def test_a_run_whose_stdout_fails_says_its_result_was_written(tmp_path):
    with open("/dev/full", "w") as full:
        r = _run(["run", "pendulum", *TINY, "--out", "o"], tmp_path, stdout=full)
    assert r.returncode == 2 and _lines(r.stderr) == [
        "mjfuzzy run: error: cannot write to standard output (No space left on device); o/ "
        "had been written whole"], r.stderr
    assert (tmp_path / "o" / "summary.json").is_file()


@pytest.mark.parametrize("args", [["list"], ["init", ACROBOT, "--out", "s.toml"]])
def test_a_closed_stdout_is_refused_before_anything_runs(tmp_path, args):
    """Bug: ``>&-`` was a traceback (sys.stdout is None) after the work was done."""
    r = _run(args, tmp_path, shell_tail=">&-")
    assert r.returncode == 2 and _lines(r.stderr) == [
        f"mjfuzzy {args[0]}: error: standard output is closed; give it a file, a pipe or "
        "/dev/null (> /dev/null)"], r.stderr
    assert os.listdir(tmp_path) == []


def test_a_pipe_whose_reader_left_is_141_and_quiet(tmp_path):
    r, w = os.pipe()
    os.close(r)
    try:
        res = _run(["list"], tmp_path, stdout=w)
    finally:
        os.close(w)
    assert res.returncode == 141 and res.stderr == "", res.stderr


@pytest.mark.parametrize("env", [{"LC_ALL": "C", "LANG": "C", "PYTHONUTF8": "0"},
                                 {"PYTHONIOENCODING": "ascii"}])
def test_an_ascii_locale_degrades_the_output(tmp_path, env):
    """Bug: ``list`` printed '§' and died with UnicodeEncodeError in an ASCII locale."""
    full = {**os.environ, **env}
    if "PYTHONIOENCODING" not in env:
        full.pop("PYTHONIOENCODING", None)
    r = subprocess.run([*CLI, "list"], cwd=tmp_path, capture_output=True, timeout=300,
                       env=full)
    assert r.returncode == 0 and r.stderr == b"", r.stderr
    assert b"(paper \\xa74.1)" in r.stdout


def test_the_exit_statuses_are_in_the_help(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    for said in ("exit status: 0 done", "2 bad input or a fault", "3 run --strict",
                 "130 interrupted", "141 the reader of the output went away"):
        assert said in text, said


HOLD = """import sys, time
from mjfuzzy.output.staging import claim
with claim(sys.argv[1]):
    print("ready", flush=True)
    time.sleep(60)
"""


@pytest.mark.timing
def test_ctrl_c_while_waiting_for_another_writer_is_its_own_line(tmp_path):
    """Bug: the waiting line was printed in two writes (text, then newline): a Ctrl-C as it
    showed ran the interruption onto it."""
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path / "o")],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "ready"
        proc, err = _start(["run", "pendulum", *TINY, "--out", tmp_path / "o", "--wait"],
                           tmp_path)
        assert _wait_for(proc, lambda: "waiting for" in _stderr(err)), _stderr(err)
        proc.send_signal(signal.SIGINT)
        rc, lines = _finish(proc, err)
    finally:
        holder.kill()
        holder.wait()
    assert rc == 130 and len(lines) == 2, lines
    assert lines[0] == (f"mjfuzzy: waiting for pid {holder.pid} to finish writing "
                        f"{tmp_path / 'o'} (no limit; Ctrl-C to stop) ..."), lines
    assert lines[1] == "mjfuzzy run: interrupted; nothing was left under a final name"
