"""Issue 19: Dask faults during a sweep. A worker killed mid-sweep loses at most its cell,
which Dask reruns: the store equals an uninterrupted in-process run. A lost scheduler ends
the sweep with one line and the store resumes to the same result. Ctrl-C at the terminal
(SIGINT to the whole process group) gives one line and exit 130."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest

from mjfuzzy.studies.sweep import run_sweep

# slow, and they wait on other processes: CI also runs them beside two busy processes
# (.ci/run, pytest -m timing)
pytestmark = [pytest.mark.slow, pytest.mark.timing]

SPEC = """
scenario = "pendulum"
plant = "analytic"
steps = 1500
seeds = 2
x0_spread = 0.05

[axes]
m = { linspace = [2.0, 4.0, 12] }  # from the nominal 2 kg: no cell added
delay = [0, 1]
"""


def _spec(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SPEC)
    return p


def _stored(store) -> int:
    import zarr

    try:
        return int((zarr.open_array(str(store / "cell_key"), mode="r")[...] != 0).sum())
    except Exception:  # noqa: BLE001 - not created yet, or being created
        return -1


def _wait_for(store, n, proc, timeout=120):
    t = time.time()
    while _stored(store) < n and proc.poll() is None and time.time() - t < timeout:
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep ended before the fault could be injected"


def _same(a, b):
    for k in a.data_vars:
        va, vb = a[k].values, b[k].values
        assert np.array_equal(va, vb, equal_nan=va.dtype.kind == "f"), k


def _messages(stderr: str) -> list[str]:
    """stderr without the progress bar's lines."""
    return [ln for ln in stderr.strip().splitlines() if ln.strip() and
            not ln.lstrip().startswith("sweep:")]


def _workers(pid):
    return [k for k in psutil.Process(pid).children(recursive=True)
            if "spawn_main" in " ".join(k.cmdline())]


def test_a_worker_killed_mid_sweep_loses_nothing(tmp_path):
    spec = _spec(tmp_path)
    reference = run_sweep(spec, tmp_path / "ref", progress=False, report=False)
    out = tmp_path / "dask"
    proc = subprocess.Popen([sys.executable, "-m", "mjfuzzy.cli", "sweep", str(spec), "--out",
                             str(out), "--workers", "2", "--no-report"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    _wait_for(out / "results.zarr", 3, proc)
    workers = _workers(proc.pid)
    assert len(workers) == 2
    workers[0].kill()  # mid-cell: each worker is always busy with one
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    _same(run_sweep(spec, out, progress=False, report=False), reference)


def test_a_lost_scheduler_is_one_line_and_the_store_resumes(tmp_path):
    spec = _spec(tmp_path)
    (tmp_path / "sched.py").write_text(
        "import time\nfrom dask.distributed import LocalCluster\n"
        "if __name__ == '__main__':\n"
        "    c = LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None)\n"
        "    print(c.scheduler_address, flush=True)\n    time.sleep(600)\n")
    sched = subprocess.Popen([sys.executable, str(tmp_path / "sched.py")],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                             cwd=tmp_path)
    try:
        address = sched.stdout.readline().strip()
        out = tmp_path / "remote"
        proc = subprocess.Popen([sys.executable, "-m", "mjfuzzy.cli", "sweep", str(spec),
                                 "--out", str(out), "--scheduler", address, "--no-report"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_for(out / "results.zarr", 2, proc)
        for k in psutil.Process(sched.pid).children(recursive=True):
            k.kill()
        sched.kill()
        _, err = proc.communicate(timeout=120)
    finally:
        sched.kill()
    lines = _messages(err)
    assert proc.returncode == 2 and len(lines) == 1, err
    assert "the Dask cluster failed" in lines[0] and "rerun the same command" in lines[0]
    import xarray as xr

    with xr.open_zarr(out / "results.zarr") as ds:  # intact, readable
        assert 0 < int((ds["cell_key"].values != 0).sum()) < 24
    resumed = run_sweep(spec, out, progress=False, report=False)
    _same(resumed, run_sweep(spec, tmp_path / "ref", progress=False, report=False))


def test_ctrl_c_with_workers_is_one_line(tmp_path):
    spec = _spec(tmp_path)
    out = tmp_path / "int"
    proc = subprocess.Popen([sys.executable, "-m", "mjfuzzy.cli", "sweep", str(spec), "--out",
                             str(out), "--workers", "2", "--no-report"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    _wait_for(out / "results.zarr", 2, proc)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole group
    _, err = proc.communicate(timeout=120)
    lines = _messages(err)
    assert proc.returncode == 130 and len(lines) == 1, err
    assert "interrupted; the cells stored so far are kept" in lines[0]


def test_a_cell_that_kills_every_worker_it_runs_on_is_named_and_the_rest_kept(tmp_path):
    """The KilledWorker path, for real: a user controller ends its process (os._exit, as a
    crashing extension does) on every worker that runs its cell, so Dask gives up on it
    (allowed-failures 1: two workers die). One line names that cell, exit 2; the other
    cell is stored, and a rerun without the culprit resumes from it."""
    import zarr

    (tmp_path / "killer.py").write_text(
        "import os\nimport numpy as np\n\n\nclass Killer:\n"
        "    def reset(self, context):\n        self.m = context.n_inputs\n\n"
        "    def act(self, k, episodes, y):\n"
        "        if k >= 3:  # (the sweep steps every cell once first, in its own process)\n"
        "            os._exit(3)\n"
        "        return np.zeros((len(episodes), self.m))\n")
    killer = f"python:{tmp_path / 'killer.py'}:Killer"
    spec = tmp_path / "kw.toml"
    spec.write_text('name = "kw"\nscenario = "pendulum"\nplant = "analytic"\nsteps = 40\n'
                    f'seeds = 2\n[axes]\nm = [2.0]\ncontroller = ["adaptive", "{killer}"]\n')
    out = tmp_path / "out"
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"}
    r = subprocess.run([sys.executable, "-m", "mjfuzzy.cli", "sweep", str(spec), "--out",
                        str(out), "--workers", "2", "--no-report", "--allow-python"],
                       capture_output=True, text=True, env=env, timeout=300)
    lines = _messages(r.stderr)
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith("mjfuzzy sweep: error: the cell {'m': 2.0, 'controller': "
                               f"'{killer}'}} killed every Dask worker it ran on "
                               "(KilledWorker"), lines
    assert "the cells stored so far are kept" in lines[0]
    keys = zarr.open_array(str(out / "results.zarr" / "cell_key"), mode="r")[...]
    assert keys[0, 0] != 0 and keys[0, 1] == 0  # adaptive stored, the culprit not
