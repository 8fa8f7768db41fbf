"""Result folders and files that appear whole or not at all.

A command first checks every target (:func:`check_dir`, :func:`check_file`: nothing is
created), then writes into a hidden staging folder or file next to the target and moves
it into place when done (:func:`staged_dir`, :func:`staged_file`). An error or Ctrl-C
removes the staging copy and any parent folder it had to create, so no partial file ever
carries a final name, and a rerun into the same folder never mixes old and new files.

A folder is replaced only if mjfuzzy wrote it (it holds the :data:`MARKER` file, or a
``summary.json``, ``report.md`` or ``comparison.json`` from an earlier version) or if it
is empty: ``--out ~`` cannot wipe a home folder.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import sys
import tempfile
from pathlib import Path

from ..errors import ConfigError

__all__ = ["MARKER", "check_dir", "check_file", "staged_dir", "staged_file", "exclusive",
           "claim", "owning"]

#: Written into every result folder; marks it as one mjfuzzy may replace.
MARKER = ".mjfuzzy-result"
_OURS = (MARKER, "summary.json", "report.md", "comparison.json")


def _check_length(path: Path, option: str) -> None:
    """Each component within the file system's name limit (255 bytes on Linux) and the
    whole path within its path limit (4096), before anything touches the path."""
    full = os.path.abspath(path)
    try:
        name_max = os.pathconf("/", "PC_NAME_MAX")
        path_max = os.pathconf("/", "PC_PATH_MAX")
    except (OSError, ValueError, AttributeError):  # pragma: no cover - not POSIX
        name_max, path_max = 255, 4096
    longest = max((len(p.encode()) for p in Path(full).parts), default=0)
    if longest > name_max:
        raise ConfigError(f"{option}: a path component is {longest} bytes long, more than the "
                          f"file system's {name_max}; give a shorter name")
    if len(full.encode()) >= path_max:
        raise ConfigError(f"{option}: the path is {len(full.encode())} bytes long, more than "
                          f"the file system's {path_max - 1}; give a shorter one")


def _existing_ancestor(path: Path) -> Path:
    p = path.absolute()
    while not p.exists():
        p = p.parent
    return p


def _probe(folder: Path, target: Path, option: str, fix: str | None = None) -> None:
    """Create and delete a file in ``folder`` (os.access is wrong for root on /proc);
    ``fix``: what the refusal advises (default: another ``option``)."""
    fix = f"choose another {option}" if fix is None else fix
    if not folder.is_dir():
        raise ConfigError(f"cannot write {target}: {folder} is not a folder; {fix}")
    try:
        fd, name = tempfile.mkstemp(prefix=".mjfuzzy-probe-", dir=folder)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise ConfigError(f"cannot write {target} ({folder}: {exc.strerror}); {fix}") \
            from None


#: A sweep's store (``studies.sweep.store.STORE_NAME``): a folder that holds one is a
#: sweep's, which only the sweep writes (replacing it whole would delete its results).
SWEEP_STORE = "results.zarr"


def check_dir(out, option: str = "--out", sweep: bool = False) -> Path:
    """Check that result folder ``out`` can be written (or replaced); create nothing.

    ``sweep``: the caller is the sweep, which resumes its own folder in place; any other
    command is refused a folder holding a sweep's store.
    """
    out = Path(out)
    _check_length(out, option)
    if out.exists():
        if not out.is_dir():
            raise ConfigError(f"{option} {out} is a file; give a folder")
        if not sweep and (out / SWEEP_STORE).exists():
            raise ConfigError(f"{option} {out} holds a sweep's results ({SWEEP_STORE}), which "
                              "this command would replace; give another folder")
        if any(out.iterdir()) and not any((out / n).exists() for n in _OURS):
            raise ConfigError(f"{option} {out} exists and holds files mjfuzzy did not write; "
                              "give a new or empty folder (mjfuzzy replaces its result "
                              "folders whole)")
        _probe(out, out, option)
    _probe(_existing_ancestor(out.parent), out, option)
    _own(out, option)
    return out


def check_file(path, option: str = "--out") -> Path:
    """Check that file ``path`` can be written (or replaced); create nothing."""
    path = Path(path)
    _check_length(path, option)
    if path.is_dir():
        raise ConfigError(f"{option} {path} is a folder; give a file name")
    _probe(_existing_ancestor(path.parent), path, option)
    _own(path, option)
    return path


def _make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; return the ones created, deepest last."""
    missing = []
    p = folder.absolute()
    while not p.exists():
        missing.append(p)
        p = p.parent
    folder.mkdir(parents=True, exist_ok=True)
    return missing[::-1]


def _remove_empty(created: list[Path]) -> None:
    for p in reversed(created):
        with contextlib.suppress(OSError):
            p.rmdir()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def _writing(target: Path, option: str, cleanup):
    """OSError from mjfuzzy's own file moves -> one-line ConfigError; cleanup on any exit."""
    try:
        yield
    except OSError as exc:
        cleanup()
        raise ConfigError(f"cannot write {target}: {exc.strerror or exc}; choose another "
                          f"{option}") from None
    except BaseException:
        cleanup()
        raise


@contextlib.contextmanager
def staged_dir(out, option: str = "--out"):
    """Yield a staging folder; on success it becomes ``out`` (replacing an earlier one).

    Examples
    --------
    >>> with staged_dir("out/run") as tmp:          # doctest: +SKIP
    ...     trajectory.save(tmp)
    """
    out = Path(check_dir(out, option))
    made: list = []
    tmp: list = []

    def cleanup():
        for d in tmp:
            shutil.rmtree(d, ignore_errors=True)
        _remove_empty(made)

    with _writing(out, option, cleanup):
        made += _make_parents(out.parent)
        tmp.append(Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial",
                                         dir=out.parent)))
        (tmp[0] / MARKER).write_text("written by mjfuzzy; replaced whole on a rerun\n")
    try:
        yield tmp[0]
    except BaseException:
        cleanup()
        raise
    with _writing(out, option, cleanup):
        tmp[0].chmod(0o777 & ~_umask())
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
            os.replace(out, old / out.name)
            os.replace(tmp[0], out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp[0], out)


