"""Hostile cases, topic signals: Ctrl-C at every moment, user code that exits or hangs,
output streams that fail (issue 31, items 5, 6 and 8).

* **Ctrl-C** on every command at each moment: during the imports (sent once the process
  has mapped numpy's or MuJoCo's library: the heavy imports have begun, however slowly a
  loaded machine got there), at a fixed time, mid-work (once its progress bar shows,
  ``MJFUZZY_PROGRESS_DELAY=0``), twice in a row, and just after the result was written
  (a ``sitecustomize`` keeps a thread alive at exit, as a slow interpreter shutdown does,
  and the signal goes once the result line is on stdout): one line, exit 130, nothing
  partial under a final name, and a result written before the signal said so.
* **User code** (``--controller python:ctrl.py:C``) that calls ``sys.exit(0)``,
  ``sys.exit(3)``, raises KeyboardInterrupt or ValueError in its import, constructor,
  ``reset``, ``act`` or ``observe``: one line naming the controller and the call, exit 2;
  an ``act`` or ``observe`` that never returns: stopped by ``--step-timeout`` /
  ``MJFUZZY_STEP_TIMEOUT``; bad limits refused; a real Ctrl-C inside user code is still
  an interruption.
* **Streams**: stdout ``/dev/full``, closed (``>&-``), a pipe whose reader is gone; an
  ASCII locale: one line (exit 2), 141 for the closed pipe, or degraded output (exit 0).

Run through ``benchmarks/hostile.py --topic signals``.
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

from hostile import Case, Outcome, _fill, kill_group

REPO = Path(__file__).resolve().parent.parent
FAST = {"MJFUZZY_PROGRESS_DELAY": "0"}
TINY = ["--steps", "5", "--no-figures"]
LONG = ["--steps", "200000", "--no-figures"]
ACROBOT = str(REPO / "models" / "acrobot" / "acrobot.xml")
INTERRUPTED = "interrupted"


# ---- runners ----------------------------------------------------------------------------


def _argv(case: Case, tmp: Path, cmd: list[str]) -> list[str]:
    args = case.args(tmp) if callable(case.args) else case.args
    return [*cmd, *(str(_fill(a, tmp)) for a in args)]


def _finish(proc, err_path: Path, out: bytes, t0: float, timeout: float) -> Outcome:
    try:
        more, _ = proc.communicate(timeout=timeout)
        rc = str(proc.returncode)
    except subprocess.TimeoutExpired:
        kill_group(proc)
        more, _ = proc.communicate()
        rc = "timeout"
    kill_group(proc)
    out += more or b""
    return Outcome(rc, err_path.read_bytes().decode(errors="replace"),
                   out.decode(errors="replace"), time.monotonic() - t0)


def _mapped(pid: int, names=("numpy", "mujoco")) -> bool:
    try:
        maps = Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False
    return any(n in maps for n in names)


def at_imports(case: Case, tmp: Path, cmd: list[str], env: dict) -> Outcome:
    """SIGINT once the process has mapped numpy's or MuJoCo's library (the imports of the
    heavy modules have begun; the command has parsed nothing yet)."""
    argv = _argv(case, tmp, cmd)
    err_path = tmp.parent / (tmp.name + ".stderr")
    t0 = time.monotonic()
    with open(err_path, "wb") as err:
        proc = subprocess.Popen(argv, cwd=tmp, env=env, stdout=subprocess.PIPE, stderr=err,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        while proc.poll() is None and time.monotonic() - t0 < case.timeout:
            if _mapped(proc.pid):
                proc.send_signal(signal.SIGINT)
                break
            time.sleep(0.005)
        return _finish(proc, err_path, b"", t0, case.timeout)


def twice(pattern: str, gap: float = 0.2):
    """SIGINT once ``pattern`` shows on stderr, and again ``gap`` seconds later."""

    def run(case: Case, tmp: Path, cmd: list[str], env: dict) -> Outcome:
        argv = _argv(case, tmp, cmd)
        err_path = tmp.parent / (tmp.name + ".stderr")
        t0 = time.monotonic()
        with open(err_path, "wb") as err:
            proc = subprocess.Popen(argv, cwd=tmp, env=env, stdout=subprocess.PIPE,
                                    stderr=err, stdin=subprocess.DEVNULL,
                                    start_new_session=True)
            rx = re.compile(pattern)
            while proc.poll() is None and time.monotonic() - t0 < case.timeout:
                if rx.search(err_path.read_text(errors="replace")):
                    break
                time.sleep(0.05)
            for _ in range(2):
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
                time.sleep(gap)
            return _finish(proc, err_path, b"", t0, case.timeout)

    return run


#: Keeps the interpreter from exiting until the file LINGER names exists (60 s at most):
#: the process sits in its shutdown (threading's join of non-daemon threads) as a slow
#: interpreter teardown would, after the command has returned.
SITE = """import os, threading, time
def _linger(flag=os.environ.get("LINGER", "")):
    end = time.monotonic() + 60
    while flag and not os.path.exists(flag) and time.monotonic() < end:
        time.sleep(0.05)
