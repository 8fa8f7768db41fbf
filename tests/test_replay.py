"""``mjfuzzy replay``: one stored episode of a sweep, run again, equals the store.

Catches: an episode rebuilt with another start or noise seed (its place among the seeds
misread), a cell found by the wrong value, a replay stepped otherwise than its cell's
batch (alone against lanes), a controller axis ignored, and a bad cell or seed that runs
anyway or writes a folder."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mjfuzzy import open_sweep, run_sweep
from mjfuzzy.errors import ConfigError
from mjfuzzy.studies.sweep.cell import EPISODE_VARS
from mjfuzzy.studies.sweep.replay import parse_cell, replay_episode

SPEC = {"name": "rp", "scenario": "pendulum", "plant": "mujoco", "steps": 60, "seeds": 3,
        "x0_spread": 0.05, "axes": {"m": [2.0, 6.0], "controller": ["adaptive", "lqr"]}}


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "s"
    run_sweep(dict(SPEC), out)
    return out


def _stored(ds, index, seed):
    return {v: ds[v].values[index + (seed,)].item() for v in EPISODE_VARS}


@pytest.mark.slow
def test_every_stored_episode_replays_to_the_stores_numbers(store):
    ds = open_sweep(store)
    for i, m in enumerate([2.0, 6.0]):
        for j, c in enumerate(["adaptive", "lqr"]):
            for seed in range(3):
                tr, rec = replay_episode(store, {"m": m}, c, seed)
                assert rec["matches"], rec["numbers"]
                assert rec["noise_seed"] == seed and tr.config["controller"]["name"] == c
                got = {v: rec["numbers"][v]["replay"] for v in EPISODE_VARS}
                want = _stored(ds, (i, j), seed)
                for v in EPISODE_VARS:
                    assert got[v] == want[v] or (np.isnan(got[v]) and np.isnan(want[v])), v
    # each seed is its own episode: the starts differ
    starts = {tuple(replay_episode(store, {"m": 2.0}, "lqr", s)[1]["x0"]) for s in range(3)}
    assert len(starts) == 3


@pytest.mark.slow
def test_an_episode_of_a_cell_run_in_lanes_replays_alone(tmp_path):
    # 130 episodes on the 2-CPU machine's MuJoCo batch: the cell runs in lanes (64 or
    # more per thread); the replay steps its episode on a batch of one
    out = tmp_path / "lanes"
    run_sweep({"name": "lanes", "scenario": "pendulum", "plant": "mujoco", "steps": 40,
               "seeds": 130, "x0_spread": 0.05, "axes": {"m": [2.0]}}, out)
    for seed in (0, 77, 129):
        assert replay_episode(out, {"m": 2.0}, None, seed)[1]["matches"]


@pytest.mark.parametrize("cell, controller, seed, says", [
    ({"m": 2.0, "M": 8.0}, "lqr", 0, "no axis 'M'"),
    ({}, "lqr", 0, r"missing \['m'\]"),
    ({"m": 3.0}, "lqr", 0, r"m = 3.0 is not one of the sweep's values \[2.0, 6.0\]"),
    ({"m": 2.0}, "oracle", 0, "'oracle' is not one of"),
    ({"m": 2.0}, "lqr", 3, "0 to 2"),
    ({"m": 2.0, "controller": "adaptive"}, "lqr", 0, "give one"),
])
def test_a_cell_or_seed_the_store_lacks_is_refused(store, cell, controller, seed, says):
    with pytest.raises(ConfigError, match=says):
        replay_episode(store, cell, controller, seed)


def test_parse_cell():
    assert parse_cell("m=2, controller=lqr,delay=1") == {"m": 2.0, "controller": "lqr",
                                                         "delay": 1.0}
    with pytest.raises(ConfigError, match="AXIS=VALUE"):
        parse_cell("m")


def test_the_command_writes_a_run_folder_that_says_it_matches(store, tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "mjfuzzy", "replay", str(store), "--cell",
                        "m=6.0", "--controller", "adaptive", "--seed", "1", "--out", str(out),
                        "--no-figures"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"{len(EPISODE_VARS)} numbers equal to the store's" in r.stdout
    rec = json.loads((out / "replay.json").read_text())
    assert rec["matches"] and rec["cell"] == {"m": 6.0, "controller": "adaptive"}
    assert (out / "trajectory.npz").is_file() and (out / "summary.json").is_file()
    bad = subprocess.run([sys.executable, "-m", "mjfuzzy", "replay", str(store), "--cell",
                          "m=5", "--seed", "0", "--controller", "lqr", "--out",
                          str(tmp_path / "no")], capture_output=True, text=True)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "not one of the sweep's values" in bad.stderr and not (tmp_path / "no").exists()


def test_the_reports_worst_cells_name_an_episode_that_did_not_settle(store):
    from mjfuzzy.studies.sweep.report import worst_cells

    ds = open_sweep(store)
    # every cell's episodes: settled, settled, then diverged (2) in the last seed
    ds["status"].values[...] = np.array([0, 0, 2], dtype=ds["status"].dtype)
    rows = worst_cells(ds)
    assert rows and all(r["replay_seed"] == 2 for r in rows)
    ds["status"].values[...] = 0  # all settled: the first
    assert all(r["replay_seed"] == 0 for r in worst_cells(ds))


@pytest.mark.slow
def test_the_stores_metrics_are_the_episodes_arrays_by_hand(store):
    """0.7.0's per-episode metrics in the store, each re-derived from the replayed
    episode's arrays (the replay equals the stored episode: the test above)."""
    ds = open_sweep(store)
    for j, c in enumerate(["adaptive", "lqr"]):
        tr, _ = replay_episode(store, {"m": 6.0}, c, 2)
        x, u = tr.arrays["x"], tr.arrays["u"]
        dt = tr.config["dt"]
        ok = np.isfinite(x).all(axis=1)
        xf, k = x[ok], np.nonzero(ok)[0]
        got = {v: ds[v].values[(1, j, 2)].item() for v in EPISODE_VARS}
        assert got["ise"] == pytest.approx(dt * np.sum(xf ** 2), rel=1e-12)
        assert got["itae"] == pytest.approx(dt * np.sum(k[:, None] * dt * np.abs(xf)),
                                            rel=1e-12)
        shoot = [max(0.0, np.max(-np.sign(s) * xf[:, i])) / abs(s)
                 for i, s in enumerate(xf[0]) if s != 0]
        assert got["overshoot"] == pytest.approx(max(shoot), rel=1e-12)
        assert got["tv_u"] == pytest.approx(np.sum(np.abs(np.diff(u, axis=0))), rel=1e-12)
        settle = got["settle_step"]
        assert got["settle_time"] == pytest.approx(settle * dt) if settle >= 0 \
            else np.isnan(got["settle_time"])
        assert got["saturated_time"] == pytest.approx(
            got["saturated_fraction"] * got["steps_taken"] * dt, rel=1e-12)
        end = got["diverged_step"] if got["diverged_step"] >= 0 else got["steps_taken"]
        assert got["time_to_failure"] == pytest.approx(end * dt, rel=1e-12)
