"""A MuJoCo batch on the compiled engine runs in lanes (each lane its episodes' whole loop
on a thread and a one-thread ``mujoco.batch`` of its own): the results are those of one
loop, bit for bit, whatever the lanes.

The reference is the same batch on one MuJoCo thread, which takes the one-loop path. The
lanes are forced small here (LANE_ROWS, LANE_BLOCK = 1, three lanes on any machine), so
that a few episodes of every kind -- a parameter change, noise, delay, limits, an early
divergence, a MuJoCo warning -- fall in different lanes and end at different steps.
Catches: a lane indexing the loop's arrays by its own row position instead of the
episode's; a lane's plant not carrying the batch's state or models (or a change of them);
a MuJoCo error or warning reported for the wrong episode; the monitor's lanes computing
other episodes' steps or missing their last ones; the lanes' states not joined back.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from mjfuzzy.loop import lanes
from mjfuzzy.loop.batch import make_batch_plant, simulate_batch
from mjfuzzy.loop.lanes import lane_count
from mjfuzzy.loop.lockstep import run_lockstep
from mjfuzzy.loop.run_setup import Run
from mjfuzzy.plants.batch import MujocoLane
from mjfuzzy.scenario.registry import get_scenario
from mjfuzzy.ts import kernels

pytestmark = pytest.mark.skipif(kernels.numba is None, reason="lanes run on the compiled engine")

STEPS = 120


@pytest.fixture
def small_lanes(monkeypatch):
    """Lanes of single episodes, up to three of them, on any machine."""
    monkeypatch.setattr(lanes, "LANE_ROWS", 1)
    monkeypatch.setattr(lanes, "LANE_BLOCK", 1)
    monkeypatch.setattr(lanes, "cpu_threads", lambda: 3)


def _mixed_arm():
    sc = get_scenario("arm")
    return [sc,
            sc.replace(noise_std=1e-4, seed=3, delay=1),
            sc.replace(u_max=40.0),
            sc.replace(x0=(1.2, -1.0, 0.0, 0.0)),
            sc.replace(delta=1.9, schedule={55: {"m1": 0.5}}),
            sc.replace(x0=(0.3, 0.2, 0.0, 0.0), schedule={}),
            sc.replace(noise_std=3e-3, seed=11)]


def _run(episodes, nthread, monitor, placer=None, progress=None):
    bplant = make_batch_plant(episodes, "mujoco", nthread=nthread)
    bt = run_lockstep(episodes, bplant, steps=STEPS, monitor=monitor, engine="numba",
                      placer=placer, progress=progress)
    return bt, bplant


def _assert_same(a, b):
    assert a.status == b.status and a.diverged == b.diverged and a.events == b.events
    np.testing.assert_array_equal(a.taken, b.taken)
    assert a.arrays.keys() == b.arrays.keys()
    for key, v in b.arrays.items():
        np.testing.assert_array_equal(a.arrays[key], v, err_msg=key)
    assert a.monitor_summaries == b.monitor_summaries
    assert a.configs == b.configs


@pytest.mark.parametrize("monitor", ["summary", "full", "off"])
def test_lanes_equal_one_loop_bit_for_bit(small_lanes, monitor):
    episodes = _mixed_arm()
    laned, lp = _run(episodes, 3, monitor)
    one, op = _run(episodes, 1, monitor)
    assert lane_count(Run(episodes, make_batch_plant(episodes, "mujoco", nthread=3), STEPS,
                            None, monitor, "numba")) == 3
    _assert_same(laned, one)
    # the kinds of episode the test is about are there: a change, a divergence, an end
    # before the others'
    assert "diverged" in laned.status and "ok" in laned.status
    assert len(set(laned.taken)) > 1
    assert any(e["kind"] == "params_changed" for ev in laned.events for e in ev)
    # the lanes' states were joined back into the batch
    np.testing.assert_array_equal(lp.batch.state, op.batch.state)


def test_lanes_of_the_pendulum_equal_one_loop(small_lanes):
    sc = get_scenario("pendulum")
    episodes = [sc.replace(x0=(0.1 * i, 0.0)) for i in range(-2, 3)]
    _assert_same(_run(episodes, 2, "summary")[0], _run(episodes, 1, "summary")[0])


def test_a_mujoco_warning_in_a_lane_names_its_own_episode(small_lanes):
    # two episodes whose second joint starts beyond MuJoCo's largest velocity, in two
    # lanes, warn at the same step: each event has its own episode's message, once
    sc = get_scenario("arm")
    episodes = [sc, sc.replace(x0=(0.1, 0.0, 0.0, 5e10)), sc,
                sc.replace(x0=(0.2, 0.0, 0.0, 6e10)), sc]
    laned = _run(episodes, 3, "off")[0]
    _assert_same(laned, _run(episodes, 1, "off")[0])
    for i, ev in enumerate(laned.events):
        errors = [e["detail"] for e in ev if e["kind"] == "plant_error"]
        if i in (1, 3):
            assert len(errors) == 1 and "mjWARN_BADQVEL" in errors[0]
            assert errors[0].count("huge value in QVEL") == 1, errors[0]
        else:
            assert not errors


def test_progress_comes_from_the_slowest_lane_and_an_error_in_one_stops_all(small_lanes):
    episodes = _mixed_arm()
    seen, once = [], []
    _run(episodes, 3, "summary", progress=lambda k, n: seen.append((k, n)))
    _run(episodes, 1, "summary", progress=lambda k, n: once.append((k, n)))
    assert seen == once == [(100, STEPS), (STEPS, STEPS)]

    def fail(k, n):
        if k >= 100:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        _run(episodes, 3, "summary", progress=fail)
    assert not [t for t in threading.enumerate() if t.name.startswith("mjfuzzy-lane")]


def test_lanes_are_taken_only_for_big_enough_mujoco_batches(monkeypatch):
    monkeypatch.setattr(lanes, "cpu_threads", lambda: 2)
    sc = get_scenario("arm")

    def count(E, kind="mujoco", nthread=2):
        eps = [sc] * E
        return lane_count(Run(eps, make_batch_plant(eps, kind, nthread=nthread), 5, None,
                              "off", "numba"))

    need = 2 * max(lanes.LANE_ROWS, lanes.LANE_BLOCK)
    assert count(need) == 2 and count(need - 1) == 1
    assert count(need, nthread=1) == 1  # one MuJoCo thread asked for: one loop
    assert count(need, kind="analytic") == 1  # numpy physics: nothing to split
    # a lane steps its own rows by the batch's episode ids
    bp = make_batch_plant([sc] * 4, "mujoco", nthread=2)
    split = bp.lanes(2, block=1)
    assert [lane.rows.tolist() for lane in split] == [[0, 2], [1, 3]]
    assert isinstance(split[1], MujocoLane)
    with pytest.raises(NotImplementedError):
        split[0].reset(np.zeros((4, 4)))


def test_a_big_batch_takes_lanes_by_default_and_equals_one_thread():
    # the default settings on this machine (two lanes where there are two CPUs)
    sc = get_scenario("arm")
    episodes = [sc.replace(x0=(0.1 + 1e-3 * i, 0.0, 0.0, 0.0)) for i in range(80)]
    a = simulate_batch(episodes, "mujoco", steps=40, monitor="summary", nthread=0)
    b = simulate_batch(episodes, "mujoco", steps=40, monitor="summary", nthread=1)
    _assert_same(a, b)