threading.Thread(target=_linger, name="linger").start()
"""


def after_output(pattern: str):
    """SIGINT once ``pattern`` shows on stdout or stderr (the result line: the command is done or
    all but done), with the interpreter held at exit by a lingering thread."""

    def run(case: Case, tmp: Path, cmd: list[str], env: dict) -> Outcome:
        rig = tmp.parent / "rig"
        rig.mkdir(exist_ok=True)
        (rig / "sitecustomize.py").write_text(SITE)
        flag = tmp.parent / "linger.done"
        env = dict(env, LINGER=str(flag),
                   PYTHONPATH=os.pathsep.join([env.get("PYTHONPATH", ""), str(rig)]))
        argv = _argv(case, tmp, cmd)
        err_path = tmp.parent / (tmp.name + ".stderr")
        t0 = time.monotonic()
        out = b""
        with open(err_path, "wb") as err:
            proc = subprocess.Popen(argv, cwd=tmp, env=env, stdout=subprocess.PIPE,
                                    stderr=err, stdin=subprocess.DEVNULL,
                                    start_new_session=True)
            rx = re.compile(pattern.encode())
            os.set_blocking(proc.stdout.fileno(), False)
            while time.monotonic() - t0 < case.timeout:
                try:
                    chunk = os.read(proc.stdout.fileno(), 65536)
                except BlockingIOError:
                    chunk = None
                if chunk:
                    out += chunk
                if rx.search(out) or rx.search(err_path.read_bytes()):
                    break
                if chunk == b"" or proc.poll() is not None:
                    break
                time.sleep(0.02)
            if proc.poll() is None:
                time.sleep(0.1)  # past the line: the command returns, the thread holds it
                proc.send_signal(signal.SIGINT)
            timer = threading.Timer(3.0, flag.write_text, ("done",))  # then let it end
            timer.start()
            os.set_blocking(proc.stdout.fileno(), True)
            try:
                o = _finish(proc, err_path, out, t0, 20)
            finally:
                timer.cancel()
                flag.write_text("done")
            return o

    return run


def _stdout_to(path: str):
    """stdout opened on ``path`` (``/dev/full``: every write fails with ENOSPC)."""

    def run(case: Case, tmp: Path, cmd: list[str], env: dict) -> Outcome:
        argv = _argv(case, tmp, cmd)
        err_path = tmp.parent / (tmp.name + ".stderr")
        t0 = time.monotonic()
        with open(err_path, "wb") as err, open(path, "wb") as out:
            proc = subprocess.Popen(argv, cwd=tmp, env=env, stdout=out, stderr=err,
                                    stdin=subprocess.DEVNULL, start_new_session=True)
            return _finish(proc, err_path, b"", t0, case.timeout)

    return run


def closed_stdout(case: Case, tmp: Path, cmd: list[str], env: dict) -> Outcome:
    """The command started with fd 1 closed (``>&-``)."""
    argv = ["sh", "-c", 'exec "$@" >&-', "sh", *_argv(case, tmp, cmd)]
    err_path = tmp.parent / (tmp.name + ".stderr")
    t0 = time.monotonic()
    with open(err_path, "wb") as err:
        proc = subprocess.Popen(argv, cwd=tmp, env=env, stderr=err, stdin=subprocess.DEVNULL,
                                start_new_session=True)
        return _finish(proc, err_path, b"", t0, case.timeout)


def gone_reader(case: Case, tmp: Path, cmd: list[str], env: dict) -> Outcome:
    """stdout a pipe whose reader closed before the command wrote (``| head -c0``)."""
    argv = _argv(case, tmp, cmd)
    err_path = tmp.parent / (tmp.name + ".stderr")
    r, w = os.pipe()
    os.close(r)
    t0 = time.monotonic()
    try:
        with open(err_path, "wb") as err:
            proc = subprocess.Popen(argv, cwd=tmp, env=env, stdout=w, stderr=err,
                                    stdin=subprocess.DEVNULL, start_new_session=True)
    finally:
        os.close(w)
    return _finish(proc, err_path, b"", t0, case.timeout)


# ---- checks -------------------------------------------------------------------------------


def nothing_left(tmp: Path, o: Outcome, state) -> str | None:
    """Nothing new in the folder (no partial file under any name), one 'interrupted' line."""
    if o.new:
        return f"left {o.new}"
    if o.exit == "130" and not any(INTERRUPTED in line for line in o.lines):
        return "no 'interrupted' line"
    return None


def written_whole(*paths: str):
    """The result ``paths`` exist, and the line says it was written (or complete)."""

    def check(tmp: Path, o: Outcome, state) -> str | None:
        missing = [p for p in paths if not (tmp / p).exists()]
        if missing:
            return f"missing {missing}"
        said = " ".join(o.lines)
        if o.exit == "130" and not ("written whole" in said or "output was complete" in said):
            return "the line does not say the result was complete"
        if o.exit == "130" and INTERRUPTED not in (o.lines or [""])[-1]:
            return "the last line is not the interruption"
        return None

    return check


def user_line(call: str):
    """The one line names the controller and the call, and is not an interruption."""

    def check(tmp: Path, o: Outcome, state) -> str | None:
        line = o.lines[0] if o.lines else ""
        if "python:ctrl.py:C" not in line or call not in line:
            return f"does not name the controller and {call!r}"
        if INTERRUPTED in line:
            return "reads as an interruption"
        if o.new:
            return f"left {o.new}"
        return None

    return check


def escaped(tmp: Path, o: Outcome, state) -> str | None:
    """Degraded output: the section sign printed as an escape."""
    return None if "\\xa7" in o.stdout else "no escaped character in the output"


# ---- the cases ------------------------------------------------------------------------------


def _ctrl_c_cases() -> list[Case]:
    cases = []
    commands = {
        "list": ["list"],
        "run": ["run", "pendulum", *TINY, "--out", "o"],
        "compare": ["compare", "pendulum", "--steps", "5", "--out", "o"],
        "init": ["init", ACROBOT, "--out", "s.toml"],
        "check": ["check", "pendulum"],
        "reproduce": ["reproduce", "--out", "o"],
        "video": ["video", "pendulum", "--steps", "5", "--size", "160x120", "--out", "v.mp4"],
        "beyond": ["beyond", "--out", "o"],
        "robots": ["robots"],
        "sweep": ["sweep", "nosuch.toml"],
        "sweep-report": ["sweep-report", "nosuch"],
        "run --help": ["run", "--help"],
    }
    for name, args in commands.items():
        cases.append(Case(f"Ctrl-C during the imports: {name}", args, expect=130,
                          runner=at_imports, check=nothing_left, timeout=60))
    for name in ("list", "run", "init", "check", "video"):
        for secs in (0.5, 1.2):
            cases.append(Case(f"Ctrl-C at {secs} s: {name}", commands[name], expect=130,
                              interrupt=secs, check=nothing_left, timeout=60))
    mid = [
        ("run (numpy loop)", ["run", "pendulum", *LONG, "--engine", "numpy", "--out", "o"],
         "pendulum on pendulum-analytic:"),
        ("run (compiled loop)", ["run", "pendulum", *LONG, "--engine", "numba", "--out", "o"],
         "pendulum on pendulum-analytic:"),
        ("run (MuJoCo batch in lanes)", ["run", "pendulum", "--plant", "mujoco", "--episodes",
                                         "256", "--steps", "20000", "--no-figures", "--out",
                                         "o"], "pendulum on pendulum-mujoco:"),
        ("compare", ["compare", "pendulum", "--steps", "200000", "--out", "o"],
         "compare pendulum:"),
        ("init", commands["init"], "init acrobot.xml:"),
        ("reproduce", commands["reproduce"], "reproduce:"),
        ("beyond", commands["beyond"], r"beyond:|\d+/\d+"),
        ("robots", ["robots"], "robots:"),
        ("video, simulating", ["video", "pendulum", "--steps", "3000", "--size", "160x120",
                               "--out", "v.mp4"], "pendulum on pendulum-mujoco:"),
        ("video, rendering", ["video", "pendulum", "--steps", "3000", "--size", "160x120",
                              "--out", "v.mp4"], "rendering v.mp4:"),
    ]
    for name, args, pattern in mid:
        cases.append(Case(f"Ctrl-C mid-work: {name}", args, expect=130, interrupt=pattern,
                          env=FAST, check=nothing_left, timeout=240))
    for name, args, pattern in mid[:1] + mid[3:4] + mid[9:]:
        cases.append(Case(f"Ctrl-C twice mid-work: {name}", args, expect=130,
                          runner=twice(pattern), env=FAST, check=nothing_left, timeout=240))
    done = [
        ("run", commands["run"], "wrote", ("o/summary.json",)),
        ("compare", commands["compare"], "wrote|comparison", ("o/comparison.json",)),
        ("init", commands["init"], "wrote", ("s.toml",)),
        ("video", commands["video"], "video:", ("v.mp4",)),
        ("list", ["list"], "kinds|mjcf", ()),
        ("check", ["check", "pendulum"], "nothing was simulated", ()),
        ("robots", ["robots"], "wrote", ("out/robots/robots.md",)),
    ]
    for name, args, pattern, paths in done:
        cases.append(Case(f"Ctrl-C just after the result: {name}", args, expect=130,
                          runner=after_output(pattern), check=written_whole(*paths),
                          lines=None if name == "init" else 1, timeout=120))
    cases.append(Case("Ctrl-C while --wait waits for another holder", lambda tmp: [
        "run", "pendulum", *TINY, "--out", "o", "--wait"], setup=_hold_o, expect=130,
        lines=2, interrupt="waiting for", check=_released, timeout=60))
    return cases


HOLD = """import sys, time
from mjfuzzy.output.staging import claim
with claim(sys.argv[1]):
    print("ready", flush=True)
    time.sleep(60)
