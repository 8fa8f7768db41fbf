"""Issue 31: locks no other local user can touch, ``--wait SECONDS``, a killed command's
staging cleared, a full disk in one line.

The intruder is a second local user (created here with ``useradd``: the tests that need
one skip where the machine cannot make one) who plants files in the shared temporary
folder with shell commands; the victim is this test's own user, running the CLI. The
checks are by uid, so root as the victim is the same case (and the worst one: a lock
followed through a symbolic link could truncate any file).
"""

from __future__ import annotations

import contextlib
import errno
import os
import pwd
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.output.locks import _lock_name, claim, exclusive, lock_folder
from mjfuzzy.output.staging import check_file, disk_error, owning, staged_dir

CLI = [sys.executable, "-m", "mjfuzzy.cli"]
RUN = ["run", "pendulum", "--steps", "5", "--no-figures"]
PRECIOUS = "precious\n"

needs_users = pytest.mark.skipif(
    os.geteuid() != 0 or not shutil.which("useradd") or not shutil.which("runuser"),
    reason="needs root with useradd and runuser to create a second local user")


@pytest.fixture(scope="module")
def intruder():
    """``(name, uid)`` of a second local user, removed at the end."""
    name = f"mjh1b{os.getpid() % 100000}"
    for _ in range(40):  # /etc/passwd may be locked by another useradd for a moment
        r = subprocess.run(["useradd", "-M", "-s", "/bin/sh", name], capture_output=True,
                           text=True)
        if r.returncode in (0, 9):  # 9: it exists (a killed earlier run)
            break
        time.sleep(0.5)
    else:
        pytest.skip(f"useradd failed: {r.stderr.strip()}")
    yield name, pwd.getpwnam(name).pw_uid
    for _ in range(40):
        if subprocess.run(["userdel", name], capture_output=True).returncode in (0, 6):
            break
        time.sleep(0.5)


@pytest.fixture
def shared():
    """A shared temporary folder (mode 1777, as /tmp), removed at the end."""
    d = Path(tempfile.mkdtemp(prefix="mjh1-", dir="/tmp"))
    d.chmod(0o1777)
    yield d
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture
def env(shared, monkeypatch):
    """The CLI's environment (TMPDIR: ``shared``, no XDG_RUNTIME_DIR), also this process's."""
    monkeypatch.setenv("TMPDIR", str(shared))
    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    monkeypatch.setattr(tempfile, "tempdir", None)
    return {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _as(user, *cmd):
    subprocess.run(["runuser", "-u", user[0], "--", *map(str, cmd)], check=True)


def _cli(*args, env, cwd):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=300)


def _one_line(r, rc=2) -> str:
    lines = r.stderr.strip().splitlines()
    assert r.returncode == rc and len(lines) == 1, r.stderr
    return lines[0]


HOLD = """
import os, sys
from mjfuzzy.output.locks import claim, lock_folder, _lock_name
target, text = sys.argv[1], sys.argv[2]
with claim(target):
    if text:
        fd = os.open(lock_folder() / _lock_name(target), os.O_WRONLY)
        os.pwrite(fd, text.encode(), 0)
        os.close(fd)
    print("ready", flush=True)
    sys.stdin.read()
"""


@contextlib.contextmanager
def _holder(target, env, text=""):
    """A process holding ``target``'s claim (its lock file overwritten with ``text``)."""
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(target), text], env=env,
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "ready"
        yield p
    finally:
        p.stdin.close()
        p.wait(60)


# ---- another user's lock folder -----------------------------------------------------


@needs_users
def test_a_symlinked_lock_in_a_folder_of_another_user_truncates_nothing(tmp_path, shared,
                                                                        env, intruder):
    precious = tmp_path / "precious.txt"
    precious.write_text(PRECIOUS)
    folder = shared / f"mjfuzzy-locks-{os.getuid()}"
    _as(intruder, "mkdir", "-m", "777", folder)
    _as(intruder, "ln", "-s", precious, folder / _lock_name(tmp_path / "o"))
    line = _one_line(_cli(*RUN, "--out", tmp_path / "o", env=env, cwd=tmp_path))
    assert str(folder) in line and f"belongs to {intruder[0]}" in line, line
    assert "remove it" in line and "TMPDIR to a folder of yours" in line
    assert precious.read_text() == PRECIOUS  # the old code truncated it to a pid
    assert not (tmp_path / "o").exists()


