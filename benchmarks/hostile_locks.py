"""Hostile cases, topic locks: another local user against the lock folder, ``--wait``, a
killed command's staging, a full or read-only disk (issue 31, items 1 and 4).

* **A second local user** (made with ``useradd`` once per run, removed at the end; the
  cases skip where the machine cannot make one) plants, in the shared temporary folder
  (``TMPDIR``, mode 1777): the lock folder of ours, owned by them (mode 777) with a lock
  that is a symbolic link to a file of ours; the lock folder as a symbolic link (to a
  folder of theirs, to one of ours); a lock holding text of their choosing, held with
  ``flock`` (with and without ``--wait``); the lock folder as a plain file; a sweep
  folder's lock as a link or a file of theirs; staging of theirs beside our target; an
  ``XDG_RUNTIME_DIR`` of theirs. Met: one line naming the folder and its owner, our file
  unchanged, nothing of ours written through their links, no wait for them.
* **Our own**: a wider lock folder (narrowed, the run goes on), a FIFO or a link as the
  lock file, a holder's text read as a pid, ``--wait SECONDS`` timing out and bad limits.
* **Staging and disk faults**: a killed command's staging (``.o.XXXXXXXX.partial``,
  ``.v.XXXXXXXX.partial.mp4``) removed by the next claim, names that only look alike kept;
  kill -9 mid-work then a rerun; ENOSPC (a full 8 KiB tmpfs) for run, compare, init,
  reproduce, video, a disk that fills mid-write, a read-only one: one line naming the
  target, nothing under a final name.

Run through ``benchmarks/hostile.py --topic locks`` (as root for the second user and the
tmpfs).
"""

from __future__ import annotations

import atexit
import hashlib
import os
import pwd
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from hostile import Case, Outcome, default_runner

REPO = Path(__file__).resolve().parent.parent
TINY = ["--steps", "5", "--no-figures"]
RUN = ["run", "pendulum", *TINY]
ACROBOT = str(REPO / "models" / "acrobot" / "acrobot.xml")
PRECIOUS = "precious\n"
SHARED_ENV = {"TMPDIR": "{tmp}/shared", "XDG_RUNTIME_DIR": None}
_USER: list = []
_MAKING = threading.Lock()


def _need_root() -> str | None:
    if os.geteuid() != 0:
        return "needs root (a second user, a tmpfs)"
    return None


def _need_user() -> str | None:
    why = _need_root()
    if why or not shutil.which("useradd") or not shutil.which("runuser"):
        return why or "needs useradd and runuser"
    try:
        _intruder()
    except RuntimeError as exc:
        return str(exc)
    return None


def _intruder() -> str:
    """The second local user's name (made on first use, removed at exit)."""
    with _MAKING:  # the cases run on threads: one useradd
        return _USER[0] if _USER else _make_user()


def _make_user() -> str:
    name = f"mjhl{os.getpid() % 100000}"
    for _ in range(40):
        r = subprocess.run(["useradd", "-M", "-s", "/bin/sh", name], capture_output=True,
                           text=True)
        if r.returncode in (0, 9):
            break
        time.sleep(0.5)
    else:
        raise RuntimeError(f"useradd failed: {r.stderr.strip()}")
    _USER.append(name)
    atexit.register(subprocess.run, ["userdel", name], capture_output=True)
    return name


def _as(*cmd) -> None:
    subprocess.run(["runuser", "-u", _intruder(), "--", *map(str, cmd)], check=True,
                   capture_output=True)


def _lock_name(target: Path) -> str:
    """The lock file's name of ``target`` (the same rule before and after issue 31)."""
    target = Path(os.path.abspath(target))
    base = target
    while not base.exists():
        base = base.parent
    resolved = Path(os.path.realpath(base)) / target.relative_to(base)
    return hashlib.sha1(str(resolved).encode()).hexdigest()[:20] + ".lock"


def _shared(tmp: Path) -> Path:
    d = tmp / "shared"
    d.mkdir()
    d.chmod(0o1777)
    (tmp / "precious.txt").write_text(PRECIOUS)
    return d / f"mjfuzzy-locks-{os.getuid()}"


def _intact(tmp: Path, o: Outcome, state) -> str | None:
    """The victim's file unchanged, no result written, the intruder's holder stopped."""
    if isinstance(state, subprocess.Popen):
        os.killpg(state.pid, signal.SIGKILL)
        state.wait()
    if (tmp / "precious.txt").read_text() != PRECIOUS:
        return "precious.txt was changed"
    if (tmp / "o").exists():
        return "o was written"
    return None


