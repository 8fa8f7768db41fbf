"""Mismatch experiments that mean what they say: the nominal model apart from the true
plant in sweep cells, paired controllers, and the cells' intervals.

References: the plant's own finite-difference linearization (nominal: the base model;
true: the cell's changed model), scipy.stats' Wilson interval and binomial test, and
counts made by hand from the stored statuses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import binomtest

from mjfuzzy.loop.batch import make_batch_plant
from mjfuzzy.loop.lockstep import run_lockstep
from mjfuzzy.studies.sweep import run_sweep
from mjfuzzy.studies.sweep.build import base_scenario, proto_plant
from mjfuzzy.studies.sweep.cell import build_cell
from mjfuzzy.studies.sweep.run import axes_meta
from mjfuzzy.studies.sweep.spec import resolve

GEAR = "actuator_gear:slide"


def _cell(spec, values, steps=None):
    episodes, proto = build_cell(spec.base, axes_meta(spec), values)
    bt = run_lockstep(episodes, make_batch_plant(episodes, proto),
                      steps=steps or spec.base["steps"], monitor="off")
    return episodes, proto, bt


def _gear_spec(**extra):
    return resolve({"scenario": "dmc_cartpole", "steps": 40, "seeds": 2, "x0_spread": 0.01,
                    "axes": {GEAR: [10.0, 20.0]}, **extra})


def test_a_model_field_in_a_cell_leaves_the_estimates_nominal():
    # catches: the controller starting from the cell's own (true, changed) model: the
    # issue's "m2 x3 equals a plain run on an XML with m2 = 3"
    spec = _gear_spec()
    sc = base_scenario(spec.base)
    nominal = proto_plant(spec.base, sc)
    A_nom, B_nom = nominal.linearize(sc.x_ops, sc.u_ops)
    episodes, proto, bt = _cell(spec, {GEAR: 20.0})
    A_true, B_true = proto.linearize(sc.x_ops, sc.u_ops)
    for i in range(2):
        np.testing.assert_array_equal(bt.arrays["A_hat"][i, 0], A_nom)
        np.testing.assert_array_equal(bt.arrays["B_hat"][i, 0], B_nom)
    # the true plant's input gain is the gear's ratio larger (velocity rows)
    np.testing.assert_allclose(B_true[:, 2:], 2.0 * B_nom[:, 2:], rtol=1e-5)
    assert not np.allclose(B_true, B_nom)


def test_estimates_true_starts_the_cell_from_the_true_plant():
    # catches: estimates = "true" ignored (the oracle start not reaching the cells)
    spec = _gear_spec(estimates="true")
    sc = base_scenario(spec.base)
    episodes, proto, bt = _cell(spec, {GEAR: 20.0})
    A_true, B_true = proto.linearize(sc.x_ops, sc.u_ops)
    np.testing.assert_array_equal(bt.arrays["B_hat"][0, 0], B_true)
    np.testing.assert_array_equal(bt.arrays["A_hat"][0, 0], A_true)


def test_nominal_and_true_cells_differ_where_the_physics_says():
    # the first prediction e(0) = x_hat(1) - x(1): with the true local models it is the
    # linearization's residual (tiny, second order in x0 = 0.2 rad); with the nominal
    # ones it carries (B_true - B_nom) u(0), the gear's mismatch (catches: no mismatch)
    nom = _cell(_gear_spec(), {GEAR: 20.0})[2]
    tru = _cell(_gear_spec(estimates="true"), {GEAR: 20.0})[2]
    e_nom = np.abs(nom.arrays["e"][:, 0]).max()
    e_tru = np.abs(tru.arrays["e"][:, 0]).max()
    assert e_nom > 20 * e_tru
    # and on the unchanged model (gear 10) both are the same cell, bit for bit
    a = _cell(_gear_spec(), {GEAR: 10.0})[2]
    b = _cell(_gear_spec(estimates="true"), {GEAR: 10.0})[2]
    np.testing.assert_array_equal(a.arrays["x"], b.arrays["x"])


def test_a_mass_axis_on_your_own_mjcf_keeps_the_nominal_masses():
    # catches: a parameter axis reaching the initial estimates (the m x3 cell)
    spec = resolve({"scenario": "dmc_cartpole", "steps": 10, "seeds": 1,
                    "axes": {"m": {"scale": [1.0, 3.0]}}})
    sc = base_scenario(spec.base)
    A_nom, B_nom = proto_plant(spec.base, sc).linearize(sc.x_ops, sc.u_ops)
    episodes, proto, _ = _cell(spec, {"m": 3.0})
    assert episodes[0].params.m == pytest.approx(3 * sc.params.m)
    np.testing.assert_array_equal(episodes[0].A0, A_nom)
    A_true, _ = proto.linearize(sc.x_ops, sc.u_ops, episodes[0].params)
    assert not np.allclose(A_true, A_nom)


def test_the_paper_scenarios_keep_their_printed_estimates():
    # the paper's pendulum starts from its printed matrices whatever the true mass
    # (catches: a nominal rework that moved the paper's numbers)
    spec = resolve({"scenario": "pendulum", "plant": "mujoco", "steps": 10, "seeds": 1,
                    "axes": {"m": [2.0, 6.0]}})
    sc = base_scenario(spec.base)
    episodes, _, _ = _cell(spec, {"m": 6.0})
    np.testing.assert_array_equal(episodes[0].A0, sc.A0)


def test_estimates_true_overrides_given_estimates():
    # the paper's pendulum gives printed matrices; estimates = "true" starts from the
    # running MJCF's own local models instead (catches: "true" honoured only where the
    # scenario gives no estimates)
    from mjfuzzy.loop.simulate import simulate
    from mjfuzzy.scenario.registry import get_scenario, make_plant

    sc = get_scenario("pendulum").replace(estimates="true")
    plant = make_plant(sc, "mujoco")
    A_true, B_true = plant.linearize(sc.x_ops, sc.u_ops)
    tr = simulate(sc, plant, steps=5)
    np.testing.assert_array_equal(tr.A_hat[0], A_true)
    np.testing.assert_array_equal(tr.B_hat[0], B_true)
    assert not np.allclose(tr.A_hat[0], sc.A0)


def test_controllers_in_one_sweep_share_x0_and_noise():
    # catches: the controller axis changing the starts or the noise streams (unpaired)
    spec = resolve({"scenario": "pendulum", "steps": 60, "seeds": 4, "x0_spread": 0.05,
                    "axes": {"controller": ["adaptive", "fixed", "lqr"], "noise": [1e-3]}})
    runs = {c: _cell(spec, {"controller": c, "noise": 1e-3}) for c in ("adaptive", "fixed",
                                                                       "lqr")}
    ref_eps, _, ref = runs["adaptive"]
    for c, (eps, _, bt) in runs.items():
        assert [e.x0 for e in eps] == [e.x0 for e in ref_eps]
        assert [e.seed for e in eps] == [e.seed for e in ref_eps]
        for i in range(4):
            n = min(bt.taken[i], ref.taken[i])
            noise = bt.arrays["y"][i, :n + 1] - bt.arrays["x"][i, :n + 1]
            ref_noise = ref.arrays["y"][i, :n + 1] - ref.arrays["x"][i, :n + 1]
            np.testing.assert_allclose(noise, ref_noise, rtol=0, atol=1e-15)
        assert bt.configs[0]["controller"]["name"] == c


@pytest.fixture(scope="module")
def paired(tmp_path_factory):
    out = tmp_path_factory.mktemp("paired")
    # wide starts and a tight limit: cells with settled and unsettled episodes, and
    # controllers that disagree on some starts
    spec = {"name": "paired", "scenario": "pendulum", "steps": 300, "seeds": 12,
            "x0_spread": 0.9, "seed": 5,
            "axes": {"controller": ["adaptive", "fixed", "lqr"], "u_max": [100.0, 1e9]}}
    ds = run_sweep(spec, out / "sw", progress=False)
    return ds, out / "sw", spec


def test_cell_intervals_are_scipys_wilson_intervals(paired):
    # catches: intervals over the wrong counts (all episodes, the wrong status code)
    ds = paired[0]
    status = ds["status"].values
    for index in np.ndindex(status.shape[:-1]):
        st = status[index]
        for name, code in (("settled", 0), ("diverged", 2), ("limit", 3)):
            ci = binomtest(int((st == code).sum()), st.size).proportion_ci(method="wilson")
            assert ds[f"{name}_ci_low"].values[index] == pytest.approx(ci.low, abs=1e-12)
            assert ds[f"{name}_ci_high"].values[index] == pytest.approx(ci.high, abs=1e-12)


def test_the_bootstrap_is_reproducible_from_the_store(paired):
    # catches: an unseeded bootstrap (a redrawn report with other numbers)
    from mjfuzzy.studies.sweep.report import open_sweep

    ds, folder, _ = paired
    again = open_sweep(folder)
    for k in ("settle_step_ci_low", "settle_step_ci_high"):
        np.testing.assert_array_equal(ds[k].values, again[k].values)
    lo, hi = ds["settle_step_ci_low"].values, ds["settle_step_ci_high"].values
    med = ds["median_settle_step"].values
    ok = np.isfinite(med)
    assert ok.any() and (lo[ok] <= med[ok]).all() and (med[ok] <= hi[ok]).all()


def test_the_settle_step_interval_is_rederived_from_the_settled_episodes(paired):
    # the bootstrap runs over the settled episodes' steps only, seeded by the sweep's seed
    # and the cell's key (catches: never-settled episodes' -1 in the sample)
    from mjfuzzy.studies.sweep.stats import bootstrap_median_interval

    ds, _, spec = paired
    status, settle = ds["status"].values, ds["settle_step"].values
    mixed = 0
    for index in np.ndindex(status.shape[:-1]):
        steps = settle[index][status[index] == 0]
        lo, hi = bootstrap_median_interval(steps, [spec["seed"], int(ds["cell_key"].values[index])])
        np.testing.assert_array_equal([ds["settle_step_ci_low"].values[index],
                                       ds["settle_step_ci_high"].values[index]], [lo, hi])
        mixed += 0 < steps.size < status[index].size
    assert mixed  # some cell has settled and unsettled episodes


def test_mcnemar_p_values_against_a_hand_count(paired):
    # catches: a paired test on unpaired data, the wrong discordant counts, or a
    # one-sided p-value
    ds = paired[0]
    names = [str(v) for v in ds["controller"].values]
    dims = list(ds["status"].dims)
    c = dims.index("controller")
    settled = ds["status"].values == 0
    ref = names.index("adaptive")
    checked = 0
    for index in np.ndindex(settled.shape[:-1]):
        if index[c] == ref:
            assert ds["paired_settled_diff"].values[index] == 0
            continue
        ref_index = index[:c] + (ref,) + index[c + 1:]
        a, b = settled[ref_index], settled[index]
        lost, won = int((a & ~b).sum()), int((~a & b).sum())
        n = lost + won
        p = 1.0 if n == 0 else min(1.0, 2 * sum(math.comb(n, i) for i in
                                                range(min(lost, won) + 1)) / 2 ** n)
        assert ds["paired_p_value"].values[index] == pytest.approx(p, rel=1e-12)
        assert ds["paired_settled_diff"].values[index] == pytest.approx((won - lost) / a.size)
        checked += n > 0
    assert checked  # some cell has discordant pairs: the test saw a difference


def test_the_report_draws_the_paired_heatmap(paired):
    # catches: the paired figure or section missing from the report (and its redraw)
    ds, folder, _ = paired
    assert (folder / "paired_settled_diff.png").is_file()
    text = (folder / "report.md").read_text()
    assert "## Controllers on the same episodes" in text and "McNemar" in text
    assert "| fixed |" in text and "(reference)" in text
    import json

    assert json.loads(ds.attrs["spec"])["base"]["estimates"] == "nominal"
    from mjfuzzy.cli import main

    (folder / "paired_settled_diff.png").unlink()
    assert main(["sweep-report", str(folder)]) == 0  # redrawn from the store alone
    assert (folder / "paired_settled_diff.png").is_file()


def test_saturation_reaches_the_store(paired):
    # catches: the saturation metrics lost between the episode and the store
    ds = paired[0]
    sat = ds["saturated_fraction"].sel(u_max=100.0).values
    assert (sat > 0).any()
    assert (ds["saturated_fraction"].sel(u_max=1e9).values == 0).all()
    assert (ds["max_abs_u_cmd"].values >= ds["max_abs_u"].values).all()


@pytest.mark.parametrize("raw,allow,msg", [
    ({"estimates": "truee"}, False, "estimates must be one of"),
    ({"controller": "lqrr"}, False, "unknown controller"),
    ({"axes": {"controller": ["adaptive", "nope"]}}, False, "unknown controller 'nope'"),
    ({"axes": {"controller": ["adaptive", "python:no_mod_q:C"]}}, True, "does not import"),
    ({"axes": {"controller": ["adaptive", "python:no_mod_q:C"]}}, False,
     r"the sweep: \[axes\] controller = 'python:no_mod_q:C' would import and run code"),
])
def test_bad_sweep_controller_input_is_one_line(raw, allow, msg):
    from mjfuzzy.errors import ConfigError

    spec = {"scenario": "pendulum", "steps": 10, "axes": {"delta": [1.0]}, **raw}
    with pytest.raises(ConfigError, match=msg):
        resolve(spec, allow_python=allow)


def test_a_user_controller_runs_in_a_sweep(tmp_path):
    # catches: a python: controller that works in run but not on the sweep's path
    spec = {"scenario": "pendulum", "steps": 60, "seeds": 2, "x0_spread": 0.05,
            "axes": {"controller": ["python:mjfuzzy.examples.nominal_placement:"
                                    "NominalPlacement"]}}
    ds = run_sweep(spec, tmp_path / "sw", progress=False, report=False, allow_python=True)
    assert (ds["status"].values == 0).all()
