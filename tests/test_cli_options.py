"""Every run option changes the saved result the way its help says (checked on the saved
arrays against a hand computation or the option's own definition)."""

from __future__ import annotations

import json
from pathlib import Path

import dm_control
import numpy as np
import pytest

from mjfuzzy.cli import main

DMC_CARTPOLE = Path(dm_control.__file__).parent / "suite" / "cartpole.xml"


def run(tmp_path, name, *args):
    out = tmp_path / name
    assert main(["run", *args, "--no-figures", "--out", str(out)]) == 0
    z = np.load(out / "trajectory.npz")
    return {k: z[k] for k in z.files}, json.loads((out / "summary.json").read_text())


def test_noise_and_seed(tmp_path):
    a, sa = run(tmp_path, "a", "pendulum", "--steps", "100", "--noise", "0.01", "--seed", "3")
    b, _ = run(tmp_path, "b", "pendulum", "--steps", "100", "--noise", "0.01", "--seed", "3")
    c, _ = run(tmp_path, "c", "pendulum", "--steps", "100", "--noise", "0.01", "--seed", "4")
    quiet, _ = run(tmp_path, "q", "pendulum", "--steps", "100")
    assert 0.008 < np.std(a["y"] - a["x"]) < 0.012  # std 0.01 on every state
    assert np.array_equal(quiet["y"], quiet["x"])
    np.testing.assert_array_equal(a["y"], b["y"])  # the same seed, the same draws
    assert not np.allclose(a["y"] - a["x"], c["y"] - c["x"])
    assert sa["config"]["noise_std"] == 0.01 and sa["config"]["seed"] == 3


def test_u_max_saturates_the_command(tmp_path):
    free, _ = run(tmp_path, "free", "pendulum", "--steps", "100")
    lim, s = run(tmp_path, "lim", "pendulum", "--steps", "100", "--u-max", "150")
    assert np.abs(free["u"]).max() > 150  # the paper's law asks for more
    assert np.abs(lim["u"]).max() == 150.0  # and is clipped to exactly the limit
    assert s["config"]["u_max"] == 150.0


def test_no_schedule_keeps_the_initial_masses(tmp_path):
    _, with_change = run(tmp_path, "a", "pendulum", "--steps", "60")
    z, s = run(tmp_path, "b", "pendulum", "--steps", "60", "--no-schedule")
    assert [e["k"] for e in with_change["events"] if e["kind"] == "params_changed"] == [20]
    assert not [e for e in s["events"] if e["kind"] == "params_changed"]
    assert s["config"]["schedule"] == {}
    # the monitor's true models stay those of m = 2, M = 8 throughout
    np.testing.assert_array_equal(z["B_true"][0], z["B_true"][-1])


def test_init_analytic_is_the_jacobian_of_eq_28_by_hand(tmp_path):
    z, s = run(tmp_path, "a", "pendulum", "--steps", "5", "--init", "analytic")
    # at x = 0, u = 0: x2' = (g x1 - a u) / (l (4/3 - a m)), a = 1 / (m + M), Euler at Te
    m, M, half, g, te = 2.0, 8.0, 0.5, 9.8, 0.01  # half = l, the half length
    a = 1.0 / (m + M)
    den = half * (4.0 / 3.0 - a * m)
    np.testing.assert_allclose(z["A_hat"][0, 0], [[1.0, te], [te * g / den, 1.0]], rtol=1e-9)
    np.testing.assert_allclose(z["B_hat"][0, 0], [[0.0], [-te * a / den]], rtol=1e-9)
    assert s["config"]["init"] == "analytic"
    paper, _ = run(tmp_path, "p", "pendulum", "--steps", "5", "--init", "paper")
    np.testing.assert_array_equal(paper["A_hat"][0, 0], [[1.0, 0.01], [0.1709, 1.0]])


def test_init_plant_starts_from_the_mujoco_models_own_jacobians(tmp_path):
    z, s = run(tmp_path, "a", "pendulum", "--plant", "mujoco", "--steps", "5", "--init",
               "plant")
    m, M, half, g, te = 2.0, 8.0, 0.5, 9.8, 0.01  # half = l, the half length
    a = 1.0 / (m + M)
    den = half * (4.0 / 3.0 - a * m)
    # the RK4 Te-step of the same ODE: Euler's A21 = Te g/den plus O(Te^2) terms
    A21 = z["A_hat"][0, 0, 1, 0]
    assert A21 == pytest.approx(te * g / den, rel=0.02) and A21 != te * g / den
    assert z["A_hat"][0, 0, 0, 0] == pytest.approx(1.0 + te**2 * g / den / 2, rel=1e-3)
    assert s["config"]["init"] == "plant"