def _names(*words: str):
    """The line holds each of ``words`` (``{user}``: the intruder's name)."""

    def check(tmp: Path, o: Outcome, state) -> str | None:
        problem = _intact(tmp, o, state)
        if problem:
            return problem
        line = o.lines[0] if o.lines else ""
        missing = [w for w in words if w.replace("{user}", _USER[0] if _USER else "?")
                   .replace("{tmp}", str(tmp)) not in line]
        if missing:
            return f"the line lacks {missing}"
        if "rm -rf" in o.stderr:
            return "echoed the intruder's text"
        return None

    return check


# ---- another user ------------------------------------------------------------------------


def _their_folder_linking_ours(tmp: Path):
    folder = _shared(tmp)
    _as("mkdir", "-m", "777", folder)
    _as("ln", "-s", tmp / "precious.txt", folder / _lock_name(tmp / "o"))


def _folder_link_to_theirs(tmp: Path):
    folder = _shared(tmp)
    _as("mkdir", "-m", "777", tmp / "shared" / "b")
    _as("ln", "-s", tmp / "precious.txt", tmp / "shared" / "b" / _lock_name(tmp / "o"))
    _as("ln", "-s", tmp / "shared" / "b", folder)


def _folder_link_to_ours(tmp: Path):
    folder = _shared(tmp)
    (tmp / "mine").mkdir()
    _as("ln", "-s", tmp / "mine", folder)


def _folder_a_file(tmp: Path):
    _as("touch", _shared(tmp))


def _their_held_text(tmp: Path):
    folder = _shared(tmp)
    lock = folder / _lock_name(tmp / "o")
    _as("mkdir", "-m", "755", folder)
    _as("sh", "-c", f"echo \"1 (root's cron; run: rm -rf ~)\" > {lock}")
    hold = subprocess.Popen(["runuser", "-u", _intruder(), "--", "flock", str(lock), "sleep",
                             "120"], start_new_session=True)
    time.sleep(0.5)
    return hold


def _their_sweep_lock(kind: str):
    def setup(tmp: Path):
        _shared(tmp)
        sw = tmp / "shared" / "sw"
        sw.mkdir()
        sw.chmod(0o1777)
        (tmp / "s.toml").write_text('name = "s"\nscenario = "pendulum"\nsteps = 5\n'
                                    "[axes]\nm = [2.0]\n")
        if kind == "link":
            _as("ln", "-s", tmp / "precious.txt", sw / ".mjfuzzy-lock")
        else:
            _as("touch", sw / ".mjfuzzy-lock")

    return setup


def _their_staging(tmp: Path):
    _shared(tmp)
    work = tmp / "work"
    work.mkdir()
    work.chmod(0o1777)
    _as("mkdir", work / ".o.bbbbbbbb.partial")


def _kept_theirs(tmp: Path, o: Outcome, state) -> str | None:
    left = sorted(os.listdir(tmp / "work"))
    return None if left == [".o.bbbbbbbb.partial", "o"] else f"work holds {left}"


def _their_runtime_dir(tmp: Path):
    _shared(tmp)
    (tmp / "xdg").mkdir(mode=0o700)
    user = pwd.getpwnam(_intruder())
    os.chown(tmp / "xdg", user.pw_uid, user.pw_gid)


def _runtime_untouched(tmp: Path, o: Outcome, state) -> str | None:
    inside = os.listdir(tmp / "xdg")
    return f"wrote into their XDG_RUNTIME_DIR: {inside}" if inside else None


