"""The compiled engine against the numpy reference where the two could differ: noise (the
controller must use the measurement y, not the true state x), input delay, limits and a
placement that fails (the previous gain kept), on both plants.

Over 40 steps: the noisy adaptive loop amplifies the engines' round-off (1e-16 at k = 1)
by about an order of magnitude every few steps (the paper's eq. 15 divides by y'y, which
noise keeps near 1e-8), so the comparison stops before that makes it meaningless; a bug
of the kind this catches (x for y) shows as the noise itself, 1e-4 relative, at k = 0.
"""

from __future__ import annotations

import numpy as np
import pytest

from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.ts.placement import PolePlacer

STEPS = 40

CASES = {
    # the pendulum with a tight conditioning bound: rule placements fail from k = 1
    "pendulum, noise, delay, limit, failing placement":
        ("pendulum", None, dict(noise_std=1e-4, seed=3, delay=1, u_max=2000.0,
                                x0=(0.1, 0.0)), 300.0),
    "arm grid, noise, delay, limit": ("arm", "grid", dict(noise_std=1e-5, seed=5, delay=1,
                                                          u_max=500.0), 1e5),
    "arm pairs, noise, limit": ("arm", "pairs", dict(noise_std=1e-5, seed=5, u_max=300.0),
                                1e12),
}


@pytest.mark.parametrize("kind", ["analytic", "mujoco"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_the_compiled_engine_follows_the_numpy_reference(case, kind):
    name, layout, changes, cond_max = CASES[case]
    sc = get_scenario(name, layout).replace(**changes)
    m = sc.u_ops.shape[-1]

    def run(engine):
        return simulate(sc, make_plant(sc, kind), steps=STEPS, engine=engine,
                        placer=PolePlacer(sc.poles, m, cond_max=cond_max))
    ref, fast = run("numpy"), run("numba")
    assert np.abs(ref.y - ref.x).max() > 0  # the noise is there
    assert (ref.status, ref.diverged_step) == (fast.status, fast.diverged_step)
    def steps(tr):  # the events' kinds and steps (a divergence's detail prints the state)
        return [(e["kind"], e["k"], e["last_k"], e["count"]) for e in tr.events]
    assert steps(ref) == steps(fast)  # placement failures (and their steps) included
    np.testing.assert_array_equal(ref.placed, fast.placed)
    for key in ("x", "y", "u_cmd", "u", "u_applied", "A_hat", "B_hat", "K", "e", "eps"):
        a, b = ref.arrays[key], fast.arrays[key]
        scale = 1.0 + np.nanmax(np.abs(a))
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-8 * scale, err_msg=key)


def test_the_failing_placement_case_fails_a_placement():
    # the case above must exercise the kept-gain path (catches: a case that tests nothing)
    name, layout, changes, cond_max = CASES["pendulum, noise, delay, limit, failing placement"]
    sc = get_scenario(name, layout).replace(**changes)
    tr = simulate(sc, make_plant(sc), steps=STEPS, placer=PolePlacer(sc.poles, 1,
                                                                        cond_max=cond_max))
    failed = ~tr.placed.all(axis=-1)
    assert failed.any() and failed[0] == False  # noqa: E712 - numpy bool
    k = int(np.nonzero(failed)[0][0])
    bad = np.nonzero(~tr.placed[k])[0]
    np.testing.assert_array_equal(tr.K[k, bad], tr.K[k - 1, bad])  # the previous gain kept
    assert tr.metrics()["saturated_fraction"] > 0