def test_te_substeps_and_integrator_of_your_own_mjcf(tmp_path):
    common = ["pendulum", "--plant", "mjcf", "--mjcf", str(DMC_CARTPOLE), "--joints",
              "hinge_1", "--actuators", "slide", "--no-schedule", "--x0", "0.02,0",
              "--steps", "40"]
    base, s0 = run(tmp_path, "base", *common)
    slow, s1 = run(tmp_path, "slow", *common, "--te", "0.02")
    euler, s2 = run(tmp_path, "euler", *common, "--integrator", "Euler")
    assert s0["config"]["plant"]["substeps"] == 1  # dm_control's timestep is 0.01 s
    assert s1["config"]["plant"]["substeps"] == 2 and s1["config"]["dt"] == 0.02
    np.testing.assert_allclose(np.diff(slow["t"]), 0.02)
    assert s0["config"]["plant"]["integrator"] == "mjINT_RK4"
    assert s2["config"]["plant"]["integrator"] == "mjINT_EULER"
    assert not np.allclose(base["x"], euler["x"])  # another integrator, another trajectory
    # the same model, the same first command (same x0, same local models to O(Te^2))
    assert base["u"][0, 0] == pytest.approx(euler["u"][0, 0], rel=0.05)


def test_a_plant_spec_file_runs(tmp_path):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"xml": str(DMC_CARTPOLE), "joints": ["hinge_1"],
                                "actuators": ["slide"], "masses": {"m": "pole_1", "M": "cart"}}))
    z, s = run(tmp_path, "a", "pendulum", "--plant", "mjcf", "--plant-spec", str(spec),
               "--x0", "0.02,0", "--steps", "60")
    assert s["config"]["plant"]["name"].startswith("mjcf:")
    assert s["config"]["params"]["m"]["value"] == pytest.approx(0.1)  # the model's own mass
    assert [e["k"] for e in s["events"] if e["kind"] == "params_changed"] == [20]
    assert np.abs(z["u_applied"]).max() <= 1.0  # dm_control's ctrlrange


def test_asymmetric_limits_and_the_models_own_ctrlrange(tmp_path):
    z, s = run(tmp_path, "a", "pendulum", "--steps", "100", "--u-limits=-150:120")
    assert z["u"].min() == -150.0 and z["u"].max() == 120.0  # both limits reached, exactly
    assert s["config"]["u_limits"] == [[-150.0, 120.0]]
    # a looser --u-max does not lift an MJCF actuator's own ctrlrange (+-1 here)
    z, s = run(tmp_path, "b", "pendulum", "--plant", "mjcf", "--mjcf", str(DMC_CARTPOLE),
               "--joints", "hinge_1", "--actuators", "slide", "--no-schedule", "--x0",
               "0.02,0", "--steps", "40", "--u-max", "5")
    assert np.abs(z["u"]).max() == 1.0 and np.array_equal(z["u"], z["u_applied"])
    for bad, msg in ((["--u-limits", "1:-1"], "LO < HI"), (["--u-limits", "x"], "LO:HI"),
                     (["--u-limits=-1:1", "--u-max", "2"], "not both"),
                     (["--u-limits=-1:1,-2:2"], "each of the 1 input")):
        assert main(["run", "pendulum", *bad, "--out", str(tmp_path / "no")]) == 2, msg
    assert not (tmp_path / "no").exists()


def test_strict_exits_3_unless_the_run_settled(tmp_path):
    assert main(["run", "pendulum", "--steps", "100", "--strict", "--no-figures", "--out",
                 str(tmp_path / "p")]) == 0
    assert main(["run", "arm", "--steps", "100", "--strict", "--no-figures", "--out",
                 str(tmp_path / "a")]) == 3  # bounded, never settles: still saved
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["metrics"]["status"] == "bounded"
    assert main(["run", "arm", "--steps", "100", "--no-figures", "--out",
                 str(tmp_path / "b")]) == 0  # any finished run exits 0 without --strict
