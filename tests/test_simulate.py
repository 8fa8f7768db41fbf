import numpy as np
import pytest

from mjfuzzy.errors import ConfigError, PlacementError
from mjfuzzy.loop.batch import perturbed, simulate_batch
from mjfuzzy.loop.results import Trajectory
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.plants import ArmParams, PendulumParams
from mjfuzzy.scenario.registry import get_scenario
from mjfuzzy.ts.placement import PolePlacer
from mjfuzzy.ts.stability import closed_loop_matrices


def test_pendulum_stabilizes_through_the_mass_change():
    tr = simulate(get_scenario("pendulum"))
    m = tr.metrics()
    assert m["status"] == "settled" and m["steps"] == 300
    assert m["settle_step"] is not None and 20 <= m["settle_step"] <= 35  # 28 measured
    assert m["final_norm_x"] < 1e-9
    assert [e["k"] for e in tr.events if e["kind"] == "params_changed"] == [20]
    # the monitor's reference models switch with the masses
    assert not np.allclose(tr.B_true[19], tr.B_true[21])
    np.testing.assert_allclose(tr.B_true[21, 0, 1, 0], -0.01 / 15 / (2 / 3 - 4 * 0.5 / 15))


def test_paper_sign_as_printed_is_an_option():
    sc = get_scenario("pendulum")
    sc = sc.replace(params=PendulumParams(input_sign=1.0))
    tr = simulate(sc)
    assert tr.config["params"]["input_sign"]["value"] == 1.0
    # the printed B_i have the wrong sign for this plant: the first move pushes the pole over
    assert tr.x[2, 0] > tr.x[0, 0]


def _tail(x, n=200):
    return float(np.sqrt(np.mean(x[-n:] ** 2)))


def _perturbed(sc, n=5, scale=1e-4, seed=0):
    """n runs from starts within ``scale`` rad of x0 in q, as one batch."""
    return simulate_batch(perturbed(sc, n, scale, seed, states=[0, 1])).episodes()


@pytest.mark.parametrize("layout", ["pairs", "grid"])
def test_arm_never_settles_with_gravity(layout):
    # q = 0 is not an equilibrium for u = 0 and u = -K x has no offset term, so
    # the paper's law cannot hold the arm still there. The loop is also very sensitive to
    # its initial state (benchmarks/arm_sensitivity.py): over perturbed starts every run
    # either keeps moving near the origin with a prediction error that does not vanish,
    # or diverges; none settles.
    runs = _perturbed(get_scenario("arm", layout))
    bounded = [tr for tr in runs if tr.status == "ok"]
    assert len(bounded) >= 3, [tr.status for tr in runs]  # the check below is not vacuous
    for tr in runs:
        assert tr.metrics()["settle_step"] is None
        if tr.status != "ok":
            assert tr.status == "diverged" and tr.diverged_step is not None
    for tr in bounded:
        assert np.max(np.abs(tr.x[-200:, :2])) < 0.01  # positions near 0 (0.0016 measured)
        assert 0.03 < _tail(tr.x[:, 2:]) < 0.3  # the joints keep moving (0.089 rad/s), boundedly
        assert _tail(tr.e) > 1e-3


@pytest.mark.parametrize("layout", ["pairs", "grid"])
def test_arm_without_gravity_settles(layout):
    for tr in _perturbed(get_scenario("arm", layout).replace(params=ArmParams(g=0.0))):
        m = tr.metrics()
        assert m["status"] == "settled" and m["settle_step"] is not None
        assert 8 <= m["settle_step"] <= 20  # 12 (pairs) and 14 (grid) measured
        assert m["final_norm_x"] < 1e-12
        assert m["event_counts"].get("no_excitation", 0) > 0  # x = u = 0 reached exactly


def test_divergence_is_detected_and_everything_before_is_kept(tmp_path):
    sc = get_scenario("pendulum").replace(x0=(1.2, 0.0), u_max=5.0)
    tr = simulate(sc)
    assert tr.status == "diverged" and tr.diverged_step is not None
    N = tr.diverged_step
    assert tr.x.shape[0] == N + 1 and tr.u.shape[0] == N and tr.V.shape[0] == N + 1
    assert np.max(np.abs(tr.u)) <= 5.0
    assert abs(tr.x[-1, 0]) > np.pi / 2
    tr.save(tmp_path)
    back = Trajectory.load(tmp_path)
    assert back.status == "diverged" and back.diverged_step == N
    np.testing.assert_array_equal(back.x, tr.x)
    assert back.metrics() == tr.metrics()


class _FailingPlacer(PolePlacer):
    def gains(self, A, B):  # A: (episodes, rules, n, n)
        K, ok = super().gains(A, B)
        if getattr(self, "calls", 0) in (5, 6):
            ok = ok.copy()
            ok[..., 1] = False
            K = K.copy()
            K[..., 1, :, :] = 0.0
        self.calls = getattr(self, "calls", 0) + 1
        return K, ok


