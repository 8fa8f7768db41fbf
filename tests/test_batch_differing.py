"""Batches whose episodes differ -- they start apart, have other masses and limits, and
end at different steps -- against each episode run alone, and the two places where a
batch deals episodes out: ``perturbed``'s starts and the lanes.

Every batch here has 64 episodes or more, so the numpy monitor's chunks of 64 episodes,
the compiled monitor's per-episode pruning and (on MuJoCo) the lanes' blocks of 64 all
see episodes that stopped early next to episodes that ran on. Catches: per-episode
values (monitor rows, LQR gains, limits) written or read at a row's position among the
running episodes instead of at its episode after the rows shift; the monitor summing
past an episode's end; a user controller's ``observe`` fed the unclipped command;
``perturbed`` drawing one-sided or narrow starts; lanes dealt other episodes than their
documented blocks.
"""

from __future__ import annotations

import dataclasses
import textwrap
from collections import Counter

import numpy as np
import pytest

from mjfuzzy import get_scenario, make_plant, perturbed, simulate, simulate_batch
from mjfuzzy.loop import lanes
from mjfuzzy.loop.batch import make_batch_plant
from mjfuzzy.loop.lanes import lane_count
from mjfuzzy.loop.results import MONITOR_METRICS
from mjfuzzy.loop.run_setup import Run
from mjfuzzy.plants.batch import MujocoBatch, MujocoLane
from mjfuzzy.scenario.controller_choice import user_class
from mjfuzzy.ts import kernels

STEPS = 150
#: the monitor's per-step arrays (full monitor): N rows, or N + 1 for the V terms and the
#: true local models they are measured against
MONITOR_ROWS = ("lam_rho", "lam_norm", "sum_rho", "sum_norm", "V1", "V2", "V3", "V",
                "A_true", "B_true")
ENGINES = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    kernels.numba is None, reason="numba is not installed"))]


def _differing(n, seed=5, controller="adaptive"):
    """``n`` pendulum episodes that differ in x0 (up to +-1.4 rad, +-3 rad/s), the
    pendulum's mass (x0.5 to x3) and the actuator limit (30 to 400 N): about a quarter
    diverge, at many different steps, the others run to the end."""
    sc = get_scenario("pendulum").replace(x0=(0.0, 0.0), controller=controller)
    rng = np.random.default_rng(seed)
    out = []
    for e, u_max, mass in zip(perturbed(sc, n, (1.4, 3.0), seed=seed),
                              rng.uniform(30.0, 400.0, n), rng.uniform(0.5, 3.0, n),
                              strict=True):
        p = dataclasses.replace(e.params, m=e.params.m * float(mass))
        out.append(e.replace(u_max=float(u_max), params=p))
    return out


def _assert_they_differ(bt, steps=STEPS):
    """The batch is what the tests are about: episodes that stopped at many steps (some
    after others had stopped, with episodes of the second chunk of 64 among them) beside
    episodes that ran to the end."""
    taken = np.asarray(bt.taken)
    early = taken < steps
    assert early.sum() >= 8 and (~early).sum() >= 8, Counter(bt.status)
    assert len(set(taken[early])) >= 6, sorted(taken[early])
    assert early[64:].any() and early[:64].any()


def _alone(sc, kind, engine, monitor):
    return simulate(sc, make_plant(sc, kind), steps=STEPS, monitor=monitor, engine=engine)


# -- 1. the summary monitor of episodes that end at different steps


@pytest.mark.parametrize("engine", ENGINES)
def test_summary_monitor_of_each_episode_equals_its_run_alone(engine):
    """Each episode's summary-monitor metrics (eq. 22's shares and maxima, the
    Lyapunov function's first/last value and its increasing steps) in a batch of 96
    differing episodes are those of the episode run alone, exactly. Catches: a summary
    computed for the wrong episode after the rows shift or across the numpy monitor's
    chunks of 64 (``taken[s + j]`` vs ``taken[j]``); eq. 22 or V summed past an
    episode's end (its NaN or stale steps); the compiled pruning keeping another
    episode's maximum."""
    episodes = _differing(96)
    bt = simulate_batch(episodes, "analytic", steps=STEPS, monitor="summary", engine=engine)
    _assert_they_differ(bt)
    assert bt.configs[0]["engine"] == engine
    for i, sc in enumerate(episodes):
        alone = _alone(sc, "analytic", engine, "summary")
        row = bt.episode(i)
        assert (row.status, row.n_steps) == (alone.status, alone.n_steps), i
        assert set(row.monitor_values) == set(MONITOR_METRICS)
        assert row.monitor_values == alone.monitor_values, i
        assert row.metrics() == alone.metrics(), i


