"""``mjfuzzy margin``: breaking points by bracketing and bisection, held against the linear
loop's eigenvalues, reproducible, replayable, and bad input refused in one line.

Catches: a bisection that keeps the wrong half or stops early, probes that skip the values
nearest the nominal one, a verdict that is not the Wilson lower bound against the target,
an eigenvalue prediction off the loop it claims (a wrong gain, B not scaled by the gear,
the mass change left out), a margin whose episodes are not the same starts across values
and controllers, a replay that is not the stored episode, and bad input that runs anyway
or writes a folder.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import control
import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.stats import norm

from mjfuzzy.cli import main
from mjfuzzy.errors import ConfigError
from mjfuzzy.scenario.weights import resolved_weights
from mjfuzzy.studies.margin.linear import origin_gain, spectral_radius
from mjfuzzy.studies.margin.report import brackets, read_margin
from mjfuzzy.studies.margin.run import run_margin
from mjfuzzy.studies.margin.search import Line, walk
from mjfuzzy.studies.margin.setup import episodes_for, resolve_margin
from mjfuzzy.studies.sweep.build import cell_scenario
from mjfuzzy.studies.sweep.cell import build_cell

ROOT = Path(__file__).resolve().parents[1]


def _small_starts(name: str, x0: str, folder: Path) -> Path:
    """A copy of ``scenarios/NAME.toml`` started at ``x0`` with no scheduled change (the
    loop then is one linear time-invariant system near the origin)."""
    text = (ROOT / "scenarios" / f"{name}.toml").read_text()
    text = re.sub(r"(?m)^x0 = .*$", f"x0 = {x0}", text, count=1)
    text = re.sub(r"\[schedule\]\nmode = [^\n]*\nchange = [^\n]*\n", "", text)
    text = re.sub(r'(?m)^schedule = ".*"\n', "", text)
    if "xml = \"../" in text:
        text = text.replace('xml = "../', f'xml = "{ROOT}/')
    path = folder / f"{name}_small.toml"
    path.write_text(text)
    return path


# ---- the search -------------------------------------------------------------------------


@pytest.mark.parametrize("line,threshold", [
    (Line(1.0, 100.0, log=True), 3.7), (Line(1.0, 0.01, log=True), 0.0421),
    (Line(0.0, 100.0), 12.3), (Line(0.0, 50.0, integer=True), 7.0),
    (Line(1.0, 1.9), 1.001)])
def test_walk_brackets_a_known_threshold_within_the_tolerance(line, threshold):
    up = line.end > line.nominal
    tried = []

    def passes(v):
        tried.append(v)
        return v < threshold if up else v > threshold

    got = walk(line, passes)
    a, b = got["last_pass"], got["first_fail"]
    assert (a < threshold <= b) if up else (a > threshold >= b)
    if line.integer:
        assert abs(b - a) == 1
    else:
        assert abs(b - a) <= line.tol * max(abs(a), abs(b))
    assert tried[0] == line.probes()[0]  # nearest first
    assert len(tried) == len(set(tried)) and len(tried) < 30


def test_the_probes_double_towards_the_end():
    assert Line(1.0, 100.0, log=True).probes()[0] == pytest.approx(100 ** (1 / 64))
    assert Line(1.0, 100.0, log=True).probes()[-1] == 100.0
    assert Line(0.0, 50.0, integer=True).probes() == [1.0, 2.0, 3.0, 6.0, 12.0, 25.0, 50.0]
    assert Line(0.0, 64.0).probes() == [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0]


def test_nothing_fails_in_the_range():
    assert walk(Line(1.0, 8.0, log=True), lambda v: True) == {"last_pass": 8.0,
                                                               "first_fail": None}


def _wilson_low(k, n):
    z = norm.ppf(0.975)
    p = k / n
    return (p + z * z / (2 * n) - z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))) \
        / (1 + z * z / n)


def test_episodes_for_a_target_is_the_fewest_that_can_pass():
    for target in (0.5, 0.8, 0.9, 0.95):
        n = episodes_for(target)
        assert _wilson_low(n, n) >= target > _wilson_low(n - 1, n - 1)


# ---- a real margin ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def delay_margin():
    ms = resolve_margin("pendulum", "delay", ["adaptive", "lqr"], plant="analytic", steps=120,
                        episodes=6, target=0.6, x0_spread=0.05, seed=3)
    return ms, *run_margin(ms, progress=False)


def test_each_verdict_is_the_wilson_lower_bound_of_the_stored_episodes(delay_margin):
    ms, record, evals = delay_margin
    arrays = evals.arrays()
    assert len(evals.rows) == len(arrays["value"])
    for i, row in enumerate(evals.rows):
        k = int(np.sum(arrays["status"][i] == 0))
        assert row["settled"] == k and row["episodes"] == 6
        assert row["settled_ci"][0] == pytest.approx(_wilson_low(k, 6), abs=1e-12)
        assert row["passes"] == (_wilson_low(k, 6) >= 0.6)
    for e in record["controllers"].values():
        up = e["up"]
        assert "down" not in e  # delay 0 is the nominal value and the range's low end
        for ev in up["evaluations"]:  # every value is a whole number of periods
            assert ev["value"] == int(ev["value"])
        if up["first_fail"] is not None and up["last_pass"] is not None:
            assert up["first_fail"] - up["last_pass"] == 1
            passed = {ev["value"]: ev["passes"] for ev in up["evaluations"]}
            passed[0.0] = e["nominal"]["passes"]
            assert passed[up["last_pass"]] and not passed[up["first_fail"]]


@pytest.mark.parametrize("settled,passes", [(8, True), (7, False), (5, False), (0, False)])
def test_a_value_passes_only_when_the_lower_bound_reaches_the_target(monkeypatch, settled,
                                                                     passes):
    """8 episodes, target 0.6: 8/8 has a Wilson lower bound of 0.676, 7/8 0.529 (its upper
    bound 0.978 would pass), 5/8 0.306."""
    import mjfuzzy.studies.margin.run as margin_run
    from mjfuzzy.studies.margin.run import Evaluations
    from mjfuzzy.studies.sweep.cell import EPISODE_VARS

    ms = resolve_margin("pendulum", "m", ["fixed"], plant="analytic", steps=20, episodes=8,
                        target=0.6)

    def cell(base, meta, values, nthread):
        out = {v: np.zeros(8, dtype) for v, (dtype, _, _) in EPISODE_VARS.items()}
        out["status"] = np.array([0] * settled + [1] * (8 - settled), np.int8)
        return out
    monkeypatch.setattr(margin_run, "run_cell", cell)
    row = Evaluations(ms).run("fixed", 1.0)
    assert row["settled"] == settled and row["passes"] is passes
    assert bool(_wilson_low(settled, 8) >= 0.6) is passes


def test_the_same_starts_for_every_value_and_controller_and_from_the_seed(delay_margin):
    ms, record, evals = delay_margin
    starts = set()
    for c in ms.controllers:
        for v in (0.0, 3.0):
            episodes, _ = build_cell(ms.sweep.base, ms.meta, {ms.axis: v, "controller": c})
            starts.add(tuple(tuple(e.x0) for e in episodes))
    assert len(starts) == 1
    again, _ = run_margin(ms, progress=False)
    again["provenance"]["wall_s"] = record["provenance"]["wall_s"]
    assert json.dumps(again, sort_keys=True) == json.dumps(record, sort_keys=True)
    other = resolve_margin("pendulum", "delay", ["lqr"], plant="analytic", steps=120,
                           episodes=6, target=0.6, x0_spread=0.05, seed=4)
    theirs, _ = build_cell(other.sweep.base, other.meta, {"delay": 0.0, "controller": "lqr"})
    assert tuple(tuple(e.x0) for e in theirs) not in starts


# ---- the eigenvalue cross-check -------------------------------------------------------------


CROSS = [("pendulum", "[0.05, 0.0]", "actuator_gear:cart_force", (0.01, 10.0)),
         ("dmc_cartpole", "[0.0, 0.02, 0.0, 0.0]", "actuator_gear:slide", (0.01, 30.0))]


@pytest.mark.slow
@pytest.mark.parametrize("name,x0,axis,span", CROSS, ids=[c[0] for c in CROSS])
def test_margin_brackets_the_linear_loops_prediction(tmp_path, name, x0, axis, span):
    """The paper's pendulum and dm_control's cart-pole (a model we did not write), on
    MuJoCo: a gear scale s multiplies B, and the simulated breaking points of fixed and
    lqr from small starts hold the linear loop's settle prediction in both directions."""
    path = _small_starts(name, x0, tmp_path)
    ms = resolve_margin(str(path), axis, ["fixed", "lqr"], plant=None if name != "pendulum"
                        else "mujoco", steps=1500, episodes=4, target=0.5, x0_spread=0.002,
                        value_range=span)
    record, _ = run_margin(ms, progress=False)
    for c in ("fixed", "lqr"):
        # independently: B(s) = s B(1) (a gear scales the actuator's force), and rho = 1
        # where max |eig(A - s B K)| crosses 1, by brentq on the nominal model
        sc, plant = cell_scenario(ms.sweep.base, ms.meta, {axis: 1.0, "controller": c})
        _, plant3 = cell_scenario(ms.sweep.base, ms.meta, {axis: 3.0, "controller": c})
        n, m = len(sc.x0), 1
        A, B = (a[0] for a in plant.linearize(np.zeros((1, n)), np.zeros((1, m))))
        A3, B3 = (a[0] for a in plant3.linearize(np.zeros((1, n)), np.zeros((1, m))))
        np.testing.assert_allclose(B3, 3 * B, rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(A3, A, rtol=1e-6, atol=1e-12)
        K = origin_gain(sc, c)
        if c == "lqr":
            Kc, _, _ = control.dlqr(*sc.nominal_origin, *_weights(sc, n, m))
            np.testing.assert_allclose(K, Kc, rtol=1e-6)
        pred = record["linear"][c]
        assert pred["rho_nominal"] == pytest.approx(spectral_radius(A - B @ K), rel=1e-9)
        s_up = brentq(lambda s, A=A, B=B, K=K: spectral_radius(A - s * B @ K) - 1, 1.0,
                      span[1])
        assert pred["up"]["rho_one"] == pytest.approx(s_up, rel=1e-4)
        for d in ("up", "down"):
            found = record["controllers"][c][d]
            assert found["last_pass"] is not None and found["first_fail"] is not None
            assert brackets(found, pred[d]["settle"], ms.tol), (c, d, found, pred[d])
            # the stable side: a run that settles has rho < 1
            assert spectral_radius(A - found["last_pass"] * B @ K) < 1
        assert brackets(record["controllers"][c]["up"], s_up, ms.tol)  # rho steep: in


def _weights(sc, n, m):
    return resolved_weights(sc, n, m)


# ---- the command --------------------------------------------------------------------------


TINY = ["--plant", "analytic", "--steps", "80", "--episodes", "4", "--target", "0.5",
        "--no-figures"]


def test_the_command_writes_its_files_and_replays_an_episode_bit_for_bit(tmp_path, capsys):
    out = tmp_path / "mg"
    rc = main(["margin", "pendulum", "--axis", "m", "--controllers", "adaptive,fixed",
               "--range", "0.5,4", *TINY, "--out", str(out)])
    assert rc == 0
    record, arrays = read_margin(out)
    assert set(record["controllers"]) == {"adaptive", "fixed"}
    assert (out / "margin.md").read_text().startswith("# Breaking points: m on pendulum")
    assert arrays["status"].shape == (len(arrays["value"]), 4)
    value = float(arrays["value"][-1])
    who = ["adaptive", "fixed"][int(arrays["controller"][-1])]
    rc = main(["replay", str(out), "--cell", f"m={value!r}", "--controller", who, "--seed",
               "2", "--out", str(tmp_path / "rp"), "--no-figures"])
    assert rc == 0
    rec = json.loads((tmp_path / "rp" / "replay.json").read_text())
    assert rec["matches"] and rec["cell"] == {"m": value, "controller": who}
    err = capsys.readouterr().err
    rc = main(["replay", str(out), "--cell", "m=1.2345", "--controller", "fixed", "--seed",
               "0", "--out", str(tmp_path / "rp2")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "was not run at m = 1.2345" in err[0]
    assert not (tmp_path / "rp2").exists()


def test_a_push_is_searched_upwards_from_no_push(tmp_path):
    ms = resolve_margin(str(ROOT / "scenarios" / "cartpole4_push.toml"),
                        "disturbances.0.force", ["fixed"], steps=300, episodes=4,
                        target=0.5, x0_spread=0.02, value_range=(0.0, 8.0))
    assert ms.nominal == 0.0 and ms.scale and list(ms.lines()) == ["up"]
    record, evals = run_margin(ms, progress=False)
    up = record["controllers"]["fixed"]["up"]
    assert record["controllers"]["fixed"]["nominal"]["passes"]
    assert up["first_fail"] is not None and 0 < up["first_fail"] <= 8.0
    assert np.all(evals.arrays()["status"][0] == 0)  # no push: all settle


@pytest.mark.parametrize("args,says", [
    (["--axis", "controller"], "chooses rather than perturbs"),
    (["--axis", "nosuch"], "unknown axis 'nosuch'"),
    (["--axis", "m", "--target", "1.5"], "--target is a settled fraction in (0, 1)"),
    (["--axis", "m", "--target", "0.9", "--episodes", "4"], "give --episodes 35 or more"),
    (["--axis", "m", "--range", "2,1"], "--range needs finite LOW < HIGH"),
    (["--axis", "m", "--range", "2,3"], "must contain the axis's nominal value 1"),
    (["--axis", "m", "--range", "0,3"], "LOW must be > 0"),
    (["--axis", "m", "--range", "1"], "--range takes LOW,HIGH"),
    (["--axis", "noise"], "has no natural search range; give --range"),
    (["--axis", "m", "--controllers", "fixed,fixed"], "names one twice"),
    (["--axis", "m", "--controllers", "nosuch"], "nosuch"),
    (["--axis", "dof_frictionloss:cart_slide", "--plant", "mujoco"],
     "is 0 in this model: margin searches a scale of its value"),
])
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, args, says):
    out = tmp_path / "mg"
    base = ["margin", "pendulum", *TINY, "--out", str(out)]
    if "--controllers" not in args:
        base += ["--controllers", "fixed"]
    if "--target" in args:
        base = [b for i, b in enumerate(base) if b != "--target" and
                (i == 0 or base[i - 1] != "--target")]
    if "--episodes" in args:
        base = [b for i, b in enumerate(base) if b != "--episodes" and
                (i == 0 or base[i - 1] != "--episodes")]
    rc = main([*base, *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("mjfuzzy margin: error:"), err
    assert says in err[0], err
    assert not out.exists()


def test_the_range_and_target_checks_name_the_fix():
    with pytest.raises(ConfigError, match="no single nominal value"):
        resolve_margin("pendulum", "u_max", ["fixed"], plant="analytic", episodes=4,
                       target=0.5, value_range=(1.0, 10.0))


def test_the_prediction_is_the_plant_after_its_scheduled_change():
    """The paper's pendulum changes its masses at k = 20 (m 2 -> 4, M 8 -> 11): the loop
    most of the run steps is the one after, linearized by hand here with those masses."""
    ms = resolve_margin("pendulum", "m", ["fixed"], plant="mujoco", episodes=4, target=0.5,
                        value_range=(0.5, 2.0))
    lines = ms.lines()
    from mjfuzzy.studies.margin.linear import final_params, predict

    sc, plant = cell_scenario(ms.sweep.base, ms.meta, {"m": 1.0, "controller": "fixed"})
    after = final_params(sc)
    assert (after.m, after.M) == (4.0, 11.0) and (sc.params.m, sc.params.M) == (2.0, 8.0)
    plant.set_params(m=4.0, M=11.0)
    A, B = (a[0] for a in plant.linearize(np.zeros((1, 2)), np.zeros((1, 1))))
    got = predict(ms, "fixed", lines)
    assert got["rho_nominal"] == pytest.approx(
        spectral_radius(A - B @ origin_gain(sc, "fixed")), rel=1e-9)


def test_a_line_from_zero_where_everything_fails_stops():
    """Bug: the relative stop never holds at 0: a push that fails at every size halved
    towards 0 for ever (1076 evaluations down to 5e-324)."""
    tried = []
    got = walk(Line(0.0, 100.0), lambda v: tried.append(v) or False)
    assert got["last_pass"] == 0.0 and 0 < got["first_fail"] <= 1e-4
    assert len(tried) < 30
