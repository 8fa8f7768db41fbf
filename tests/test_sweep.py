"""Sweeps: the spec's checks, what each axis does to a cell, the metrics against the
loop's own results, the store, resume after kills, and Dask against in-process."""

from __future__ import annotations

import dataclasses
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mjfuzzy.cli import main
from mjfuzzy.errors import ConfigError
from mjfuzzy.loop.results import aggregate
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.studies.sweep import resolve, run_sweep
from mjfuzzy.studies.sweep import run as sweep_run
from mjfuzzy.studies.sweep.cell import build_cell, run_cell
from mjfuzzy.studies.sweep.run import axes_meta

BASE = """
scenario = "pendulum"
plant = "analytic"
steps = 120
seeds = 2
x0_spread = 0.05
"""


def spec_file(tmp_path, axes: str, base: str = BASE, name="s.toml") -> Path:
    p = tmp_path / name
    p.write_text(base + "\n[axes]\n" + axes + "\n")
    return p


def variables(ds) -> dict:
    return {k: ds[k].values for k in ds.data_vars}


def assert_same(a, b):
    va, vb = variables(a), variables(b)
    assert sorted(va) == sorted(vb)
    for k in va:
        assert np.array_equal(va[k], vb[k], equal_nan=va[k].dtype.kind == "f"), k


# ---------------------------------------------------------------- bad specs