"""


def _hold_o(tmp: Path):
    """A process holding the claim on ``tmp/o`` (this checkout's claim: the newer one; the
    lock file's name is the same in both)."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp / "o")], env=env,
                         stdout=subprocess.PIPE, text=True, start_new_session=True)
    p.stdout.readline()
    return p


def _released(tmp: Path, o: Outcome, holder) -> str | None:
    holder.kill()
    holder.wait()
    return nothing_left(tmp, o, None)


CALLS = {"import": ("module ctrl.py", "module ctrl.py"), "init": ("C()", "C()"),
         "reset": ("reset()", "reset()"), "act": ("act() at k = 0", "act"),
         "observe": ("observe() at k = 0", "observe")}
KINDS = {"sys.exit(0)": "sys.exit(0)", "sys.exit(3)": "sys.exit(3)",
         "raise KeyboardInterrupt": "raise KeyboardInterrupt",
         "raise ValueError": "raise ValueError('bad gain')"}


def controller(where: str, stmt: str) -> str:
    """``ctrl.py``: class ``C`` whose ``where`` (import, init, reset, act, observe) runs
    ``stmt``."""
    body = dict.fromkeys(CALLS, "pass")
    body[where] = stmt
    return f"""import sys, time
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
        {body['act']}
        return np.zeros((len(episodes), self.m))

    def observe(self, k, episodes, y, u, y_next):
        {body['observe']}
"""