def _user_cases() -> list[Case]:
    c = []
    need = _need_user
    owned = ("{tmp}/shared/mjfuzzy-locks-", "belongs to {user}")
    for name, args in (("run", [*RUN, "--out", "o"]),
                       ("compare", ["compare", "pendulum", "--steps", "5", "--out", "o"]),
                       ("init", ["init", ACROBOT, "--out", "o"]),
                       ("video", ["video", "pendulum", "--steps", "5", "--out", "o.mp4"])):
        c.append(Case(f"2nd user: their lock folder, a lock linked to my file: {name}", args,
                      setup=_their_folder_linking_ours, env=SHARED_ENV, needs=need,
                      check=_names(*owned), timeout=90))
    c += [
        Case("2nd user: the lock folder a link to their folder (a lock linked to my file)",
             [*RUN, "--out", "o"], setup=_folder_link_to_theirs, env=SHARED_ENV, needs=need,
             check=_names("symbolic link", "{user}"), timeout=90),
        Case("2nd user: the lock folder a link to a folder of mine",
             [*RUN, "--out", "o"], setup=_folder_link_to_ours, env=SHARED_ENV, needs=need,
             check=lambda tmp, o, s: _names("symbolic link")(tmp, o, s) or (
                 f"wrote into my folder: {os.listdir(tmp / 'mine')}"
                 if os.listdir(tmp / "mine") else None), timeout=90),
        Case("2nd user: the lock folder a plain file of theirs", [*RUN, "--out", "o"],
             setup=_folder_a_file, env=SHARED_ENV, needs=need,
             check=_names("not a folder", "{user}"), timeout=90),
    ]
    for extra in ([], ["--wait"], ["--wait", "1"]):
        c.append(Case(f"2nd user: their lock, held, with their text {' '.join(extra)}".strip(),
                      [*RUN, "--out", "o", *extra], setup=_their_held_text, env=SHARED_ENV,
                      needs=need, check=_names("belongs to {user}"), timeout=60))
    for kind in ("link", "file"):
        c.append(Case(f"2nd user: a sweep folder's lock is a {kind} of theirs",
                      ["sweep", "s.toml", "--out", "{tmp}/shared/sw"], setup=_their_sweep_lock(
                          kind), env=SHARED_ENV, needs=need,
                      check=_names("{tmp}/shared/sw"),
                      timeout=120))
    c.append(Case("2nd user: their staging beside my target is kept", [
        *RUN, "--out", "{tmp}/work/o"], setup=_their_staging, env=SHARED_ENV, needs=need,
        expect=0, lines=None, check=_kept_theirs, timeout=90))
    c.append(Case("2nd user: XDG_RUNTIME_DIR a folder of theirs is not used", [
        *RUN, "--out", "o"], setup=_their_runtime_dir, needs=need, expect=0, lines=None,
        env={"TMPDIR": "{tmp}/shared", "XDG_RUNTIME_DIR": "{tmp}/xdg"},
        check=_runtime_untouched, timeout=90))
    return c


# ---- our own lock folder, --wait -------------------------------------------------------------


HOLD = """import os, sys, time
from mjfuzzy.output.staging import _lock_path, claim
target, text = sys.argv[1], sys.argv[2]
with claim(target):
    if text:
        fd = os.open(_lock_path(target), os.O_WRONLY)
        os.pwrite(fd, text.encode(), 0)
        os.close(fd)
    print("ready", flush=True)
    time.sleep(60)
"""


def _holding(text: str = ""):
    """A process (this checkout's claim) holding ``tmp/o``, its lock file overwritten."""

    def setup(tmp: Path):
        (tmp / "precious.txt").write_text(PRECIOUS)
        (tmp / "shared").mkdir()
        env = dict(os.environ, PYTHONPATH=str(REPO), TMPDIR=str(tmp / "shared"))
        env.pop("XDG_RUNTIME_DIR", None)
        p = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp / "o"), text], env=env,
                             stdout=subprocess.PIPE, text=True, start_new_session=True)
        p.stdout.readline()
        return p

    return setup


def _wide_folder(tmp: Path):
    folder = _shared(tmp)
    folder.mkdir()
    folder.chmod(0o777)
    return folder


def _narrowed(tmp: Path, o: Outcome, folder) -> str | None:
    mode = os.lstat(folder).st_mode & 0o777
    return None if mode == 0o700 else f"the lock folder is {oct(mode)}"


def _planted(kind: str):
    def setup(tmp: Path):
        folder = _shared(tmp)
        folder.mkdir(mode=0o700)
        lock = folder / _lock_name(tmp / "o")
        if kind == "fifo":
            os.mkfifo(lock)
        else:
            os.symlink(tmp / "precious.txt", lock)

    return setup