BAD = {
    "unknown axis": ("mass = [1.0]", "unknown axis 'mass'"),
    "unknown model field": ('"body_massx:pole" = [1.0]', "unknown model field"),
    "unknown body": ('"body_mass:nope" = [1.0]', "no body named 'nope'"),
    "empty list": ("m = []", "is empty"),
    "reversed range": ("m = { linspace = [4.0, 1.0, 3] }", "reversed"),
    "no points": ("m = { linspace = [1.0, 4.0, 0] }", "n >= 1"),
    "non-positive mass": ("m = [1.0, 0.0]", "must be > 0"),
    "negative scale": ("M = { scale = [-1.0] }", "scale must be > 0"),
    "negative delay": ("delay = [0, -1]", "whole numbers >= 0"),
    "fractional delay": ("delay = [0.5]", "whole numbers >= 0"),
    "delta out of range": ("delta = [1.0, 2.5]", "0 < delta < 2"),
    "repeated value": ("m = [1.0, 1.0]", "repeats a value"),
    "range on a grid": ("m = { range = [1.0, 2.0] }", "lhs/sobol"),
    "change past the run": ("change_step = [500]", "past the run"),
    "unknown layout": ('layout = ["grid"]', "unknown rule layout"),
    "bad TOML": ("m = [1.0,", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_spec_is_one_line_exit_2_and_writes_nothing(case, tmp_path, monkeypatch, capsys):
    axes, expect = BAD[case]
    base = BASE.replace('"analytic"', '"mujoco"') if "field" in case or "body" in case \
        else BASE
    spec = spec_file(tmp_path, axes, base)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    rc = main(["sweep", str(spec), "--out", "sw"])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and expect in err, err
    assert list(work.iterdir()) == []


@pytest.mark.parametrize("text, expect", [
    (BASE + "colour = 'red'\n[axes]\nm = [1.0]\n", "unknown key(s) ['colour']"),
    (BASE + "[axes]\nm = [1.0]\n[design]\nkind = 'sobol'\nn = 6\n", "power of 2"),
    (BASE + "[axes]\nm = [1.0]\n[design]\nkind = 'lhs'\nn = 4\nsize = 3\n", "in [design]"),
    (BASE + "[axes]\n'body_mass:pole' = [1.0]\n", "need a MuJoCo plant"),
    (BASE.replace("seeds = 2", "seeds = 0") + "[axes]\nm = [1.0]\n", "seeds must be"),
    (BASE, "needs an [axes] table"),
])
def test_bad_top_level_entries(text, expect, tmp_path, monkeypatch, capsys):
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as err:
        resolve(p)
    assert expect in str(err.value)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["sweep", str(p), "--out", "sw"]) == 2
    msg = capsys.readouterr().err
    assert len(msg.strip().splitlines()) == 1 and expect in msg
    assert list(work.iterdir()) == []


# ---------------------------------------------------------------- what the axes do


def cell(spec, **values):
    s = resolve(spec)
    return build_cell(s.base, axes_meta(s), values)


def test_parameter_axes_set_or_scale_the_initial_and_the_scheduled_values():
    spec = {"scenario": "pendulum", "plant": "analytic", "seeds": 1,
            "axes": {"m": [3.0], "M": {"scale": [2.0]}}}
    (ep,), _ = cell(spec, m=3.0, M=2.0)
    assert (ep.params.m, ep.params.M) == (3.0, 16.0)  # paper: m = 2, M = 8
    assert ep.schedule == {20: {"m": 3.0, "M": 22.0}}  # paper: m = 4, M = 11 from k = 20
    # the controller's initial estimates stay the paper's (the mismatch being swept)
    from mjfuzzy.scenario.registry import paper_pendulum_matrices

    assert np.array_equal(ep.A0, paper_pendulum_matrices()[0])


def test_change_step_delay_noise_u_max_delta_and_plant_te():
    spec = {"scenario": "pendulum", "plant": "mujoco", "seeds": 1,
            "axes": {"change_step": [5], "delay": [1], "noise": [0.01], "u_max": [30.0],
                     "delta": [0.5], "plant_dt": [0.02]}}
    (ep,), proto = cell(spec, change_step=5, delay=1, noise=0.01, u_max=30.0, delta=0.5,
                        plant_dt=0.02)
    assert ep.schedule == {5: {"m": 4.0, "M": 11.0}}
    assert (ep.delay, ep.noise_std, ep.u_max, ep.delta) == (1, 0.01, 30.0, 0.5)
    assert ep.dt == 0.01 and proto.dt == 0.02 and proto.substeps == 10


def test_layout_and_init_axes_change_the_rule_base_and_the_initial_estimates():
    from mjfuzzy.scenario.registry import get_scenario, with_init

    spec = {"scenario": "arm", "plant": "analytic", "seeds": 1, "steps": 20,
            "axes": {"layout": ["pairs", "grid"], "init": ["analytic", "plant"]}}
    (ep,), proto = cell(spec, layout="grid", init="plant")
    # init = "plant": the nominal plant's own local models, fixed before the axes apply
    grid = get_scenario("arm", "grid")
    A_plant, _ = proto.linearize(grid.x_ops, grid.u_ops)
    assert ep.rules.n_rules == 4 and np.array_equal(ep.A0, A_plant)
    (ep,), _ = cell(spec, layout="pairs", init="analytic")
    ref = with_init(get_scenario("arm", "pairs"), "analytic")
    assert ep.rules.n_rules == 2 and np.array_equal(ep.A0, ref.A0)
    s = resolve(spec)
    out = run_cell(s.base, axes_meta(s), {"layout": "grid", "init": "plant"})
    assert out["steps_taken"].tolist() == [20]


def test_model_field_axis_holds_on_every_compiled_model():
    spec = {"scenario": "pendulum", "plant": "mujoco", "seeds": 2,
            "axes": {"body_mass:pole": [3.0], "dof_damping:pole_hinge": {"scale": [1.0]}}}
    eps, proto = cell(spec, **{"body_mass:pole": 3.0})
    pole = proto.model.body("pole").id
    assert proto.model.body_mass[pole] == 3.0
    # through the scheduled change (m -> 4 kg) the field still holds
    later = proto.model_for(dataclasses.replace(proto.params, m=4.0))
    assert later.body_mass[pole] == 3.0
    from mjfuzzy.loop.batch import make_batch_plant

    rows = make_batch_plant(eps, proto)
    assert all(m.body_mass[pole] == 3.0 for m in rows._models)


def test_input_delay_feeds_the_plant_the_command_of_d_steps_before():
    from mjfuzzy.plants import PendulumPlant
    from mjfuzzy.scenario.registry import get_scenario

    sc = get_scenario("pendulum").replace(delay=3)
    tr = simulate(sc, steps=80)
    assert np.array_equal(tr.u_applied[:3], np.zeros((3, 1)))
    assert np.array_equal(tr.u_applied[3:], tr.u[:-3])
    # independent check: the plant driven open loop by the delayed sequence gives x
    plant = PendulumPlant(sc.params, dt=sc.dt)
    x = [plant.reset(np.array(sc.x0))]
    for k, u in enumerate(tr.u_applied):
        if k == 20:
            plant.set_params(m=4.0, M=11.0)
        x.append(plant.step(u))
    assert np.array_equal(np.array(x), tr.x)


# ---------------------------------------------------------------- metrics


@pytest.mark.parametrize("name, values, outcomes", [
    ("pendulum", {"delay": 0}, {"settled"}),
    ("pendulum", {"delay": 1}, {"diverged"}),  # one period of delay: every episode diverges
    ("arm", {"delay": 0}, {"not settled"}),  # the arm's limit cycle: bounded, never settles
])
def test_cell_metrics_equal_separate_runs_of_its_episodes(name, values, outcomes):
    spec = resolve({"scenario": name, "plant": "analytic", "seeds": 3, "steps": 150,
                    "x0_spread": 0.4 if name == "pendulum" else 1e-3,
                    "axes": {"delay": [values["delay"]]}})
    out = run_cell(spec.base, axes_meta(spec), values)
    eps, proto = build_cell(spec.base, axes_meta(spec), values)
    metrics = []
    for i, ep in enumerate(eps):
        tr = simulate(ep, steps=150)
        m = tr.metrics()
        assert out["status"][i] == {"settled": 0, "not settled": 1, "diverged": 2}[m["outcome"]]
        metrics.append(m)
        assert out["settle_step"][i] == (-1 if m["settle_step"] is None else m["settle_step"])
        assert out["final_norm_x"][i] == m["final_norm_x"]
        assert out["max_abs_u"][i] == m["max_abs_u"]
        x = tr.x[np.isfinite(tr.x).all(axis=1)]
        assert out["rms_x"][i] == pytest.approx(np.sqrt(np.mean(np.sum(x**2, axis=1))),
                                                rel=1e-12)
        assert out["iae"][i] == pytest.approx(0.01 * np.abs(x).sum(), rel=1e-12)
        assert out["effort"][i] == pytest.approx(0.01 * np.sum(tr.u**2), rel=1e-12)
        assert out["placement_failures"][i] == np.sum(~tr.placed.all(axis=1))
    assert outcomes <= {m["outcome"] for m in metrics}  # the case holds what it is for
    agg = aggregate(metrics)
    assert out["settled_fraction"] == agg["settled_fraction"]
    assert out["diverged_fraction"] == agg["diverged_fraction"]
    assert out["worst_final_norm_x"] == agg["worst_final_norm_x"]
    if agg["median_settle_step"] is not None:
        assert out["median_settle_step"] == agg["median_settle_step"]


def test_latin_hypercube_cells_follow_scipy():
    from scipy.stats import qmc

    s = resolve({"scenario": "pendulum", "seeds": 1, "design": {"kind": "lhs", "n": 6,
                                                                "seed": 3},
                 "axes": {"m": {"range": [1.0, 3.0]}, "delay": {"range": [0, 2]}}})
    U = qmc.LatinHypercube(2, seed=3).random(6)
    assert s.dims == ("sample",) and s.n_cells == 6
    m = [v["m"] for _, v in s.cells()]
    d = [v["delay"] for _, v in s.cells()]
    assert np.allclose(m, 1.0 + 2.0 * U[:, 0])
    assert d == [min(int(np.floor(3 * u)), 2) for u in U[:, 1]]


# ---------------------------------------------------------------- store, resume, executors


def test_store_opens_with_xarray_and_holds_the_spec(tmp_path):
    import xarray as xr

    spec = spec_file(tmp_path, "m = [1.0, 2.0]\ndelay = [0, 1]")
    run_sweep(spec, tmp_path / "out", progress=False, report=False)
    with xr.open_zarr(tmp_path / "out" / "results.zarr") as ds:
        assert dict(ds.sizes) == {"m": 2, "delay": 2, "seed": 2}
        for v in ("status", "settle_step", "final_norm_x", "max_abs_u", "cell_key"):
            assert v in ds
        assert json.loads(ds.attrs["spec"])["base"]["scenario"] == "pendulum"
        assert "numpy" in json.loads(ds.attrs["versions"])
        assert "machine" in json.loads(ds.attrs["machine"])


def test_rerun_skips_stored_cells_and_new_axis_values_recompute_only_theirs(tmp_path,
                                                                            monkeypatch):
    calls = []
    real = sweep_run.run_cell

    def counting(base, meta, values, nthread):
        calls.append(dict(values))
        return real(base, meta, values, nthread)
    monkeypatch.setattr(sweep_run, "run_cell", counting)
    out = tmp_path / "out"
    run_sweep(spec_file(tmp_path, "m = [1.0, 2.0]\ndelay = [0, 1]"), out, progress=False,
              report=False)
    assert len(calls) == 4
    calls.clear()
    run_sweep(spec_file(tmp_path, "m = [1.0, 2.0]\ndelay = [0, 1]"), out, progress=False,
              report=False)
    assert calls == []
    ds = run_sweep(spec_file(tmp_path, "m = [1.0, 3.0]\ndelay = [0, 1]"), out,
                   progress=False, report=False)
    assert sorted(c["m"] for c in calls) == [3.0, 3.0]
    fresh = run_sweep(spec_file(tmp_path, "m = [1.0, 3.0]\ndelay = [0, 1]"),
                      tmp_path / "fresh", progress=False, report=False)
    assert_same(ds, fresh)


def test_another_sweep_in_the_folder_is_an_error_unless_forced(tmp_path):
    out = tmp_path / "out"
    run_sweep(spec_file(tmp_path, "m = [1.0]"), out, progress=False, report=False)
    longer = BASE.replace("steps = 120", "steps = 130")
    with pytest.raises(ConfigError, match="holds another sweep.*steps"):
        run_sweep(spec_file(tmp_path, "m = [1.0]", longer), out, progress=False, report=False)
    ds = run_sweep(spec_file(tmp_path, "m = [1.0]", longer), out, progress=False,
                   report=False, force=True)
    assert int(ds["steps_taken"].max()) <= 130 and json.loads(ds.attrs["spec"])["base"][
        "steps"] == 130


KILL_SPEC = BASE.replace("steps = 120", "steps = 400").replace("seeds = 2", "seeds = 3")
KILL_AXES = "m = [1.0, 2.0, 3.0, 4.0]\nM = { scale = [0.5, 1.0, 2.0] }\ndelay = [0, 1, 2]"


def _stored(store: Path) -> int:
    import zarr

    try:
        return int((zarr.open_array(str(store / "cell_key"), mode="r")[...] != 0).sum())
    except Exception:  # noqa: BLE001 - not created yet, or being created
        return -1


@pytest.mark.slow
@pytest.mark.timing  # waits on another process or the clock (.ci/run: beside busy ones)
def test_sigkill_at_random_points_then_resume_equals_an_uninterrupted_sweep(tmp_path):
    spec = spec_file(tmp_path, KILL_AXES, KILL_SPEC)
    reference = run_sweep(spec, tmp_path / "ref", progress=False, report=False)
    out = tmp_path / "killed"
    store = out / "results.zarr"
    cmd = [sys.executable, "-m", "mjfuzzy.cli", "sweep", str(spec), "--out", str(out),
           "--no-report"]
    rng = random.Random(7)
    import xarray as xr

    kills, seen = 0, []
    for _ in range(4):
        before = max(_stored(store), 0)
        # the sweep at a lower priority than this test: beside busy processes this test's
        # polling was starved while the sweep stored its remaining cells, and the "kill"
        # then came after the last one (CI's timing rerun failed so)
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                preexec_fn=lambda: os.nice(10))
        # kill once this run has stored a new cell, at a random moment after it
        # (usually while the next cell simulates, sometimes while it is being written)
        while proc.poll() is None and _stored(store) <= before:
            time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 0.15))
        if proc.poll() is not None:
            break
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        kills += 1
        with xr.open_zarr(store, mask_and_scale=False) as ds:
            ds = ds.load()
        stored = ds["cell_key"].values != 0
        seen.append(int(stored.sum()))
        for v in ("status", "settle_step", "final_norm_x", "rms_e"):  # stored = complete
            assert np.array_equal(ds[v].values[stored], reference[v].values[stored],
                                  equal_nan=True), v
    assert kills >= 3 and seen == sorted(seen) and seen[-1] < 36, seen
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    ds = run_sweep(spec, out, progress=False, report=False)  # nothing left to run
    assert_same(ds, reference)


