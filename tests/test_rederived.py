"""A run's saved arrays re-derived, step by step, from the paper's equations.

Each step of a saved trajectory must follow from the step before with nothing but the
equations: alpha(k) from the *measured* state y(k) (eq. 5), K_i(k) placed from the
estimates of step k (eq. 7), u(k) = -sum alpha_i K_i y(k) saturated (eq. 8), the plant's
x(k+1) from x(k) and the input it received under the parameters in force at k, x_hat and e
(eq. 12), and the gradient step (eqs. 13-15) on y(k) and the commanded u(k). Run with
measurement noise, an actuator limit, a delayed input and a parameter change, so that y
and x, commanded and applied input, and the two sides of the change all differ.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.ts.placement import PolePlacer

CASES = {
    "pendulum": dict(noise_std=2e-3, u_max=60.0, delay=0, x0=(0.3, 0.0), seed=4),
    # an input delay of 2 periods makes the pendulum diverge at k = 7: re-derived up to there
    "pendulum, delay 2": dict(noise_std=1e-3, u_max=None, delay=2, x0=(0.05, 0.0), seed=1),
    "arm": dict(noise_std=1e-3, u_max=(400.0, 150.0), delay=0, x0=(0.1, -0.1, 0.0, 0.0),
                seed=2),
}


def params_at(sc, k):
    p = sc.params
    for step, change in sorted(sc.schedule.items()):
        if step <= k:
            p = dataclasses.replace(p, **change)
    return p


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_step_follows_from_the_equations(case):
    opts = CASES[case]
    name = case.split(",")[0]
    sc = get_scenario(name).replace(steps=60, **opts)
    tr = simulate(sc, steps=60)
    if opts["delay"]:
        assert tr.status == "diverged" and tr.n_steps == 7
    else:
        assert tr.status == "ok" and tr.n_steps == 60
    plant = make_plant(sc)  # a second plant object, only for its transition map
    placer = PolePlacer(sc.poles, plant.n_inputs)
    x, y, u, ua = tr.x, tr.y, tr.u, tr.u_applied
    d = opts["delay"]
    lim = np.inf if opts["u_max"] is None else np.asarray(opts["u_max"], float)
    # noise on: y differs from x, by about the noise's size
    assert 0.3 * opts["noise_std"] < np.std(y - x) < 3 * opts["noise_std"]
    if d:
        assert np.any(ua[d:] != u[d:])  # the delayed input differs from the command
    for k in range(tr.n_steps):
        alpha, _ = sc.rules.alpha(y[k])
        np.testing.assert_allclose(tr.alpha[k], alpha, rtol=1e-12, atol=1e-15)
        K, ok = placer.gains(tr.A_hat[k], tr.B_hat[k])
        np.testing.assert_array_equal(tr.placed[k], ok)
        K = np.where(ok[:, None, None], K, tr.K[k - 1] if k else K)  # a failure keeps K(k-1)
        np.testing.assert_allclose(tr.K[k], K, rtol=1e-9, atol=1e-9 * np.abs(K).max())
        cmd = -np.einsum("i,imn,n->m", alpha, tr.K[k], y[k])
        np.testing.assert_allclose(u[k], np.clip(cmd, -lim, lim), rtol=1e-10, atol=1e-12)
        np.testing.assert_array_equal(ua[k], u[k - d] if k >= d else np.zeros_like(u[k]))
        x_next = plant.transition(x[k], ua[k], params_at(sc, k), sc.dt)
        np.testing.assert_allclose(x[k + 1], x_next, rtol=1e-12, atol=1e-14)
        x_hat = np.einsum("i,ijl,l->j", alpha, tr.A_hat[k], y[k]) \
            + np.einsum("i,ijl,l->j", alpha, tr.B_hat[k], u[k])
        np.testing.assert_allclose(tr.x_hat[k + 1], x_hat, rtol=1e-12, atol=1e-15)
        e = x_hat - y[k + 1]
        np.testing.assert_allclose(tr.e[k], e, rtol=1e-9, atol=1e-15)
        eps = tr.delta[k] / (np.sum(alpha**2) * (y[k] @ y[k] + u[k] @ u[k]))
        np.testing.assert_allclose(tr.eps[k], eps, rtol=1e-12)
        A = tr.A_hat[k] - eps * alpha[:, None, None] * np.outer(e, y[k])[None]
        B = tr.B_hat[k] - eps * alpha[:, None, None] * np.outer(e, u[k])[None]
        np.testing.assert_allclose(tr.A_hat[k + 1], A, rtol=1e-11, atol=1e-15)
        np.testing.assert_allclose(tr.B_hat[k + 1], B, rtol=1e-11, atol=1e-15)
    (k0,) = sc.schedule
    if tr.n_steps > k0:  # the change is logged at its step and in force from it
        assert [ev["k"] for ev in tr.events if ev["kind"] == "params_changed"] == [k0]
        assert params_at(sc, k0) != params_at(sc, k0 - 1)
    if opts["u_max"] is not None:
        assert np.any(np.abs(u) >= lim - 1e-12), "the limit was never reached: a weak case"