def _with(where: str, stmt: str):
    def setup(tmp: Path):
        (tmp / "ctrl.py").write_text(controller(where, stmt))

    return setup


USER = ["--controller", "python:ctrl.py:C"]


def _user_cases() -> list[Case]:
    cases = []
    for where, (said, _) in CALLS.items():
        for kind, stmt in KINDS.items():
            cases.append(Case(f"user code: {kind} in {where}", ["run", "pendulum", *TINY, *USER,
                                                                 "--out", "o"],
                              setup=_with(where, stmt), check=user_line(said), timeout=90))
    for kind in ("sys.exit(0)", "raise KeyboardInterrupt"):
        cases.append(Case(f"user code: {kind} in act, compare", [
            "compare", "pendulum", "--steps", "5", *USER, "--out", "o"],
            setup=_with("act", KINDS[kind]), check=user_line("act() at k = 0"), timeout=90))
        cases.append(Case(f"user code: {kind} in reset, video", [
            "video", "pendulum", "--steps", "5", "--size", "160x120", *USER, "--out", "v.mp4"],
            setup=_with("reset", KINDS[kind]), check=user_line("reset()"), timeout=90))
    for where in ("act", "observe"):
        for what, stmt in (("loops forever", "while True: pass"),
                           ("sleeps", "time.sleep(1000)")):
            cases.append(Case(f"user code: {where}() {what}, --step-timeout 1", [
                "run", "pendulum", *TINY, *USER, "--step-timeout", "1", "--out", "o"],
                setup=_with(where, stmt), check=user_line("ran past the limit of 1 s"),
                timeout=90))
    cases.append(Case("user code: act() loops forever, MJFUZZY_STEP_TIMEOUT=0.5", [
        "run", "pendulum", *TINY, *USER, "--out", "o"], env={"MJFUZZY_STEP_TIMEOUT": "0.5"},
        setup=_with("act", "while True: pass"), check=user_line("limit of 0.5 s"), timeout=90))
    cases.append(Case("user code: act() loops forever, compare --step-timeout 1", [
        "compare", "pendulum", "--steps", "5", *USER, "--step-timeout", "1", "--out", "o"],
        setup=_with("act", "while True: pass"), check=user_line("limit of 1 s"), timeout=90))
    for bad in ("-1", "nan", "inf", "abc", "1e400"):
        cases.append(Case(f"--step-timeout {bad} is refused", [
            "run", "pendulum", *TINY, "--step-timeout", bad, "--out", "o"], timeout=60))
    for bad in ("-1", "nan", "soon"):
        cases.append(Case(f"MJFUZZY_STEP_TIMEOUT={bad} is refused", [
            "run", "pendulum", *TINY, "--out", "o"], env={"MJFUZZY_STEP_TIMEOUT": bad},
            timeout=60))
    for where in ("reset", "act"):
        cases.append(Case(f"a real Ctrl-C while user code sleeps in {where}()", [
            "run", "pendulum", *TINY, *USER, "--step-timeout", "0", "--out", "o"],
            setup=_with(where, "time.sleep(1000)"), expect=130, interrupt=4.0 if
            where == "reset" else 5.0, env=FAST, check=nothing_left, timeout=90))
    return cases


