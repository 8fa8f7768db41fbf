"""Locks that no other local user can touch: one writer per result target.

Every result target (a folder or a file, existing or not) has a lock file in one per-user
lock folder, named after the target's resolved path (:func:`_lock_path`): a second
mjfuzzy writing the same target is refused with one line naming the holder's pid, or
waits for it (``--wait``, ``--wait SECONDS``). A sweep also locks its own folder
(:func:`exclusive`, the file :data:`LOCK` inside it).

The lock folder is ``$XDG_RUNTIME_DIR/mjfuzzy-locks`` where ``XDG_RUNTIME_DIR`` is a
folder of yours that only you can enter (mode 0700; systemd makes one per login), else
``$TMPDIR/mjfuzzy-locks-UID`` (``TMPDIR`` unset: ``/tmp``). It is created mode 0700 and
used only if it is a real folder (not a symbolic link) owned by you (a wider mode on a
folder of yours is narrowed to 0700); otherwise the command refuses in one line naming
the folder and its owner. A lock file is opened relative to the opened folder, never
following a symbolic link, created mode 0600, used only if it is a regular file of
yours, and truncated only once its lock is held; the holder's pid is read back as a
number only (anything else reads as an unknown pid), never as text.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import math
import os
import stat
import sys
import tempfile
import time
from pathlib import Path

from ..errors import ConfigError

try:
    import pwd
except ImportError:  # pragma: no cover - not POSIX: users shown by uid
    pwd = None

__all__ = ["LOCK", "claim", "exclusive", "lock_folder", "owning"]

#: The lock file of a folder that one process writes in place (a sweep's folder).
LOCK = ".mjfuzzy-lock"

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_DIRECTORY = getattr(os, "O_DIRECTORY", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
#: A lock file: read-write, created if missing, never through a symbolic link, never
#: truncated on open, no blocking open on a FIFO planted under its name.
_LOCK_FLAGS = os.O_RDWR | os.O_CREAT | _NOFOLLOW | _CLOEXEC | _NONBLOCK


def _user(uid: int) -> str:
    """``uid``'s user name (``uid 1234`` where it has none)."""
    try:
        return pwd.getpwuid(uid).pw_name
    except (AttributeError, KeyError):  # no pwd module (not POSIX), or no such user
        return f"uid {uid}"


def _private(path: str) -> bool:
    """``path`` is a real folder (no symbolic link) of this user's, mode 0700 or narrower."""
    try:
        st = os.lstat(path)
    except (OSError, ValueError):
        return False
    return (stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid()
            and not st.st_mode & 0o077)


def lock_folder() -> Path:
    """The per-user lock folder (not created here): ``$XDG_RUNTIME_DIR/mjfuzzy-locks``
    where ``XDG_RUNTIME_DIR`` is an absolute path to a folder of yours with mode 0700,
    else ``$TMPDIR/mjfuzzy-locks-UID``."""
    runtime = os.environ.get("XDG_RUNTIME_DIR", "")
    if os.path.isabs(runtime) and _private(runtime):
        return Path(runtime) / "mjfuzzy-locks"
    return Path(tempfile.gettempdir()) / f"mjfuzzy-locks-{os.getuid()}"


def _refuse_folder(folder: Path, problem: str, fix: str) -> ConfigError:
    return ConfigError(f"cannot use the lock folder {folder}: {problem}; {fix}")


def _open_folder() -> tuple[Path, int]:
    """Create (mode 0700) and open the lock folder; return it and its descriptor.

    Raises
    ------
    ConfigError
        It is a symbolic link or not a folder, belongs to another user, or cannot be
        created or opened (one line naming the folder, its owner and what to do).
    """
    folder = lock_folder()
    elsewhere = "or set TMPDIR to a folder of yours"
    try:
        os.mkdir(folder, 0o700)
    except FileExistsError:  # or a symbolic link, dangling or not: looked at below
        pass
    except OSError as exc:
        raise _refuse_folder(folder, exc.strerror or str(exc),
                             f"make {folder.parent} writable {elsewhere}") from None
    try:
        st = os.lstat(folder)
    except OSError as exc:  # removed between mkdir and lstat
        raise _refuse_folder(folder, exc.strerror or str(exc), f"retry {elsewhere}") from None
    owner = _user(st.st_uid)
    mine = st.st_uid == os.getuid()
    remove = f"remove it{'' if mine else f' (as {owner} or root)'}"
    if stat.S_ISLNK(st.st_mode):
        raise _refuse_folder(folder, f"it is a symbolic link (made by {owner}), not a "
                             "folder", f"{remove} {elsewhere}")
    if not stat.S_ISDIR(st.st_mode):
        raise _refuse_folder(folder, f"it is not a folder (a file of {owner}'s)",
                             f"{remove} {elsewhere}")
    if not mine:
        raise _refuse_folder(folder, f"it belongs to {owner}, not to you "
                             f"({_user(os.getuid())})", f"ask {owner} or root to remove it "
                             f"{elsewhere}")
    try:
        fd = os.open(folder, os.O_RDONLY | _DIRECTORY | _NOFOLLOW | _CLOEXEC)
    except OSError as exc:
        raise _refuse_folder(folder, exc.strerror or str(exc), f"{remove} {elsewhere}") \
            from None
    try:
        now = os.fstat(fd)
        if (now.st_dev, now.st_ino) != (st.st_dev, st.st_ino) or now.st_uid != os.getuid():
            raise _refuse_folder(folder, "it was replaced while being opened",
                                 f"retry {elsewhere}")
        if now.st_mode & 0o077:  # a folder of yours that others may enter: narrow it
            os.fchmod(fd, 0o700)
    except BaseException:
        os.close(fd)
        raise
    return folder, fd


