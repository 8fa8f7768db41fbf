"""Fair comparisons in a sweep: the nominal cell as the reference (added where the grid
lacks it, controllers failing there flagged), one significance rule, the sweep checked
whole before any cell runs, and the report's per-controller numbers.

References: the Clopper-Pearson interval from beta quantiles (not scipy's binomtest),
the exact McNemar p-value summed by hand from the binomial pmf, the stored per-episode
arrays re-reduced.
"""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from mjfuzzy.studies.sweep.report import open_sweep
from mjfuzzy.studies.sweep.stats import (
    exact_conditional_interval,
    mcnemar_exact,
    min_discordant,
    seeds_needed,
)

ROBOTS = Path(__file__).parent / "robots"


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "mjfuzzy", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def _p_by_hand(b: int, c: int) -> float:
    """Two-sided exact McNemar: twice the smaller binomial(b + c, 1/2) tail, at most 1."""
    N = b + c
    if N == 0:
        return 1.0
    tail = sum(math.comb(N, k) for k in range(min(b, c) + 1)) / 2 ** N
    return min(1.0, 2 * tail)


@pytest.mark.parametrize("n", range(1, 11))
def test_the_interval_excludes_zero_exactly_where_the_test_rejects(n):
    # Every paired table with n pairs. Catches: a mark from one test and an interval
    # from another (Newcombe's excludes 0 at 4 of 4 one way, where p = 0.125), the
    # Clopper-Pearson ends swapped, the interval not scaled by the discordant share.
    for b, c in itertools.product(range(n + 1), repeat=2):
        if b + c > n:
            continue
        p = mcnemar_exact(b, c)
        assert p == pytest.approx(_p_by_hand(b, c), abs=1e-12)
        lo, hi = exact_conditional_interval(b, c, n)
        assert lo <= (c - b) / n <= hi
        assert (lo > 0 or hi < 0) == (p < 0.05), (b, c, n, lo, hi, p)
        N = b + c
        if N:  # Clopper-Pearson from beta quantiles, mapped to the difference
            cl = 0.0 if c == 0 else stats.beta.ppf(0.025, c, N - c + 1)
            cu = 1.0 if c == N else stats.beta.ppf(0.975, c + 1, N - c)
            np.testing.assert_allclose([lo, hi], [N / n * (2 * cl - 1), N / n * (2 * cu - 1)],
                                       atol=1e-9)


def test_the_fewest_discordant_pairs_and_the_seeds_an_observed_split_needs():
    # catches: an off-by-one in the smallest N, a search that returns a count that
    # does not reach significance (or one that is not the smallest)
    assert min_discordant(0.05) == 6
    assert _p_by_hand(0, 6) < 0.05 <= _p_by_hand(0, 5)
    assert seeds_needed(4, 0, 4) == 6
    assert seeds_needed(2, 2, 8) is None  # no difference seen: no number of seeds
    need = seeds_needed(5, 1, 32)
    assert mcnemar_exact(round(5 * need / 32), round(need / 32)) < 0.05
    assert mcnemar_exact(round(5 * (need - 1) / 32), round((need - 1) / 32)) >= 0.05


@pytest.fixture(scope="module")
def friction_sweep(tmp_path_factory):
    """A 2-link arm with frictionloss, its `init` file, a sweep whose mass axis lacks the
    nominal value, adaptive against fixed on 4 seeds."""
    folder = tmp_path_factory.mktemp("friction")
    r = _cli("init", ROBOTS / "arm2_friction.xml", "--out", "arm.toml", cwd=folder)
    assert r.returncode == 0, r.stderr
    (folder / "sweep.toml").write_text(
        'name = "friction"\nscenario = "arm.toml"\nsteps = 400\nseeds = 4\n'
        'x0_spread = 0.02\n[axes]\n"body_mass:l2" = { scale = [2.0] }\n'
        'controller = ["adaptive", "fixed"]\n')
    r = _cli("sweep", "sweep.toml", "--out", "out", cwd=folder)
    assert r.returncode == 0, r.stderr
    return folder, r


def test_a_grid_without_its_nominal_cell_gets_one_and_says_so(friction_sweep):
    # catches: a reference cell that is not there, or added silently
    folder, r = friction_sweep
    ds = open_sweep(folder / "out")
    assert list(ds["body_mass:l2"].values) == [1.0, 2.0]
    spec = json.loads(ds.attrs["spec"])
    assert spec["nominal"]["body_mass:l2"] == 1.0 and spec["nominal_added"]
    assert "lacks its nominal value 1" in r.stderr
    report = (folder / "out" / "report.md").read_text()
    assert "The grid lacked it: the sweep added `body_mass:l2` = 1" in report