@pytest.mark.slow
def test_local_dask_cluster_gives_the_in_process_result(tmp_path):
    base = BASE.replace('"analytic"', '"mujoco"').replace("steps = 120", "steps = 80")
    spec = spec_file(tmp_path, "m = { scale = [1.0, 2.0] }\ndelay = [0, 1]\n"
                     '"dof_damping:pole_hinge" = [0.0, 0.05]', base)
    here = run_sweep(spec, tmp_path / "here", progress=False, report=False)
    dask = run_sweep(spec, tmp_path / "dask", workers=2, progress=False, report=False)
    assert_same(here, dask)
    assert int((here["status"] >= 0).sum()) == 8 * 2


def test_sweep_report_redraws_from_the_store(tmp_path, capsys):
    out = tmp_path / "out"
    ds = run_sweep(spec_file(tmp_path, "m = [1.0, 2.0]\ndelay = [0, 1, 2]"), out,
                   progress=False)
    for f in out.glob("*.png"):
        f.unlink()
    (out / "report.md").unlink()
    assert main(["sweep-report", str(out)]) == 0
    names = sorted(f.name for f in out.iterdir())
    assert "heatmap_settled_fraction.png" in names and "line_delay.png" in names
    text = (out / "report.md").read_text()
    # the first worst cell has the lowest settled fraction in the Dataset
    row = text.split("## Worst cells")[1].splitlines()[6]
    assert float(row.split("|")[3].split()[0]) == pytest.approx(float(ds["settled_fraction"].min()),
                                                     abs=0.005)
    assert main(["sweep-report", str(tmp_path / "nothing")]) == 2


