"""Everything about a scenario that can be judged without simulating it.

``mjfuzzy check FILE`` prints these findings and exits non-zero on an error; ``run``,
``compare`` and ``video`` take the same findings first and refuse the ones marked
``refuse`` (x0 outside a joint's range, local models that are not finite); batches and
sweeps check every start against the joint ranges.

Findings, in order: the timing (Te against the model's timestep); the start (x0 inside
every joint's range); each rule's local model (finite, controllable by the PBH test,
with its condition number); the equilibrium residual at the origin and at each rule's
operating point (MuJoCo's inverse dynamics: the generalized force needed to hold it,
against what the actuators can give); notes on frictionloss, servos and tendons; a
frictionloss the linear law cannot break inside the settle band, and contacts at a rule's
operating point (:mod:`~mjfuzzy.onboard.operating_checks`); and the settle and divergence
thresholds that will apply.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import ConfigError, MjfuzzyError
from ..loop.disturb import resolve_disturbances
from ..loop.run_config import outside_ranges
from ..loop.simulate import run_bounds
from ..plants.base import AnalyticPlant
from ..plants.batch import SingleBatch
from ..plants.equilibrium import actuator_map, holding_input, is_held, residual, state_acceleration
from ..plants.inventory import actuators_of, joints_of
from ..scenario.nominal import input_bounds
from ..scenario.settling import settle_from
from ..ts.placement import PolePlacer, place_poles
from .failures import base_joints, bound_findings, command_findings
from .operating_checks import constraint_findings, operating_findings

__all__ = ["Finding", "preflight", "pbh", "refuse_problems", "outside_ranges", "LEVELS",
           "ILL_CONDITIONED"]

#: ``error``: the run cannot do what the file asks (``check`` exits 1); ``warning``: it
#: runs, but a result will likely be wrong or surprising; ``note``: what will apply.
LEVELS = ("error", "warning", "note")

#: PBH condition numbers above this are reported as ill-conditioned (gains then miss
#: their poles by more than placement's tolerance, see :mod:`mjfuzzy.ts.placement`).
ILL_CONDITIONED = 1e8

#: Below this ratio of the PBH matrix's smallest to largest singular value a rule's
#: local model counts as uncontrollable.
UNCONTROLLABLE = 1e-10


@dataclass(frozen=True)
class Finding:
    """One line of ``mjfuzzy check``: its level, what it is about and what it says.

    ``refuse``: ``run`` refuses to simulate (the result would be meaningless)."""

    level: str
    topic: str
    text: str
    refuse: bool = False

    def line(self) -> str:
        return f"{self.level:7s} {self.topic}: {self.text}"


def pbh(A, B) -> tuple[bool, float, complex | None]:
    """The PBH (Popov-Belevitch-Hautus) test of ``(A, B)``.

    ``[A - lam I, B]`` has full row rank for every eigenvalue ``lam`` of A iff the pair
    is controllable. Returns ``(controllable, cond, worst_lam)``: ``cond`` is the largest
    over the eigenvalues of ``sigma_max / sigma_min`` of that matrix (inf where it loses
    rank), ``worst_lam`` the eigenvalue it was worst at.
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    n = A.shape[0]
    worst, worst_lam = 0.0, None
    for lam in np.linalg.eigvals(A):
        s = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        ratio = s[-1] / s[0] if s[0] > 0 else 0.0
        cond = np.inf if ratio == 0 else 1.0 / ratio
        if cond > worst or worst_lam is None:
            worst, worst_lam = cond, complex(lam)
    return bool(1.0 / worst >= UNCONTROLLABLE), float(worst), worst_lam


def preflight(scenario, plant) -> list[Finding]:
    """The findings on ``scenario`` run on ``plant`` (the nominal plant, as built).

    Parameters
    ----------
    scenario : Scenario
        After :func:`~mjfuzzy.scenario.nominal.with_nominal` (its A0, B0 are what the
        controller starts from).
    plant : Plant
    """
    out = []
    mujoco_plant = hasattr(plant, "smooth_model")
    if mujoco_plant:
        out += _timing(plant)
        out += _ranges(scenario, plant)
    out += _local_models(scenario, plant)
    out += _equilibria(scenario, plant, mujoco_plant)
    if mujoco_plant:
        out += _physics_notes(plant)
        out += operating_findings(scenario, plant, Finding)
        out += constraint_findings(scenario, plant, Finding)
    out += _thresholds(scenario, plant)
    out += _disturbances(scenario, plant)
    out += bound_findings(scenario, plant, Finding)
    out += command_findings(scenario, plant, Finding)
    return out