def _lock_name(target) -> str:
    """The lock file's name of result ``target``: the hash of its resolved path (the real
    path of its nearest existing ancestor, then the rest). A fixed place: a lock beside
    the target would move once its parent folders are created."""
    target = Path(os.path.abspath(target))
    base = target
    while not base.exists():
        base = base.parent
    resolved = Path(os.path.realpath(base)) / target.relative_to(base)
    return hashlib.sha1(str(resolved).encode()).hexdigest()[:20] + ".lock"


def _lock_path(target) -> Path:
    """The lock file of a result ``target`` that may not exist yet, in the checked lock
    folder (:func:`lock_folder`; created here if missing)."""
    folder, fd = _open_folder()
    os.close(fd)
    return folder / _lock_name(target)


def _check_lock_file(fd: int, shown) -> None:
    """A lock file must be a regular file of this user's."""
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_uid != os.getuid():
        kind = "a regular file" if stat.S_ISREG(st.st_mode) else "not a regular file"
        raise ConfigError(f"cannot use the lock file {shown}: {kind} of "
                          f"{_user(st.st_uid)}'s, not one of yours; remove it")


def _open_lock(name: str, dir_fd: int | None, shown) -> int:
    """Open (create, mode 0600) lock file ``name``, relative to ``dir_fd``; never through a
    symbolic link, nothing truncated; checked to be a regular file of this user's."""
    try:
        fd = os.open(name, _LOCK_FLAGS, 0o600, dir_fd=dir_fd)
    except OSError as exc:
        try:  # a planted symbolic link: ELOOP, or EACCES in a sticky folder
            st = os.stat(name, dir_fd=dir_fd, follow_symlinks=False)
        except OSError:
            st = None
        problem = (f"it is a symbolic link (made by {_user(st.st_uid)}), which mjfuzzy never "
                   "makes" if exc.errno == errno.ELOOP or (st and stat.S_ISLNK(st.st_mode))
                   else exc.strerror or str(exc))
        raise ConfigError(f"cannot use the lock file {shown}: {problem}; remove it") \
            from None
    try:
        _check_lock_file(fd, shown)
    except BaseException:
        os.close(fd)
        raise
    return fd


def read_pid(fd: int) -> int | None:
    """The pid written in lock file ``fd``, as a number; None unless it holds only 1 to
    10 digits (and surrounding white space)."""
    try:
        text = os.pread(fd, 24, 0)
    except OSError:
        return None
    text = text.strip()
    if not 1 <= len(text) <= 10 or not text.isdigit():
        return None
    return int(text)


def _pid(fd: int) -> str:
    pid = read_pid(fd)
    return "unknown pid" if pid is None else f"pid {pid}"


def _write_pid(fd: int) -> None:
    """Write this process's pid (the lock is held: truncating cannot hurt another's)."""
    with contextlib.suppress(OSError):  # a full disk: the pid reads as unknown
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)


def _limit(wait) -> float | None:
    """``wait`` as seconds: None no waiting; ``math.inf`` no limit."""
    if wait is None or wait is False:
        return None
    if wait is True:
        return math.inf
    wait = float(wait)
    return None if not wait > 0 else wait