@needs_users
@pytest.mark.parametrize("to", ["intruder", "victim"])
def test_a_lock_folder_that_is_a_symlink_is_refused(tmp_path, shared, env, intruder, to):
    precious = tmp_path / "precious.txt"
    precious.write_text(PRECIOUS)
    folder = shared / f"mjfuzzy-locks-{os.getuid()}"
    if to == "intruder":  # to the intruder's folder, holding a lock linked to our file
        _as(intruder, "mkdir", "-m", "777", shared / "b")
        _as(intruder, "ln", "-s", precious, shared / "b" / _lock_name(tmp_path / "o"))
        _as(intruder, "ln", "-s", shared / "b", folder)
    else:  # to a folder of ours: our files would fill with lock files
        _as(intruder, "ln", "-s", tmp_path, folder)
    line = _one_line(_cli(*RUN, "--out", tmp_path / "o", env=env, cwd=tmp_path))
    assert str(folder) in line and "symbolic link" in line and intruder[0] in line, line
    assert precious.read_text() == PRECIOUS
    assert sorted(os.listdir(tmp_path)) == ["precious.txt"]


@needs_users
def test_text_in_another_users_lock_is_not_echoed_and_no_wait_hangs(tmp_path, shared, env,
                                                                     intruder):
    folder = shared / f"mjfuzzy-locks-{os.getuid()}"
    lock = folder / _lock_name(tmp_path / "o")
    _as(intruder, "mkdir", "-m", "755", folder)
    _as(intruder, "sh", "-c", f"echo \"1 (root's cron; run: rm -rf ~)\" > {lock}")
    hold = subprocess.Popen(["runuser", "-u", intruder[0], "--", "flock", str(lock), "sleep",
                             "120"], start_new_session=True)
    try:
        for args in ([], ["--wait"], ["--wait", "1"]):
            r = _cli(*RUN, "--out", tmp_path / "o", *args, env=env, cwd=tmp_path)
            line = _one_line(r)
            assert f"belongs to {intruder[0]}" in line and "rm -rf" not in r.stderr, line
    finally:
        os.killpg(hold.pid, 9)  # runuser, flock and sleep
        hold.wait()


def test_a_holders_text_reads_as_an_unknown_pid(tmp_path, env):
    with _holder(tmp_path / "o", env, "1 (root's cron; run: rm -rf ~)"):
        r = _cli(*RUN, "--out", tmp_path / "o", env=env, cwd=tmp_path)
    line = _one_line(r)
    assert "being written by another run (unknown pid)" in line, line
    assert "rm -rf" not in r.stderr and "cron" not in r.stderr


@needs_users
def test_a_sweep_folders_lock_planted_by_another_user_is_refused(tmp_path, shared, intruder):
    precious = tmp_path / "precious.txt"
    precious.write_text(PRECIOUS)
    (shared / "sw").mkdir(mode=0o777)
    (shared / "sw").chmod(0o1777)
    _as(intruder, "ln", "-s", precious, shared / "sw" / ".mjfuzzy-lock")
    with pytest.raises(ConfigError, match=f"symbolic link \\(made by {intruder[0]}\\)"), \
            exclusive(shared / "sw"):
        pass
    assert precious.read_text() == PRECIOUS
    os.unlink(shared / "sw" / ".mjfuzzy-lock")
    _as(intruder, "touch", shared / "sw" / ".mjfuzzy-lock")
    with pytest.raises(ConfigError, match=f"of {intruder[0]}'s, not one of yours"), \
            exclusive(shared / "sw"):
        pass


# ---- our own lock folder --------------------------------------------------------------


def test_the_lock_folder_is_private_and_a_wider_one_of_ours_is_narrowed(tmp_path, shared,
                                                                          env):
    folder = lock_folder()
    assert folder == shared / f"mjfuzzy-locks-{os.getuid()}"
    folder.mkdir(mode=0o777)
    folder.chmod(0o777)
    with claim(tmp_path / "o"):
        assert stat.S_IMODE(os.lstat(folder).st_mode) == 0o700
        lock = folder / _lock_name(tmp_path / "o")
        assert stat.S_IMODE(os.lstat(lock).st_mode) == 0o600
        assert lock.read_text() == str(os.getpid())


def test_xdg_runtime_dir_is_preferred_where_it_is_private(tmp_path, shared, env, monkeypatch):
    run = tmp_path / "run"
    run.mkdir(mode=0o700)
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(run))
    assert lock_folder() == run / "mjfuzzy-locks"
    with claim(tmp_path / "o"):
        assert (run / "mjfuzzy-locks" / _lock_name(tmp_path / "o")).is_file()
    run.chmod(0o755)  # others may look in: not a runtime folder
    assert lock_folder() == shared / f"mjfuzzy-locks-{os.getuid()}"
    os.symlink(run, tmp_path / "link")
    run.chmod(0o700)
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path / "link"))
    assert lock_folder() == shared / f"mjfuzzy-locks-{os.getuid()}"  # a link: not trusted
    monkeypatch.setenv("XDG_RUNTIME_DIR", "relative")
    assert lock_folder() == shared / f"mjfuzzy-locks-{os.getuid()}"


