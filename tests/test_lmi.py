"""LMI certificates and design (ts/lmi.py, loop/certificates.py, --certify, --design lmi)
and the affine T-S model (ts/affine.py, --model affine)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mjfuzzy.cli import main
from mjfuzzy.loop.certificates import certified_steps, certify_run, lmi_summary
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.ts import lmi
from mjfuzzy.ts.affine import affine_gain, offset_inputs, predict_offsets, update_offsets
from mjfuzzy.ts.estimator import predict_next_state, update_consequents
from mjfuzzy.ts.lmi import certify, closed_loop_pairs, design_gains


def two_rules(a1, a2):
    """Two scalar-input rules with K = 0: G_ij = A_i."""
    A = np.stack([a1, a2]).astype(float)
    return A, np.zeros((2, A.shape[1], 1)), np.zeros((2, 1, A.shape[1]))


def test_certificate_of_a_stable_loop_and_its_re_check():
    # both rules contract in the same norm: V = x'x works with rho = max ||A_i||
    a1 = np.array([[0.5, 0.2], [0.0, 0.6]])
    a2 = np.array([[0.4, -0.1], [0.1, 0.5]])
    A, B, K = two_rules(a1, a2)
    c = certify(A, B, K)
    assert c.feasible is True and c.solver in lmi.SOLVERS
    # the certified rate can be no better than the slowest mode and no worse than the
    # common norm bound (V = x'x gives max_i ||G||_2 for every G of the LMIs)
    slowest = max(np.abs(np.linalg.eigvals(G)).max() for G in closed_loop_pairs(A, B, K))
    bound = max(np.linalg.norm(G, 2) for G in closed_loop_pairs(A, B, K))
    assert slowest - 1e-9 <= c.rate <= bound + 2e-3
    # P itself, re-checked here: P > 0 and rho^2 P - G'PG >= 0 for every G
    assert np.linalg.eigvalsh(c.P)[0] > 0
    for G in closed_loop_pairs(A, B, K):
        S = c.rate**2 * c.P - G.T @ c.P @ G
        assert np.linalg.eigvalsh((S + S.T) / 2)[0] > -1e-7 * np.linalg.norm(c.P, 2)
    assert c.margin > 0


def test_certificate_refuses_an_unstable_loop():
    A, B, K = two_rules(np.array([[1.1, 0.0], [0.0, 0.5]]), np.eye(2) * 0.5)
    c = certify(A, B, K)
    assert c.feasible is False and c.rate is None and c.status == "infeasible"


def test_certificate_refuses_stable_modes_without_a_common_lyapunov_function():
    # each mode is stable (eigenvalues 0.5) but they share no quadratic V: the product
    # of the two has spectral radius > 1, so the switched system itself is unstable
    a1 = np.array([[0.5, 2.0], [0.0, 0.5]])
    a2 = np.array([[0.5, 0.0], [2.0, 0.5]])
    assert np.abs(np.linalg.eigvals(a1 @ a2)).max() > 1
    A, B, K = two_rules(a1, a2)
    assert certify(A, B, K).feasible is False
    # with only rule 1 active there is nothing to switch between
    assert certify(A, B, K, active=np.array([True, False])).feasible is True


def test_lmi_designed_gains_satisfy_their_own_lmis():
    sc = get_scenario("arm")
    K, ok, status = design_gains(sc.A0, sc.B0, rate=0.95)
    assert ok, status
    c = certify(sc.A0, sc.B0, K)
    assert c.feasible and c.rate <= 0.95 + 2e-3
    # the disk version: each rule's own loop has its poles in the disk |z - 0.5| <= 0.45
    K2, ok2, _ = design_gains(sc.A0, sc.B0, disk=(0.5, 0.45))
    assert ok2
    for i in range(2):
        eig = np.linalg.eigvals(sc.A0[i] - sc.B0[i] @ K2[i])
        assert np.all(np.abs(eig - 0.5) <= 0.45 + 1e-6)


def test_solver_failures_are_events_not_crashes(monkeypatch):
    tr = simulate(get_scenario("pendulum"), steps=30)
    monkeypatch.setattr(lmi, "_solve", lambda problem, solvers: (None, "boom"))
    events = []
    a = certify_run(tr, 10, events=events)
    assert (a["lmi_feasible"] == -1).all()
    assert [e["kind"] for e in events].count("lmi_failed") >= a["lmi_k"].size
    K, ok, status = design_gains(tr.A_hat[0], tr.B_hat[0])
    assert not ok and status == "boom"


def test_certify_run_steps_arrays_and_summary():
    sc = get_scenario("pendulum")
    tr = simulate(sc, steps=60)
    assert certified_steps(60, 25, [20]).tolist() == [0, 20, 25, 50]
    a = certify_run(tr, 25)
    assert a["lmi_k"].tolist() == [0, 20, 25, 50]
    for j, k in enumerate(a["lmi_k"]):  # each entry is the certificate of that step
        c = certify(tr.A_hat[k], tr.B_hat[k], tr.K[k], tr.alpha[k] > 1e-6)
        assert a["lmi_feasible"][j] == int(c.feasible)
    tr.arrays.update(a)
    s = lmi_summary(tr.arrays)
    cond22 = tr.sum_rho[a["lmi_k"]] < 1
    assert s["certified_but_eq22_fails"] == a["lmi_k"][(a["lmi_feasible"] == 1) & ~cond22].tolist()
    assert tr.metrics()["lmi"] == s


def test_cli_certify_and_design_lmi(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "pendulum", "--design", "lmi", "--lmi-every", "40", "--certify", "50",
                 "--steps", "120", "--no-figures", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    z = np.load(out / "trajectory.npz")
    assert s["config"]["design"]["kind"] == "lmi" and s["config"]["design"]["every"] == 40
    # designs at k = 0, 20 (the mass change), 60 and 100
    assert s["config"]["design"]["designs"] == 4
    assert s["metrics"]["lmi"]["steps"] == z["lmi_k"].tolist() == [0, 20, 50, 100]
    K = z["K"]
    assert np.array_equal(K[21], K[59]) and not np.array_equal(K[19], K[20])
    assert s["metrics"]["outcome"] == "settled"
    assert main(["run", "pendulum", "--design", "lmi", "--engine", "numba"]) == 2


# ---------------------------------------------------------------- affine T-S


def test_offset_inputs_by_hand():
    B = np.array([[[0.0], [2.0]]])  # n = 2, m = 1
    u0, res = offset_inputs(B, np.array([[0.0, -1.0]]))
    assert u0[0, 0] == pytest.approx(0.5) and res[0] == pytest.approx(0.0, abs=1e-15)
    u0, res = offset_inputs(B, np.array([[3.0, -1.0]]))  # 3 in the first row: unreachable
    assert u0[0, 0] == pytest.approx(0.5) and res[0] == pytest.approx(3.0)


def test_affine_estimator_recovers_the_offsets_of_a_ts_plant():
    rng = np.random.default_rng(0)
    A = np.array([[[1.0, 0.01], [0.2, 0.98]], [[1.0, 0.01], [-0.1, 0.97]]])
    B = np.array([[[0.0], [0.01]], [[0.0], [0.02]]])
    d = np.array([[0.001, -0.05], [-0.002, 0.03]])
    Ah, Bh, dh = A.copy(), B.copy(), np.zeros_like(d)
    x = np.array([0.1, 0.0])
    for _ in range(4000):
        w = rng.uniform(0, 1)
        alpha = np.array([w, 1 - w])
        u = rng.normal(size=1)
        x_next = np.einsum("i,ijk,k->j", alpha, A, x) + np.einsum("i,ijk,k->j", alpha, B, u) \
            + alpha @ d
        xh = predict_next_state(alpha, Ah, Bh, x, u) + predict_offsets(alpha, dh)
        e = xh - x_next
        eps, _ = affine_gain(1.0, alpha, x, u)
        Ah, Bh = update_consequents(Ah, Bh, eps, alpha, e, x, u)
        dh = update_offsets(dh, eps, alpha, e)
        x = np.clip(x_next, -1, 1) * 0.5 + rng.normal(scale=0.05, size=2)
    np.testing.assert_allclose(dh, d, atol=2e-3)


@pytest.mark.parametrize("kind", ["analytic", "mujoco"])
def test_the_arm_settles_with_the_affine_model(kind):
    sc = get_scenario("arm")
    linear = simulate(sc, make_plant(sc, kind)).metrics()
    affine = simulate(sc.replace(model="affine"), make_plant(sc, kind))
    m = affine.metrics()
    assert linear["outcome"] == "not settled"  # the paper's law: the gravity limit cycle
    assert m["outcome"] == "settled" and m["final_norm_x"] < 1e-12
    assert m["settle_step"] <= (70 if kind == "analytic" else 120)  # 54 and 97 measured
    # the learned offsets hold the arm: rule 1's u0 is the gravity torque G(0) of the
    # masses in force at the end (m1 = m2 = 1.5 kg from k = 30)
    from mjfuzzy.plants.arm import arm_terms

    _, bias = arm_terms(np.zeros(2), np.zeros(2), type(sc.params)(m1=1.5, m2=1.5))
    u0, res = offset_inputs(affine.B_hat[-1], affine.d_hat[-1])
    np.testing.assert_allclose(u0[0], bias, rtol=0.05)
    assert res[0] < 1e-6


@pytest.mark.slow
def test_beyond_regenerates_docs_beyond_md(regenerate):
    """docs/beyond.md (which the README quotes) is what `mjfuzzy beyond` publishes now, on
    the pinned floating-point path it was generated on, even with the arm's initial
    estimates moved by one ulp (which moves the LMI design's first input by about a factor
    of 2: published as an order of magnitude). One run does both: a change of the code
    that moves what the page publishes moves it in the perturbed run as in the plain one
    (they differ by one ulp), and the plain run would take another minute of the suite."""
    from conftest import assert_same_page

    fresh, committed, out = regenerate("beyond", "beyond.md", perturbed=True)
    assert_same_page(fresh, committed, "docs/beyond.md", "mjfuzzy beyond")
    # the exact figures behind the page's orders of magnitude, in beyond.json beside it
    import json

    from mjfuzzy.studies.pages import magnitude

    exact = json.loads((out / "beyond.json").read_text())
    for line in fresh.splitlines():
        if line.startswith(("| pendulum |", "| arm |")) and line.count("|") == 8 \
                and "~10^" in line:
            cells = [c.strip() for c in line.strip("|").split("|")]
            run = exact[f"{cells[0]}/{cells[1]}/linear/lmi"]
            assert cells[5] == magnitude(run["max_abs_u"]), line
            assert (run["outcome"] == "settled") == cells[4].startswith("settles"), line