def _stream_cases() -> list[Case]:
    cases = []
    commands = {"list": ["list"], "run": ["run", "pendulum", *TINY, "--out", "o"],
                "check": ["check", "pendulum"], "init": ["init", ACROBOT, "--out", "s.toml"],
                "--version": ["--version"], "run --help": ["run", "--help"],
                "robots": ["robots"]}
    for name, args in commands.items():
        if name == "init":  # it writes nothing to stdout: it works (its own two lines)
            cases.append(Case("stdout /dev/full: init (nothing on stdout: it works)", args,
                              runner=_stdout_to("/dev/full"), expect=0, lines=None,
                              check=written_whole("s.toml"), timeout=120))
        else:
            cases.append(Case(f"stdout /dev/full: {name}", args, timeout=120,
                              runner=_stdout_to("/dev/full"),
                              check=written_whole("o/summary.json") if name == "run" else None))
        cases.append(Case(f"stdout closed (>&-): {name}", args, runner=closed_stdout,
                          check=nothing_left, timeout=120))
    for name in ("list", "run", "check", "robots"):
        cases.append(Case(f"stdout a pipe with no reader (| head -c0): {name}",
                          commands[name], runner=gone_reader, expect=141, lines=0,
                          timeout=120))
    ascii_env = {"LANG": "C", "LC_ALL": "C", "PYTHONUTF8": "0", "PYTHONIOENCODING": None}
    cases.append(Case("ASCII locale (LC_ALL=C, no UTF-8 mode): list", ["list"], expect=0,
                      lines=0, env=ascii_env, check=escaped))
    cases.append(Case("ASCII stdout (PYTHONIOENCODING=ascii): list", ["list"], expect=0,
                      lines=0, env={"PYTHONIOENCODING": "ascii"}, check=escaped))
    cases.append(Case("ASCII locale: a non-ASCII scenario path in the error", [
        "run", "scénario.toml", "--steps", "5"], env=ascii_env, timeout=60))
    cases.append(Case("ASCII locale: run", ["run", "pendulum", *TINY, "--out", "o"],
                      expect=0, lines=None, env=ascii_env, timeout=60))
    return cases


CASES = _ctrl_c_cases() + _user_cases() + _stream_cases()