def test_a_fifo_or_symlink_as_a_lock_file_is_refused_without_hanging(tmp_path, env):
    folder = lock_folder()
    folder.mkdir(mode=0o700)
    os.mkfifo(folder / _lock_name(tmp_path / "fifo"))
    with pytest.raises(ConfigError, match="not a regular file"), claim(tmp_path / "fifo"):
        pass
    (tmp_path / "mine").write_text(PRECIOUS)
    os.symlink(tmp_path / "mine", folder / _lock_name(tmp_path / "o"))
    with pytest.raises(ConfigError, match="symbolic link"), claim(tmp_path / "o"):
        pass
    assert (tmp_path / "mine").read_text() == PRECIOUS


# ---- --wait SECONDS ---------------------------------------------------------------------


@pytest.mark.timing
def test_wait_with_a_limit_times_out_in_one_line(tmp_path, env):
    with _holder(tmp_path / "o", env) as p:
        t0 = time.monotonic()
        r = _cli(*RUN, "--out", tmp_path / "o", "--wait", "1", env=env, cwd=tmp_path)
        took = time.monotonic() - t0
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 2, r.stderr
    assert lines[0].startswith(f"mjfuzzy: waiting for pid {p.pid} to finish writing "
                               f"{tmp_path / 'o'} (at most 1 s)"), lines[0]
    assert lines[1].startswith(f"mjfuzzy run: error: waited 1 s for pid {p.pid} writing "
                               f"{tmp_path / 'o'}"), lines[1]
    assert "--wait 2" in lines[1] and took < 120
    assert not (tmp_path / "o").exists()


@pytest.mark.timing
def test_wait_with_a_limit_writes_once_the_holder_is_done(tmp_path, env):
    err = tmp_path.parent / f"{tmp_path.name}.err"
    with _holder(tmp_path / "o", env) as p, open(err, "w") as f:
        proc = subprocess.Popen([*CLI, *RUN, "--out", str(tmp_path / "o"), "--wait", "300"],
                                cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=f)
        deadline = time.monotonic() + 240
        while f"waiting for pid {p.pid}" not in err.read_text() and proc.poll() is None \
                and time.monotonic() < deadline:
            time.sleep(0.1)
        assert proc.poll() is None, err.read_text()
    assert proc.wait(240) == 0, err.read_text()
    assert (tmp_path / "o" / "summary.json").is_file()


@pytest.mark.parametrize("bad", ["0", "-1", "nan", "inf", "pendulum"])
def test_wait_limits_that_are_no_number_of_seconds_are_refused(tmp_path, env, bad):
    args = ["run", "--wait", bad, "pendulum"] if bad == "pendulum" else [*RUN, "--wait", bad]
    line = _one_line(_cli(*args, env=env, cwd=tmp_path))
    assert "argument --wait: expected a number of seconds" in line, line
    assert ("after the scenario" in line) == (bad == "pendulum")
    assert os.listdir(tmp_path) == []


# ---- a killed command's staging ---------------------------------------------------------


STALE = [".o.abcd1234.partial", ".o.k9_zz0yx.partial"]
KEPT = [".o.abc.partial", ".other.abcd1234.partial", ".o.abcd1234.partial.x", "o.abcd1234"]