@pytest.mark.parametrize("engine", ENGINES)
def test_full_monitor_rows_of_each_episode_equal_its_run_alone(engine):
    """The full monitor's per-step rows (lam_*, sum_*, V1..V3, V, and the true models
    A_true, B_true, which differ per episode with its mass) of every episode of a
    differing batch equal those of the episode alone over the steps it ran, and are NaN
    after its end. Catches: a monitor row written at another episode's index after rows
    shift, another episode's true models, rows left over (not NaN) after an episode
    stopped (the true models run to the batch's end unless cut)."""
    episodes = _differing(80, seed=7)
    bt = simulate_batch(episodes, "analytic", steps=STEPS, monitor="full", engine=engine)
    _assert_they_differ(bt)
    for i, sc in enumerate(episodes):
        alone = _alone(sc, "analytic", engine, "full")
        t = bt.taken[i]
        for key in MONITOR_ROWS:
            got, want = bt.arrays[key][i], alone.arrays[key]
            n = t + 1 if got.shape[0] == STEPS + 1 else t
            assert want.shape[0] == n, (i, key)
            np.testing.assert_allclose(got[:n], want, rtol=1e-12, atol=1e-12,
                                       err_msg=f"episode {i}: {key}")
            assert np.isnan(got[n:]).all(), (i, key)
        assert row_metrics(bt, i) == row_metrics(alone)


def row_metrics(tr, i=None):
    """The monitor's metrics of a trajectory (or of episode ``i`` of a batch)."""
    m = (tr if i is None else tr.episode(i)).metrics()
    return {k: m[k] for k in MONITOR_METRICS}


@pytest.mark.slow
@pytest.mark.skipif(kernels.numba is None, reason="lanes run on the compiled engine")
def test_summary_monitor_on_mujoco_in_lanes_equals_each_run_alone(monkeypatch):
    """The same on MuJoCo with 192 episodes in two lanes (blocks of 64, the default
    sizes): each lane's monitor summarizes its own episodes, which end at different
    steps. Catches: a lane's monitor computing another lane's episodes, or stopping at
    the slowest lane's step instead of each episode's."""
    monkeypatch.setattr(lanes, "cpu_threads", lambda: 2)
    episodes = _differing(192, seed=11)
    assert lane_count(Run(episodes, make_batch_plant(episodes, "mujoco", nthread=2), STEPS,
                          None, "summary", "numba")) == 2
    bt = simulate_batch(episodes, "mujoco", steps=STEPS, monitor="summary", nthread=2)
    _assert_they_differ(bt)
    assert bt.configs[0]["engine"] == "numba"
    for i, sc in enumerate(episodes):
        alone = _alone(sc, "mujoco", "auto", "summary")
        row = bt.episode(i)
        assert (row.status, row.n_steps) == (alone.status, alone.n_steps), i
        assert row.monitor_values == alone.monitor_values, i


# -- 2. the LQR of episodes that end at different steps


@pytest.mark.parametrize("kind", ["analytic", "mujoco"])
def test_lqr_gains_and_commands_of_each_episode_equal_its_run_alone(kind):
    """With controller "lqr", each episode's gain (one per episode: their masses
    differ), its feedforward, and its commands before and after the clipping in a batch
    of 96 differing episodes are those of the episode alone. Catches: ``K[episodes]``
    replaced by ``K[:len(episodes)]`` or by the running rows' positions (the gain of
    another episode once one has stopped), one gain for the whole batch, the limits of
    another row."""
    episodes = _differing(96, seed=3, controller="lqr")
    bt = simulate_batch(episodes, kind, steps=STEPS, monitor="off")
    _assert_they_differ(bt)
    K = np.asarray(bt.configs[0]["controller"]["K"])
    assert K.shape == (96, 1, 2) and len({tuple(k.ravel()) for k in K}) == 96
    for i, sc in enumerate(episodes):
        alone = _alone(sc, kind, "auto", "off")
        row = bt.episode(i)
        c_row, c_alone = row.config["controller"], alone.config["controller"]
        assert c_row["name"] == c_alone["name"] == "lqr"
        np.testing.assert_array_equal(np.asarray(c_row["K"])[i], np.asarray(c_alone["K"])[0])
        np.testing.assert_array_equal(np.asarray(c_row["u_eq"])[i],
                                      np.asarray(c_alone["u_eq"])[0])
        assert (row.status, row.n_steps) == (alone.status, alone.n_steps), i
        for key in ("x", "u_cmd", "u", "u_applied"):
            np.testing.assert_array_equal(row.arrays[key], alone.arrays[key],
                                          err_msg=f"episode {i}: {key}")