def test_the_performance_table_is_the_stores_medians(tmp_path):
    """Each column of the report's performance table, recomputed from the store: the
    median over every episode, settle time over the settled ones, time to failure over
    the diverged ones."""
    out = tmp_path / "out"
    ds = run_sweep(spec_file(tmp_path, "m = [1.0, 40.0]\ndelay = [0, 3]"), out,
                   progress=False)
    text = (out / "report.md").read_text().split("## Performance, per controller")[1]
    row = next(r for r in text.splitlines() if r.startswith("| adaptive |"))
    cells = [c.strip() for c in row.strip("|").split("|")][1:]
    status = ds["status"].values.ravel()
    among = {"settle_time": status == 0, "time_to_failure": status == 2}
    names = ["ise", "iae", "itae", "overshoot", "settle_time", "effort", "tv_u",
             "saturated_time", "time_to_failure"]
    assert (status == 2).any() and (status == 0).any()  # both kinds of episode
    for name, cell in zip(names, cells, strict=True):
        v = ds[name].values.ravel()[among.get(name, status >= 0)]
        want = float(np.median(v[np.isfinite(v)]))
        got = float(cell.split(" (n")[0])
        assert got == pytest.approx(want, rel=5e-3, abs=5e-3), name
        if name in among:
            assert f"(n {int(among[name].sum())})" in cell


