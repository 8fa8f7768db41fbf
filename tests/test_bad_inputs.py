"""Bad input that used to end in a traceback, or was silently ignored or accepted: each is
now one line on stderr, exit status 2, and nothing written (issue 19's first cases)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from mjfuzzy.plants.assets import model_path

ROOT = Path(__file__).resolve().parent.parent


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "mjfuzzy.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


def _one_line(r, msg):
    assert r.returncode == 2, (r.returncode, r.stderr[-500:])
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and msg in lines[0], r.stderr[-500:]


@pytest.fixture
def files(tmp_path):
    (tmp_path / "latin1.toml").write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    (tmp_path / "latin1.json").write_bytes('{"xml": "caf\xe9.xml"}'.encode("latin-1"))
    (tmp_path / "folder.toml").mkdir()
    xml = Path(model_path("cartpole")).read_text().replace('timestep="0.002"', 'timestep="0"')
    (tmp_path / "zero_dt.xml").write_text(xml)
    axes = '\n[axes]\nm = [2.0]\n'
    (tmp_path / "huge.toml").write_text('scenario = "pendulum"\nsteps = 10\n'
                                        'seeds = 1000000000' + axes)
    (tmp_path / "small.toml").write_text('scenario = "pendulum"\nsteps = 10\nseeds = 1' + axes)
    return tmp_path


CASES = {
    "a negative seed": (["run", "pendulum", "--seed", "-1"], "--seed must be a whole number"),
    "a folder as the scenario": (["run", "folder.toml"], "is a folder; give the file"),
    "a non-UTF-8 scenario file": (["run", "latin1.toml"], "is not UTF-8 text"),
    "a non-UTF-8 sweep file": (["sweep", "latin1.toml"], "is not UTF-8 text"),
    "a non-UTF-8 plant spec": (["run", "pendulum", "--plant", "mjcf", "--plant-spec",
                                "latin1.json"], "is not UTF-8 text"),
    "steps too many for memory": (["run", "pendulum", "--steps", "100000000000"],
                                  "GiB for their arrays"),
    "episodes too many for memory": (["run", "pendulum", "--episodes", "1000000000"],
                                     "GiB for their arrays"),
    "--te without an MJCF plant": (["run", "pendulum", "--te", "0.02"],
                                   "--te applies to your own MJCF"),
    "--substeps and --mass without an MJCF plant": (
        ["run", "arm", "--plant", "mujoco", "--substeps", "2", "--mass", "m1=link1"],
        "--substeps --mass apply to your own MJCF"),
    "--x0-spread without --episodes": (["run", "pendulum", "--x0-spread", "0.1"],
                                       "add --episodes N"),
    "an MJCF timestep of 0": (["run", "pendulum", "--plant", "mjcf", "--mjcf", "zero_dt.xml",
                               "--joints", "pole_hinge", "--actuators", "cart_force"],
                              "the model's timestep must be > 0 s"),
    "an odd video size": (["video", "pendulum", "--steps", "5", "--size", "641x481"],
                          "must be even in both dimensions"),
    "an odd video size on run --video": (["run", "pendulum", "--steps", "5", "--video",
                                          "--size", "640x481"], "give e.g. 640x482"),
    "a joint offset that is not a number": (
        ["run", "pendulum", "--plant", "mjcf", "--mjcf", str(model_path("cartpole")),
         "--joints", "pole_hinge:nan", "--actuators", "cart_force"],
        "offset must be a finite number"),
    "a sweep whose cells would not fit in memory": (["sweep", "huge.toml"],
                                                    "seeds x steps"),
    "a scheduler address that is no address": (["sweep", "small.toml", "--scheduler",
                                                "not a url"], "cannot reach the Dask"),
    "an empty scheduler address": (["sweep", "small.toml", "--scheduler", ""],
                                   "cannot reach the Dask"),
}


@pytest.mark.parametrize("command", [["run", "pendulum"], ["compare", "pendulum"],
                                     ["video", "pendulum"], ["sweep", "small.toml"]])
def test_an_empty_out_is_refused_not_replaced_by_the_default(command, files):
    # --out '' used to write into the default folder (out/NAME-PLANT) without a word
    r = _cli(*command, "--steps", "5", "--out", "", cwd=files) if command[0] != "sweep" \
        else _cli(*command, "--out", "", cwd=files)
    _one_line(r, "--out needs a folder or file name")
    assert not (files / "out").exists() and not (files / "videos").exists()


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_is_one_line_exit_2_and_writes_nothing(case, files):
    args, msg = CASES[case]
    before = sorted(p.name for p in files.iterdir())
    r = _cli(*args, "--out", "o", cwd=files)
    _one_line(r, msg)
    assert sorted(p.name for p in files.iterdir()) == before


def test_the_memory_estimate_counts_the_arrays_a_run_allocates():
    # catches: an estimate that misses the per-step arrays (the guard would let a run
    # through that then dies allocating)
    import numpy as np

    from mjfuzzy.loop.layout import array_bytes
    from mjfuzzy.loop.simulate import simulate
    from mjfuzzy.scenario.registry import get_scenario

    tr = simulate(get_scenario("arm", "grid"), steps=50)
    loop = sum(v.nbytes for k, v in tr.arrays.items() if k != "t")
    est = array_bytes(50, 1, 4, 2, 4, monitor="full")
    assert loop <= est <= 1.2 * loop, (loop, est)
    assert array_bytes(50, 3, 4, 2, 4, "off") < est * 3
    assert np.isfinite(est)


def test_the_config_records_the_bounds_in_force(tmp_path):
    # provenance: the config gave the plant's own bounds, not the scenario file's that
    # decided "diverged"
    import json

    import numpy as np

    r = _cli("run", "dmc_cartpole", "--steps", "5", "--no-figures", "--out", "o",
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    cfg = json.loads((tmp_path / "o" / "summary.json").read_text())["config"]
    assert cfg["bounds"] == [np.inf, np.pi / 2, np.inf, np.inf]
