"""Property: every row of a batch is the separate run of its episode.

For random sets of episodes, each with its own x0, masses and schedule, noise and seed,
input delay, limits, eq. (15)'s form and dead zone, delta and controller, some diverging
early and some driving a MuJoCo joint into its range, run in a random order and thread
count, episode i of ``simulate_batch`` equals ``simulate`` of episode i, bit for bit, on
both plants and both engines. The per-episode state of the loop (noise streams, the delay
buffer, the estimator's form and dead zone, the limits, a controller's state) indexed by
a row's position among the running episodes instead of by the episode, or applied only
when every episode has it, breaks this as soon as the episodes differ and end at
different steps.

Examples found by the search that once failed stay as ``@example`` regressions.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from mjfuzzy.loop.batch import make_batch_plant
from mjfuzzy.loop.lockstep import run_lockstep
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.nominal import with_nominal
from mjfuzzy.scenario.registry import get_scenario, make_plant

STEPS = 120


def MassParamsLike(**values):  # noqa: N802 - reads as the parameter class it builds
    """cartpole4's mass parameters with ``values`` changed."""
    return dataclasses.replace(get_scenario("cartpole4").params, **values)


def _episode(draw, base, engine, controller, rail=False):
    """One episode's scenario drawn around ``base``."""
    numpy_only = engine == "numpy"
    n = len(base.x0)
    angle = draw(st.one_of(st.floats(-0.5, 0.5), st.sampled_from([1.3, -1.3])))
    x0 = [0.0] * n
    x0[1 if rail else 0] = angle
    if rail:  # the cart near a stop: some episodes reach the rail's range
        x0[0] = draw(st.sampled_from([0.0, 0.0, 0.93, -0.93]))
    params = base.params
    m = draw(st.floats(0.5, 4.0))
    params = dataclasses.replace(params, m=params.m * m)
    schedule = {}
    if draw(st.booleans()):
        k = draw(st.integers(1, STEPS - 1))
        schedule = {k: {"m": params.m * draw(st.floats(0.5, 3.0))}}
    changes = dict(params=params, schedule=schedule, x0=tuple(x0),
                   seed=draw(st.integers(0, 2**31 - 1)),
                   noise_std=draw(st.sampled_from([0.0, 0.0, 1e-4, 3e-3])),
                   delay=draw(st.integers(0, 2)),
                   delta=draw(st.floats(0.2, 1.8)))
    limit = draw(st.sampled_from(["none", "sym", "asym"]))
    if limit == "sym":
        changes["u_max"] = draw(st.floats(50.0, 2000.0))
    elif limit == "asym":
        lo = draw(st.floats(-2000.0, -50.0))
        changes["u_limits"] = ((lo, draw(st.floats(50.0, 2000.0))),)
    if numpy_only and controller == "adaptive":
        changes["eps_form"] = draw(st.sampled_from(["paper", "regularized"]))
        changes["dead_zone"] = draw(st.sampled_from([0.0, 0.0, 1e-5, 1e-3]))
    return base.replace(**changes)


@st.composite
def batches(draw, kind):
    engine = draw(st.sampled_from(["numpy", "numba"]))
    controller = draw(st.sampled_from(["adaptive", "adaptive", "fixed", "oracle"]
                                      + (["lqr"] if engine == "numpy" else [])))
    rail = kind == "mjcf"
    base = get_scenario("cartpole4" if rail else "pendulum").replace(controller=controller)
    episodes = [_episode(draw, base, engine, controller, rail)
                for _ in range(draw(st.integers(2, 5)))]
    order = draw(st.permutations(range(len(episodes))))
    nthread = draw(st.sampled_from([1, 2]))
    return [episodes[i] for i in order], engine, nthread


