"""Hostile cases of issue 31 for ``sweep`` and ``sweep-report`` (run by
``benchmarks/hostile.py --topic sweep``): grids that lose stored cells, a full disk and a
killed sweep's staging, damaged stores, ``--workers``, axis sizes past ``--max-cells``,
``--scheduler`` addresses, ``DASK_*`` settings, Ctrl-C with Dask workers.

Tiny sweeps (pendulum, 20 steps, one seed). The stored sweeps the cases start from are
made once per run (by this checkout's CLI; the store's layout is the same before and
after) and copied into each case's folder.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from hostile import REPO, Case, Outcome, default_runner, kill_group

HEAD = 'scenario = "pendulum"\nsteps = 20\nseeds = 1\n'
GRID = {"m3": "[axes]\nm = [1.0, 2.0, 3.0]\n",
        "m2": "[axes]\nm = [1.0, 2.0]\n",
        "m_changed": "[axes]\nm = [1.0, 2.0, 3.5]\n",
        "m_first_dropped": "[axes]\nm = [2.0, 3.0]\n",
        "m_wider": "[axes]\nm = [0.5, 1.0, 2.0, 3.0, 4.0]\n",
        "lin3": "[axes]\nm = { linspace = [1.0, 3.0, 3] }\n",
        "lin2": "[axes]\nm = { linspace = [1.0, 2.0, 2] }\n",
        "scale3": "[axes]\nm = { scale = [0.5, 1.0, 1.5] }\n",
        "scale2": "[axes]\nm = { scale = [0.5, 1.0] }\n",
        "M": "[axes]\nM = [4.0, 8.0]\n",
        "m_delay": "[axes]\nm = [1.0, 2.0, 3.0]\ndelay = [0, 1]\n",
        "lhs3": "[design]\nkind = 'lhs'\nn = 3\n[axes]\nm = { range = [1.0, 3.0] }\n",
        "lhs4": "[design]\nkind = 'lhs'\nn = 4\n[axes]\nm = { range = [1.0, 3.0] }\n",
        "lhs3_seed": "[design]\nkind = 'lhs'\nn = 3\nseed = 7\n[axes]\n"
                     "m = { range = [1.0, 3.0] }\n",
        "lhs3_range": "[design]\nkind = 'lhs'\nn = 3\n[axes]\nm = { range = [1.0, 2.5] }\n",
        "seeds2": "[axes]\nm = [1.0, 2.0, 3.0]\n",
        "ten": "[axes]\nm = { linspace = [1.0, 3.0, 11] }\n",
        "forty": "[axes]\nm = { linspace = [2.0, 4.0, 40] }\n"}


def _text(name: str) -> str:
    head = HEAD.replace("seeds = 1", "seeds = 2") if name == "seeds2" else HEAD
    if name == "forty":
        head = head.replace("steps = 20", "steps = 400")
    return head + GRID[name]


def _spec(tmp: Path, name: str) -> Path:
    p = tmp / f"{name}.toml"
    p.write_text(_text(name))
    return p


_CACHE: dict = {}
_LOCK = threading.Lock()


def _stored(name: str) -> Path:
    """A folder holding the finished sweep ``name`` (made once, by this checkout)."""
    with _LOCK:
        if name not in _CACHE:
            root = Path(tempfile.mkdtemp(prefix=f"mjfuzzy-hostile-sweep-{name}-"))
            spec = _spec(root, name)
            env = dict(os.environ, PYTHONPATH=str(REPO))
            subprocess.run([sys.executable, "-m", "mjfuzzy.cli", "sweep", str(spec), "--out",
                            str(root / "o"), "--no-report"], env=env, cwd=root, check=True,
                           capture_output=True, timeout=300)
            _CACHE[name] = root / "o"
        return _CACHE[name]


def _copy_store(tmp: Path, name: str, dest: str = "o") -> Path:
    subprocess.run(["cp", "-a", str(_stored(name)), str(tmp / dest)], check=True)
    return tmp / dest


def _digest(folder: Path) -> dict:
    out = {}
    for p in sorted(folder.rglob("*")) if folder.exists() else []:
        if p.is_file() and p.name != ".mjfuzzy-lock":
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _cells(store: Path) -> int:
    """Stored cells of ``store`` (read by this checkout's numpy: the chunk files)."""
    n = 0
    folder = store / "cell_key"
    for p in folder.iterdir() if folder.is_dir() else []:
        if not p.name.startswith(".") and any(p.read_bytes()):
            n += 1
    return n


def _staging(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".results")) \
        if folder.is_dir() else []