@contextlib.contextmanager
def staged_file(path, option: str = "--out"):
    """Yield a staging file name (same folder, same suffix); on success it becomes ``path``."""
    path = Path(check_file(path, option))
    made: list = []
    names: list = []

    def cleanup():
        for n in names:
            with contextlib.suppress(OSError):
                os.unlink(n)
        _remove_empty(made)

    with _writing(path, option, cleanup):
        made += _make_parents(path.parent)
        fd, name = tempfile.mkstemp(prefix=f".{path.stem}.",
                                    suffix=f".partial{path.suffix}", dir=path.parent)
        os.close(fd)
        names.append(name)
    try:
        yield Path(name)
    except BaseException:
        cleanup()
        raise
    with _writing(path, option, cleanup):
        os.chmod(name, 0o666 & ~_umask())
        os.replace(name, path)


#: The lock file of a folder that one process writes in place (a sweep's folder).
LOCK = ".mjfuzzy-lock"


@contextlib.contextmanager
def exclusive(folder, what: str = "mjfuzzy", wait: bool | None = None):
    """Hold an exclusive lock on ``folder`` (a ``fcntl.flock`` on its lock file, released on
    any exit, a kill included) while the block runs.

    Raises
    ------
    ConfigError
        Another process holds it (the message names its pid).
    """
    folder = Path(folder)
    path = folder / LOCK
    try:
        import fcntl  # deferred: POSIX only: elsewhere no lock
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
    try:
        wait = _owned["wait"] if wait is None else wait
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            if not wait:
                raise ConfigError(f"{folder} is being written by another {what} (pid "
                                  f"{holder}); wait for it (--wait), or give another --out") \
                    from None
            print(f"mjfuzzy: waiting for pid {holder} to finish writing {folder} ...",
                  file=sys.stderr, flush=True)
            fcntl.flock(fd, fcntl.LOCK_EX)
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock


def _lock_path(target: Path) -> Path:
    """The lock file of a result ``target`` that may not exist yet: in one per-user
    folder of the system's temporary directory, named after the target's resolved path
    (the real path of its nearest existing ancestor, then the rest). A fixed place: a
    lock beside the target would move once its parent folders are created, and a killed
    command's lock file would clutter the user's folders."""

    target = Path(os.path.abspath(target))
    base = _existing_ancestor(target)
    resolved = Path(os.path.realpath(base)) / target.relative_to(base)
    digest = hashlib.sha1(str(resolved).encode()).hexdigest()[:20]
    folder = Path(tempfile.gettempdir()) / f"mjfuzzy-locks-{os.getuid()}"
    folder.mkdir(mode=0o700, exist_ok=True)
    return folder / f"{digest}.lock"


@contextlib.contextmanager
def claim(target, what: str = "mjfuzzy", wait: bool = False, option: str = "--out"):
    """Own result ``target`` (a folder or a file, existing or not) while the block runs:
    a second mjfuzzy writing the same target is refused with one line naming the holder's
    pid, or with ``wait`` waits for it. The lock (``fcntl.flock`` on a file of
    :func:`_lock_path`'s per-user folder) is released on any exit, a kill included; its
    file is removed on a normal exit (a killed command's stays in the temporary folder,
    harmless: the next claim takes it).

    Raises
    ------
    ConfigError
        Another process holds ``target`` (and ``wait`` is False).
    """
    try:
        import fcntl  # deferred: POSIX only: elsewhere no lock
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    path = _lock_path(target)
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        except OSError as exc:
            raise ConfigError(f"cannot lock {target} ({path.parent}: {exc.strerror}); set "
                              "TMPDIR to a writable folder") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            if not wait:
                os.close(fd)
                raise ConfigError(f"{target} is being written by another {what} (pid "
                                  f"{holder}); wait for it (--wait), or give another "
                                  f"{option}") from None
            print(f"mjfuzzy: waiting for pid {holder} to finish writing {target} ...",
                  file=sys.stderr, flush=True)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)
            except BaseException:
                os.close(fd)
                raise
        # the holder removes the file on release: a lock on an unlinked file is no lock
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)


# The targets a command owns: :func:`check_dir` and :func:`check_file` claim each target
# they pass, for the rest of the command (:func:`owning`, entered by the CLI), so a second
# command writing the same target is refused (or waits) before it simulates anything.
_owned: dict = {"stack": None, "paths": set(), "wait": False, "what": "mjfuzzy"}


def _own(target: Path, option: str) -> None:
    stack = _owned["stack"]
    key = os.path.abspath(target)
    if stack is None or key in _owned["paths"]:
        return
    stack.enter_context(claim(target, _owned["what"], wait=_owned["wait"], option=option))
    _owned["paths"].add(key)


@contextlib.contextmanager
def owning(wait: bool = False, what: str = "mjfuzzy"):
    """While the block runs, every target :func:`check_dir` or :func:`check_file` passes
    is claimed (:func:`claim`) until the block ends; ``wait``: wait for another holder
    instead of refusing; ``what``: how a refusal names the holder (the command). Outside
    it (library use) nothing is claimed."""
    with contextlib.ExitStack() as stack:
        _owned.update(stack=stack, paths=set(), wait=wait, what=what)
        try:
            yield
        finally:
            _owned.update(stack=None, paths=set(), wait=False, what="mjfuzzy")
