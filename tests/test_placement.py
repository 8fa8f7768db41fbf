import control
import numpy as np
import pytest

from mjfuzzy.errors import PlacementError, PoleError, ShapeError
from mjfuzzy.ts.placement import PolePlacer, place_poles, validate_poles


def _random_poles(rng, n, complex_pairs):
    pc = rng.uniform(0.05, 0.95, complex_pairs) * np.exp(1j * rng.uniform(0.1, 3.0, complex_pairs))
    reals = rng.uniform(-0.95, 0.95, n - 2 * complex_pairs)
    return np.concatenate([pc, pc.conj(), reals])


def _rel_err(A, B, K, poles):
    got = np.sort_complex(np.linalg.eigvals(A - B @ K))
    want = np.sort_complex(np.asarray(poles, complex))
    return np.max(np.abs(got - want) / np.abs(want))


@pytest.mark.parametrize("n,m", [(2, 1), (3, 1), (4, 1), (4, 2), (5, 2), (6, 3), (4, 4)])
@pytest.mark.parametrize("kind", ["real", "complex"])
def test_exact_on_random_controllable_systems(rng, n, m, kind):
    for _ in range(25):
        A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
        poles = _random_poles(rng, n, 0 if kind == "real" else n // 2)
        K = place_poles(A, B, poles)
        assert K.shape == (m, n) and np.isrealobj(K)
        assert _rel_err(A, B, K, poles) <= 1e-8
        # python-control's place (YT) reaches the same spectrum, to its own accuracy
        # (measured: up to ~1e-6 relative on random real pole sets, where ours stays < 1e-8).
        Kc = control.place(A, B, poles)
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A - B @ K)),
                                   np.sort_complex(np.linalg.eigvals(A - B @ Kc)),
                                   rtol=1e-5, atol=1e-9)


def test_single_input_gain_equals_python_control(rng):
    for _ in range(20):
        A, B = rng.standard_normal((3, 3)), rng.standard_normal((3, 1))
        poles = _random_poles(rng, 3, 1)
        np.testing.assert_allclose(place_poles(A, B, poles)[0], control.acker(A, B, poles),
                                   rtol=1e-7, atol=1e-9)


def test_repeated_poles():
    A = np.array([[1.0, 0.01], [0.17, 1.0]])
    B = np.array([[0.0], [-0.0018]])
    K = place_poles(A, B, [0.5, 0.5])
    np.testing.assert_allclose(np.poly(A - B @ K), np.poly([0.5, 0.5]), atol=1e-10)
    rng = np.random.default_rng(1)
    A4, B4 = rng.standard_normal((4, 4)), rng.standard_normal((4, 2))
    assert _rel_err(A4, B4, place_poles(A4, B4, [0.3, 0.3, 0.6, 0.6]), [0.3, 0.3, 0.6, 0.6]) < 1e-7


def test_placer_batched_over_rules_and_episodes_equals_loop(rng):
    p1 = (0.1 + 0.1j, 0.1 - 0.1j, 0.4 + 0.2j, 0.4 - 0.2j)
    p2 = (0.0016 + 0.3834j, 0.0016 - 0.3834j, -0.0022 + 0.5879j, -0.0022 - 0.5879j)
    pl = PolePlacer([p1, p2], 2)
    A, B = rng.standard_normal((8, 2, 4, 4)), rng.standard_normal((8, 2, 4, 2))
    K, ok = pl.gains(A, B)
    assert K.shape == (8, 2, 2, 4) and ok.all()
    for b in range(8):
        for i, p in enumerate((p1, p2)):
            np.testing.assert_allclose(K[b, i], place_poles(A[b, i], B[b, i], p), rtol=1e-9,
                                       atol=1e-9)
            assert _rel_err(A[b, i], B[b, i], K[b, i], p) <= 1e-8


def test_uncontrollable_gives_flag_not_nan():
    pl = PolePlacer([[0.5, 0.6], [0.5, 0.6]], 1)
    A = np.stack([np.eye(2), np.array([[1.0, 0.01], [0.2, 1.0]])])
    B = np.stack([np.array([[1.0], [1.0]]), np.zeros((2, 1))])  # both uncontrollable
    K, ok = pl.gains(A, B)
    assert not ok.any() and np.all(np.isfinite(K))
    pl2 = PolePlacer([[0.5, 0.6, 0.7, 0.8]], 2)
    K2, ok2 = pl2.gains(np.eye(4)[None], np.zeros((1, 4, 2)))
    assert not ok2.any() and np.all(np.isfinite(K2))
    with pytest.raises(PlacementError, match="uncontrollable"):
        place_poles(np.eye(2), np.array([[1.0], [1.0]]), [0.5, 0.6])


def test_pole_equal_to_open_loop_eigenvalue_is_placed():
    # A - lambda I is singular for lambda = 0.5, so (A - lambda I)^-1 B f does not exist;
    # the pole is still placeable (the system is controllable): it must be placed.
    A = np.diag([0.5, 0.2, 0.9, -0.3])
    B = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, -1.0]])
    K, ok = PolePlacer([[0.5, 0.1, 0.3, 0.7]], 2).gains(A[None], B[None])
    assert ok[0]
    assert _rel_err(A, B, K[0], [0.5, 0.1, 0.3, 0.7]) < 1e-8


