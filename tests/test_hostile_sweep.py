"""Issue 31, the sweep: nothing discarded without ``--force``, the store whole or absent
(a full disk, a killed sweep's staging), a damaged store in one line, and the limits on
what a sweep is given (``--workers``, axis sizes, ``--scheduler``, ``DASK_*``), Ctrl-C
with Dask workers.

Tiny sweeps (pendulum, analytic, 20 steps, one seed); the CLI runs are subprocesses with
timeouts; the checks that need no process are function calls.
"""

from __future__ import annotations

import contextlib
import hashlib
import http.server
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.studies.sweep import resolve, run_sweep
from mjfuzzy.studies.sweep.cluster import (
    WORKERS_PER_CPU,
    check_dask_env,
    check_scheduler,
    check_workers,
    max_workers,
)
from mjfuzzy.studies.sweep.store import recover

CLI = [sys.executable, "-m", "mjfuzzy.cli"]
BASE = {"scenario": "pendulum", "plant": "analytic", "steps": 20, "seeds": 1}


def _spec(m, **extra) -> dict:
    return {**BASE, **extra, "axes": {"m": m}}


def _run(spec, out, **kw):
    return run_sweep(spec, out, progress=False, report=False, **kw)


def _digest(folder: Path) -> dict:
    """Every file under ``folder`` (the lock file's pid aside) and its SHA-256."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.name != ".mjfuzzy-lock":
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _cli(*args, cwd, env=None, timeout=240):
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          env=e, timeout=timeout)


def _lines(stderr: str) -> list[str]:
    return [ln for ln in stderr.strip().splitlines()
            if ln.strip() and not ln.lstrip().startswith("sweep:")
            and "lacks its nominal value" not in ln]


def _one_line(r) -> str:
    lines = _lines(r.stderr)
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def _toml(path: Path, m: str, extra: str = "") -> Path:
    path.write_text(f'scenario = "pendulum"\nsteps = 20\nseeds = 1\n{extra}[axes]\nm = {m}\n')
    return path


# ------------------------------------------------------------------ 1. nothing discarded


@pytest.mark.parametrize("second", [[1.0, 2.0], [1.0, 2.0, 3.5], [2.0, 3.0]],
                         ids=["narrowed", "changed", "dropped-first"])
def test_a_grid_that_loses_stored_cells_is_refused_and_nothing_changes(tmp_path, second):
    # catches: a rerun with narrowed or changed axis values silently discarding the stored
    # cells outside the new grid (exit 0, no word)
    out = tmp_path / "o"
    _run(_spec([1.0, 2.0, 3.0]), out)
    before = _digest(out)
    with pytest.raises(ConfigError, match=r"no longer reach .*--force to discard"):
        _run(_spec(second), out)
    assert _digest(out) == before
    assert not [p.name for p in out.iterdir() if p.name.startswith(".results")]


def test_added_values_keep_every_stored_cell_and_force_discards(tmp_path):
    # catches: a widened grid recomputing (or losing) the cells it already had, and
    # --force not keeping its meaning (discard the store, recompute every cell)
    out = tmp_path / "o"
    first = _run(_spec([1.0, 2.0]), out)
    wider = _run(_spec([0.5, 1.0, 2.0, 3.0]), out)
    keys = {int(k) for k in first["cell_key"].values.ravel()}
    assert keys <= {int(k) for k in wider["cell_key"].values.ravel()}
    narrowed = _run(_spec([1.0]), out, force=True)
    assert narrowed.sizes["m"] == 2  # 1.0 and the nominal 2.0 the sweep adds


def test_a_random_design_whose_samples_changed_is_refused(tmp_path):
    # catches: an lhs design over another range rebuilt without its old samples (another
    # n or seed is another sweep: refused as such)
    out = tmp_path / "o"
    design = {"kind": "lhs", "n": 3}
    _run({**BASE, "design": design, "axes": {"m": {"range": [1.0, 3.0]}}}, out)
    before = _digest(out)
    with pytest.raises(ConfigError, match="samples changed.*--force"):
        _run({**BASE, "design": design, "axes": {"m": {"range": [1.0, 2.5]}}}, out)
    with pytest.raises(ConfigError, match="holds another sweep.*--force"):
        _run({**BASE, "design": {**design, "n": 4}, "axes": {"m": {"range": [1.0, 3.0]}}},
             out)
    assert _digest(out) == before


def test_the_cli_refusal_is_one_line_naming_force(tmp_path):
    # catches: the refusal as a traceback, or after the store was rebuilt
    a, b = _toml(tmp_path / "a.toml", "[1.0, 2.0, 3.0]"), _toml(tmp_path / "b.toml", "[1.0]")
    assert _cli("sweep", a, "--out", "o", "--no-report", cwd=tmp_path).returncode == 0
    before = _digest(tmp_path / "o")
    line = _one_line(_cli("sweep", b, "--out", "o", "--no-report", cwd=tmp_path))
    assert "--force" in line and "m = 3.0" in line
    assert _digest(tmp_path / "o") == before


# ------------------------------------------------------------------ 2. whole or absent


def test_a_killed_sweeps_staging_is_cleared_and_a_store_moved_aside_comes_back(tmp_path):
    # catches: .results.zarr.partial/.new left forever, and a rebuild killed between its
    # two renames losing the store (only .results.zarr.old left)
    out = tmp_path / "o"
    ref = _run(_spec([1.0, 2.0]), out)
    store = out / "results.zarr"
    for kind in ("partial", "new"):
        (out / f".results.zarr.{kind}").mkdir()
        (out / f".results.zarr.{kind}" / "junk").write_text("x")
    store.rename(out / ".results.zarr.old")
    recover(store)
    assert sorted(p.name for p in out.iterdir() if "zarr" in p.name) == ["results.zarr"]
    again = _run(_spec([1.0, 2.0]), out)
    np.testing.assert_array_equal(again["cell_key"].values, ref["cell_key"].values)


@pytest.fixture
def tmpfs(tmp_path):
    """``tmpfs(size, full)``: a small tmpfs (skipped where none can be mounted), filled
    when ``full``; unmounted at the end."""
    mounted = []

    def make(size: str, full: bool = False) -> Path:
        d = tmp_path / f"fs{len(mounted)}"
        d.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)],
                           capture_output=True, text=True)
        if r.returncode:
            pytest.skip(f"cannot mount a tmpfs: {r.stderr.strip() or 'not root'}")
        mounted.append(d)
        if full:
            _fill(d)
        return d
    yield make
    for d in mounted:
        subprocess.run(["umount", str(d)], check=False)


def _fill(d: Path) -> None:
    with contextlib.suppress(OSError), open(d / "fill", "wb") as f:
        while True:
            f.write(b"\0" * 1024)
            f.flush()


@pytest.mark.parametrize("size", ["8k", "100k", "300k"],
                         ids=["full", "store-does-not-fit", "cells-do-not-fit"])
def test_a_full_disk_is_one_line_and_leaves_a_whole_store_or_nothing(tmpfs, tmp_path, size):
    # catches: 19-59 lines of traceback, and a lone marker beside .results.zarr.partial
    fs = tmpfs(size, full=size == "8k")
    spec = _toml(tmp_path / "s.toml", "{ linspace = [1.0, 3.0, 11] }")
    line = _one_line(_cli("sweep", spec, "--out", fs / "o", "--no-report", cwd=tmp_path))
    assert line.startswith(f"mjfuzzy sweep: error: no space left on device writing {fs / 'o'}")
    if (fs / "o").exists():  # cells stored before the disk filled: a whole, resumable store
        assert sorted(os.listdir(fs / "o")) == [".mjfuzzy-lock", ".mjfuzzy-result",
                                                "results.zarr"]
        assert "are kept" in line
        from mjfuzzy.studies.sweep.integrity import check_store

        check_store(fs / "o" / "results.zarr")
    else:
        assert "nothing was left" in line
        assert set(os.listdir(fs)) <= {"fill"}


def test_a_full_disk_during_a_rebuild_keeps_the_previous_store(tmpfs, tmp_path):
    # catches: the earlier store removed (or half replaced) when its rebuild cannot finish
    fs = tmpfs("600k")
    a = _toml(tmp_path / "a.toml", "[1.0, 2.0, 3.0]")
    b = _toml(tmp_path / "b.toml", "[1.0, 2.0, 3.0, 4.0]")
    assert _cli("sweep", a, "--out", fs / "o", "--no-report", cwd=tmp_path).returncode == 0
    _fill(fs)
    before = _digest(fs / "o")
    line = _one_line(_cli("sweep", b, "--out", fs / "o", "--no-report", cwd=tmp_path))
    assert "no space left on device" in line
    assert _digest(fs / "o") == before
    assert sorted(os.listdir(fs / "o")) == [".mjfuzzy-lock", ".mjfuzzy-result", "results.zarr"]


# ------------------------------------------------------------------ 3. a damaged store


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """A finished tiny sweep (its folder and spec file), copied by each test that damages
    it."""
    root = tmp_path_factory.mktemp("stored")
    spec = _toml(root / "s.toml", "[1.0, 2.0, 3.0]")
    _run(str(spec), root / "o")
    return root


def _copy(stored, tmp_path) -> Path:
    subprocess.run(["cp", "-a", str(stored / "o"), str(tmp_path / "o")], check=True)
    return tmp_path / "o"


DAMAGE = {
    "attrs-removed": lambda s: (s / ".zattrs").unlink(),
    "attrs-garbage": lambda s: (s / ".zattrs").write_text("{not json"),
    "spec-attr-removed": lambda s: (s / ".zattrs").write_text('{"versions": "{}"}'),
    "zmetadata-garbage": lambda s: (s / ".zmetadata").write_text("{"),
    "status-chunk-garbage": lambda s: (s / "status" / "0.0").write_bytes(os.urandom(100)),
    "status-chunk-wrong-code": lambda s: (s / "status" / "1.0").write_bytes(b"\x7f"),
    "status-chunk-empty": lambda s: (s / "status" / "2.0").write_bytes(b""),
    "chunk-missing": lambda s: (s / "status" / "2.0").unlink(),
    "zarray-garbage": lambda s: (s / "status" / ".zarray").write_text("garbage"),
}


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_a_damaged_store_is_refused_by_the_sweep_naming_the_fix(stored, tmp_path, damage):
    # catches: KeyError 'spec', "cannot reshape array of size 100", a status 127 taken
    # for a result, each a traceback, when resuming a store
    out = _copy(stored, tmp_path)
    DAMAGE[damage](out / "results.zarr")
    before = _digest(out)
    with pytest.raises(ConfigError, match=r"restore .* from a copy, or rerun the sweep with "
                                          r"--force"):
        _run(str(stored / "s.toml"), out)
    assert _digest(out) == before


def test_a_stored_cell_whose_chunks_are_all_fill_value_resumes(stored, tmp_path):
    # zarr writes no chunk that is all fill value: a cell where no episode diverged has
    # no diverged_step chunk. Catches: such a store refused as damaged on resume ("the
    # stored cell 0 lacks its chunk diverged_step/0.0"), which broke every resume.
    # A rebuild (a value added) copies the stored cells into a new store, and zarr
    # skips their all -1 chunks; the next resume read them.
    out = _copy(stored, tmp_path)
    store = out / "results.zarr"
    _run(str(_toml(tmp_path / "s.toml", "[1.0, 2.0, 3.0, 4.0]")), out)
    absent = [c for c in ("0.0", "1.0", "2.0") if not (store / "diverged_step" / c).exists()]
    assert absent, "every copied cell kept its chunks: the test lost its teeth"
    ds = _run(str(_toml(tmp_path / "s.toml", "[1.0, 2.0, 3.0, 4.0, 5.0]")), out)
    assert (ds["cell_key"].values != 0).all()
    assert (ds["diverged_step"].values == -1).all()  # read back as the fill value


@pytest.mark.parametrize("damage", ["attrs-removed", "status-chunk-garbage"])
def test_sweep_report_on_a_damaged_store_is_one_line(stored, tmp_path, damage):
    # catches: sweep-report's KeyError: 'spec' traceback on a store whose attrs were removed
    out = _copy(stored, tmp_path)
    DAMAGE[damage](out / "results.zarr")
    line = _one_line(_cli("sweep-report", out, cwd=tmp_path))
    assert "restore" in line and "--force" in line
    assert not (out / "report.md").exists()


# ------------------------------------------------------------------ 4. --workers


@pytest.mark.parametrize("value", ["0", "-1", "abc", "1.5", "", str(4 * os.cpu_count() + 1),
                                   "1000"])
def test_workers_outside_1_to_4_x_the_cpus_are_refused(value):
    # catches: --workers 1000 accepted (1000 processes), 0/-1 only after the sweep started
    with pytest.raises(ConfigError, match=r"--workers must be a whole number from 1 to"):
        check_workers(value)


def test_workers_up_to_the_documented_multiple_are_accepted():
    # catches: a limit tighter than documented
    assert max_workers() >= WORKERS_PER_CPU
    assert check_workers(str(max_workers())) == max_workers()
    assert check_workers(1) == 1 and check_workers(None) is None


def test_workers_1000_on_the_cli_is_one_line_before_anything_runs(tmp_path):
    spec = _toml(tmp_path / "s.toml", "[1.0, 2.0]")
    line = _one_line(_cli("sweep", spec, "--out", "o", "--workers", "1000", cwd=tmp_path))
    assert "--workers" in line and not (tmp_path / "o").exists()


# ------------------------------------------------------------------ 5. axis sizes


@pytest.mark.parametrize("axes", [
    {"m": {"linspace": [1, 2, 100_000_000]}},
    {"m": {"logspace": [1, 2, 100_000_000]}},
    {"m": {"scale": {"linspace": [0.5, 2, 100_000_000]}}},
    {"m": {"linspace": [1, 2, 1000]}, "M": {"linspace": [1, 2, 1000]}},
    {"m": list(np.linspace(1, 2, 400).tolist()), "delay": {"linspace": [0, 1, 400]}},
], ids=["linspace", "logspace", "scale-linspace", "product", "list-times-linspace"])
def test_an_axis_past_the_cell_limit_is_refused_before_its_values_are_made(axes):
    # catches: linspace = [1, 2, 100000000] building and checking 10^8 values for minutes
    t = time.monotonic()
    with pytest.raises(ConfigError, match="more than the limit of 100,000"):
        resolve({**BASE, "axes": axes})
    assert time.monotonic() - t < 5  # (~0.1 s; generous for a loaded machine)


def test_a_random_design_past_the_cell_limit_is_refused_before_sampling():
    # catches: [design] n = 10^9 drawn (memory) before the limit was checked
    t = time.monotonic()
    with pytest.raises(ConfigError, match="more than the limit of 1,000"):
        resolve({**BASE, "design": {"kind": "lhs", "n": 10**9},
                 "axes": {"m": {"range": [1, 2]}}}, max_cells=1000)
    assert time.monotonic() - t < 5


# ------------------------------------------------------------------ 6. --scheduler


@pytest.fixture
def http_port():
    """A local HTTP server's port (python -m http.server's handler)."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                             http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.server_address[1]
    server.shutdown()


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_scheduler_address_that_answers_http_is_refused_within_the_timeout(http_port):
    # catches: a silent hang, or "Unable to allocate 3.07 EiB" (HTTP read as a length)
    t = time.monotonic()
    with pytest.raises(ConfigError, match=r"--scheduler .* is not a Dask scheduler"):
        check_scheduler(f"tcp://127.0.0.1:{http_port}", timeout=1.0)
    assert time.monotonic() - t < 5


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:{closed}", "127.0.0.1:{closed}",
                                     "tcp://:::", "notaurl", "http://127.0.0.1:8786",
                                     "tcp://127.0.0.1:99999", "tcp://127.0.0.1:", "",
                                     "tcp://user@host:8786", "tcp://no-such-host.invalid:8786"])