def _nominal(episodes, kind):
    """Every episode's nominal models from the plant with episode 0's parameters (a
    batch shares one nominal model; the episodes' own parameters are the true ones)."""
    plant = make_plant(episodes[0], kind)
    fixed = with_nominal(episodes[0], plant)
    return [dataclasses.replace(e, A0=fixed.A0, B0=fixed.B0, D0=fixed.D0,
                                nominal_origin=fixed.nominal_origin, choices=fixed.choices)
            for e in episodes]


def _check(episodes, kind, engine, nthread):
    episodes = _nominal(episodes, kind)
    proto = make_plant(episodes[0], kind)
    bt = run_lockstep(episodes, make_batch_plant(episodes, proto, nthread=nthread),
                      steps=STEPS, monitor="summary", engine=engine)
    for i, sc in enumerate(episodes):
        single = simulate(sc, make_plant(sc, kind), steps=STEPS, monitor="summary",
                          engine=engine)
        row = bt.episode(i)
        assert (row.status, row.diverged_step) == (single.status, single.diverged_step), i
        assert row.events == single.events, i
        assert row.monitor_values == single.monitor_values, i
        assert row.arrays.keys() == single.arrays.keys()
        for key, v in single.arrays.items():
            np.testing.assert_array_equal(row.arrays[key], v, err_msg=f"episode {i}: {key}")
    return bt


@pytest.mark.slow
@given(batches("analytic"))
def test_a_random_batch_on_the_euler_model_equals_its_separate_runs(case):
    episodes, engine, nthread = case
    _check(episodes, "analytic", engine, nthread)


@pytest.mark.slow
@given(batches("mujoco"))
def test_a_random_batch_on_mujoco_equals_its_separate_runs(case):
    episodes, engine, nthread = case
    _check(episodes, "mujoco", engine, nthread)


def _rail(*changes):
    base = get_scenario("cartpole4").replace(controller="fixed")
    return [base.replace(**c) for c in changes]


@pytest.mark.slow
@given(batches("mjcf"))
# Found by the search, kept as regressions. (1) MujocoBatch's state came out in Fortran
# order (the batch's live views are episode-minor): numpy's matmul then summed the PDC's
# product in another order than for the one-episode plant's C-ordered state, and the row
# left its single run by 1e-15 at k = 8, diverging a step earlier. (2) make_plant("mjcf")
# ignored a scenario's own masses (the single run had the model's, the batch row its own).
@example((_rail({"x0": (0.0, 0.0, 0.0, 0.0)}, {"x0": (0.0, 0.28848740991739175, 0.0, 0.0)}),
          "numpy", 2))
@example((_rail({"x0": (0.0, 0.0, 0.0, 0.0)},
                {"x0": (0.0, 1.3, 0.0, 0.0), "params": MassParamsLike(m=4.0)}), "numpy", 1))
def test_a_random_batch_on_a_railed_mjcf_equals_its_separate_runs(case):
    episodes, engine, nthread = case
    _check(episodes, "mjcf", engine, nthread)


def test_the_search_space_holds_what_the_property_needs():
    # A fixed case with every kind of row at once: an early divergence, a joint at its
    # range, noise, delay, asymmetric limits, the regularized form and a dead zone; the
    # rows must end at different steps (catches: a strategy too narrow to test anything)
    base = get_scenario("cartpole4")
    eps = [base.replace(x0=(0.0, 0.1, 0.0, 0.0), noise_std=1e-4, seed=4, delay=1),
           base.replace(x0=(0.95, 0.05, 0.0, 0.0), eps_form="regularized", dead_zone=1e-4,
                        u_limits=((-250.0, 300.0),)),
           base.replace(x0=(0.0, 1.3, 0.0, 0.0), u_max=60.0),
           base.replace(x0=(0.0, -0.1, 0.0, 0.0), schedule={30: {"m": 5.0}}, delta=0.5)]
    bt = _check(eps, "mjcf", "numpy", 2)
    assert bt.status[:2] == ["diverged", "limit"] and "ok" in bt.status
    assert len(set(bt.taken)) > 2