def _unchanged(tmp, o, state):
    """The store as it was before the command (the lock file's pid aside)."""
    if _digest(tmp / "o") != state:
        return "the store changed"
    return None


# ------------------------------------------------------------------ 1. grids


def _grid_setup(first: str, second: str):
    def setup(tmp):
        _copy_store(tmp, first)
        _spec(tmp, second)
        return _digest(tmp / "o")
    return setup


def _grid(name: str, first: str, second: str, expect: int = 2, extra=(), check=None):
    return Case(f"rerun over a stored {first} sweep: {name}",
                ["sweep", f"{second}.toml", "--out", "o", "--no-report", *extra],
                setup=_grid_setup(first, second), expect=expect,
                lines=1 if expect == 2 else None,
                check=check or (_unchanged if expect == 2 else None))


def _kept_all(n):
    def check(tmp, o, state):
        got = _cells(tmp / "o" / "results.zarr")
        return None if got == n else f"{got} cells stored, {n} expected"
    return check


GRIDS = [
    _grid("values narrowed [1,2,3] -> [1,2]", "m3", "m2"),
    _grid("a value changed 3.0 -> 3.5", "m3", "m_changed"),
    _grid("the first value dropped", "m3", "m_first_dropped"),
    _grid("linspace narrowed (n 3 -> 2)", "lin3", "lin2"),
    _grid("scale values narrowed", "scale3", "scale2"),
    _grid("another axis (m -> M)", "m3", "M"),
    _grid("an axis added (m -> m, delay)", "m3", "m_delay"),
    _grid("an axis removed (m, delay -> m)", "m_delay", "m3"),
    _grid("lhs n changed 3 -> 4", "lhs3", "lhs4"),
    _grid("lhs seed changed", "lhs3", "lhs3_seed"),
    _grid("lhs range changed (other samples)", "lhs3", "lhs3_range"),
    _grid("seeds changed 1 -> 2", "m3", "seeds2"),
    _grid("values added (keeps every stored cell)", "m3", "m_wider", expect=0,
          check=_kept_all(5)),
    _grid("values narrowed with --force (discards, recomputes)", "m3", "m2", expect=0,
          extra=["--force"], check=_kept_all(2)),
]

# ------------------------------------------------------------------ 2. faults


def _needs_root():
    return None if os.geteuid() == 0 else "needs root to mount a tmpfs"


def _tmpfs_runner(size: str, fill: bool, prepare=None, leftover=None):
    """Run the case with ``tmp/fs`` a tmpfs of ``size`` (filled when ``fill``, after
    ``prepare(tmp, fs)``); ``leftover(tmp, fs, outcome)`` judges what is left."""
    def runner(case, tmp, cmd, env):
        fs = tmp / "fs"
        fs.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(fs)],
                           capture_output=True, text=True)
        if r.returncode:
            return Outcome("skipped", note=f"cannot mount a tmpfs: {r.stderr.strip()}")
        try:
            state = prepare(tmp, fs) if prepare else None
            if fill:
                with contextlib.suppress(OSError), open(fs / "fill", "wb") as f:
                    while True:
                        f.write(b"\0" * 4096)
                        f.flush()
            o = default_runner(case, tmp, cmd, env)
            o.note = (leftover(tmp, fs, o, state) if leftover else "") or ""
            return o
        finally:
            subprocess.run(["umount", "-l", str(fs)], check=False)
    return runner


def _whole_or_nothing(tmp, fs, o, state):
    out = fs / "o"
    if not out.exists():
        return None
    names = sorted(os.listdir(out))
    if names != [".mjfuzzy-lock", ".mjfuzzy-result", "results.zarr"]:
        return f"left {names}"
    return None


def _prev_kept(tmp, fs, o, state):
    return None if _digest(fs / "o") == state else "the previous store changed"


def _rebuild_prepare(tmp, fs):
    subprocess.run(["cp", "-a", str(_stored("m3")), str(fs / "o")], check=True)
    return _digest(fs / "o")


def _report_prepare(tmp, fs):
    subprocess.run(["cp", "-a", str(_stored("m3")), str(fs / "o")], check=True)
    return None


def _no_partial(tmp, fs, o, state):
    left = [p for p in os.listdir(fs / "o") if ".partial" in p]
    return f"left {left}" if left else None


def _disk(name, size, fill, args, prepare=None, leftover=_whole_or_nothing, setup=None):
    return Case(name, args, setup=setup, needs=_needs_root,
                runner=_tmpfs_runner(size, fill, prepare, leftover))


def _ten(tmp):
    _spec(tmp, "ten")