def _disturbances(scenario, plant) -> list[Finding]:
    """Each disturbance resolved against the plant as a run resolves it: one that never
    reaches it (a body or joint the model lacks, a MuJoCo target on an analytic plant, a
    size of the wrong length, a window after the run's end) is refused."""
    if not scenario.disturbances:
        return []
    try:
        d = resolve_disturbances([scenario], SingleBatch(plant), int(scenario.steps),
                                 plant.n_states, plant.n_inputs)
    except MjfuzzyError as exc:
        return [Finding("error", "disturbances", str(exc), refuse=True)]
    targets = ", ".join(x.on for x in scenario.disturbances)
    return [Finding("note", "disturbances", f"{len(scenario.disturbances)} acting on "
                    f"{d.width} channel(s): {targets}")]


def refuse_problems(findings, where: str = "") -> None:
    """Raise the first finding that ``run`` refuses, as a one-line ConfigError."""
    for f in findings:
        if f.refuse:
            raise ConfigError(f"{where}{f.topic}: {f.text}")


# ----------------------------------------------------------------------------- sections

def _timing(plant) -> list[Finding]:

    m = plant.model
    name = mujoco.mjtIntegrator(m.opt.integrator).name[6:]
    return [Finding("note", "timing", f"Te = {plant.dt:g} s = {plant.substeps} x the model's "
                    f"timestep {m.opt.timestep:g} s ({name})")]


def _ranges(scenario, plant) -> list[Finding]:
    """x0 (refused) and the operating points (warned) inside each state joint's range."""
    out = []
    for where in outside_ranges(plant, np.asarray(scenario.x0, float)):
        out.append(Finding("error", "range", f"x0 puts {where}; start inside the range (x0 "
                           "in the file, or --x0)", refuse=True))
    for i, xo in enumerate(np.asarray(scenario.x_ops, float)):
        for where in outside_ranges(plant, xo):
            out.append(Finding("warning", "range", f"rule {i + 1}'s operating point puts "
                               f"{where}: its local model is of a pose the joint cannot "
                               "reach"))
    if not out and plant.spec.joints:
        out.append(Finding("note", "range", "x0 and every operating point lie inside the "
                           "state joints' ranges"))
    return out


def _local_models(scenario, plant) -> list[Finding]:
    out = []
    A0, B0 = scenario.A0, scenario.B0
    where = {"plant": "the nominal plant's Te-step Jacobians"}.get(scenario.init,
                                                                    f"init = {scenario.init}")
    if A0 is None or B0 is None:  # estimates = "true": the plant's own, as the run takes
        A0, B0 = plant.linearize(scenario.x_ops, scenario.u_ops)
        where = "the plant's own Te-step Jacobians"
    for i, (A, B) in enumerate(zip(A0, B0, strict=True)):
        topic = f"rule {i + 1}"
        if not (np.isfinite(A).all() and np.isfinite(B).all()):
            out.append(Finding("error", topic, "its local model (" + where + ") is not "
                               "finite: the physics returned NaN or inf at the operating "
                               f"point {np.round(scenario.x_ops[i], 4).tolist()} (a servo's "
                               "gear or gain far too large, or a state the model cannot "
                               "take)", refuse=True))
            continue
        ok, cond, lam = pbh(A, B)
        wild = float(np.max(np.abs(np.linalg.eigvals(A))))
        if wild > 10:  # a Te-step map whose modes grow 10x per step: not a physical model
            out.append(Finding("error", topic, f"its local model is numerically unstable (an "
                               f"eigenvalue of A of size {wild:.3g} per Te step): the physics "
                               "is stiff at this timestep, e.g. a servo's gain or an inherited "
                               "gear far too large (see the servo notes), or too few substeps",
                               ))
        elif not ok:
            out.append(Finding("error", topic, f"(A, B) is uncontrollable (PBH test fails at "
                               f"eigenvalue {lam:.4g}, condition {cond:.3g}): no gain places "
                               "its poles; map an actuator that reaches this mode"))
        elif cond > ILL_CONDITIONED:
            out.append(Finding("warning", topic, f"(A, B) is barely controllable (PBH "
                               f"condition {cond:.3g} > {ILL_CONDITIONED:g} at eigenvalue "
                               f"{lam:.4g}): the gains will be huge and miss their poles"))
        else:
            out.append(Finding("note", topic, f"(A, B) controllable, PBH condition "
                               f"{cond:.3g}"))
    if not any(f.level == "error" for f in out) and len(A0):
        try:  # what the run's first step does: a failure here refuses the run there
            _, ok = PolePlacer(scenario.poles, B0.shape[-1]).gains(A0, B0)
        except MjfuzzyError as exc:
            out.append(Finding("error", "poles", f"{exc}"))
        else:
            failed = [i + 1 for i in np.nonzero(~np.asarray(ok))[0]]
            if failed:
                out.append(Finding("error", "poles", f"pole placement fails on the initial "
                                   f"local models of rule(s) {failed} (too ill-conditioned "
                                   "for these poles): the run refuses to start; try other "
                                   "poles, fewer state joints or more inputs"))
    return out


