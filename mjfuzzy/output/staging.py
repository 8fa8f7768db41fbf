"""Result folders and files that appear whole or not at all.

A command first checks every target (:func:`check_dir`, :func:`check_file`: nothing is
created), then writes into a hidden staging folder or file next to the target and moves
it into place when done (:func:`staged_dir`, :func:`staged_file`). An error or Ctrl-C
removes the staging copy and any parent folder it had to create, so no partial file ever
carries a final name, and a rerun into the same folder never mixes old and new files.

A killed command's staging copies of a target are removed by the next command that claims
it (:func:`clear_stale`); a full disk (or a quota, a read-only or failing one) while
writing is one line naming the target (:func:`disk_error`), the staging removed. The
claims themselves (one writer per target) are :mod:`mjfuzzy.output.locks`'.

A folder is replaced only if mjfuzzy wrote it (it holds the :data:`MARKER` file, or a
``summary.json``, ``report.md`` or ``comparison.json`` from an earlier version) or if it
is empty: ``--out ~`` cannot wipe a home folder.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
import stat
import tempfile
from pathlib import Path

from ..errors import ConfigError

# re-exported: the locks were defined here (benchmarks/bad_inputs.py imports _lock_path)
from .locks import LOCK, _lock_path, _owned, claim, exclusive, owning  # noqa: F401

__all__ = ["MARKER", "LOCK", "check_dir", "check_file", "staged_dir", "staged_file",
           "exclusive", "claim", "owning", "clear_stale", "disk_error"]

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


#: The faults of the disk itself: one line naming the target, never a traceback.
_DISK = {errno.ENOSPC: ("no space left on device writing {}", "free space there or give "
                        "another {}"),
         errno.EDQUOT: ("disk quota exceeded writing {}", "free space there or give "
                        "another {}"),
         errno.EROFS: ("cannot write {}: a read-only file system", "give another {}"),
         errno.EIO: ("input/output error writing {} (a failing disk or a lost network "
                     "mount)", "give another {}")}
_DISK_TEXT = {os.strerror(e): e for e in _DISK}


def _disk_fault(exc: BaseException) -> int | None:
    """The errno of a disk fault (:data:`_DISK`) behind ``exc``: an OSError of one (or a
    subclass: numpy's, matplotlib's, Pillow's writes), or an encoder's error whose
    message quotes one (ffmpeg's, through mediapy's RuntimeError), anywhere in its chain
    of causes; None otherwise."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, OSError) and exc.errno in _DISK:
            return exc.errno
        if isinstance(exc, (OSError, RuntimeError)):
            text = str(exc)
            for quoted, code in _DISK_TEXT.items():
                if quoted in text:
                    return code
        exc = exc.__cause__ or exc.__context__
    return None


def disk_error(exc: BaseException, target, option: str = "--out") -> ConfigError | None:
    """The one-line error of a disk fault behind ``exc`` while writing ``target`` (no space,
    over quota, read-only, an I/O error); None if ``exc`` is not one.

    Examples
    --------
    >>> try:                                         # doctest: +SKIP
    ...     write(tmp)
    ... except OSError as exc:
    ...     raise (disk_error(exc, out) or exc) from None
    """
    code = _disk_fault(exc)
    if code is None:
        return None
    what, fix = _DISK[code]
    return ConfigError(f"{what.format(target)}; {fix.format(option)}")


@contextlib.contextmanager
def _writing(target: Path, option: str, cleanup):
    """Any error while writing ``target``: ``cleanup`` first; a disk fault (no space, over
    quota, read-only, I/O: :func:`disk_error`) raised anywhere inside, by mjfuzzy's moves
    or by the writers of the block, is a one-line ConfigError; anything else is raised
    as it came."""
    try:
        yield
    except BaseException as exc:
        cleanup()
        disk = disk_error(exc, target, option)
        if disk is not None:
            raise disk from None
        raise


@contextlib.contextmanager
def _moving(target: Path, option: str, cleanup):
    """mjfuzzy's own file moves: an OSError is a one-line ConfigError; cleanup first."""
    with _writing(target, option, cleanup):
        try:
            yield
        except OSError as exc:
            if _disk_fault(exc) is not None:
                raise
            raise ConfigError(f"cannot write {target}: {exc.strerror or exc}; choose "
                              f"another {option}") from None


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

    with _moving(out, option, cleanup):
        made += _make_parents(out.parent)
        tmp.append(Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial",
                                         dir=out.parent)))
        (tmp[0] / MARKER).write_text("written by mjfuzzy; replaced whole on a rerun\n")
    with _writing(out, option, cleanup):  # the caller's writes: a full disk is one line
        yield tmp[0]
    with _moving(out, option, cleanup):
        tmp[0].chmod(0o777 & ~_umask())
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
            os.replace(out, old / out.name)
            try:
                os.replace(tmp[0], out)
            except BaseException:
                os.replace(old / out.name, out)  # the earlier result back in place
                raise
            finally:
                shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp[0], out)
    _written(f"{out}/")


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

    with _moving(path, option, cleanup):
        made += _make_parents(path.parent)
        fd, name = tempfile.mkstemp(prefix=f".{path.stem}.",
                                    suffix=f".partial{path.suffix}", dir=path.parent)
        os.close(fd)
        names.append(name)
    with _writing(path, option, cleanup):  # the caller's writes: a full disk is one line
        yield Path(name)
    with _moving(path, option, cleanup):
        os.chmod(name, 0o666 & ~_umask())
        os.replace(name, path)
    _written(str(path))