def _m_wider(tmp):
    _spec(tmp, "m_wider")


def _stale(kind: str):
    def setup(tmp):
        out = _copy_store(tmp, "m3")
        store = out / "results.zarr"
        if kind == "old":
            store.rename(out / ".results.zarr.old")
        elif kind == "chunk":
            (store / "status" / ".0.0.abcdefgh.partial").write_bytes(b"\0")
        elif kind == "report":
            (out / ".report.abcdefgh.partial.md").write_text("half a report")
        else:
            shutil.copytree(store, out / f".results.zarr.{kind}")
        _spec(tmp, "m3")
    return setup


def _stale_cleared(tmp, o, state):
    out = tmp / "o"
    left = _staging(out) + [p.name for p in out.iterdir() if ".partial" in p.name]
    left += [p.name for p in (out / "results.zarr" / "status").iterdir()
             if ".partial" in p.name] if (out / "results.zarr").is_dir() else []
    if left:
        return f"left {sorted(set(left))}"
    if _cells(out / "results.zarr") != 3:
        return "the stored cells are gone"
    return None


def _killed_creation(tmp):
    (tmp / "o").mkdir()
    (tmp / "o" / ".mjfuzzy-result").write_text("written by mjfuzzy\n")
    (tmp / "o" / ".results.zarr.partial").mkdir()
    (tmp / "o" / ".results.zarr.partial" / ".zgroup").write_text("{")
    _spec(tmp, "m3")


FAULTS = [
    _disk("sweep onto a full disk (8k tmpfs, full)", "8k", True,
          ["sweep", "ten.toml", "--out", "fs/o", "--no-report"], setup=_ten),
    _disk("sweep: the store does not fit (100k tmpfs)", "100k", False,
          ["sweep", "ten.toml", "--out", "fs/o", "--no-report"], setup=_ten),
    _disk("sweep: the disk fills between cells (300k tmpfs)", "300k", False,
          ["sweep", "ten.toml", "--out", "fs/o", "--no-report"], setup=_ten),
    _disk("sweep: the disk fills while a widened store is rebuilt", "600k", True,
          ["sweep", "m_wider.toml", "--out", "fs/o", "--no-report"], prepare=_rebuild_prepare,
          leftover=_prev_kept, setup=_m_wider),
    _disk("sweep-report onto a full disk", "600k", True, ["sweep-report", "fs/o"],
          prepare=_report_prepare, leftover=_no_partial),
    Case("a killed sweep's .results.zarr.partial and lone marker, then a rerun",
         ["sweep", "m3.toml", "--out", "o", "--no-report"], setup=_killed_creation, expect=0,
         lines=None, check=lambda tmp, o, s: (f"left {_staging(tmp / 'o')}"
                                              if _staging(tmp / "o") else None)),
    Case("a stale .results.zarr.partial beside a store, then a rerun",
         ["sweep", "m3.toml", "--out", "o", "--no-report"], setup=_stale("partial"), expect=0,
         lines=None, check=_stale_cleared),
    Case("a stale .results.zarr.new (a killed rebuild), then a rerun",
         ["sweep", "m3.toml", "--out", "o", "--no-report"], setup=_stale("new"), expect=0,
         lines=None, check=_stale_cleared),
    Case("the store moved to .results.zarr.old (killed mid-rebuild), then a rerun",
         ["sweep", "m3.toml", "--out", "o", "--no-report"], setup=_stale("old"), expect=0,
         lines=None, check=_stale_cleared),
    Case("a stale chunk .partial inside the store, then a rerun",
         ["sweep", "m3.toml", "--out", "o", "--no-report"], setup=_stale("chunk"), expect=0,
         lines=None, check=_stale_cleared),
    Case("a stale report staging file, then sweep-report",
         ["sweep-report", "o"], setup=_stale("report"), expect=0, lines=None,
         check=_stale_cleared),
]

# ------------------------------------------------------------------ 3. damaged stores

DAMAGE = {
    "attrs removed": lambda s: (s / ".zattrs").unlink(),
    "attrs garbage": lambda s: (s / ".zattrs").write_text("{not json"),
    "spec attr removed": lambda s: (s / ".zattrs").write_text('{"versions": "{}"}'),
    ".zmetadata garbage": lambda s: (s / ".zmetadata").write_text("{"),
    "status chunk garbage (100 bytes)": lambda s: (s / "status" / "0.0").write_bytes(
        bytes(range(100))),
    "status chunk of the right size, no status code": lambda s: (s / "status" / "1.0")
    .write_bytes(b"\x7f"),
    "a status chunk missing": lambda s: (s / "status" / "2.0").unlink(),
    "status .zarray garbage": lambda s: (s / "status" / ".zarray").write_text("garbage"),
}


