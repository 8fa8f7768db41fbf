"""The numba engine equals the numpy reference (each kernel, and whole closed loops), and
places the requested poles (python-control independent check: the eigenvalues)."""

import numpy as np
import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.loop.batch import perturbed, simulate_batch
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.ts.estimator import adaptation_gain, predict_next_state, update_consequents
from mjfuzzy.ts.fuzzy import FuzzySet, RuleBase
from mjfuzzy.ts.kernels import CompiledController
from mjfuzzy.ts.membership import (
    Complement,
    Gaussian,
    Sigmoid,
    SigmoidBand,
    Trapezoidal,
    Triangular,
)
from mjfuzzy.ts.placement import PolePlacer

pytest.importorskip("numba")


def _rules():
    a = (FuzzySet("g", Gaussian(0.1, 0.4), 0.0), FuzzySet("not g", Complement(Gaussian(0.1, 0.4)),
                                                            1.0),
         FuzzySet("tri", Triangular(-1.0, 0.0, 0.5), 0.0))
    b = (FuzzySet("s", Sigmoid(0.2, -3.0), 0.0), FuzzySet("band", SigmoidBand(-0.5, 0.5, 7.0), 0.0),
         FuzzySet("trap", Trapezoidal(-np.inf, -np.inf, 0.0, 1.0), 0.0),
         FuzzySet("not not band", Complement(Complement(SigmoidBand(-0.5, 0.5, 7.0))), 0.0))
    return RuleBase.grid(4, (0, 2), (a, b))


def test_membership_and_weights_equal_numpy():
    rules = _rules()
    cc = CompiledController(rules, PolePlacer([[0.5, 0.4, 0.3, 0.2]] * rules.n_rules, 2))
    Y = np.random.default_rng(0).uniform(-2, 2, (300, 4))
    a_np, v_np = rules.alpha(Y)
    from mjfuzzy.ts import kernels

    a_nb, v_nb = np.empty_like(a_np), np.empty(300, bool)
    cr = cc.rules
    kernels._alpha(Y, cr.premises, cr.code, cr.par, cr.flips, cr.n_sets, cr.index, cc.floor,
                   a_nb, v_nb)
    # tanh/exp differ from numpy's SIMD versions in the last bit; 1 - mu near mu = 1 and
    # the normalization make that ~1e-14
    np.testing.assert_allclose(a_nb, a_np, rtol=0, atol=1e-13)
    assert np.array_equal(v_nb, v_np)


@pytest.mark.parametrize("n,m", [(2, 1), (3, 1), (4, 2), (3, 2)])
def test_placement_equals_numpy_and_places_the_poles(n, m):
    rng = np.random.default_rng(n * 10 + m)
    poles = {2: [0.7 + 0.02j, 0.7 - 0.02j], 3: [0.5, 0.3 + 0.1j, 0.3 - 0.1j],
             4: [0.1 + 0.1j, 0.1 - 0.1j, 0.4 + 0.2j, 0.4 - 0.2j]}[n]
    placer = PolePlacer([poles, poles], m)
    A = np.eye(n) + 0.1 * rng.standard_normal((64, 2, n, n))
    B = rng.standard_normal((64, 2, n, m))
    K_np, ok_np = placer.gains(A, B)
    cc = CompiledController(RuleBase.grid(n, (0,), ((FuzzySet("a", Gaussian(0, 1), 0.0),
                                                     FuzzySet("b", Gaussian(1, 1), 1.0)),)),
                            placer)
    Y = np.zeros((64, n))
    _, _, K_nb, ok_nb, _ = cc.controller(Y, A, B, np.zeros_like(K_np), np.full((64, m), np.inf),
                                         False)
    assert np.array_equal(ok_nb, ok_np) and ok_np.mean() > 0.9
    scale = np.abs(K_np).max(axis=(-2, -1), keepdims=True)
    np.testing.assert_allclose(K_nb[ok_np], K_np[ok_np], rtol=0,
                               atol=1e-9 * float(scale.max()))
    eig = np.sort_complex(np.linalg.eigvals(A - B @ K_nb)[ok_np])
    np.testing.assert_allclose(eig, np.broadcast_to(np.sort_complex(np.asarray(poles)),
                                                    eig.shape), atol=1e-7)