class _Waiter:
    """Takes the lock of ``fd`` for ``target``: at once, or waiting up to ``wait`` seconds
    (a poll of non-blocking tries: Ctrl-C stays responsive); the deadline holds over
    :func:`claim`'s reopenings."""

    def __init__(self, target, what: str, wait, option: str):
        self.target, self.what, self.option = target, what, option
        self.limit = _limit(wait)
        self.deadline = None

    def lock(self, fd: int) -> None:
        import fcntl  # deferred: POSIX only (the callers checked it)

        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            pass
        if self.limit is None:
            raise ConfigError(f"{self.target} is being written by another {self.what} "
                              f"({_pid(fd)}); wait for it (--wait, or --wait SECONDS), or "
                              f"give another {self.option}") from None
        if self.deadline is None:
            self.deadline = time.monotonic() + self.limit
            bound = ("no limit; Ctrl-C to stop" if math.isinf(self.limit)
                     else f"at most {self.limit:g} s")
            # one write, its newline included (print writes the end apart: a Ctrl-C
            # between the two ran the next line onto this one)
            sys.stderr.write(f"mjfuzzy: waiting for {_pid(fd)} to finish writing "
                             f"{self.target} ({bound}) ...\n")
            sys.stderr.flush()
        pause = 0.05
        while True:
            if time.monotonic() >= self.deadline:
                raise ConfigError(f"waited {self.limit:g} s for {_pid(fd)} writing "
                                  f"{self.target}, which still holds it; wait longer "
                                  f"(--wait {2 * self.limit:g}, or --wait for no limit), or "
                                  f"give another {self.option}")
            time.sleep(min(pause, max(self.deadline - time.monotonic(), 0.0)))
            pause = min(2 * pause, 0.5)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return
            except BlockingIOError:
                continue


@contextlib.contextmanager
def claim(target, what: str = "mjfuzzy", wait=False, option: str = "--out"):
    """Own result ``target`` (a folder or a file, existing or not) while the block runs:
    a second mjfuzzy writing the same target is refused with one line naming the holder's
    pid, or with ``wait`` (True: no limit; a number: at most that many seconds) waits for
    it. The lock (``fcntl.flock`` on a file of the lock folder, :func:`lock_folder`) is
    released on any exit, a kill included; its file is removed on a normal exit (a killed
    command's stays, harmless: the next claim takes it).

    Raises
    ------
    ConfigError
        Another process holds ``target`` (and ``wait`` is False, or its limit passed), or
        the lock folder or file is not this user's own.
    """
    try:
        import fcntl  # noqa: F401 - deferred: POSIX only: elsewhere no lock
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    folder, dfd = _open_folder()
    try:
        name = _lock_name(target)
        waiter = _Waiter(target, what, wait, option)
        while True:
            fd = _open_lock(name, dfd, folder / name)
            try:
                waiter.lock(fd)
                # the holder removes the file on release: a lock on an unlinked file is no
                # lock
                try:
                    same = os.fstat(fd).st_ino == os.stat(name, dir_fd=dfd,
                                                           follow_symlinks=False).st_ino
                except FileNotFoundError:
                    same = False
            except BaseException:
                os.close(fd)
                raise
            if same:
                break
            os.close(fd)
        try:
            _write_pid(fd)
            yield
        finally:
            with contextlib.suppress(OSError):
                os.unlink(name, dir_fd=dfd)
            os.close(fd)
    finally:
        os.close(dfd)


@contextlib.contextmanager
def exclusive(folder, what: str = "mjfuzzy", wait=None):
    """Hold an exclusive lock on ``folder`` (a ``fcntl.flock`` on its lock file
    :data:`LOCK`, released on any exit, a kill included) while the block runs; ``wait``:
    as :func:`claim`'s (None: the command's ``--wait``). The lock file is opened without
    following a symbolic link and must be a regular file of this user's.

    Raises
    ------
    ConfigError
        Another process holds it (the message names its pid), or the lock file is a
        symbolic link or not this user's.
    """
    folder = Path(folder)
    try:
        import fcntl  # noqa: F401 - deferred: POSIX only: elsewhere no lock
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    wait = _owned["wait"] if wait is None else wait
    fd = _open_lock(str(folder / LOCK), None, folder / LOCK)
    try:
        _Waiter(folder, what, wait, "--out").lock(fd)
        _write_pid(fd)
        yield
    finally:
        os.close(fd)  # releases the lock


# The targets a command owns (see mjfuzzy.output.staging._own): claimed for the rest of the
# command (:func:`owning`, entered by the CLI), so a second command writing the same
# target is refused (or waits) before it simulates anything.
# ``written``: the targets it has moved into place, whole (kept past the block, for the
# command's last line: a Ctrl-C or a failing stdout then says what had been written).
_owned: dict = {"stack": None, "paths": set(), "wait": False, "what": "mjfuzzy",
                "written": []}


@contextlib.contextmanager
def owning(wait=False, what: str = "mjfuzzy"):
    """While the block runs, every target :func:`mjfuzzy.output.staging.check_dir` or
    :func:`~mjfuzzy.output.staging.check_file` passes is claimed (:func:`claim`) until the
    block ends; ``wait``: wait for another holder instead of refusing (True: no limit; a
    number: at most that many seconds); ``what``: how a refusal names the holder (the
    command). Outside it (library use) nothing is claimed."""
    with contextlib.ExitStack() as stack:
        _owned.update(stack=stack, paths=set(), wait=wait, what=what, written=[])
        try:
            yield
        finally:
            _owned.update(stack=None, paths=set(), wait=False, what="mjfuzzy")