def test_a_closed_or_malformed_scheduler_address_is_one_line_naming_the_flag(address):
    # catches: 10 s of retries then Dask's own text, or a traceback
    with pytest.raises(ConfigError, match="--scheduler"):
        check_scheduler(address.format(closed=_closed_port()), timeout=2.0)


def test_a_scheduler_address_that_never_answers_is_refused_after_the_timeout():
    # catches: no connect timeout (an address that drops packets hangs)
    t = time.monotonic()
    with pytest.raises(ConfigError, match="--scheduler"):
        check_scheduler("tcp://10.255.255.1:8786", timeout=1.0)  # (or a proxy: not Dask)
    assert time.monotonic() - t < 5


def test_the_cli_refuses_an_http_scheduler_in_one_line(http_port, tmp_path):
    spec = _toml(tmp_path / "s.toml", "[1.0, 2.0]")
    line = _one_line(_cli("sweep", spec, "--out", "o", "--scheduler",
                          f"tcp://127.0.0.1:{http_port}", cwd=tmp_path, timeout=120))
    assert "--scheduler" in line and not (tmp_path / "o").exists()


# ------------------------------------------------------------------ 7. DASK_* settings


@pytest.mark.parametrize("name, value", [
    ("DASK_DISTRIBUTED__WORKER__MEMORY__TARGET", "banana"),
    ("DASK_DISTRIBUTED__WORKER__MEMORY__SPILL", "1.5"),
    ("DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT", "soon"),
    ("DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES", "many"),
    ("DASK_DISTRIBUTED__WORKER__DAEMON", "maybe"),
    ("DASK_TEMPORARY_DIRECTORY", "{file}"),
    ("DASK_TEMPORARY_DIRECTORY", "{file}/sub"),
])
def test_a_bad_dask_setting_is_one_line_naming_the_variable(tmp_path, name, value):
    # catches: 68 lines of the nanny's traceback ("Nanny failed to start")
    (tmp_path / "f").write_text("a file")
    env = {name: value.format(file=tmp_path / "f")}
    with pytest.raises(ConfigError, match=name):
        check_dask_env(env)