def test_a_killed_commands_staging_of_the_same_target_is_removed(tmp_path, env):
    for name in STALE + KEPT:
        (tmp_path / name).mkdir()
        (tmp_path / name / "trajectory.npz").write_bytes(b"half")
    r = _cli(*RUN, "--out", "o", env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(os.listdir(tmp_path)) == sorted(KEPT + ["o"])


@needs_users
def test_staging_of_another_user_or_of_a_live_writer_is_kept(tmp_path, shared, env, intruder):
    work = shared / "work"
    work.mkdir()
    work.chmod(0o1777)
    _as(intruder, "mkdir", work / ".o.bbbbbbbb.partial")  # not ours to remove
    with _holder(work / "o", env):
        (work / ".o.live1234.partial").mkdir()  # the holder's own, while it writes
        _one_line(_cli(*RUN, "--out", work / "o", env=env, cwd=work))
        assert (work / ".o.live1234.partial").is_dir()
    r = _cli(*RUN, "--out", work / "o", env=env, cwd=work)  # the holder is gone: stale
    assert r.returncode == 0, r.stderr
    assert sorted(os.listdir(work)) == [".o.bbbbbbbb.partial", "o"]


def test_a_killed_commands_staging_file_is_removed_by_the_next_claim(tmp_path, env):
    for name in (".v.abcd1234.partial.mp4", ".v.abcd1234.partial.gif", ".v.abcd1234.partial"):
        (tmp_path / name).write_bytes(b"")
    os.symlink(tmp_path / "elsewhere", tmp_path / ".v.linklink.partial.mp4")
    with owning():
        check_file(tmp_path / "v.mp4")
    assert sorted(os.listdir(tmp_path)) == [".v.abcd1234.partial", ".v.abcd1234.partial.gif",
                                            ".v.linklink.partial.mp4"]
    check_file(tmp_path / "v.gif")  # outside a command (no claim): nothing removed
    assert (tmp_path / ".v.abcd1234.partial.gif").exists()


# ---- a full disk ---------------------------------------------------------------------------


@pytest.fixture
def full(tmp_path):
    """A full 8 KiB tmpfs (skipped where it cannot be mounted), unmounted at the end."""
    d = tmp_path / "full"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8k", "tmpfs", str(d)],
                       capture_output=True, text=True)
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs: {r.stderr.strip() or 'not root'}")
    try:
        with contextlib.suppress(OSError), open(d / "fill", "wb") as f:
            while True:
                f.write(b"\0" * 1024)
                f.flush()
        yield d
    finally:
        subprocess.run(["umount", str(d)], check=False)


FULL = {"run": (RUN, "o"), "compare": (["compare", "pendulum", "--steps", "5"], "o"),
        "init": (["init", Path(__file__).parents[1] / "models" / "acrobot" / "acrobot.xml"],
                 "s.toml"),
        "reproduce": (["reproduce"], "o"),
        "video": (["video", "pendulum", "--steps", "5", "--size", "160x120"], "v.mp4")}


@pytest.mark.parametrize("command", list(FULL))
def test_a_full_disk_is_one_line_and_leaves_nothing(full, env, command):
    """Bug: ENOSPC was 19 to 59 lines of traceback (run, compare, init, reproduce)."""
    args, name = FULL[command]
    out = full / name
    r = _cli(*args, "--out", out, env=env, cwd=full.parent)
    r.stderr = "\n".join(x for x in r.stderr.replace("\r", "\n").splitlines()
                         if "%|" not in x)  # no progress bars
    line = _one_line(r)
    assert line == (f"mjfuzzy {command}: error: no space left on device writing {out}; free "
                    "space there or give another --out")
    assert os.listdir(full) == ["fill"]


@pytest.mark.timing
def test_a_kill_9_mid_compare_leaves_staging_that_the_next_compare_clears(tmp_path, env):
    """Bug: after kill -9, the hidden ``.o.XXXX.partial/`` stayed for good."""
    err = tmp_path.parent / f"{tmp_path.name}.err"
    with open(err, "w") as f:
        p = subprocess.Popen([*CLI, "compare", "pendulum", "--steps", "200000", "--out", "o"],
                             cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=f,
                             env={**env, "MJFUZZY_PROGRESS_DELAY": "0"},
                             start_new_session=True)
        deadline = time.monotonic() + 240
        while "compare pendulum:" not in err.read_text() and time.monotonic() < deadline \
                and p.poll() is None:
            time.sleep(0.1)
        time.sleep(0.5)
        os.killpg(p.pid, 9)
        p.wait()
    left = [n for n in os.listdir(tmp_path) if n.startswith(".o.")]
    assert left and all(n.endswith(".partial") for n in left), os.listdir(tmp_path)
    r = _cli("compare", "pendulum", "--steps", "5", "--out", "o", env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert os.listdir(tmp_path) == ["o"]


def test_a_disk_fault_raised_by_any_writer_is_one_line(tmp_path):
    out = tmp_path / "o"
    faults = [OSError(errno.ENOSPC, "No space left on device"),
              PermissionError(errno.EDQUOT, "Disk quota exceeded"),
              RuntimeError("Error writing '.v.x.partial.mp4': Error closing file: No space "
                           "left on device"), OSError(errno.EROFS, "Read-only file system")]
    for exc in faults:
        with pytest.raises(ConfigError) as err, staged_dir(out) as tmp:
            (tmp / "half.npy").write_bytes(b"half")
            raise exc
        assert str(err.value).split(" writing ")[0].split(":")[0] in (
            "no space left on device", "disk quota exceeded", "cannot write " + str(out)), err
        assert str(out) in str(err.value) and os.listdir(tmp_path) == []
    assert disk_error(ValueError("No space left on device"), out) is None  # not a write's
    with pytest.raises(OSError, match="Permission denied"), staged_dir(out):
        raise PermissionError(errno.EACCES, "Permission denied")  # not a disk fault: as is
    assert os.listdir(tmp_path) == []