def test_a_baseline_failing_with_no_mismatch_is_flagged(friction_sweep):
    # Frictionloss the linear law cannot break: fixed never settles at the nominal
    # masses, adaptive does (its estimates raise the gains). Catches: the flag missing
    # from the report or stderr, or raised on the controller that settles.
    folder, r = friction_sweep
    ds = open_sweep(folder / "out")
    status = ds["status"].sel({"body_mass:l2": 1.0})
    fixed = status.sel(controller="fixed").values
    adaptive = status.sel(controller="adaptive").values
    assert np.all(fixed != 0) and np.all(adaptive == 0)  # the premise, from the store
    report = (folder / "out" / "report.md").read_text()
    assert "**fixed fails without any mismatch: its comparisons measure something else**" \
        in report
    assert "adaptive fails without" not in report
    assert "fixed fails without any mismatch" in r.stderr
    assert "adaptive fails without" not in r.stderr


def test_the_report_marks_no_cell_four_seeds_cannot_make_significant(friction_sweep):
    # 4 of 4 pairs discordant one way: p = 0.125. Catches: the old star from Newcombe's
    # interval beside p = 0.125, and a report silent on the seeds it would need.
    folder, _ = friction_sweep
    ds = open_sweep(folder / "out")
    report = (folder / "out" / "report.md").read_text()
    assert "With 4 seeds no cell can reach p < 0.05" in report
    p = ds["paired_p_value"].values
    lo, hi = ds["paired_ci_low"].values, ds["paired_ci_high"].values
    done = np.isfinite(p)
    assert np.array_equal((lo > 0) | (hi < 0), p < 0.05, equal_nan=False) or \
        np.array_equal(((lo > 0) | (hi < 0))[done], (p < 0.05)[done])
    # the stored interval is the test's own, re-derived from the stored statuses
    for mass in ds["body_mass:l2"].values:
        ref = ds["status"].sel({"body_mass:l2": mass, "controller": "adaptive"}).values == 0
        got = ds["status"].sel({"body_mass:l2": mass, "controller": "fixed"}).values == 0
        b, c, n = int(np.sum(ref & ~got)), int(np.sum(~ref & got)), ref.size
        N = b + c
        cl = 0.0 if c == 0 else stats.beta.ppf(0.025, c, N - c + 1)
        cu = 1.0 if c == N else stats.beta.ppf(0.975, c + 1, N - c)
        cell = ds.sel({"body_mass:l2": mass, "controller": "fixed"})
        np.testing.assert_allclose([float(cell["paired_ci_low"]), float(cell["paired_ci_high"])],
                                   [N / n * (2 * cl - 1), N / n * (2 * cu - 1)], atol=1e-9)
        assert float(cell["paired_p_value"]) == pytest.approx(_p_by_hand(b, c), abs=1e-12)
    rows = [line for line in report.splitlines() if line.startswith("| 1 | fixed")]
    assert rows and all(" *" not in row for row in rows)
    assert "0.125" in rows[-1] and "(too few)" in rows[-1]


def test_the_nominal_table_reports_iae_and_effort_re_derived(friction_sweep):
    # catches: IAE/effort columns missing, or medians of the wrong cell
    folder, _ = friction_sweep
    ds = open_sweep(folder / "out")
    report = (folder / "out" / "report.md").read_text()
    head = report.index("## The nominal cell")
    table = report[head:report.index("## The controllers")]
    assert "median IAE | median effort" in table
    for name in ("adaptive", "fixed"):
        at = {"body_mass:l2": 1.0, "controller": name}
        iae = float(np.median(ds["iae"].sel(at).values))
        effort = float(np.median(ds["effort"].sel(at).values))
        row = next(line for line in table.splitlines() if line.startswith(f"| {name} |"))
        assert f"| {iae:.3g} | {effort:.3g} |" in row


def test_the_figures_include_time_responses_and_are_not_blank(friction_sweep):
    # catches: a figure written empty, or the time responses left out
    import matplotlib.image as mpimg

    folder, _ = friction_sweep
    for name in ("time_response.png", "paired_settled_diff.png", "line_body_mass_l2.png"):
        img = mpimg.imread(folder / "out" / name)
        assert img[..., :3].std() > 0.05, name


def test_the_lqr_baseline_states_its_weights(friction_sweep):
    # catches: a report with an lqr row that does not say which Q and R it used
    folder = friction_sweep[0]
    (folder / "lqr.toml").write_text(
        'name = "lqr"\nscenario = "arm.toml"\nsteps = 30\nseeds = 1\n'
        '[axes]\ncontroller = ["adaptive", "lqr"]\n')
    r = _cli("sweep", "lqr.toml", "--out", "lqr_out", cwd=folder)
    assert r.returncode == 0, r.stderr
    report = (folder / "lqr_out" / "report.md").read_text()
    assert "* **lqr**" in report and "Q = diag(" in report and "Bryson's rule" in report