def test_stored_cells_read_back_through_zarr_and_xarray_as_computed(tmp_path):
    """The store's hand-written chunk files against the cell results in memory."""
    import xarray as xr
    import zarr

    spec = resolve(spec_file(tmp_path, "m = [1.0, 2.5]\ndelay = [0, 2]"))
    out = tmp_path / "out"
    run_sweep(spec, out, progress=False, report=False)
    meta = axes_meta(spec)
    with xr.open_zarr(out / "results.zarr", mask_and_scale=False) as ds:
        ds = ds.load()
    for index, values in spec.cells():
        mine = run_cell(spec.base, meta, values)
        sel = ds.sel(m=values["m"], delay=values["delay"])
        for k in ("status", "settle_step", "final_norm_x", "rms_x", "iae", "effort", "rms_e",
                  "cond22_fraction", "placement_failures", "max_abs_u", "diverged_step"):
            assert sel[k].dtype == mine[k].dtype
            assert np.array_equal(sel[k].values, mine[k], equal_nan=mine[k].dtype.kind == "f")
            assert np.array_equal(zarr.open_array(str(out / "results.zarr" / k))[index],
                                  mine[k], equal_nan=mine[k].dtype.kind == "f")
    assert not list((out / "results.zarr").glob("*/.*.partial"))  # no temporary chunk left


def test_your_own_mjcf_as_the_swept_plant(tmp_path):
    """dm_control's cart-pole through a [plant] table: its masses are the parameters."""
    import dm_control

    xml = Path(dm_control.__file__).parent / "suite" / "cartpole.xml"
    text = (f'scenario = "pendulum"\nsteps = 40\nseeds = 1\nx0_spread = 0.0\n'
            f'[plant]\nxml = "{xml}"\njoints = ["hinge_1"]\nactuators = ["slide"]\n'
            '[plant.masses]\nm = "pole_1"\nM = "cart"\n'
            '[axes]\nm = { scale = [1.0, 2.0] }\n"actuator_ctrlrange:slide" = [0.5]\n')
    (tmp_path / "s.toml").write_text(text)
    s = resolve(tmp_path / "s.toml")
    (ep,), proto = build_cell(s.base, axes_meta(s), {"m": 2.0,
                                                      "actuator_ctrlrange:slide": 0.5})
    assert ep.params.m == pytest.approx(0.2) and ep.init == "plant"  # dm_control: 0.1 kg
    assert proto.model.body_mass[proto.model.body("pole_1").id] == pytest.approx(0.2)
    assert proto.applied_input(np.array([3.0])) == 0.5
    ds = run_sweep(s, tmp_path / "out", progress=False, report=False)
    assert (ds["max_abs_u"].values >= 0).all() and (ds["status"].values >= 0).all()
    bad = text.replace('M = "cart"', 'M = "cartx"')
    (tmp_path / "b.toml").write_text(bad)
    with pytest.raises(ConfigError, match=r"\[plant\].*cartx"):
        resolve(tmp_path / "b.toml")