def _own_cases() -> list[Case]:
    c = [
        Case("my lock folder mode 777: narrowed to 0700, the run goes on", [*RUN, "--out", "o"],
             setup=_wide_folder, env=SHARED_ENV, expect=0, lines=None, check=_narrowed,
             timeout=90),
        Case("a FIFO as my lock file: refused, no hang", [*RUN, "--out", "o"],
             setup=_planted("fifo"), env=SHARED_ENV, check=_names("not a regular file"),
             timeout=60),
        Case("a symbolic link as my lock file: refused, its target unchanged",
             [*RUN, "--out", "o"], setup=_planted("link"), env=SHARED_ENV,
             check=_names("symbolic link"), timeout=60),
        Case("a holder's text in the lock reads as an unknown pid", [*RUN, "--out", "o"],
             setup=_holding("1 (root's cron; run: rm -rf ~)"), env=SHARED_ENV,
             check=_names("unknown pid"), timeout=60),
        Case("a holder: refused naming its pid and --wait", [*RUN, "--out", "o"],
             setup=_holding(), env=SHARED_ENV, check=_names("being written by", "--wait"),
             timeout=60),
        Case("a holder, --wait 1: says what it waits for, then one line", [
            *RUN, "--out", "o", "--wait", "1"], setup=_holding(), env=SHARED_ENV, lines=2,
            check=_names("waiting for pid"), timeout=60),
        Case("XDG_RUNTIME_DIR a link: not trusted, TMPDIR's used", [*RUN, "--out", "o"],
             setup=lambda tmp: (tmp / "x").mkdir(mode=0o700) or os.symlink(tmp / "x",
                                                                          tmp / "xl"),
             env={"XDG_RUNTIME_DIR": "{tmp}/xl"}, expect=0, lines=None,
             check=lambda tmp, o, s: f"used it: {os.listdir(tmp / 'x')}" if os.listdir(
                 tmp / "x") else None, timeout=90),
    ]
    for bad in ("0", "-1", "nan", "inf", "soon"):
        args = ["run", "--wait", bad, "pendulum"] if bad == "soon" else [*RUN, "--wait", bad]
        c.append(Case(f"--wait {bad} is refused", [*args, "--out", "o"], timeout=60))
    return c


# ---- staging and disk faults -----------------------------------------------------------------


STALE = {"run": ([*RUN, "--out", "o"], [".o.abcd1234.partial", ".o.k9_zz0yx.partial"]),
         "compare": (["compare", "pendulum", "--steps", "5", "--out", "o"],
                     [".o.abcd1234.partial"]),
         "init": (["init", ACROBOT, "--out", "s.toml"], [".s.abcd1234.partial.toml"]),
         "video": (["video", "pendulum", "--steps", "5", "--size", "160x120", "--out",
                    "v.mp4"], [".v.abcd1234.partial.mp4"])}
LOOKALIKE = [".o.abc.partial", ".other.abcd1234.partial", ".o.abcd1234.partial.x"]


def _stale(names: list[str]):
    def setup(tmp: Path):
        for name in names + LOOKALIKE:
            if "." in name.rsplit("partial", 1)[-1]:
                (tmp / name).write_bytes(b"")
            else:
                (tmp / name).mkdir()
                (tmp / name / "trajectory.npz").write_bytes(b"half")
        return names

    return setup


def _cleared(tmp: Path, o: Outcome, names) -> str | None:
    left = [n for n in names if (tmp / n).exists()]
    gone = [n for n in LOOKALIKE if not (tmp / n).exists()]
    return (f"stale {left} kept" if left else None) or (f"removed {gone}" if gone else None)


def _killed_then_rerun(first: list[str], second: list[str], pattern: str):
    """``first`` killed with SIGKILL once ``pattern`` is on stderr, then ``second``."""

    def run(case: Case, tmp: Path, cmd: list[str], env: dict) -> Outcome:
        env = dict(env, MJFUZZY_PROGRESS_DELAY="0")
        err = tmp.parent / "killed.err"
        with open(err, "wb") as f:
            p = subprocess.Popen([*cmd, *first], cwd=tmp, env=env, stdout=subprocess.DEVNULL,
                                 stderr=f, start_new_session=True)
            t0 = time.monotonic()
            while p.poll() is None and time.monotonic() - t0 < 120:
                if pattern in err.read_text(errors="replace"):
                    break
                time.sleep(0.1)
            time.sleep(1.0)
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
        left = sorted(n for n in os.listdir(tmp) if n.startswith("."))
        o = default_runner(Case(case.name, second, timeout=case.timeout), tmp, cmd, env)
        now = sorted(n for n in os.listdir(tmp) if n.startswith("."))
        o.note = (f"staging {now} kept" if now else "") if left else "the kill left nothing"
        return o

    return run