def _damaged(what: str, command: str):
    def setup(tmp):
        out = _copy_store(tmp, "m3")
        DAMAGE[what](out / "results.zarr")
        _spec(tmp, "m3")
        return _digest(out)
    args = (["sweep", "m3.toml", "--out", "o", "--no-report"] if command == "sweep"
            else ["sweep-report", "o"])
    return Case(f"{command} on a store with {what}", args, setup=setup, check=_unchanged)


DAMAGED = [_damaged(w, c) for w in DAMAGE for c in ("sweep", "sweep-report")
           if not (c == "sweep-report"
                   and w in ("status .zarray garbage", "a status chunk missing"))]

# ------------------------------------------------------------------ 4. --workers


def _no_out(tmp, o, state):
    return "created o" if (tmp / "o").exists() else None


def _m2(tmp):
    _spec(tmp, "m2")


WORKERS = [Case(f"--workers {v!r}", ["sweep", "m2.toml", "--out", "o", "--workers", v],
                setup=_m2, check=_no_out, timeout=120)
           for v in ("0", "-1", "1000", str(4 * (os.cpu_count() or 1) + 1), "abc", "1.5", "")]

# ------------------------------------------------------------------ 5. axis sizes

BIG = {
    "linspace = [1, 2, 100000000]": "[axes]\nm = { linspace = [1, 2, 100000000] }\n",
    "logspace = [1, 2, 100000000]": "[axes]\nm = { logspace = [1, 2, 100000000] }\n",
    "scale = { linspace = [0.5, 2, 100000000] }":
        "[axes]\nm = { scale = { linspace = [0.5, 2, 100000000] } }\n",
    "two linspace axes of 1000 (10^6 cells)":
        "[axes]\nm = { linspace = [1, 2, 1000] }\nM = { linspace = [1, 2, 1000] }\n",
    "a list of 400 x a linspace of 400": "[axes]\nm = ["
        + ", ".join(f"{1 + i / 400:.4f}" for i in range(400))
        + "]\nM = { linspace = [0.5, 2, 400] }\n",
    "lhs n = 1000000000": "[design]\nkind = 'lhs'\nn = 1000000000\n[axes]\n"
                          "m = { range = [1.0, 3.0] }\n",
    "sobol n = 2^30": "[design]\nkind = 'sobol'\nn = 1073741824\n[axes]\n"
                      "m = { range = [1.0, 3.0] }\n",
}


def _big(text):
    def setup(tmp):
        (tmp / "big.toml").write_text(HEAD + text)
    return setup


def _quick(tmp, o, state):
    if (tmp / "o").exists():
        return "created o"
    return f"took {o.secs:.0f} s" if o.secs > 30 else None


SIZES = [Case(f"axis size past --max-cells: {k}", ["sweep", "big.toml", "--out", "o"],
              setup=_big(v), check=_quick, timeout=90) for k, v in BIG.items()]
SIZES.append(Case("a linspace of 40 with --max-cells 10",
                  ["sweep", "big.toml", "--out", "o", "--max-cells", "10"],
                  setup=_big("[axes]\nm = { linspace = [1, 2, 40] }\n"), check=_quick,
                  timeout=90))

# ------------------------------------------------------------------ 6. --scheduler


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _http_setup(tmp):
    _spec(tmp, "m2")
    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "http.server", str(port), "--bind",
                             "127.0.0.1"], cwd=tmp, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    for _ in range(100):
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 1):
            break
        time.sleep(0.1)
    (tmp / "port").write_text(str(port))
    return proc


def _http_done(tmp, o, proc):
    kill_group(proc)
    return _no_out(tmp, o, None)


def _sched(name, address, setup=_m2, check=_no_out):
    return Case(f"--scheduler {name}",
                lambda tmp: ["sweep", "m2.toml", "--out", "o", "--scheduler",
                             address(tmp) if callable(address) else address],
                setup=setup, check=check, timeout=90)