def test_estimator_equals_numpy():
    rng = np.random.default_rng(1)
    E, r, n, m = 50, 3, 4, 2
    alpha = rng.dirichlet(np.ones(r), E)
    A, B = rng.standard_normal((E, r, n, n)), rng.standard_normal((E, r, n, m))
    Y, U, Yn = rng.standard_normal((E, n)), rng.standard_normal((E, m)), rng.standard_normal((E, n))
    delta = rng.uniform(0.1, 1.9, E)
    Y[3], U[3] = 0.0, 0.0  # no excitation: no update
    xh = predict_next_state(alpha, A, B, Y, U)
    eps, exc = adaptation_gain(delta, alpha, Y, U)
    An, Bn = update_consequents(A, B, eps, alpha, xh - Yn, Y, U)
    cc = CompiledController(RuleBase.grid(n, (0,), ((FuzzySet("a", Gaussian(0, 1), 0.0),),)),
                            PolePlacer([[0.5, 0.4, 0.3, 0.2]], m))
    out = cc.estimator(alpha, A, B, Y, U, Yn, delta)
    for got, want in zip(out, (xh, xh - Yn, eps, exc, An, Bn), strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14)
    assert not out[3][3] and out[2][3] == 0.0


@pytest.mark.parametrize("name,layout", [("pendulum", "paper"), ("arm", "pairs"),
                                         ("arm", "grid")])
def test_closed_loops_equal_numpy(name, layout):
    sc = get_scenario(name, layout)
    for kind in ("analytic", "mujoco"):
        a = simulate(sc, make_plant(sc, kind), engine="numpy")
        b = simulate(sc, make_plant(sc, kind), engine="numba")
        assert (a.status, a.diverged_step) == (b.status, b.diverged_step)
        upto = None if name == "pendulum" else 51  # the arm amplifies round-off
        for key in ("x", "u", "A_hat", "B_hat", "e"):
            va, vb = a.arrays[key][:upto], b.arrays[key][:upto]
            scale = max(1.0, float(np.nanmax(np.abs(va))))
            np.testing.assert_allclose(vb, va, rtol=0, atol=1e-7 * scale, err_msg=key)
        assert b.config["engine"] == "numba" and a.config["engine"] == "numpy"


def test_batches_and_overflow_on_the_numba_engine():
    sc = get_scenario("pendulum")
    starts = perturbed(sc, 3, 0.05) + [sc.replace(x0=(0.0, 1e308))]
    batch = simulate_batch(starts, engine="numba")
    assert batch.status[3] == "diverged" and batch.diverged[3] == 0
    assert [e["kind"] for e in batch.events[3]] == ["overflow"]
    for i in range(3):
        alone = simulate(starts[i], engine="numba")
        np.testing.assert_array_equal(batch.episode(i).x, alone.x)


def test_what_the_numba_engine_cannot_compile_is_a_clear_error():
    sc = get_scenario("pendulum")

    class Odd(PolePlacer):
        pass

    with pytest.raises(ConfigError, match="other than mjfuzzy's PolePlacer runs on the numpy"):
        simulate(sc, engine="numba", placer=Odd(sc.poles, 1))
    with pytest.raises(ConfigError, match="engine must be one of"):
        simulate(sc, engine="fortran")


def test_the_numba_engine_verifies_ill_conditioned_gains_like_numpy():
    A = np.diag(1 + 0.02 * np.arange(6))[None, None]
    B = np.ones((1, 1, 6, 1))
    poles = [0.97, 0.965, 0.96, 0.955, 0.95, 0.945]
    placer = PolePlacer([poles], 1)
    K_np, ok_np = placer.gains(A, B)
    cc = CompiledController(RuleBase(6, (0,), ((FuzzySet("a", Gaussian(0, 1), 0.0),),), ((0,),)),
                            placer)
    _, _, K_nb, ok_nb, _ = cc.controller(np.zeros((1, 6)), A, B, np.zeros_like(K_np),
                                         np.full((1, 1), np.inf), False)
    assert ok_nb[0, 0] and ok_np[0, 0]
    np.testing.assert_allclose(K_nb, K_np, rtol=1e-9)  # the same scipy re-placement