def _written(shown: str) -> None:
    """Record a target moved into place whole, inside a command (:func:`owning`)."""
    if _owned["stack"] is not None and shown not in _owned["written"]:
        _owned["written"].append(shown)


def _stale(target: Path) -> list[Path]:
    """The staging copies of ``target`` a killed command left beside it: the exact names
    :func:`staged_dir` and :func:`staged_file` give (``.NAME.XXXXXXXX.partial``,
    ``.STEM.XXXXXXXX.partial.SUFFIX``; and ``.NAME.XXXXXXXX.old``, the earlier result
    moved aside, once ``target`` is back in place), real folders or files of this user's.
    """
    target = Path(os.path.abspath(target))
    name, stem, suffix = target.name, target.stem, target.suffix
    rand = "[a-z0-9_]{8}"  # tempfile's names
    pattern = [re.escape(f".{name}.") + rand + r"\.partial",
               re.escape(f".{stem}.") + rand + re.escape(f".partial{suffix}")]
    if os.path.lexists(target):
        pattern.append(re.escape(f".{name}.") + rand + r"\.old")
    match = re.compile("|".join(f"(?:{p})" for p in pattern)).fullmatch
    found = []
    try:
        with os.scandir(target.parent) as entries:
            for e in entries:
                if not match(e.name):
                    continue
                try:
                    st = os.lstat(e.path)
                except OSError:
                    continue
                if st.st_uid == os.getuid() and (stat.S_ISDIR(st.st_mode)
                                                  or stat.S_ISREG(st.st_mode)):
                    found.append(Path(e.path))
    except OSError:  # no parent yet, or not readable: nothing to clear
        pass
    return sorted(found)


def clear_stale(target) -> list[Path]:
    """Remove the staging copies of ``target`` left by a killed command (:func:`_stale`).
    Call it only while holding ``target``'s claim (:func:`claim`): no live writer's
    staging is then beside it. Returns what was removed."""
    removed = []
    for p in _stale(Path(target)):
        try:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                os.unlink(p)
            removed.append(p)
        except OSError:  # another user's file inside, a read-only folder: left as it was
            continue
    return removed


def _own(target: Path, option: str) -> None:
    """Claim ``target`` for the rest of the command (inside :func:`owning`), then clear
    a killed command's staging copies of it."""
    stack = _owned["stack"]
    key = os.path.abspath(target)
    if stack is None or key in _owned["paths"]:
        return
    stack.enter_context(claim(target, _owned["what"], wait=_owned["wait"], option=option))
    _owned["paths"].add(key)
    clear_stale(target)