SCHEDULERS = [
    _sched("that answers HTTP (python -m http.server)",
           lambda tmp: f"tcp://127.0.0.1:{(tmp / 'port').read_text()}", setup=_http_setup,
           check=_http_done),
    _sched("a closed local port", lambda tmp: f"tcp://127.0.0.1:{_free_port()}"),
    _sched("unreachable tcp://10.255.255.1:8786", "tcp://10.255.255.1:8786"),
    _sched("unresolvable tcp://no-such-host.invalid:8786", "tcp://no-such-host.invalid:8786"),
    _sched("malformed tcp://:::", "tcp://:::"),
    _sched("malformed notaurl", "notaurl"),
    _sched("malformed http://127.0.0.1:8786", "http://127.0.0.1:8786"),
    _sched("port out of range tcp://127.0.0.1:99999", "tcp://127.0.0.1:99999"),
    _sched("empty ''", ""),
]

# ------------------------------------------------------------------ 7. DASK_* settings


def _dask(var, value, workers=True, command="sweep"):
    def setup(tmp):
        _spec(tmp, "m2")
        (tmp / "afile").write_text("a file\n")
        (tmp / "bad.yaml").write_text("distributed: [unclosed\n")
        if command == "sweep-report":
            _copy_store(tmp, "m3", "r")
    args = (["sweep", "m2.toml", "--out", "o", "--no-report"]
            + (["--workers", "1"] if workers else [])) if command == "sweep" \
        else ["sweep-report", "r"]
    where = command + (" --workers 1" if workers and command == "sweep" else "")
    return Case(f"{where} with {var}={value}", args, setup=setup, env={var: value},
                check=_no_out if command == "sweep" else None, timeout=150)


DASK = [
    _dask("DASK_DISTRIBUTED__WORKER__MEMORY__TARGET", "banana"),
    _dask("DASK_DISTRIBUTED__WORKER__MEMORY__SPILL", "1.5"),
    _dask("DASK_DISTRIBUTED__WORKER__MEMORY__PAUSE", "[]"),
    _dask("DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT", "soon"),
    _dask("DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES", "many"),
    _dask("DASK_DISTRIBUTED__WORKER__DAEMON", "maybe"),
    _dask("DASK_TEMPORARY_DIRECTORY", "{tmp}/afile"),
    _dask("DASK_TEMPORARY_DIRECTORY", "{tmp}/afile/sub"),
    _dask("DASK_CONFIG", "{tmp}/bad.yaml"),
    _dask("DASK_CONFIG", "{tmp}/bad.yaml", workers=False),
    _dask("DASK_CONFIG", "{tmp}/bad.yaml", command="sweep-report"),
]

# ------------------------------------------------------------------ 8. Ctrl-C


def _forty(tmp):
    _spec(tmp, "forty")


def _some_kept(tmp, o, state):
    n = _cells(tmp / "o" / "results.zarr")
    return None if 0 < n < 40 else f"{n} of 40 cells stored"


def _group_runner(case, tmp, cmd, env):
    """SIGINT to the whole process group (a terminal's Ctrl-C) once a cell is stored;
    then the group must be empty."""
    argv = [*cmd, *case.args]
    t0 = time.monotonic()
    proc = subprocess.Popen(argv, cwd=tmp, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        while _cells(tmp / "o" / "results.zarr") < 1 and proc.poll() is None \
                and time.monotonic() - t0 < case.timeout:
            time.sleep(0.1)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=case.timeout)
            rc = str(proc.returncode)
        except subprocess.TimeoutExpired:
            kill_group(proc)
            out, err = proc.communicate()
            rc = "timeout"
        left = ""
        for _ in range(40):
            r = subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True, text=True)
            if not r.stdout.strip():
                break
            time.sleep(0.25)
        else:
            left = f"processes left in the group: {r.stdout.split()}"
    finally:
        kill_group(proc)
    o = Outcome(rc, err.decode(errors="replace"), out.decode(errors="replace"),
                time.monotonic() - t0)
    o.note = left
    return o


SIGNALS = [
    Case("Ctrl-C (SIGINT to the process) a few seconds into sweep --workers 2",
         ["sweep", "forty.toml", "--out", "o", "--workers", "2", "--no-report"], setup=_forty,
         expect=130, interrupt=r"/cell\]", check=_some_kept, timeout=240),
    Case("Ctrl-C (SIGINT to the process group) into sweep --workers 2",
         ["sweep", "forty.toml", "--out", "o", "--workers", "2", "--no-report"], setup=_forty,
         expect=130, runner=_group_runner, check=_some_kept, timeout=240),
    Case("Ctrl-C (SIGINT to the process group) into an in-process sweep",
         ["sweep", "forty.toml", "--out", "o", "--no-report"], setup=_forty,
         expect=130, runner=_group_runner, check=_some_kept, timeout=240),
]

CASES = GRIDS + FAULTS + DAMAGED + WORKERS + SIZES + SCHEDULERS + DASK + SIGNALS
