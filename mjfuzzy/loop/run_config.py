"""What every run shares before it starts: the checks of its start, its divergence
bounds, and the JSON record of its configuration (one episode's or each of a batch's)."""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..plants.base import ParamSchedule, param_table
from ..scenario.controller_choice import check_controller
from ..scenario.nominal import check_estimates, run_bounds
from ..scenario.registry import Scenario
from ..scenario.settling import settle_from
from ..ts.affine import MODELS
from ..ts.estimator import EPS_FORMS, DeltaSchedule

__all__ = ["scenario_config", "check_start", "run_bounds", "outside_ranges"]


def outside_ranges(plant, x) -> list[str]:
    """Where the paper state ``x`` puts a state joint outside its range: one phrase per
    joint (empty: all inside, or not a MuJoCo plant)."""
    if not hasattr(plant, "spec"):
        return []
    model, out = plant.model, []
    for j, jm in enumerate(plant.spec.joints):
        jid = int(plant._jid[j])
        if not model.jnt_limited[jid]:
            continue
        lo, hi = (float(v) for v in model.jnt_range[jid])
        q = jm.offset + jm.sign * float(x[j])
        if not lo <= q <= hi:
            out.append(f"joint {jm.name!r} at qpos {q:.6g}, outside its range [{lo:.6g}, "
                       f"{hi:.6g}] (the state is sign * (qpos - offset))")
    return out


def check_start(scenario: Scenario, plant, params=None) -> None:
    """Everything about a run's start that can be checked without simulating.

    Raises
    ------
    ConfigError
        x0 of the wrong size, not finite or outside the run's bounds; a rule base for
        another state size; a schedule naming unknown parameters or invalid values.
    """
    n = plant.n_states
    x0 = np.asarray(scenario.x0, float)
    if x0.shape != (n,):
        raise ConfigError(f"x0 needs {n} values for plant {plant.name}; got {x0.size}")
    if not np.isfinite(x0).all():
        raise ConfigError(f"x0 must be finite; got {x0.tolist()}")
    bad = outside_ranges(plant, x0)
    if bad:  # (said before the bounds, which a joint's range sets for init's files)
        raise ConfigError(f"x0 = {x0.tolist()} puts {bad[0]}; start inside the range")
    bounds = run_bounds(scenario, plant)
    if (np.abs(x0) > bounds).any():
        raise ConfigError(f"x0 = {x0.tolist()} lies outside the run's bounds |x_i| <= "
                          f"{bounds.tolist()} (beyond them a run counts as diverged); start "
                          "inside them")
    if isinstance(scenario.delay, bool) or not isinstance(scenario.delay, (int, np.integer)) \
            or scenario.delay < 0:
        raise ConfigError(f"the input delay must be a whole number of control periods >= 0; "
                          f"got {scenario.delay!r}")
    if scenario.model not in MODELS:
        raise ConfigError(f"the model (--model, or model in a scenario file) must be one of "
                          f"{list(MODELS)}; got {scenario.model!r}")
    if scenario.eps_form not in EPS_FORMS:
        raise ConfigError(f"the step form (--eps-form, or eps_form in a scenario file) must be one "
                          f"of {list(EPS_FORMS)}; got "
                          f"{scenario.eps_form!r}")
    check_controller(scenario.controller)
    check_estimates(scenario.estimates)
    if not (np.isfinite(scenario.dead_zone) and scenario.dead_zone >= 0):
        raise ConfigError(f"the dead zone (--dead-zone, or dead_zone in a scenario file) must be a "
                          f"finite number >= 0; got "
                          f"{scenario.dead_zone!r}")
    if scenario.u_limits is not None:
        if scenario.u_max is not None:
            raise ConfigError("give one input limit: --u-max or --u-limits (a file: u_max or "
                              "limits on [[inputs]]), not both")
        lim = np.asarray(scenario.u_limits, float)
        if lim.shape != (plant.n_inputs, 2):
            raise ConfigError(f"the input limits (--u-limits, or limits on [[inputs]]) need "
                              f"LO, HI for each of the {plant.n_inputs} input(s); got "
                              f"{len(lim)}")
        # an input without limits is (-inf, inf): a file may limit some inputs only
        if np.isnan(lim).any() or not (lim[:, 0] < lim[:, 1]).all() \
                or np.isposinf(lim[:, 0]).any() or np.isneginf(lim[:, 1]).any():
            raise ConfigError(f"the input limits (--u-limits, or limits on [[inputs]]) need "
                              f"LO < HI for each input; got {lim.tolist()}")
    if scenario.rules.n_states != n:
        raise ConfigError(f"the rule base is for {scenario.rules.n_states} states, the plant "
                          f"has {n}")
    ParamSchedule(scenario.schedule).validate(plant.params if params is None else params)


def scenario_config(scenario: Scenario, plant, params=None) -> dict:
    """JSON-ready description of everything that defines a run.

    Call it before the run: ``plant.describe()`` holds the plant's parameters *now*, and a
    schedule changes them (the run's changes are in ``schedule`` and in the events).
    ``params``: the episode's own parameters where ``plant`` runs several episodes.
    """
    described = plant.describe()
    if params is not None:
        described["params"] = param_table(params)
    return {
        "scenario": scenario.name,
        "system": scenario.system,
        "description": scenario.summary(),
        "layout": scenario.layout,
        "plant": described,
        # the bounds in force (the scenario's where it gives them, else the plant's own):
        # beyond them the run counts as diverged
        "bounds": [float(b) for b in np.broadcast_to(run_bounds(scenario, plant),
                                                     (plant.n_states,))],
        "params": param_table(scenario.params),
        "schedule": ParamSchedule(scenario.schedule).describe(),
        "dt": scenario.dt,
        "rules": scenario.rules.describe(),
        "operating_points": scenario.x_ops.tolist(),
        "input_operating_points": scenario.u_ops.tolist(),
        "source": scenario.source,
        "poles": [[[complex(p).real, complex(p).imag] for p in row] for row in scenario.poles],
        "init": scenario.init,
        "delta": DeltaSchedule(scenario.delta).describe(),
        "x0": list(scenario.x0),
        "settle": settle_from(scenario.settle).describe(),
        "equilibrium": scenario.equilibrium,
        "u_max": scenario.u_max,
        "u_limits": None if scenario.u_limits is None else [list(p) for p in scenario.u_limits],
        "plant_input_limits": [[float(a), float(b)] for a, b in
                               zip(*plant.input_limits(), strict=True)]
        if hasattr(plant, "input_limits") else None,
        "noise_std": scenario.noise_std,
        "seed": scenario.seed,
        "delay": int(scenario.delay),
        "model": scenario.model,
        "eps_form": scenario.eps_form,
        "dead_zone": float(scenario.dead_zone),
        "controller": {"name": scenario.controller},
        "estimates": scenario.estimates,
        "lqr_weights": None if scenario.lqr_Q is None and scenario.lqr_R is None else
        {"Q": scenario.lqr_Q, "R": scenario.lqr_R},
        "choices": scenario.choices,
    }