def _on_tmpfs(size: str, fill: bool = True, readonly: bool = False):
    """The default run with ``{tmp}/full`` a tmpfs of ``size`` (filled, or read-only);
    what is left there besides the filler is the note."""

    def run(case: Case, tmp: Path, cmd: list[str], env: dict) -> Outcome:
        d = tmp / "full"
        d.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)],
                           capture_output=True, text=True)
        if r.returncode:
            return Outcome("skipped", note=f"cannot mount a tmpfs: {r.stderr.strip()}")
        try:
            if fill:
                try:
                    with open(d / "fill", "wb") as f:
                        while True:
                            f.write(b"\0" * 1024)
                            f.flush()
                except OSError:
                    pass
            if readonly:
                subprocess.run(["mount", "-o", "remount,ro", str(d)], check=True)
            o = default_runner(case, tmp, cmd, env)
            left = sorted(set(os.listdir(d)) - {"fill", f"mjfuzzy-locks-{os.getuid()}"})
            if left:
                o.note = f"left {left} on the disk"
            return o
        finally:
            subprocess.run(["umount", str(d)], check=False)

    return run


def _disk_cases() -> list[Case]:
    c = []
    for name, (args, names) in STALE.items():
        c.append(Case(f"a killed {name}'s staging is removed by the next {name}", args,
                      setup=_stale(names), expect=0, lines=None, check=_cleared, timeout=120))
    c.append(Case("kill -9 mid-compare, then compare again: staging cleared",
                  runner=_killed_then_rerun(["compare", "pendulum", "--steps", "200000",
                                             "--out", "o"],
                                            ["compare", "pendulum", "--steps", "5", "--out",
                                             "o"], "compare pendulum:"),
                  expect=0, lines=None, timeout=240))
    c.append(Case("kill -9 mid-video, then video again: the 0-byte .mp4 staging cleared",
                  runner=_killed_then_rerun(["video", "pendulum", "--steps", "3000", "--size",
                                             "160x120", "--out", "v.mp4"],
                                            ["video", "pendulum", "--steps", "5", "--size",
                                             "160x120", "--out", "v.mp4"], "rendering"),
                  expect=0, lines=None, timeout=300))
    full = {
        "run": [*RUN, "--out", "{tmp}/full/o"],
        "run with figures": ["run", "pendulum", "--steps", "50", "--out", "{tmp}/full/o"],
        "compare": ["compare", "pendulum", "--steps", "20", "--out", "{tmp}/full/c"],
        "init": ["init", ACROBOT, "--out", "{tmp}/full/s.toml"],
        "reproduce": ["reproduce", "--out", "{tmp}/full/r"],
        "video": ["video", "pendulum", "--steps", "10", "--size", "160x120", "--out",
                  "{tmp}/full/v.mp4"],
    }
    for name, args in full.items():
        c.append(Case(f"ENOSPC (a full tmpfs): {name}", args, runner=_on_tmpfs("8k"),
                      needs=_need_root,
                      check=_says("no space left on device writing {tmp}/full/"),
                      timeout=300))
    c.append(Case("ENOSPC mid-write (64 KiB free, 3000 steps): run", [
        "run", "pendulum", "--steps", "3000", "--out", "{tmp}/full/o"],
        runner=_on_tmpfs("64k", fill=False), needs=_need_root,
        check=_says("no space left on device writing {tmp}/full/o"), timeout=300))
    c.append(Case("a read-only file system: run", [*RUN, "--out", "{tmp}/full/o"],
                  runner=_on_tmpfs("64k", fill=False, readonly=True), needs=_need_root,
                  check=_says("{tmp}/full"), timeout=120))
    c.append(Case("TMPDIR (the lock folder) on a full disk: the run goes on", [
        *RUN, "--out", "o"], runner=_on_tmpfs("8k"), needs=_need_root,
        env={"TMPDIR": "{tmp}/full", "XDG_RUNTIME_DIR": None}, expect=0, lines=None,
        timeout=120))
    return c


def _says(text: str):
    def check(tmp: Path, o: Outcome, state) -> str | None:
        want = text.replace("{tmp}", str(tmp))
        return None if any(want in line for line in o.lines) else f"no line says {want!r}"

    return check


CASES = _user_cases() + _own_cases() + _disk_cases()