# -- 3. what a user controller's observe() is given

RECORDER = """
import numpy as np

from mjfuzzy.loop.controllers import LQR


class Recorder(LQR):
    # the LQR, whose every observe() call is kept (class-wide: the loop makes the object)
    runs = []

    def reset(self, context):
        super().reset(context)
        self.calls = []
        type(self).runs.append(self)

    def act(self, k, episodes, y):
        return 3.0 * super().act(k, episodes, y)  # well past the limits far out

    def observe(self, k, episodes, y, u, y_next):
        self.calls.append((k, np.array(episodes), np.array(y), np.array(u),
                           np.array(y_next)))
"""


@pytest.mark.parametrize("kind", ["analytic", "mujoco"])
def test_observe_is_given_the_clipped_command_the_plant_applied(tmp_path, kind):
    """A user controller's ``observe(k, episodes, y, u, y_next)`` gets, for the running
    episodes, the command clipped to each episode's own limit (the trajectory's ``u``,
    what the plant applied), not the controller's raw command (``u_cmd``), with y(k) and
    y(k+1) of those same episodes. Catches: observe fed ``u_cmd``; clipped to another
    row's limit; given the rows of episodes that stopped, or the rows' positions instead
    of the episodes, after an episode diverged."""
    path = tmp_path / "recorder.py"
    path.write_text(textwrap.dedent(RECORDER))
    name = f"python:{path}:Recorder"
    Recorder = user_class(name)  # noqa: N806 - the class the loop instantiates
    episodes = _differing(96, seed=9, controller=name)
    bt = simulate_batch(episodes, kind, steps=STEPS, monitor="off")
    _assert_they_differ(bt)
    (ctl,) = Recorder.runs[-1:]
    u, u_cmd, y = bt.arrays["u"], bt.arrays["u_cmd"], bt.arrays["y"]
    taken = np.asarray(bt.taken)
    clipped = 0
    assert [c[0] for c in ctl.calls] == list(range(STEPS))
    for k, eps, y_k, u_k, y_next in ctl.calls:
        np.testing.assert_array_equal(eps, np.nonzero(taken > k)[0], err_msg=f"k = {k}")
        np.testing.assert_array_equal(u_k, u[eps, k], err_msg=f"k = {k}")
        lim = np.array([[episodes[i].u_max] for i in eps])
        np.testing.assert_array_equal(u_k, np.clip(u_cmd[eps, k], -lim, lim))
        np.testing.assert_array_equal(y_k, y[eps, k])
        np.testing.assert_array_equal(y_next, y[eps, k + 1])
        clipped += int(np.sum(u_k != u_cmd[eps, k]))
    # the limits did clip (often), and not always
    n_calls = sum(len(c[1]) for c in ctl.calls)
    assert 0.05 * n_calls < clipped < n_calls


# -- 4. perturbed's starts


