"""The nominal model apart from the true plant.

A mismatch experiment has two models of one system:

* the **nominal** model: what the designer believes, i.e. the scenario's plant with its
  own parameters (a scenario file's MJCF with the model's own masses, the paper's Euler
  model with the file's ``[params]``, or the paper's printed matrices);
* the **true** plant: the nominal one plus what the experiment changes (sweep axes on
  parameters and model fields, the schedule, a foreign model's masses).

Everything the controller is given comes from the nominal model: the initial estimates
(``init = "plant"`` linearizes the *nominal* plant), the affine model's offsets, the LQR
linearization at the origin. :func:`with_nominal` fixes them on the scenario *before*
the experiment changes the plant, so no later change can leak into them. With
``estimates = "true"`` (the oracle start, named as such) the initial estimates are the
true plant's own local models instead, whatever ``init`` says.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ConfigError
from ..plants.base import AnalyticPlant
from ..plants.equilibrium import holding_input, is_held
from ..ts.affine import local_offsets
from ..ts.pdc import pdc_control
from ..ts.placement import PolePlacer
from .weights import bryson_scales, check_weights

__all__ = ["ESTIMATES", "with_nominal", "check_estimates", "input_bounds", "limit_ratios",
           "with_weights", "run_bounds"]

#: ``nominal``: the initial estimates from the nominal model (the default);
#: ``true``: from the true plant (an oracle start).
ESTIMATES = ("nominal", "true")


def check_estimates(value, where: str = "estimates") -> str:
    """``value`` if it is one of :data:`ESTIMATES`, else a one-line ConfigError."""
    if value not in ESTIMATES:
        raise ConfigError(f"{where} must be one of {list(ESTIMATES)} ('nominal': the "
                          f"designer's model; 'true': the true plant's, an oracle); got "
                          f"{value!r}")
    return value


def with_nominal(scenario, plant):
    """The scenario with everything the controller takes from the nominal model fixed.

    Parameters
    ----------
    scenario : Scenario
        Its parameters are the nominal ones (call this before an experiment changes them).
    plant : Plant
        The nominal plant: the scenario's plant with those parameters and without the
        experiment's model-field changes.

    Returns
    -------
    Scenario
        ``A0``, ``B0`` (and ``D0`` for the affine model) from ``plant``'s own local models
        where the scenario has none (``init = "plant"``), and ``nominal_origin``: the
        nominal model linearized at x = 0, u = 0 (the LQR's model), and for the affine
        model ``nominal_offset``, its offset there.
        ``lqr_Q``, ``lqr_R`` where the scenario gives none: Bryson's rule
        (:func:`~mjfuzzy.scenario.weights.with_weights`).
    """

    check_estimates(scenario.estimates)
    if scenario.equilibrium == "hold":
        if scenario.ops_u is not None:
            raise ConfigError("[init] equilibrium = 'hold' sets each rule's input operating "
                              "point; the layout gives u_ops too: drop one of them")
        scenario = dataclasses.replace(scenario, ops_u=holding_inputs(scenario, plant),
                                       equilibrium="held")
    n = plant.n_states
    u0 = origin_input(scenario, plant)
    A, B = plant.linearize(np.zeros(n), u0)
    changes = {"nominal_origin": (A, B)}
    if scenario.model == "affine":  # the offset the LQR's feedforward holds at x = 0
        f0 = np.asarray(_step_map(plant)(np.zeros((1, n)), u0[None]), float)[0]
        changes["nominal_offset"] = tuple(float(v) for v in f0 - np.asarray(B) @ u0)
        if np.any(u0 != 0):
            changes["origin_u"] = tuple(float(v) for v in u0)
    if scenario.A0 is None and scenario.estimates == "nominal":
        x_ops, u_ops = scenario.x_ops, scenario.u_ops
        A0, B0 = plant.linearize(x_ops, u_ops)
        changes.update(A0=A0, B0=B0)
        if scenario.model == "affine":
            changes["D0"] = local_offsets(_step_map(plant), A0, B0, x_ops, u_ops)
        choices = {**scenario.choices, "A0, B0": "the nominal plant's own Te-step Jacobians "
                   "(eq. 6) at the rule operating points, with its own parameters (before "
                   "any change the experiment makes to the true plant)"}
        changes["choices"] = choices
    # the LQR's weights where the scenario gives none: Bryson's rule on this nominal plant
    return with_weights(dataclasses.replace(scenario, **changes), plant)


def origin_input(scenario, plant) -> np.ndarray:
    """The input the origin's model is linearized at (``Scenario.origin_u``): on the
    affine model whose rules hold their points (``equilibrium = "hold"``, resolved), the
    origin rule's holding input, or the input that holds the origin where no rule sits
    there; 0 otherwise, and where nothing inside the limits holds the origin."""
    m = plant.n_inputs
    if scenario.model != "affine" or scenario.equilibrium != "held":
        return np.zeros(m)
    x_ops = np.asarray(scenario.x_ops, float)
    at_origin = np.nonzero(np.all(x_ops == 0, axis=1))[0]
    if at_origin.size and scenario.ops_u is not None:
        return np.asarray(scenario.ops_u, float)[at_origin[0]].copy()
    eq = holding_input(plant, np.zeros(plant.n_states), bounds=input_bounds(scenario, plant))
    return np.asarray(eq.u, float) if is_held(eq, plant._vadr) else np.zeros(m)


def input_bounds(scenario, plant) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` per input: the plant's own limits (an MJCF's ctrlrange) within the
    scenario's ``u_limits`` or ``u_max``."""
    lo, hi = plant.input_limits()
    if scenario.u_limits is not None:
        lim = np.asarray(scenario.u_limits, float)
        lo, hi = np.maximum(lo, lim[:, 0]), np.minimum(hi, lim[:, 1])
    elif scenario.u_max is not None:
        lo, hi = np.maximum(lo, -np.asarray(scenario.u_max)), np.minimum(hi, scenario.u_max)
    return lo, hi


def limit_ratios(u, lo, hi) -> np.ndarray:
    """Each input of ``u`` as a multiple of its limit on its side (``u / hi`` where u >= 0,
    ``u / lo`` below; 0 where that side is unlimited or both are 0): above 1, the input
    would be clipped."""
    u = np.asarray(u, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(u >= 0, u / hi, u / lo)
    return np.where(np.isfinite(ratio), ratio, 0.0)


def run_bounds(scenario, plant) -> np.ndarray:
    """|x_i| beyond which the run is diverged: the scenario's bounds, else the plant's."""
    return plant.bounds if scenario.bounds is None else np.asarray(scenario.bounds, float)


def _first_pdc_command(scenario, plant) -> np.ndarray:
    """The PDC law's command at k = 0 from x0 on the initial estimates (the nominal
    plant's local models where the scenario gives none)."""
    x0 = np.asarray(scenario.x0, float)
    A0, B0 = scenario.A0, scenario.B0
    if A0 is None or B0 is None:
        A0, B0 = plant.linearize(scenario.x_ops, scenario.u_ops)
    K, ok = PolePlacer(scenario.poles, np.shape(B0)[-1]).gains(np.asarray(A0), np.asarray(B0))
    if not np.all(ok):
        return np.zeros(np.shape(B0)[-1])
    alpha, _ = scenario.rules.alpha(x0)
    return np.asarray(pdc_control(alpha, K, x0), float)


def with_weights(scenario, plant):
    """The scenario with its LQR weights resolved: those it gives, Bryson's rule for the
    ones it does not (on its own x0, divergence bounds and input limits with ``plant``,
    the nominal plant); its ``choices`` say which.

    Call it on the scenario as the episodes will run it (input limits applied) but before
    x0 is perturbed, so that every episode of a batch has the same weights.
    """
    if scenario.lqr_Q is not None and scenario.lqr_R is not None:
        return scenario
    n, m = len(scenario.x0), plant.n_inputs
    lo, hi = input_bounds(scenario, plant)
    try:
        first = _first_pdc_command(scenario, plant)
    except (ValueError, np.linalg.LinAlgError):  # (the run says what is wrong)
        first = None
    center = holding_origin(scenario)
    x_max, u_max = bryson_scales(scenario.x0, np.broadcast_to(run_bounds(scenario, plant),
                                                              (n,)), lo, hi, first, center)
    Q = scenario.lqr_Q if scenario.lqr_Q is not None else np.diag(1.0 / x_max ** 2)
    R = scenario.lqr_R if scenario.lqr_R is not None else np.diag(1.0 / u_max ** 2)
    Q, R = check_weights(Q, R, n, m)
    what = []
    if scenario.lqr_Q is None:
        what.append(f"Q = diag(1 / x_max^2), x_max = {_show(x_max)} (the start's scale "
                    "max|x0_i|, capped by each state's divergence bound)")
    if scenario.lqr_R is None:
        what.append(f"R = diag(1 / u_max^2), u_max = {_show(u_max)} (each input's limit"
                    + ("" if center is None else f" measured from u_eq = {_show(center)}, "
                       "the input that holds the origin on the affine model")
                    + "; without one, the PDC law's first command from x0)")
    choices = {**scenario.choices, "Q, R": "Bryson's rule: " + "; ".join(what)}

    def tup(a):
        return tuple(map(tuple, np.asarray(a, float).tolist()))
    return dataclasses.replace(scenario, lqr_Q=tup(Q), lqr_R=tup(R), choices=choices)


def holding_origin(scenario) -> np.ndarray | None:
    """The affine model's u_eq = -B^+ d at the origin (the LQR's feedforward, from the
    scenario's nominal model: :func:`with_nominal` sets ``nominal_origin`` and
    ``nominal_offset``); None for the linear model, where the law moves about 0."""
    if scenario.model != "affine" or scenario.nominal_offset is None \
            or scenario.nominal_origin is None:
        return None
    B0 = np.asarray(scenario.nominal_origin[1], float)
    return -np.linalg.pinv(B0) @ np.asarray(scenario.nominal_offset, float)


def _show(v) -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in np.asarray(v, float)) + "]"


def holding_inputs(scenario, plant) -> np.ndarray:
    """``[init] equilibrium = "hold"``: the input that holds each rule's operating point
    at rest on the nominal plant (:func:`~mjfuzzy.plants.equilibrium.holding_input`),
    shape (r, m).

    Raises
    ------
    ConfigError
        The plant has no inverse dynamics (not MuJoCo), an operating point needs a force
        the inputs cannot give, or its holding input lies outside the input limits.
    """

    if not hasattr(plant, "smooth_model"):
        raise ConfigError("equilibrium = 'hold' needs a MuJoCo plant (inverse dynamics); "
                          f"{plant.name} has none")
    lo, hi = input_bounds(scenario, plant)
    out = []
    for i, x in enumerate(scenario.x_ops):
        eq = holding_input(plant, x, bounds=(lo, hi))
        if not is_held(eq, plant._vadr):
            raise ConfigError(f"[init] equilibrium = 'hold': rule {i + 1}'s operating point "
                              f"{np.round(x, 4).tolist()} needs generalized forces "
                              f"{np.round(eq.needed, 4).tolist()} that the inputs cannot give "
                              f"within the input limits {np.c_[lo, hi].tolist()} (left over: "
                              f"{np.round(eq.residual, 4).tolist()}); move the operating point, "
                              "raise the limits or map more actuators")
        if (eq.u < lo - 1e-12).any() or (eq.u > hi + 1e-12).any():
            raise ConfigError(f"[init] equilibrium = 'hold': rule {i + 1}'s operating point "
                              f"{np.round(x, 4).tolist()} is held by u = "
                              f"{np.round(eq.u, 4).tolist()}, outside the input limits "
                              f"{np.c_[lo, hi].tolist()}; move it or raise the limits")
        out.append(eq.u)
    return np.asarray(out)


def _step_map(plant):

    if isinstance(plant, AnalyticPlant):
        return lambda x, u: plant.transition(x, u, plant.params, plant.dt)
    if not hasattr(plant, "transition"):
        raise ConfigError(f"plant {plant.name!r} has no one-period map; the affine model "
                          "needs one")
    if hasattr(plant, "local_map"):  # the map the local models come from (smooth terms)
        return lambda x, u: plant.local_map(x, u)
    return lambda x, u: plant.transition(x, u)
