"""Issue 19: one owner per result target (run, batch, video, compare folders and files),
and no foreign file overwritten.

Concurrency is tested with two real processes: the first holds the target (a lock taken
here through the same function the CLI uses, in a child process), the second is the CLI.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.output.staging import _lock_path, claim, owning

# they wait on other processes or on the clock: CI also runs them beside two busy
# processes (.ci/run, pytest -m timing)
pytestmark = pytest.mark.timing

CLI = [sys.executable, "-m", "mjfuzzy.cli"]


def _hold(target, ready, release):
    with claim(target):
        ready.set()
        release.wait(600)  # the test releases it (a loaded machine is slow to get there)


@pytest.fixture
def holder(tmp_path):
    """``(process, release)``: a child process holding ``tmp_path / 'o'`` until
    ``release.set()`` or the test's end."""
    ctx = mp.get_context("spawn")
    ready, release = ctx.Event(), ctx.Event()
    p = ctx.Process(target=_hold, args=(tmp_path / "o", ready, release))
    p.start()
    assert ready.wait(240)
    yield p, release
    release.set()
    p.join(60)


@pytest.fixture
def held(holder):
    """The holding child process (see :func:`holder`)."""
    return holder[0]


def _cli(*args, cwd):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def test_a_second_writer_is_refused_naming_the_holder_and_nothing_is_written(tmp_path, held):
    r = _cli("run", "pendulum", "--steps", "5", "--no-figures", "--out", "o", cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert f"pid {held.pid}" in lines[0] and "--wait" in lines[0]
    assert not (tmp_path / "o").exists()
    r = _cli("run", "pendulum", "--steps", "5", "--no-figures", "--out", "o", "--episodes",
             "2", cwd=tmp_path)
    assert r.returncode == 2 and f"pid {held.pid}" in r.stderr  # a batch too


def test_wait_waits_for_the_holder_then_writes(tmp_path, holder):
    p, release = holder
    err_file = tmp_path.parent / f"{tmp_path.name}.stderr"
    with open(err_file, "w") as f:
        proc = subprocess.Popen([*CLI, "run", "pendulum", "--steps", "5", "--no-figures",
                                 "--out", "o", "--wait"], cwd=tmp_path,
                                stdout=subprocess.DEVNULL, stderr=f, text=True)
    # released once the command says it waits (not after a fixed time: a loaded machine
    # may not have started it yet)
    deadline = time.monotonic() + 240
    while f"waiting for pid {p.pid}" not in err_file.read_text() and proc.poll() is None \
            and time.monotonic() < deadline:
        time.sleep(0.1)
    assert proc.poll() is None, err_file.read_text()  # still waiting
    assert not (tmp_path / "o").exists()
    release.set()
    proc.wait(timeout=240)
    p.join(60)
    err = err_file.read_text()
    assert proc.returncode == 0, err
    assert f"waiting for pid {p.pid}" in err and (tmp_path / "o" / "summary.json").is_file()
    assert not _lock_path(tmp_path / "o").exists()  # released and removed


def test_claims_are_per_target_and_released(tmp_path):
    with owning():
        from mjfuzzy.output.staging import check_dir

        check_dir(tmp_path / "a")
        assert _lock_path(tmp_path / "a").exists()
        check_dir(tmp_path / "a")  # the same command checking again: no self-conflict
        with claim(tmp_path / "b"):  # another target is free
            pass
    assert not _lock_path(tmp_path / "a").exists()
    with claim(tmp_path / "a"), pytest.raises(ConfigError, match="being written"), \
            claim(tmp_path / "a"):
        pass  # a second claim, even in one process, is refused


@pytest.mark.render
def test_video_refuses_a_foreign_file_unless_forced(tmp_path):
    foreign = tmp_path / "mine.mp4"
    foreign.write_bytes(b"not mjfuzzy's")
    r = _cli("video", "pendulum", "--plant", "analytic", "--steps", "10", "--out", str(foreign),
             "--size", "64x48", cwd=tmp_path)
    assert r.returncode == 2 and "--force" in r.stderr and "did not write" in r.stderr
    assert foreign.read_bytes() == b"not mjfuzzy's"
    ours = tmp_path / "ours.gif"
    for extra in ([], []):  # written, then replaced: mjfuzzy's own file needs no --force
        r = _cli("video", "pendulum", "--steps", "10", "--out", str(ours), "--size", "64x48",
                 *extra, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
    from mjfuzzy.viz.video import read_video, written_by_mjfuzzy

    assert written_by_mjfuzzy(ours) and len(read_video(ours)) > 1  # the comment keeps it valid
    r = _cli("video", "pendulum", "--steps", "10", "--out", str(foreign), "--size", "64x48",
             "--force", cwd=tmp_path)
    assert r.returncode == 0 and written_by_mjfuzzy(foreign)


def test_no_lock_file_is_left_after_an_error(tmp_path):
    r = _cli("run", "pendulum", "--steps", "5", "--x0", "1,2,3", "--out", "o", cwd=tmp_path)
    assert r.returncode == 2
    assert sorted(os.listdir(tmp_path)) == []
    assert not Path(_lock_path(tmp_path / "o")).exists()


def test_the_lock_does_not_move_when_parent_folders_appear(tmp_path):
    target = tmp_path / "a" / "b" / "run"
    before = _lock_path(target)
    (tmp_path / "a" / "b").mkdir(parents=True)
    assert _lock_path(target) == before  # a second writer started later finds the same lock
    os.symlink(tmp_path / "a", tmp_path / "link")
    assert _lock_path(tmp_path / "link" / "b" / "run") == before  # and by another spelling
    with claim(target), pytest.raises(ConfigError, match="being written"), \
            claim(tmp_path / "link" / "b" / "run"):
        pass


def test_a_huge_sweep_grid_is_refused_before_anything_is_created(tmp_path):
    spec = tmp_path / "huge.toml"
    spec.write_text('scenario = "pendulum"\nsteps = 10\nseeds = 2\n[axes]\n'
                    'm = { linspace = [2, 4, 10000] }\nM = { linspace = [8, 10, 10000] }\n'
                    'delay = [0, 1, 2]\n')
    r = _cli("sweep", str(spec), "--out", "sw", cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "300,000,000 cells" in lines[0] and "--max-cells 300000000" in lines[0]
    assert sorted(os.listdir(tmp_path)) == ["huge.toml"]
    from mjfuzzy.studies.sweep import resolve
    from mjfuzzy.studies.sweep.run import check_cells

    # the axis sizes are checked before any value is made: resolve refuses too
    with pytest.raises(ConfigError, match="300,000,000 cells"):
        resolve(spec)
    check_cells(resolve(spec, max_cells=300_000_000), max_cells=300_000_000)  # raised: passes
    with pytest.raises(ConfigError, match="--max-cells must be"):
        check_cells(resolve(spec, max_cells=300_000_000), max_cells=0)


def test_ctrl_c_after_the_run_folder_was_written_says_it_is_kept(tmp_path, monkeypatch,
                                                                    capsys):
    import mjfuzzy.cli as cli

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(cli, "_video_of", interrupted)
    monkeypatch.setattr(cli, "_prepare_video", lambda *a, **k: (None, None, None, False))
    rc = cli.main(["run", "pendulum", "--steps", "5", "--no-figures", "--out", "o", "--video"])
    err = capsys.readouterr().err
    assert rc == 130 and "o/ had been written whole" in err, err
    assert (tmp_path / "o" / "summary.json").is_file()