def test_cells_stored_by_other_versions_are_kept_with_a_warning(tmp_path, caplog):
    import zarr

    out = tmp_path / "out"
    spec = spec_file(tmp_path, "m = [1.0, 2.0]")
    first = run_sweep(spec, out, progress=False, report=False)
    g = zarr.open_group(str(out / "results.zarr"), mode="r+")
    v = json.loads(g.attrs["versions"])
    g.attrs["versions"] = json.dumps({**v, "numpy": "0.0"})
    with caplog.at_level("WARNING", logger="mjfuzzy.sweep"):
        again = run_sweep(spec, out, progress=False, report=False)
    assert "2 cells" in caplog.text and "--force" in caplog.text
    assert_same(first, again)


def _as_made_before_0_7(store: Path) -> None:
    """Take the 0.7.0 variables out of a store, as a store made before has none."""
    import shutil

    import zarr

    from mjfuzzy.studies.sweep.cell import ADDED_0_7

    for name in ADDED_0_7:
        shutil.rmtree(store / name)
    zarr.consolidate_metadata(str(store))


@pytest.mark.parametrize("grow", [False, True], ids=["same axes", "axes grown"])
def test_a_store_made_before_0_7_is_reported_then_rerun_to_the_same_numbers(tmp_path, caplog,
                                                                          capsys, grow):
    """Its report draws (the new metrics not stored: '-'); a resume (or a rebuild for
    grown axes) runs its cells again, which adds the metrics and changes no other bit."""
    from mjfuzzy.studies.sweep.cell import ADDED_0_7

    out = tmp_path / "out"
    first = run_sweep(spec_file(tmp_path, "m = [1.0, 2.0]"), out, progress=False,
                      report=False)
    _as_made_before_0_7(out / "results.zarr")
    assert main(["sweep-report", str(out)]) == 0
    # its episodes replay, held against the numbers it has (a KeyError on 'ise' before)
    assert main(["replay", str(out), "--cell", "m=2.0", "--seed", "1", "--out",
                 str(tmp_path / f"rp{grow}"), "--no-figures"]) == 0
    capsys.readouterr()
    values = "m = [1.0, 2.0, 3.0]" if grow else "m = [1.0, 2.0]"
    with caplog.at_level("WARNING", logger="mjfuzzy.sweep"):
        again = run_sweep(spec_file(tmp_path, values), out, progress=False, report=False)
    assert "made before mjfuzzy 0.7.0" in caplog.text and "2 stored cell(s)" in caplog.text
    for name in ADDED_0_7:
        assert np.isfinite(again[name].values[..., 0, :]).any() or name in (
            "overshoot", "settle_time"), name
    assert_same(first, again.isel(m=slice(0, 2)))