def _equilibria(scenario, plant, mujoco_plant) -> list[Finding]:
    """The force that holds the origin and each operating point, against the inputs."""
    out = []
    n = plant.n_states
    points = [("the origin", np.zeros(n), np.zeros(plant.n_inputs))]
    points += [(f"rule {i + 1}'s operating point {np.round(x, 4).tolist()}"
                + (f" with its input {np.round(u, 4).tolist()}" if np.any(u != 0) else ""), x, u)
               for i, (x, u) in enumerate(zip(scenario.x_ops, scenario.u_ops, strict=True))
               if np.any(x != 0) or np.any(u != 0)]
    affine = scenario.model == "affine"
    band = settle_from(scenario.settle).band(np.asarray(scenario.x0, float))
    base = base_joints(plant.model, {j.name for j in plant.spec.joints}) \
        if mujoco_plant else []
    for label, x, u in points:
        if mujoco_plant:
            eq = holding_input(plant, x, bounds=input_bounds(scenario, plant))
            _, G = actuator_map(plant, x)
            dofs = plant._vadr  # the state joints' dofs; the others evolve freely
            left = np.zeros(plant.model.nv)
            left[dofs] = residual(plant, x, u)[dofs]
            acc = state_acceleration(plant, x, -left)
            shown = (f"needs generalized force {np.round(eq.needed[dofs], 4).tolist()} on the "
                     f"state joints to hold at rest; u = {np.round(u, 4).tolist()} leaves "
                     f"{np.round(left[dofs], 4).tolist()} (mj_inverse)"
                     + _share_text(left, G, plant))
            held = is_held(eq, dofs)
        else:
            f = plant.transition(x, u, plant.params, plant.dt) \
                if isinstance(plant, AnalyticPlant) else plant.transition(x, u)
            acc = (np.asarray(f) - x)[n // 2:] / plant.dt
            shown = f"accelerates at {np.round(acc, 4).tolist()} under u = " \
                    f"{np.round(u, 4).tolist()} (the model's own one-period map)"
            held = True
        offset = _offset(scenario, x, acc, plant.dt)
        zero = offset <= NEGLIGIBLE * band
        shown += (f"; left alone it would hold the loop ~{offset:.3g} off the point (max "
                  f"over the state, in its units), {offset / band:.3g} x the settle band "
                  f"{band:.3g}")
        if zero:
            out.append(Finding("note", "equilibrium", f"{label} is an equilibrium"
                               + ("" if offset == 0 else f" (its unheld force would move the "
                                  f"loop ~{offset:.2g}, under {NEGLIGIBLE:g} x the settle "
                                  "band)")))
            continue
        origin = label == "the origin"
        if base:  # held at rest in the air, the base is not what a run has
            out.append(Finding("warning", "base", f"cannot judge whether {label} is an "
                               f"equilibrium: the joints {base} carry the robot outside the "
                               "state, and a model held at rest (mj_inverse) keeps them where "
                               f"they start, so it {shown}; in a run the base falls, lands "
                               "and pushes on the ground. Run it: [[outside]] bounds say "
                               "whether the robot fell"))
        elif affine and not held:
            out.append(Finding("error", "equilibrium", f"{label} {shown}; no input within the "
                               "input limits (the ctrlrange, the forcerange and the file's "
                               "limits) holds it, so no offset can cancel it: the loop "
                               "cannot settle there; give stronger actuators or move the "
                               "point"))
        elif affine:
            out.append(Finding("note", "equilibrium", f"{label} {shown}; the affine model's "
                               "offset carries it"))
        elif origin:
            out.append(Finding("error", "equilibrium", f"{label} is not an equilibrium: it "
                               f"{shown}; the linear T-S model drops that force, so the loop "
                               "cannot settle at the origin: give model = \"affine\" and "
                               "[init] equilibrium = \"hold\" (or compensate gravity)"))
        else:
            out.append(Finding("warning", "equilibrium", f"{label} is not an equilibrium: it "
                               f"{shown}; the linear model drops that force (model = "
                               "\"affine\" with [init] equilibrium = \"hold\" keeps it)"))
    return out


#: An unheld force counts as none where the offset it would hold the closed loop at
#: (:func:`_offset`) is below this share of the settle band (a pole drawn a millimetre
#: off vertical).
NEGLIGIBLE = 0.1


def _offset(scenario, x, acc, dt) -> float:
    """The steady offset a constant acceleration ``acc`` of the positions would hold the
    closed loop at near ``x``: ``|(I - A_cl)^-1 d|`` in the max-norm, with ``A_cl`` the
    rules' blended ``A_i - B_i K_i`` (the gains placed on A0, B0) and ``d`` the
    acceleration's effect over one period (``acc Te^2 / 2`` on the positions, ``acc Te``
    on the velocities). inf where the closed loop cannot be formed."""

    acc = np.asarray(acc, float)
    if not np.any(acc):
        return 0.0
    A0, B0 = scenario.A0, scenario.B0
    if A0 is None or not (np.isfinite(A0).all() and np.isfinite(B0).all()):
        return float("inf")
    alpha = np.asarray(scenario.rules.alpha(np.asarray(x, float))[0], float)
    try:
        K = [place_poles(A, B, p) for A, B, p in zip(A0, B0, scenario.poles, strict=True)]
    except MjfuzzyError:
        return float("inf")
    Acl = sum(a * (A - B @ k) for a, A, B, k in zip(alpha, A0, B0, K, strict=True))
    d = np.concatenate([acc * dt * dt / 2, acc * dt])
    try:
        return float(np.max(np.abs(np.linalg.solve(np.eye(len(d)) - Acl, d))))
    except np.linalg.LinAlgError:
        return float("inf")


def _share_text(left, G, plant) -> str:
    """``", 13% of what the inputs can give"``: the largest share over the dofs of the
    unheld force against ``sum_j |G_dj| max |u_j|`` (the inputs at their limits); empty
    where an input has no limits, a dof no input reaches named as such."""
    lo, hi = plant.input_limits()
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        return ""
    cap = np.abs(G) @ np.maximum(np.abs(lo), np.abs(hi))
    unreached = (np.abs(left) > 1e-9) & (cap == 0)
    if unreached.any():
        return ", part of it on dofs no input reaches"
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(cap > 0, np.abs(left) / cap, 0.0)
    return f", {100 * float(np.max(r, initial=0.0)):.3g}% of what the inputs can give"


def _contacts_at_origin(plant) -> list[str]:
    """``"geom_a/geom_b"`` of the contacts active with the state at 0 (the true model,
    the other joints at their reference configuration) that involve a body the state
    joints move."""

    model = plant.model
    d = mujoco.MjData(model)
    plant.reset_data(d, model)
    plant._write(d, np.zeros(plant.n_states))
    mujoco.mj_forward(model, d)
    moved = set()
    for jid in plant._jid:
        body = int(model.jnt_bodyid[jid])
        moved.update(b for b in range(model.nbody) if _descends(model, b, body))
    out = []
    for c in d.contact[:d.ncon]:
        b1, b2 = int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])
        if (b1 in moved) != (b2 in moved):  # the moving chain against something else
            names = [model.geom(g).name or f"#{g}" for g in (c.geom1, c.geom2)]
            out.append("/".join(names))
    return out


