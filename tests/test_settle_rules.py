"""The settle rule (mjfuzzy/scenario/settling.py, docs/scenario-files.md ``settle``) and
``mjfuzzy check``'s settle limits, stated by behaviour.

The documented rule: the band is ``|x(k)| <= tol * |x(0)|`` (``scale = "x0"``; 1e-3 when
x(0) = 0) or ``|x(k)| <= tol`` (``"absolute"``), ``|.|`` the max-norm or the 2-norm of
the whole state; the settle step is the first k after which x stays in the band to the
end (k .. N); the run is settled only if that is at least ``hold`` samples (N - k + 1).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from mjfuzzy.cli import main
from mjfuzzy.loop.results import Trajectory
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.nominal import with_nominal
from mjfuzzy.scenario.reader import load_scenario_file
from mjfuzzy.scenario.registry import make_plant
from mjfuzzy.scenario.settling import DEFAULT, Settle, settle_from

ROOT = Path(__file__).resolve().parent.parent
ORD = {"max": np.inf, "2": 2}


def reference(x, tol, norm, scale, hold):
    """The documented rule, written independently: (band, entered, held, settle_step)."""
    x = np.asarray(x, float)
    sizes = [np.linalg.norm(row, ORD[norm]) for row in x]
    start = np.linalg.norm(x[0], ORD[norm])
    band = tol if scale == "absolute" else (tol * start if start > 0 else 1e-3)
    last = len(x) - 1
    entered = next((k for k in range(last + 1)
                    if all(sizes[j] <= band for j in range(k, last + 1))), None)
    held = 0 if entered is None else last - entered + 1
    return band, entered, held, (entered if entered is not None and held >= hold else None)


def _metrics(x, rule):
    n = len(x) - 1
    arrays = {"x": np.asarray(x, float), "u": np.zeros((n, 1)), "e": np.zeros((n, 2))}
    return Trajectory(arrays, {"settle": rule.describe()}).metrics()


_k = np.arange(71)[:, None]
TRAJECTORIES = {
    # x1 fast and positive, x2 slow and negative: late on |x2| = 0.8 r, |x|_2 = r, the sum
    # 1.4 r, the signed sum -0.2 r, so every norm enters its band at another step
    "fast_slow": 0.95 ** _k * np.array([0.6, -0.8]) + 2.0 * 0.5 ** _k * [1.0, 0.0],
    # three entries, x1 alternating in sign against the others
    "opposite_signs": 0.93 ** _k * np.array([-0.5, 0.7, 0.3]) + 1.5 * (-0.6) ** _k * [1, 0, 0],
}
# in the band from k = 36, out again at k = 55: the last exit counts, not the first entry
TRAJECTORIES["late_excursion"] = TRAJECTORIES["fast_slow"] + np.where(_k == 55, [0.3, 0], 0)
TOL = {"x0": 0.05, "absolute": 0.1}  # bands the trajectories enter mid-run


@pytest.mark.parametrize("name,norm,scale,hold", [
    (t, n, s, h) for t, n, s, h in itertools.product(TRAJECTORIES, ("max", "2"),
                                                       ("x0", "absolute"), (1, 10))])
def test_judge_and_run_metrics_match_the_documented_rule(name, norm, scale, hold):
    """Catches a wrong norm (the 2-norm as a sum, a signed sum or without its square
    root; the max of signed entries), a band scaled by the wrong |x(0)| (per state, or
    the other norm's), the first entry taken for the last one and a held count off by
    one, in Settle.judge and in the run metrics that every result reports."""
    x = TRAJECTORIES[name]
    rule = Settle(tol=TOL[scale], norm=norm, scale=scale, hold=hold)
    band, entered, held, step = reference(x, TOL[scale], norm, scale, hold)
    got = rule.judge(x)
    assert got["band"] == pytest.approx(band, rel=1e-12)
    assert (got["entered"], got["held"], got["settle_step"]) == (entered, held, step)
    assert entered is not None and 0 < entered < len(x) - 10  # a case that means something
    m = _metrics(x, rule)
    assert (m["settle_entered"], m["settle_held"], m["settle_step"]) == (entered, held, step)
    assert m["settle_tolerance"] == pytest.approx(band, rel=1e-12)
    assert m["settle_norm"] == norm and m["settle_hold"] == hold


def test_the_trajectories_tell_the_norms_and_scales_apart():
    """Guards the test above: on ``fast_slow`` a wrong size (a sum, a signed sum, a sum of
    squares, the max of signed entries, the other norm), a band from the other norm of
    x(0) or per state, or the first entry, each give another step than the rule."""
    x = TRAJECTORIES["fast_slow"]
    wrong = {"sum": lambda v: np.sum(np.abs(v), -1), "signed": lambda v: np.abs(np.sum(v, -1)),
             "squares": lambda v: np.sum(v * v, -1), "max signed": lambda v: np.max(v, -1),
             "max": lambda v: np.max(np.abs(v), -1), "2": lambda v: np.linalg.norm(v, axis=-1)}

    def first_after(sizes, band):
        return next(k for k in range(len(sizes)) if np.all(sizes[k:] <= band))

    for scale, norm in itertools.product(("x0", "absolute"), ("max", "2")):
        right = reference(x, TOL[scale], norm, scale, 1)[1]
        for name, size in wrong.items():
            if name != norm:
                s = size(x)
                band = TOL[scale] * (s[0] if scale == "x0" else 1.0)
                assert first_after(s, band) != right, (scale, norm, name)
        if scale == "x0":
            other = wrong["2" if norm == "max" else "max"](x[0])
            assert first_after(wrong[norm](x), TOL[scale] * other) != right
    per_state = first_after(np.max(np.abs(x) / np.abs(x[0]), -1), TOL["x0"])
    assert per_state != reference(x, TOL["x0"], "max", "x0", 1)[1]
    assert reference(TRAJECTORIES["late_excursion"], TOL["x0"], "max", "x0", 1)[1] == 56


EDGES = {  # (norm, scale): tol, x(0), a sample whose size is exactly the band (in floats)
    ("max", "x0"): (0.125, [-4.0, 1.0], [0.5, -0.25]),
    ("2", "x0"): (0.125, [3.0, -4.0], [-0.375, 0.5]),
    ("max", "absolute"): (0.5, [-4.0, 1.0], [-0.25, 0.5]),
    ("2", "absolute"): (0.625, [3.0, -4.0], [0.375, -0.5]),
}


@pytest.mark.parametrize("norm,scale", list(EDGES))
@pytest.mark.parametrize("hold", [1, 10])
def test_a_state_exactly_on_the_band_edge_is_inside(norm, scale, hold):
    """Catches the band compared with < instead of the documented <=, and a hold off by
    one at its limit: entered at k = 2 with exactly ``hold`` samples settles, one sample
    fewer does not; just above the edge is outside."""
    tol, x0, edge = EDGES[norm, scale]
    x = np.array([x0, [2.0, -2.0]] + [edge] * hold)
    rule = Settle(tol=tol, norm=norm, scale=scale, hold=hold)
    got = rule.judge(x)
    assert got["band"] == reference(x, tol, norm, scale, hold)[0]
    assert (got["entered"], got["held"], got["settle_step"]) == (2, hold, 2)
    assert Settle(tol=tol, norm=norm, scale=scale, hold=hold + 1).judge(x)["settle_step"] \
        is None
    above = x.copy()
    above[-1] = np.nextafter(above[-1], 2 * above[-1])  # each entry one float further out
    out = rule.judge(above)
    assert out["entered"] is None and out["settle_step"] is None and out["held"] == 0


def test_hold_counts_samples_from_the_settle_step_to_the_end():
    """Catches held counted as N - k (not N - k + 1), ``held > hold`` for ``>=``, and the
    first entry (k = 2) taken for the last one: hold 1 settles on the last sample."""
    x = np.array([[1.0, -1.0], [0.5, 0.3], [0.01, -0.015], [0.3, 0.0]] + [[0.0, 0.015]] * 9)
    assert Settle(hold=1).judge(x[:-9])["settle_step"] is None  # the last sample is out
    last_in = np.vstack([x[:3], [[0.3, 0.0], [0.0, -0.01]]])
    assert Settle(hold=1).judge(last_in)["settle_step"] == 4
    assert Settle(hold=2).judge(last_in)["settle_step"] is None
    got = Settle(hold=9).judge(x)  # in from k = 4 to k = 12: nine samples
    assert (got["entered"], got["held"], got["settle_step"]) == (4, 9, 4)
    assert Settle(hold=10).judge(x) == {**got, "settle_step": None}


@pytest.mark.parametrize("norm", ["max", "2"])
def test_a_start_at_the_origin_gets_the_fixed_band(norm):
    """Catches a band of tol x |x(0)| = 0 at a start at rest (nothing would ever settle)
    or tol itself: the documented band is 1e-3 there, edge included."""
    x = np.array([[0.0, 0.0], [0.0, 0.002], [-1e-3, 0.0], [0.0, 1e-3]])
    got = Settle(norm=norm, hold=2).judge(x)
    assert got["band"] == 1e-3 and (got["entered"], got["settle_step"]) == (2, 2)
    assert reference(x, 0.02, norm, "x0", 2)[:2] == (1e-3, 2)


def _default_case(held):
    """x(0) = [2, -0.5]: band 0.04 by default; 0.1 with tol 0.05; 0.0412 in the 2-norm;
    0.02 absolute. k = 3 is in the 0.1 band only; from k = 4 on, ``held`` samples in the
    default band, the last one out of the 2-norm's and the absolute band."""
    return np.array([[2.0, -0.5], [0.5, -0.4], [0.2, -0.3], [0.06, -0.01]]
                    + [[0.01, 0.035]] * (held - 1) + [[0.03, -0.03]])


@pytest.mark.parametrize("rule", [DEFAULT, Settle(), settle_from({}), settle_from(None)],
                         ids=["DEFAULT", "Settle()", "empty table", "no table"])
def test_the_default_rule_by_behaviour(rule):
    """Catches any default changed (tol 0.02, norm "max", scale "x0", hold 10), in the
    dataclass or in what a file without a ``settle`` (or with an empty one) gets: every
    other value of one of them gives another settle step on these trajectories."""
    ten, nine = _default_case(10), _default_case(9)
    assert rule.judge(ten)["settle_step"] == 4 and rule.judge(nine)["settle_step"] is None
    assert _metrics(ten, rule)["settle_step"] == 4
    others = [Settle(tol=0.05), Settle(tol=0.01), Settle(norm="2"), Settle(scale="absolute"),
              Settle(hold=11), Settle(hold=9)]
    steps = [(o.judge(ten)["settle_step"], o.judge(nine)["settle_step"]) for o in others]
    assert steps == [(3, 3), (None, None), (None, None), (None, None), (None, None),
                     (4, 4)]
    for o in others:
        assert reference(ten, o.tol, o.norm, o.scale, o.hold)[3] == o.judge(ten)["settle_step"]


def test_a_run_without_settle_is_judged_by_the_default():
    """Catches a run of a file with no ``settle`` judged by another rule than the default
    (the legacy hold = 1, another tol or scale) on the real simulation path: 35 steps
    enter the 2% band at k = 29 and hold 7 samples, too few for hold 10."""
    sc = load_scenario_file(ROOT / "scenarios" / "pendulum.toml")
    assert sc.settle is None
    plant = make_plant(sc)
    tr = simulate(with_nominal(sc, plant), plant, steps=35, monitor="off")
    x, m = tr.arrays["x"], tr.metrics()
    assert len(x) == 36
    band, entered, held, step = reference(x, 0.02, "max", "x0", 10)
    assert (m["settle_entered"], m["settle_held"], m["settle_step"]) == (entered, held, step)
    assert m["settle_tolerance"] == pytest.approx(band) and m["status"] == "bounded"
    assert step is None and 0 < held < 10
    for other in [(0.02, "max", "x0", 1), (0.05, "max", "x0", 10), (0.02, "max", "absolute", 10)]:
        assert reference(x, *other)[3] is not None  # each would have called it settled


def _check(tmp_path, capsys, steps, settle):
    text = (ROOT / "scenarios" / "pendulum.toml").read_text(encoding="utf-8")
    assert "\nsteps = 300\n" in text
    text = text.replace("\nsteps = 300\n", f"\nsteps = {steps}\nsettle = {settle}\n")
    path = tmp_path / "p.toml"
    path.write_text(text, encoding="utf-8")
    rc = main(["check", str(path)])
    out = capsys.readouterr().out
    return rc, [line.strip() for line in out.splitlines()]


@pytest.mark.parametrize("extra,warned", [(0, False), (1, False), (2, True), (30, True)])
def test_check_warns_only_for_a_hold_longer_than_the_runs_samples(tmp_path, capsys, extra,
                                                                  warned):
    """Catches the limit off by one either way (a run of N steps has N + 1 samples: hold
    = N + 1 can still settle, N + 2 never can), and a warning turned into an error."""
    steps = 20
    rc, lines = _check(tmp_path, capsys, steps, f"{{ hold = {steps + extra} }}")
    assert rc == 0
    never = [s for s in lines if s.startswith("warning settle:")]
    assert bool(never) == warned, lines
    if warned:
        assert f"hold = {steps + extra} samples" in never[0]
        assert f"more than the run's {steps + 1}" in never[0]
    note = [s for s in lines if s.startswith("note    settle:")]
    assert len(note) == 1 and f"for {steps + extra} samples to the end" in note[0]


def test_a_hold_of_all_the_runs_samples_can_settle():
    """Catches check's limit and the judge disagreeing: hold = N + 1, which check allows,
    settles a run of N steps that starts inside an absolute band; N + 2 cannot."""
    x = np.full((21, 2), 0.01) * [1.0, -1.0]
    assert Settle(tol=0.02, scale="absolute", hold=21).judge(x)["settle_step"] == 0
    assert Settle(tol=0.02, scale="absolute", hold=22).judge(x)["settle_step"] is None


def test_check_states_the_default_band(tmp_path, capsys):
    """Catches check describing another band than the run uses: x(0) = [0.3, 0] gives
    |x|_max <= 0.006 (2% of |x0|) held 10 samples; a file's own rule is shown as given."""
    rc, lines = _check(tmp_path, capsys, 50, "{}")
    assert rc == 0
    assert "note    settle: settled once |x|_max <= 0.006 (0.02 x |x0|) for 10 samples to " \
           "the end" in lines
    rc, lines = _check(tmp_path, capsys, 50, '{ tol = 0.5, norm = "2", scale = "absolute" }')
    assert "note    settle: settled once |x|_2 <= 0.5 (absolute) for 10 samples to the end" \
        in lines