def test_a_sweep_with_one_cell_that_cannot_run_is_refused_before_any_runs(tmp_path):
    # A user's controller whose reset() refuses: its cells would fail after the
    # adaptive ones were stored. Catches: a sweep checked cell by cell as it runs, a
    # message that does not name the file key, a folder created before the refusal.
    (tmp_path / "refuse.py").write_text(
        "class Refuses:\n    def reset(self, context):\n"
        "        raise ValueError('needs a model with two inputs')\n"
        "    def act(self, k, episodes, y):\n        return 0 * y[:, :1]\n")
    (tmp_path / "sweep.toml").write_text(
        'scenario = "dmc_pendulum"\nsteps = 20\nseeds = 1\n[axes]\n'
        'm = { scale = [1.0, 2.0] }\n'
        'controller = ["adaptive", "python:refuse.py:Refuses"]\n')
    r = _cli("sweep", "sweep.toml", "--out", "out", "--allow-python", cwd=tmp_path)
    assert r.returncode != 0
    lines = [line for line in r.stderr.strip().splitlines() if "error" in line]
    assert len(lines) == 1, r.stderr
    assert "cannot run" in lines[0] and "reset() failed" in lines[0]
    assert "[axes] controller = 'python:refuse.py:Refuses'" in lines[0]
    assert "[axes] m" not in lines[0]
    assert not (tmp_path / "out").exists()


def test_a_value_at_the_plants_own_limit_is_the_nominal_input_limit():
    # Gymnasium's pendulum: ctrlrange +-3, no u_max of its own; u_max = 3 clips nothing
    # the model does not already clip. Catches: inf added as a second nominal cell (the
    # limits compared as numbers, not as what the command is clipped to).
    from mjfuzzy.studies.sweep.spec import resolve

    spec = resolve(Path(__file__).parent.parent / "sweeps" / "gym_pendulum_mismatch.toml")
    assert spec.nominal["u_max"] == 3.0 and spec.added == ()
    assert spec.nominal["m"] == 1.0 and spec.nominal["controller"] == "any"


def test_each_cells_lqr_weighs_the_input_by_that_cells_limit():
    # catches: R fixed on the base's limit (+-3) in a cell whose limit is 0.5
    from mjfuzzy.studies.sweep.cell import build_cell
    from mjfuzzy.studies.sweep.run import axes_meta
    from mjfuzzy.studies.sweep.spec import resolve

    spec = resolve(Path(__file__).parent.parent / "sweeps" / "gym_pendulum_mismatch.toml")
    for u_max, want in ((0.5, 4.0), (3.0, 1 / 9)):
        episodes, _ = build_cell(spec.base, axes_meta(spec),
                                 {"m": 1.0, "u_max": u_max, "controller": "lqr"})
        np.testing.assert_allclose([np.asarray(e.lqr_R).item() for e in episodes], want,
                                   rtol=1e-12)
        np.testing.assert_allclose(np.asarray(episodes[0].lqr_Q), np.eye(4) / 0.2 ** 2)


def test_lqr_cells_of_an_older_store_rerun_and_the_others_resume():
    # The key of 0.6 was the SHA-256 of {"base", "cell"}; an LQR cell's results changed
    # with its weights (Bryson's rule), so its key must change, the others' must not.
    # Catches: identity-weight LQR cells kept as done, or every cell recomputed.
    import hashlib

    from mjfuzzy.studies.sweep.spec import _keyed, cell_key

    base = {"scenario": "pendulum", "plant": "analytic", "steps": 10, "seeds": 1,
            "controller": "adaptive"}

    def old(values):
        text = json.dumps({"base": _keyed(base), "cell": values}, sort_keys=True, default=str)
        return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big") >> 1 | 1
    for name in ("adaptive", "fixed", "oracle"):
        assert cell_key(base, {"controller": name}) == old({"controller": name})
    assert cell_key(base, {"controller": "lqr"}) != old({"controller": "lqr"})
    # 0.7.0's LQR key ("lqr_weights": "bryson") changes too: the affine LQR changed
    text = json.dumps({"base": _keyed(base), "cell": {"controller": "lqr"},
                       "lqr_weights": "bryson"}, sort_keys=True, default=str)
    v070 = int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big") >> 1 | 1
    assert cell_key(base, {"controller": "lqr"}) != v070
    lqr_base = {**base, "controller": "lqr"}
    assert cell_key(lqr_base, {"m": 1.0}) != \
        int.from_bytes(hashlib.sha256(json.dumps({"base": _keyed(lqr_base), "cell": {"m": 1.0}},
                                                 sort_keys=True, default=str).encode()
                                      ).digest()[:8], "big") >> 1 | 1