def _descends(model, b: int, root: int) -> bool:
    while b > 0:
        if b == root:
            return True
        b = int(model.body_parentid[b])
    return root == 0


def _physics_notes(plant) -> list[Finding]:

    out = []
    model = plant.model
    joints = {j.label: j for j in joints_of(model)}
    options = plant.spec.linearize_options()
    for jm in plant.spec.joints:
        j = joints[jm.name]
        if j.frictionloss > 0:
            out.append(Finding("note", "frictionloss", f"joint {j.label!r} has frictionloss "
                               f"{j.frictionloss:g}: the true plant keeps it, the local models "
                               + ("leave it out ([linearize] frictionloss = 'exclude')"
                                  if options["frictionloss"] == "exclude" else
                                  "include it ([linearize] frictionloss = 'include': a joint "
                                  "at rest looks stuck, its local model is wrong)"),
                               ))
    touching = _contacts_at_origin(plant)
    if touching:
        out.append(Finding("warning", "contacts", f"at the origin {len(touching)} contact(s) "
                           f"are active ({touching[:4]}{' ...' if len(touching) > 4 else ''}):"
                           " the local models leave contacts out ([linearize] contacts), the "
                           "true plant pushes back, so the loop may not reach the origin; "
                           "move it (offsets) off the contact"))
    inside = {j.name for j in plant.spec.joints}
    free = [j.label + ("" if j.one_dof else f" ({j.type})") for j in joints.values()
            if j.label not in inside]
    if free:
        out.append(Finding("note", "unmapped", f"joints outside the state evolve freely: "
                           f"{free[:12]}{' ...' if len(free) > 12 else ''}; a joint that moves "
                           "with the actuated chain (a pole on a cart) belongs in [[states]]"))
    acts = actuators_of(model)
    for a in (acts[int(i)] for i in plant._act):
        if a.servo:
            kp, kv = a.gain[0], abs(a.bias[2])
            text = (f"actuator {a.label!r} is a {a.kind} servo (kp {kp:g}, kv {kv:g}): u is a "
                    f"setpoint of {a.setpoint}, not a force")
            out.append(Finding("note", "servo", text))
            if a.gear != 1:
                out.append(Finding("warning", "servo", f"actuator {a.label!r} is a {a.kind} "
                                   f"servo with gear {a.gear:g}: its force is kp x gear^2 "
                                   "(probably inherited from a <default><motor gear=...>); "
                                   "give it gear=\"1\" unless you mean it"))
        if a.transmission == "tendon":
            out.append(Finding("note", "tendon", f"actuator {a.label!r} pulls tendon "
                               f"{a.target!r}, which reaches joints {list(a.joints)}"))
    return out