@pytest.mark.slow
def test_scheduler_address_joins_a_running_cluster(tmp_path):
    """--scheduler: the sweep runs on a cluster someone else started (here a LocalCluster
    standing in for dask-jobqueue / dask-kubernetes), with the in-process result."""
    from dask.distributed import LocalCluster

    spec = spec_file(tmp_path, "m = [1.0, 2.0]\ndelay = [0, 1]")
    here = run_sweep(spec, tmp_path / "here", progress=False, report=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        there = run_sweep(spec, tmp_path / "there", scheduler=cluster.scheduler_address,
                          progress=False, report=False)
        assert len(cluster.scheduler.workers) == 2  # the cluster is still up: not ours
    assert_same(here, there)
    with pytest.raises(ConfigError, match="cannot reach the Dask scheduler"):
        run_sweep(spec, tmp_path / "nowhere", scheduler="tcp://127.0.0.1:9", progress=False,
                  report=False)
    assert not (tmp_path / "nowhere").exists()  # refused before anything was written


@pytest.mark.parametrize("command", [["run", "pendulum", "--steps", "5"],
                                     ["compare", "pendulum", "--steps", "5"]])
def test_a_run_into_a_sweep_folder_is_refused_and_the_store_kept(command, tmp_path, capsys):
    # data loss: a run replaced the folder whole and deleted its results.zarr
    out = tmp_path / "sw"
    run_sweep(spec_file(tmp_path, "m = [2.0]"), out, progress=False, report=False)
    assert main([*command, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds a sweep's results" in err and len(err.strip().splitlines()) == 1
    import xarray as xr

    with xr.open_zarr(out / "results.zarr") as ds:
        assert int(ds["cell_key"].values.ravel()[0]) != 0
    assert main(["sweep", str(spec_file(tmp_path, "m = [2.0]")), "--out", str(out),
                 "--no-report"]) == 0  # the sweep itself still resumes there


def test_a_sweep_into_a_run_folder_is_refused_and_the_run_kept(tmp_path, capsys):
    # a sweep wrote its store into a run's folder, mixing the two
    out = tmp_path / "run"
    assert main(["run", "pendulum", "--steps", "5", "--no-figures", "--out", str(out)]) == 0
    before = sorted(p.name for p in out.iterdir())
    assert main(["sweep", str(spec_file(tmp_path, "m = [2.0]")), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds a run's results" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == before


@pytest.mark.slow
@pytest.mark.timing  # waits on another process or the clock (.ci/run: beside busy ones)
def test_a_second_writer_on_a_sweep_folder_is_refused_while_the_first_runs(tmp_path):
    # two sweeps on one --out duplicated every cell (or died with a traceback), and
    # --force while another wrote killed it: the folder has one writer at a time
    spec = spec_file(tmp_path, "m = { linspace = [2.0, 4.0, 24] }",
                     base=BASE.replace("steps = 120", "steps = 300").replace("seeds = 2",
                                                                            "seeds = 4"))
    out = tmp_path / "sw"
    first = subprocess.Popen([sys.executable, "-m", "mjfuzzy.cli", "sweep", str(spec),
                              "--out", str(out), "--no-report"], stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 240  # a loaded machine starts it slowly
        while not (out / "results.zarr").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert first.poll() is None, "the first sweep ended before the test could race it"
        first.send_signal(signal.SIGSTOP)  # held while it writes: the race, every time
        for extra in ([], ["--force"]):
            r = subprocess.run([sys.executable, "-m", "mjfuzzy.cli", "sweep", str(spec),
                                "--out", str(out), "--no-report", *extra],
                               capture_output=True, text=True, timeout=120)
            assert r.returncode == 2, r.stderr
            lines = r.stderr.strip().splitlines()
            assert len(lines) == 1 and "being written by another sweep (pid" in lines[0]
            assert str(first.pid) in lines[0]
    finally:
        first.send_signal(signal.SIGCONT)
        assert first.wait(timeout=300) == 0, first.stderr.read()
    fresh = run_sweep(spec, tmp_path / "fresh", progress=False, report=False)
    assert_same(run_sweep(spec, out, progress=False, report=False), fresh)


def test_a_sweep_for_a_newer_format_is_one_line_and_format_1_is_the_default(tmp_path):
    # catches: a spec written for a later format judged key by key (its new keys reported
    # as mistakes), and a stated format = 1 read otherwise than no format at all
    from mjfuzzy.scenario.fileformat import FORMAT

    plain = resolve(spec_file(tmp_path, "m = [1.0, 2.0]", name="a.toml"))
    stated = resolve(spec_file(tmp_path, "m = [1.0, 2.0]", base=f"format = {FORMAT}\n" + BASE,
                               name="b.toml"))
    assert stated.describe() == plain.describe()
    newer = spec_file(tmp_path, "m = [1.0, 2.0]", base=f"format = {FORMAT + 1}\nnovel = 1\n"
                      + BASE, name="c.toml")
    r = subprocess.run([sys.executable, "-m", "mjfuzzy.cli", "sweep", str(newer), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert f"written for format = {FORMAT + 1}" in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("change,msg", [
    (('actuators = ["slide"]', "actuators = [1]"), "each of actuators must be a name; got 1"),
    (('joints = ["hinge_1"]', "joints = [{ name = 5 }]"), "each of joints must be a name"),
    (('actuators = ["slide"]', 'actuators = ["slide"]\nintegrator = 5'),
     "integrator must be a name"),
    (('actuators = ["slide"]', 'actuators = ["slide"]\nbounds = "x"'),
     "bounds must be a list of numbers > 0"),
    (('m = "pole_1"', "m = 3"), "masses must map parameter names to bodies"),
])
def test_wrongly_typed_plant_values_are_one_line(tmp_path, change, msg):
    # catches: a number where a name belongs, or text where numbers do, reaching MuJoCo or
    # numpy (AttributeError, ValueError, a traceback) instead of one line naming [plant]
    import dm_control

    xml = Path(dm_control.__file__).parent / "suite" / "cartpole.xml"
    text = (f'scenario = "pendulum"\nsteps = 40\nseeds = 1\nx0_spread = 0.0\n'
            f'[plant]\nxml = "{xml}"\njoints = ["hinge_1"]\nactuators = ["slide"]\n'
            '[plant.masses]\nm = "pole_1"\nM = "cart"\n[axes]\nm = { scale = [1.0, 2.0] }\n')
    assert change[0] in text
    (tmp_path / "s.toml").write_text(text.replace(change[0], change[1], 1))
    with pytest.raises(ConfigError, match=re.escape(msg)):
        resolve(tmp_path / "s.toml")


def test_the_report_flags_cells_saturated_most_of_the_time(tmp_path):
    # catches: a study whose verdict is about the actuator (a controller saturated at most
    # steps, with no mismatch at all) reported like any other cell
    from mjfuzzy.studies.sweep.report import saturated_cells

    spec = spec_file(tmp_path, "u_max = [2.0, 1e6]\nm = { scale = [1.0] }")
    out = tmp_path / "out"
    ds = run_sweep(spec, out, progress=False)
    sat = ds["saturated_fraction"].values  # per episode: re-derived per cell below
    rows = saturated_cells(ds)
    expected = [i for i in range(2) if np.median(sat[i, 0]) > 0.5]
    assert expected == [0]  # u_max = 2 N against first moves of ~1783 N
    assert [r["u_max"] for r in rows] == [2.0]
    assert not rows[0]["nominal"]  # the scenario's own u_max is none: 2 N is a mismatch
    assert rows[0]["median_saturated_fraction"] == pytest.approx(np.median(sat[0, 0]))
    report = (out / "report.md").read_text()
    assert "## Saturated controllers" in report and "**the nominal cell**" not in report
    # a scenario whose own limit is 2 N: its cell at scale 1 is the nominal one, saturated
    # with no mismatch at all
    text = (Path(__file__).resolve().parent.parent / "scenarios" / "pendulum.toml").read_text()
    scen = tmp_path / "tight.toml"
    scen.write_text(text.replace('name = "pendulum"', 'name = "tight"\nu_max = 2.0'))
    spec = spec_file(tmp_path, "m = { scale = [1.0, 2.0] }\ndelay = [0, 1]", base=BASE.replace(
        'scenario = "pendulum"', f'scenario = "{scen}"'), name="t.toml")
    rows = saturated_cells(run_sweep(spec, tmp_path / "t", progress=False, report=False))
    assert [(r["m"], r["delay"], r["nominal"]) for r in rows] == [
        (1.0, 0, True), (1.0, 1, False), (2.0, 0, False), (2.0, 1, False)]


def test_a_sweep_warns_when_its_starts_saturate_the_first_command(tmp_path, caplog):
    # catches: a sweep whose baselines saturate from the first step run with no word said
    import logging

    from mjfuzzy.onboard.failures import first_command_ratios
    from mjfuzzy.scenario.registry import get_scenario, make_plant
    from mjfuzzy.studies.sweep.spec import resolve

    with caplog.at_level(logging.WARNING, logger="mjfuzzy.sweep"):
        resolve(spec_file(tmp_path, "m = [1.0]"))  # no input limits: nothing to say
    assert not [r for r in caplog.records if "first command" in r.getMessage()]
    sc = get_scenario("pendulum").replace(u_max=2.0)
    plant = make_plant(sc, "analytic")
    ratios = first_command_ratios(sc, plant, 0.05)
    # re-derived: the PDC's first command from x0 + 0.05 (the largest start) over 2 N
    assert ratios["pdc"] > 100 and ratios["lqr"] > 0
    scen = tmp_path / "tight.toml"
    from pathlib import Path as _P

    text = (_P(__file__).resolve().parent.parent / "scenarios" / "pendulum.toml").read_text()
    scen.write_text(text.replace('name = "pendulum"', 'name = "tight"\nu_max = 2.0'))
    with caplog.at_level(logging.WARNING, logger="mjfuzzy.sweep"):
        resolve(spec_file(tmp_path, "m = [1.0]", base=BASE.replace(
            'scenario = "pendulum"', f'scenario = "{scen}"'), name="t.toml"))
    said = [r.getMessage() for r in caplog.records if "first command" in r.getMessage()]
    assert len(said) == 1 and "the PDC gains'" in said[0]  # no lqr in this sweep
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="mjfuzzy.sweep"):
        resolve(spec_file(tmp_path, 'm = [1.0]\ncontroller = ["adaptive", "lqr"]',
                          base=BASE.replace('scenario = "pendulum"', f'scenario = "{scen}"'),
                          name="t2.toml"))
    said = [r.getMessage() for r in caplog.records if "first command" in r.getMessage()]
    assert len(said) == 2 and "the PDC gains'" in said[0] and "LQR's" in said[1]
    assert f"reaches {ratios['pdc']:.3g} x the input limits" in said[0]
