"""What ``mjfuzzy check`` says about failures a run could miss or cannot avoid: states with
no finite bound, joints outside the state that could fall with no bound to see it, a
floating base that makes the equilibrium unjudgeable from a model at rest, and a first
command the actuators cannot give.
"""

from __future__ import annotations

import numpy as np

from ..errors import MjfuzzyError
from ..loop.controllers import lqr_gain
from ..loop.simulate import run_bounds
from ..plants.inventory import joints_of
from ..scenario.nominal import input_bounds, limit_ratios
from ..scenario.weights import check_weights
from ..ts.pdc import pdc_control
from ..ts.placement import PolePlacer
from .init_bounds import outside_bounds, robot_joints

__all__ = ["base_joints", "bound_findings", "first_commands", "first_command_ratios",
           "command_findings"]


def base_joints(model, state_labels) -> list[str]:
    """The joints outside the state that carry the robot as a whole under gravity: a free
    joint, or a hinge or slide of a body attached to the world (a planar base's root
    joints), in the robot's tree (:func:`~mjfuzzy.onboard.init_bounds.robot_joints`). Where
    there is one, a model held at rest (``mj_inverse``) is not what a run does: the base
    falls, lands, pushes on the ground."""
    if not np.any(np.asarray(model.opt.gravity) != 0):
        return []
    out = []
    robot = set(robot_joints(model, state_labels))
    for j in joints_of(model):
        if j.index not in robot or j.type == "ball":
            continue
        body = int(model.jnt_bodyid[j.index])
        if j.type == "free" or int(model.body_parentid[body]) == 0:
            out.append(j.label)
    return out


def bound_findings(scenario, plant, finding) -> list:
    """Findings on the failure bounds: positions with none (a warning: a spinning or fallen
    joint then counts as bounded), velocities with none (a note), the ``[[outside]]``
    bounds given, and joints outside the state that ``mjfuzzy init`` would bound but the
    file does not (a warning: a fallen robot would count as settled)."""
    n = plant.n_states
    bounds = np.broadcast_to(run_bounds(scenario, plant), (n,))
    names = list(scenario.state_names) if len(scenario.state_names) == n else \
        [f"x{i + 1}" for i in range(n)]
    limited = set()
    model = getattr(plant, "model", None)
    if model is not None:  # a joint's range stops it: the limit status sees it
        joints = {j.label: j for j in joints_of(model)}
        limited = {i for i, jm in enumerate(plant.spec.joints)
                   if joints[jm.name].range is not None}
        names = [jm.name for jm in plant.spec.joints] + [f"{jm.name} velocity"
                                                         for jm in plant.spec.joints]
    half = n // 2
    loose = [names[i] for i in range(half) if not np.isfinite(bounds[i]) and i not in limited]
    out = []
    if loose:
        out.append(finding("warning", "bounds", f"position(s) {loose} have no finite bound: a "
                           "joint that falls or spins away there counts as bounded, never as "
                           "diverged; give [[states]] bound = ... (mjfuzzy init writes one: "
                           "pi/2 for an unactuated hinge, pi for an actuated one)"))
    fast = [names[i] for i in range(half, n) if not np.isfinite(bounds[i])]
    if fast:
        out.append(finding("note", "bounds", f"velocities {fast} have no bound ([[states]] "
                           "velocity_bound); a position bound still catches a joint that "
                           "spins away"))
    if model is None:
        return out
    state = {jm.name for jm in plant.spec.joints}
    given = {b.joint for b in plant.spec.outside}
    if given:
        out.append(finding("note", "outside", f"joints outside the state with a failure "
                           f"bound ([[outside]]): {sorted(given)}"))
    missing = [b.joint for b, _ in outside_bounds(model, state) if b.joint not in given]
    if missing:
        out.append(finding("warning", "outside", f"joints outside the state with no failure "
                           f"bound: {missing}: a robot that falls or swings away there "
                           "still counts as settled when its state joints settle; give "
                           "[[outside]] tables (mjfuzzy init writes them)"))
    return out


def first_commands(scenario, plant) -> dict[str, np.ndarray]:
    """Each linear controller's first command from x0, ``{name: u}``: the PDC family's
    (adaptive and fixed place the initial estimates' gains; the oracle the true plant's,
    equal at k = 0 unless the estimates start elsewhere) and LQR's on the nominal model at
    the origin. Raises MjfuzzyError where the gains cannot be computed."""
    x0 = np.asarray(scenario.x0, float)
    A0, B0 = scenario.A0, scenario.B0
    if A0 is None or B0 is None:
        A0, B0 = plant.linearize(scenario.x_ops, scenario.u_ops)
    K, _ = PolePlacer(scenario.poles, B0.shape[-1]).gains(A0, B0)
    alpha, _ = scenario.rules.alpha(x0)
    out = {"pdc": np.asarray(pdc_control(alpha, K, x0), float)}
    A, B = plant.linearize(np.zeros((1, len(x0))), np.zeros((1, B0.shape[-1])))
    Q, R = check_weights(scenario.lqr_Q, scenario.lqr_R, len(x0), B0.shape[-1])
    out["lqr"] = -lqr_gain(A[0], B[0], Q, R) @ x0
    return out


def first_command_ratios(scenario, plant, spread: float) -> dict[str, float]:
    """The largest first command of each linear controller (:func:`first_commands`) from x0
    and the corners x0 +- spread (a sweep's starts), as a multiple of the input limits
    (0: no limits)."""
    lo, hi = input_bounds(scenario, plant)
    x0 = np.asarray(scenario.x0, float)
    worst = {}
    for corner in (x0, x0 - spread, x0 + spread):
        for who, u in first_commands(scenario.replace(x0=tuple(corner)), plant).items():
            r = float(np.max(limit_ratios(u, lo, hi), initial=0.0))
            worst[who] = max(worst.get(who, 0.0), r)
    return worst


#: What each entry of :func:`first_commands` stands for, and what makes it fit.
_WHO = {"pdc": "the PDC gains (adaptive, fixed, oracle)", "lqr": "LQR"}
_FIX = {"pdc": "give slower poles (mjfuzzy init picks the fastest that fit), a smaller x0 "
               "or larger limits",
        "lqr": "give a larger R in [controller] (the default, Bryson's rule, weighs u by "
               "1 / u_max^2 but does not bound the first command), a smaller x0 or larger "
               "limits"}


def command_findings(scenario, plant, finding) -> list:
    """A warning for each linear controller whose first command from x0 exceeds an input
    limit, with the ratio: such a law saturates from the start, and a study's verdict on it
    is about the actuator, not the law."""
    lo, hi = input_bounds(scenario, plant)
    if not (np.isfinite(lo).any() or np.isfinite(hi).any()):
        return []
    try:
        commands = first_commands(scenario, plant)
    except (MjfuzzyError, np.linalg.LinAlgError, ValueError):
        return []  # (the local-model findings say why the gains fail)
    out = []
    for who, u in commands.items():
        ratio = limit_ratios(u, lo, hi)
        worst = int(np.argmax(ratio))
        if ratio[worst] > 1:
            out.append(finding("warning", "first command", f"{_WHO[who]}: the first command "
                               f"from x0 is {np.round(u, 4).tolist()}, {ratio[worst]:.3g} x "
                               f"input {worst + 1}'s limit [{lo[worst]:g}, {hi[worst]:g}]: it "
                               f"saturates from the start; {_FIX[who]}"))
        else:
            out.append(finding("note", "first command", f"{_WHO[who]}: the first command from "
                               f"x0 is {ratio[worst]:.2g} x the limit"))
    return out