def _thresholds(scenario, plant) -> list[Finding]:
    rule = settle_from(scenario.settle)
    band = rule.band(np.asarray(scenario.x0, float))
    text = (f"settled once |x|_{rule.norm} <= {band:.4g} "
            + (f"({rule.tol:g} x |x0|)" if rule.scale == "x0" else "(absolute)")
            + f" for {rule.hold} samples to the end")
    bounds = np.broadcast_to(run_bounds(scenario, plant), (plant.n_states,))
    names = [f"x{i + 1}" for i in range(plant.n_states)]
    given = [f"|{names[i]}| > {b:g}" for i, b in enumerate(bounds) if np.isfinite(b)]
    out = [Finding("note", "settle", text)]
    if scenario.u_limits is not None and hasattr(plant, "input_limits"):
        lo, hi = plant.input_limits()
        lim = np.asarray(scenario.u_limits, float)
        wider = [i + 1 for i in range(len(lo)) if lim[i, 0] < lo[i] or lim[i, 1] > hi[i]]
        if wider:
            out.append(Finding("note", "limits", f"the limits of input(s) {wider} are wider "
                               f"than the model's ctrlrange {np.c_[lo, hi].tolist()}, which "
                               "still clips the command"))
    if rule.hold > scenario.steps + 1:
        out.append(Finding("warning", "settle", f"settling needs hold = {rule.hold} samples in "
                           f"the band, more than the run's {scenario.steps + 1}: it can never "
                           "settle; lower hold or raise steps"))
    out.append(Finding("note", "diverged", ("diverged once " + " or ".join(given)
                                            if given else "diverged only on non-finite "
                                            "states (no bounds)")))
    return out