def test_perturbed_starts_fill_the_box_around_x0_on_both_sides():
    """``perturbed(sc, 200, spread)`` draws every start within x0 +- spread on every
    state, below and above x0 on every state, filling the box (each state's extremes
    near both bounds, each half and each quarter of the range well populated), states
    independently, the noise seeds seed + i. Catches: a one-sided draw (x0 + U(0,
    spread)), a draw of half or twice the spread, one draw shared by all states or all
    episodes, the spread applied to the wrong states."""
    sc = get_scenario("arm")
    x0 = np.array([0.2, -0.3, 0.05, -0.1])
    sc = sc.replace(x0=tuple(x0), seed=40)
    spread = np.array([0.5, 0.1, 2.0, 0.25])
    eps = perturbed(sc, 200, spread, seed=3)
    d = np.array([e.x0 for e in eps]) - x0
    assert [e.seed for e in eps] == list(range(40, 240))
    assert (np.abs(d) <= spread).all()
    s = d / spread  # each state's draws on [-1, 1]
    assert (s.min(axis=0) < -0.95).all() and (s.max(axis=0) > 0.95).all()
    for j in range(4):
        below, above = np.sum(s[:, j] < 0), np.sum(s[:, j] > 0)
        assert below >= 70 and above >= 70, (j, below, above)
        quarters = np.histogram(s[:, j], bins=4, range=(-1, 1))[0]
        assert quarters.min() >= 30, (j, quarters)
    assert np.abs(np.corrcoef(s.T) - np.eye(4)).max() < 0.25  # states drawn apart
    assert len({e.x0 for e in eps}) == 200
    # only the states asked for move, each by its own spread
    some = perturbed(sc, 200, [0.5, 2.0], seed=3, states=[0, 2])
    d2 = np.array([e.x0 for e in some]) - x0
    assert (d2[:, [1, 3]] == 0).all()
    assert (np.abs(d2[:, [0, 2]]) <= [0.5, 2.0]).all()
    assert (d2[:, [0, 2]].min(axis=0) < -0.45 * np.array([1, 4])).all()
    assert (d2[:, [0, 2]].max(axis=0) > 0.45 * np.array([1, 4])).all()
    # a spread of 0 is x0 itself, and a seed gives the same starts again
    assert all(e.x0 == tuple(x0) for e in perturbed(sc, 5, 0.0))
    assert [e.x0 for e in perturbed(sc, 200, spread, seed=3)] == [e.x0 for e in eps]


# -- 5. which episodes each lane takes


@pytest.mark.skipif(kernels.numba is None, reason="lanes run on the compiled engine")
@pytest.mark.parametrize("count", [2, 3])
def test_lanes_take_round_robin_blocks_of_64_and_equal_one_loop(monkeypatch, count):
    """A MuJoCo batch of 300 differing episodes in ``count`` lanes: lane L steps
    exactly the episodes i with (i // LANE_BLOCK) % count == L (blocks of 64 dealt
    round-robin, as MujocoBatch.lanes and LANE_BLOCK document; the last block short),
    every episode in one lane, none stepped after its end, and the results equal the
    one-thread loop's bit for bit. Catches: contiguous shares instead of round-robin
    blocks, blocks of another size, a lane stepping another lane's episodes or a stopped
    episode, a lane count other than the documented one."""
    monkeypatch.setattr(lanes, "cpu_threads", lambda: count)
    episodes = _differing(300, seed=13)
    stepped = {}
    step = MujocoLane.step

    def spy(self, U, ids):
        stepped.setdefault(id(self), []).append(np.array(ids))
        return step(self, U, ids)

    monkeypatch.setattr(MujocoLane, "step", spy)
    split = []
    deal = MujocoBatch.lanes

    def spy_lanes(self, n, block=64):
        split.append((n, block))
        return deal(self, n, block)

    monkeypatch.setattr(MujocoBatch, "lanes", spy_lanes)
    steps = 60
    bt = simulate_batch(episodes, "mujoco", steps=steps, monitor="summary", nthread=count)
    assert split == [(count, lanes.LANE_BLOCK)] and lanes.LANE_BLOCK == 64
    assert len(stepped) == count
    taken = np.asarray(bt.taken)
    assert (taken < steps).sum() >= 8
    want = [np.nonzero((np.arange(300) // 64) % count == lane)[0] for lane in range(count)]
    got = []
    for calls in stepped.values():
        assert [len(c) for c in calls] == sorted((len(c) for c in calls), reverse=True)
        first = calls[0]
        got.append(first)
        for k, ids in enumerate(calls):  # each step: its lane's episodes still running
            np.testing.assert_array_equal(ids, first[taken[first] > k])
    got.sort(key=lambda rows: rows[0])
    assert [g.tolist() for g in got] == [w.tolist() for w in want]
    one = simulate_batch(episodes, "mujoco", steps=steps, monitor="summary", nthread=1)
    assert (bt.status, bt.taken, bt.events) == (one.status, one.taken, one.events)
    for key, v in one.arrays.items():
        np.testing.assert_array_equal(bt.arrays[key], v, err_msg=key)
    assert bt.monitor_summaries == one.monitor_summaries