def test_good_dask_settings_pass():
    # catches: a check stricter than Dask (False is a memory fraction's "off")
    env = {"DASK_DISTRIBUTED__WORKER__MEMORY__TARGET": "False",
           "DASK_DISTRIBUTED__WORKER__MEMORY__SPILL": "0.9",
           "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "20s",
           "DASK_SOME__UNKNOWN__KEY": "whatever"}
    assert check_dask_env(env)


def test_a_bad_dask_setting_on_the_cli_is_one_line(tmp_path):
    spec = _toml(tmp_path / "s.toml", "[1.0, 2.0]")
    line = _one_line(_cli("sweep", spec, "--out", "o", "--workers", "1", cwd=tmp_path,
                          env={"DASK_DISTRIBUTED__WORKER__MEMORY__TARGET": "banana"}))
    assert "DASK_DISTRIBUTED__WORKER__MEMORY__TARGET" in line


def test_an_unreadable_dask_config_file_is_one_line_in_process_too(tmp_path):
    # catches: xarray's import of Dask's config failing inside open_zarr (a traceback)
    (tmp_path / "bad.yaml").write_text("distributed: [unclosed\n")
    spec = _toml(tmp_path / "s.toml", "[1.0, 2.0]")
    line = _one_line(_cli("sweep", spec, "--out", "o", "--no-report", cwd=tmp_path,
                          env={"DASK_CONFIG": str(tmp_path / "bad.yaml")}))
    assert "DASK_CONFIG" in line