@pytest.mark.parametrize("noise", [0.0, 1e-9, 1e-3])
@pytest.mark.parametrize("which", ["single", "double", "with a pair"])
def test_requested_pole_at_an_open_loop_eigenvalue_of_a_4x2_system(rng, noise, which):
    # The defect found in review: diag(0.9, 0.8, 1.1, 1.2) + noise, one requested pole
    # equal to the (computed) eigenvalue near 0.9; ok was False and K zero.
    A = np.diag([0.9, 0.8, 1.1, 1.2]) + noise * rng.standard_normal((4, 4))
    B = rng.standard_normal((4, 2))
    lam = np.linalg.eigvals(A)
    l0 = float(lam[np.argmin(np.abs(lam - 0.9))].real)
    poles = {"single": [l0, 0.5, 0.3, 0.2], "double": [l0, l0, 0.3, 0.2],
             "with a pair": [0.5 + 0.1j, 0.5 - 0.1j, l0, 0.2]}[which]
    K, ok = PolePlacer([poles], 2).gains(A[None], B[None])
    assert ok[0] and np.isrealobj(K)
    assert _rel_err(A, B, K[0], poles) < 1e-7
    assert np.linalg.matrix_rank(control.ctrb(A, B)) == 4  # controllable: a valid request


@pytest.mark.parametrize("poles,msg", [([1.0, 0.5], "inside the unit circle"),
                                       ([0.5 + 0.9j, 0.5 - 0.9j], "inside the unit circle"),
                                       ([0.5 + 0.1j, 0.3], "conjugate"),
                                       ([0.5 + 0.1j, 0.5 + 0.1j], "conjugate"),
                                       ([0.5], "need 2 poles")])
def test_bad_poles(poles, msg):
    with pytest.raises(PoleError, match=msg):
        validate_poles(poles, 2, 1)


def test_multiplicity_above_inputs_rejected():
    with pytest.raises(PoleError, match="repeat"):
        validate_poles([0.5, 0.5, 0.5, 0.2], 4, 2)


def test_wrong_shapes():
    pl = PolePlacer([[0.5, 0.6]], 1)
    with pytest.raises(ShapeError, match="shape"):
        pl.gains(np.eye(3)[None], np.ones((1, 3, 1)))
    with pytest.raises(ShapeError):
        place_poles(np.eye(2), np.ones((3, 1)), [0.5, 0.6])


# ---- verified placements (issue 19): ill-conditioned gains that miss their poles


def _close_modes(step, n=6):
    """A with closely spaced eigenvalues 1, 1 + step, ... and b = ones: a Vandermonde
    controllability matrix, conditioned ~1e7 to ~1e11 for step 0.1 to 0.01."""
    return np.diag(1 + step * np.arange(n)), np.ones((n, 1))


CLOSE_POLES = [0.97, 0.965, 0.96, 0.955, 0.95, 0.945]


@pytest.mark.parametrize("step", [0.01, 0.02, 0.05, 0.1])
def test_ill_conditioned_gains_are_verified_and_replaced_to_the_tolerance(step):
    from mjfuzzy.ts.placement import PLACE_TOL, pole_error

    A, B = _close_modes(step)
    raw, _ = PolePlacer([CLOSE_POLES], 1, verify_cond=np.inf).gains(A[None], B[None])
    # the independent measure: numpy's eigenvalues of the closed loop, nearest to each pole
    miss = max(np.min(np.abs(np.linalg.eigvals(A - B @ raw[0]) - p)) for p in CLOSE_POLES)
    assert miss > PLACE_TOL  # Ackermann alone misses (the bug the check catches)
    K, ok = PolePlacer([CLOSE_POLES], 1).gains(A[None], B[None])
    assert ok[0]
    got = max(np.min(np.abs(np.linalg.eigvals(A - B @ K[0]) - p)) for p in CLOSE_POLES)
    assert got <= PLACE_TOL and pole_error(A - B @ K[0], CLOSE_POLES) == pytest.approx(got)


def test_a_gain_no_method_can_fix_counts_as_failed(monkeypatch):
    import scipy.signal

    def refuse(*a, **k):
        raise ValueError("no")

    monkeypatch.setattr(scipy.signal, "place_poles", refuse)
    A, B = _close_modes(0.02)
    K, ok = PolePlacer([CLOSE_POLES], 1).gains(A[None], B[None])
    assert not ok[0] and not K.any()  # flagged: the loop keeps its previous gain


def test_well_conditioned_gains_are_not_touched():
    rng = np.random.default_rng(5)
    A, B = np.eye(4) + 0.1 * rng.standard_normal((50, 1, 4, 4)), rng.standard_normal((50, 1, 4, 1))
    poles = [[0.5, 0.4, 0.3, 0.2]]
    a = PolePlacer(poles, 1).gains(A, B)
    b = PolePlacer(poles, 1, verify_cond=np.inf).gains(A, B)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