def test_failed_placement_keeps_the_previous_gain():
    sc = get_scenario("pendulum")
    tr = simulate(sc, placer=_FailingPlacer(sc.poles, 1))
    # call 0 is the initial placement; calls 5, 6 are steps 4, 5
    assert not tr.placed[4, 1] and not tr.placed[5, 1] and tr.placed[6, 1]
    np.testing.assert_array_equal(tr.K[4, 1], tr.K[3, 1])
    np.testing.assert_array_equal(tr.K[5, 1], tr.K[3, 1])
    ev = [e for e in tr.events if e["kind"] == "placement_failed"]
    assert ev == [{"k": 4, "last_k": 5, "count": 2, "kind": "placement_failed",
                   "detail": ev[0]["detail"]}]


def test_uncontrollable_initial_estimates_are_refused():
    sc = get_scenario("pendulum")
    sc = sc.replace(B0=np.zeros((2, 2, 1)))
    with pytest.raises(PlacementError, match="initial estimates"):
        simulate(sc)


def test_noise_is_seeded():
    sc = get_scenario("pendulum").replace(noise_std=1e-3, seed=7)
    a, b = simulate(sc, steps=50), simulate(sc, steps=50)
    c = simulate(sc.replace(seed=8), steps=50)
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.array_equal(a.x, c.x)
    assert not np.array_equal(a.x, a.y)


def test_monitor_matches_a_direct_computation():
    tr = simulate(get_scenario("arm"), steps=60)
    k = 37
    G = closed_loop_matrices(tr.A_hat[k], tr.B_hat[k], tr.K[k])
    lam = [max(np.max(np.abs(np.linalg.eigvals(G[i, j]))) for j in range(2)) for i in range(2)]
    assert tr.sum_rho[k] == pytest.approx(float(np.dot(tr.alpha[k], lam)))
    V = np.linalg.norm(tr.x[k]) + np.sum((tr.A_hat[k] - tr.A_true[k]) ** 2) \
        + np.sum((tr.B_hat[k] - tr.B_true[k]) ** 2)
    assert tr.V[k] == pytest.approx(V)


def test_bad_steps():
    with pytest.raises(ConfigError, match="steps"):
        simulate(get_scenario("pendulum"), steps=0)


@pytest.mark.parametrize("kind", ["analytic", "mujoco"])
def test_saved_config_holds_the_initial_parameters_and_the_schedule(kind):
    from mjfuzzy.scenario.registry import make_plant

    sc = get_scenario("pendulum")
    tr = simulate(sc, make_plant(sc, kind), steps=25)  # the change at k = 20 happened
    assert tr.config["plant"]["params"]["m"]["value"] == 2.0
    assert tr.config["plant"]["params"]["M"]["value"] == 8.0
    assert tr.config["schedule"] == {"20": {"m": 4.0, "M": 11.0}}
    assert tr.config["description"].endswith("m=2 kg, M=8 kg; from k=20: m=4 kg, M=11 kg")


def test_provenance_follows_what_the_user_changed():
    sc = get_scenario("pendulum")
    assert sc.choices["delta"].startswith("1.0 constant")
    user = sc.replace(delta={0: 1.5, 200: 0.5}, schedule={}, x0=(0.1, 0.0))
    c = simulate(user, steps=5).config
    assert c["choices"]["delta"] == "set by the user: {0: 1.5, 200: 0.5}"
    assert c["choices"]["schedule"] == "set by the user: none"
    assert c["choices"]["x0"] == "set by the user: (0.1, 0.0)"
    assert c["description"].endswith("m=2 kg, M=8 kg; no parameter change")
    assert c["delta"] == {"0": 1.5, "200": 0.5}
    # an unchanged value keeps the preset's explanation
    assert sc.replace(delta=1.0).choices["delta"] == sc.choices["delta"]


@pytest.mark.parametrize("x, tol, expect", [
    ([[1.0], [0.5], [0.01], [0.001], [0.0]], 0.02, 2),   # inside from k = 2 on
    ([[1.0], [0.01], [0.5], [0.01], [0.0]], 0.02, 3),    # a late excursion resets it
    ([[0.01], [0.0], [0.001]], 0.02, 0),                  # inside from the start
    ([[1.0], [0.01], [0.5]], 0.02, None),                 # outside at the end: never
    ([[1.0, 0.0], [0.0, 0.03], [0.0, 0.01]], 0.02, 2),    # max over the states
])
def test_settle_step_on_hand_made_trajectories(x, tol, expect):
    from mjfuzzy.loop.results import settle_step

    assert settle_step(np.asarray(x), tol) == expect