# ------------------------------------------------------------------ 8. Ctrl-C


def _stored_cells(store: Path) -> int:
    import zarr

    try:
        return int((zarr.open_array(str(store / "cell_key"), mode="r")[...] != 0).sum())
    except Exception:  # noqa: BLE001 - not created yet
        return -1


@pytest.mark.slow
@pytest.mark.parametrize("group", [True, False], ids=["process-group", "process"])
def test_ctrl_c_with_workers_stops_keeps_the_cells_and_leaves_no_worker(tmp_path, group):
    # catches: Ctrl-C a few seconds into --workers 2 ignored (the sweep ran to the end)
    import psutil

    spec = _toml(tmp_path / "s.toml", "{ linspace = [2.0, 4.0, 40] }").read_text()
    (tmp_path / "s.toml").write_text(spec.replace("steps = 20", "steps = 400"))
    out = tmp_path / "o"
    proc = subprocess.Popen([*CLI, "sweep", "s.toml", "--out", "o", "--workers", "2",
                             "--no-report"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        t = time.monotonic()
        while _stored_cells(out / "results.zarr") < 1 and proc.poll() is None \
                and time.monotonic() - t < 240:
            time.sleep(0.1)
        assert proc.poll() is None, "the sweep ended before the Ctrl-C"
        kids = psutil.Process(proc.pid).children(recursive=True)
        if group:
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    lines = _lines(err)
    assert proc.returncode == 130 and len(lines) == 1, err
    assert "interrupted" in lines[0] and "kept" in lines[0]
    kept = _stored_cells(out / "results.zarr")
    assert 0 < kept < 40
    _, alive = psutil.wait_procs([k for k in kids if k.is_running()], timeout=20)
    assert not alive, alive


def test_ctrl_c_once_every_cell_is_stored_says_the_sweep_completed(tmp_path, monkeypatch,
                                                                    capsys):
    # catches: a Ctrl-C while the report is drawn read as "the cells stored so far are
    # kept", as if the sweep had not finished
    from mjfuzzy.cli.entry import main
    from mjfuzzy.studies.sweep import run as run_mod

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(run_mod, "write_report", interrupted)
    spec = _toml(tmp_path / "s.toml", "[1.0, 2.0]")
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", str(spec), "--out", "o"]) == 130
    err = capsys.readouterr().err
    assert "interrupted after the sweep completed (all 2 cells stored" in err
    assert "sweep-report o" in err
