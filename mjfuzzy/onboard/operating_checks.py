"""What ``mjfuzzy check`` says about the physics the local models leave out near the
rules: stiction the linear law cannot break inside the settle band, and contacts at a
rule's operating point.

* **Frictionloss.** A joint with ``frictionloss`` stays stuck while the generalized force
  on it is below that value. Near the origin the PDC law ``u = -sum_i alpha_i K_i x``
  gives the dof ``d`` the force ``(W_i x)_d``, with ``W_i`` the actuators' force map
  under rule i's gain (:func:`law_force_maps`). Inside the settle band (the box
  ``|x|_inf <= band`` for the max-norm, the ball for the 2-norm) the largest such force
  is ``band`` times the dual norm of that row (its 1-norm, its 2-norm), maximized over
  the rules; where the frictionloss exceeds it, the joint can stop short of the band and
  stay there, up to ``frictionloss / |W_i[d, k]|`` from the target with the other states
  at 0 (k the joint's own position state; the smallest such offset over the rules),
  further where other joints stall too. MuJoCo's friction is a soft constraint: a stuck
  joint creeps, slowly; the adaptive law may raise its gains and break it loose.
* **Contacts.** At each rule's operating point the contacts active or within their
  margin, a part resting on another (distance 0) included (:func:`contacts_at`): the
  local model there is taken through a constraint that makes and breaks as the state
  moves.
* **Equality constraints.** At x0 and at each rule's operating point, with the joints
  outside the state where the constraints put them
  (:func:`~mjfuzzy.plants.constraints.project`), the residual left: a state the closed
  chain cannot reach, or a joint slaved by an equality that is itself a state, is an
  error with the residual and the constraint.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import mujoco
import numpy as np

from ..errors import MjfuzzyError
from ..plants.constraints import RESIDUAL_TOL, equality_names, equality_residual
from ..scenario.settling import settle_from
from ..ts.placement import PolePlacer

__all__ = ["operating_findings", "stiction_findings", "contact_findings", "Stall", "stalls",
           "constraint_findings",
           "law_force_maps", "moment_matrix", "ctrl_gains", "contacts_at", "MARGIN_EPS"]

#: Added to every geom's and pair's margin on a copy of the model before collision
#: detection, so that parts that just touch (distance 0) yield a contact whatever the
#: collider's test (MuJoCo's convex collider drops distance-0 pairs at margin 0).
MARGIN_EPS = 1e-6

#: ``mjContact.exclude``: 0 included, 1 in the gap beyond the margin (inactive), 2 fused
#: bodies, 3 no dofs. Only the first is a contact within its margin.
_ACTIVE = 0


def operating_findings(scenario, plant, finding) -> list:
    """The stiction and contact findings of ``scenario`` on a MuJoCo ``plant`` (none for
    other plants).

    Parameters
    ----------
    scenario : Scenario
        After :func:`~mjfuzzy.scenario.nominal.with_nominal` (A0, B0 are the initial local
        models the gains are placed on).
    plant : MujocoPlant
    finding : type
        The finding class (:class:`~mjfuzzy.onboard.preflight.Finding`).

    Returns
    -------
    list of Finding
        Warnings only.
    """
    if not hasattr(plant, "smooth_model"):
        return []
    return stiction_findings(scenario, plant, finding) + contact_findings(scenario, plant,
                                                                          finding)


# ----------------------------------------------------------------------------- stiction

class Stall(NamedTuple):
    """A state joint whose frictionloss the law cannot break inside the settle band."""

    joint: str  #: the joint's name
    frictionloss: float  #: N m (hinge) or N (slide)
    force: float  #: the largest force the law applies on the dof inside the band
    #: the smallest deviation of the joint alone at which the law's force reaches the
    #: frictionloss (inf where the law puts no force on the joint's own position)
    offset: float
    band: float  #: the settle band's size
    hinge: bool  #: a hinge (rad, N m) rather than a slide (m, N)


def stiction_findings(scenario, plant, finding) -> list:
    """One warning per state joint in :func:`stalls` (none where placement fails: the
    check's ``poles`` finding says why)."""
    norm = settle_from(scenario.settle).norm
    options = plant.spec.linearize_options()
    left_out = options["frictionloss"] == "exclude"
    out = []
    for s in stalls(scenario, plant):
        force_unit, unit = ("N m", "rad") if s.hinge else ("N", "m")
        where = (f"it can stall up to {s.offset:.3g} {unit} from the target, more where "
                 "other joints stall too" if np.isfinite(s.offset) else "it can stall "
                 "anywhere (the law puts no force on its own position)")
        out.append(finding("warning", "frictionloss", f"joint {s.joint!r}: frictionloss "
                           f"{s.frictionloss:.3g} {force_unit} exceeds the {s.force:.3g} "
                           f"{force_unit} the linear law applies inside the settle band "
                           f"(|x|_{norm} <= {s.band:.3g}, the initial PDC gains): {where} ("
                           + ("stiction the local models leave out" if left_out else
                              "stiction the local models see only as a stuck joint")
                           + "); with these gains a settled verdict cannot be reached "
                           "there, unless the adaptation raises them"))
    return out


def stalls(scenario, plant) -> list[Stall]:
    """The state joints whose ``dof_frictionloss`` exceeds the largest force the law can
    apply on their dof inside the settle band (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        After :func:`~mjfuzzy.scenario.nominal.with_nominal`.
    plant : MujocoPlant

    Returns
    -------
    list of Stall
        Empty where no state joint has frictionloss, the model disables it, or no rule's
        gain can be placed.
    """
    model = plant.model
    if model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS):
        return []
    dofs = np.asarray(model.jnt_dofadr[plant._jid], int)
    loss = np.asarray(model.dof_frictionloss[dofs], float)
    if not np.any(loss > 0):
        return []
    W = law_force_maps(scenario, plant)
    if W is None:
        return []
    rule = settle_from(scenario.settle)
    band = rule.band(np.asarray(scenario.x0, float))
    dual = 1 if rule.norm == "max" else 2  # the largest |w . x| over |x| <= band
    hinge = int(mujoco.mjtJoint.mjJNT_HINGE)
    out = []
    for k, (jm, dof, fl) in enumerate(zip(plant.spec.joints, dofs, loss, strict=True)):
        if fl <= 0:
            continue
        rows = W[:, dof, :]  # (r, n): the force on this dof per unit state, per rule
        force = band * float(np.max(np.linalg.norm(rows, ord=dual, axis=-1)))
        if fl <= force:
            continue
        own = float(np.max(np.abs(rows[:, k])))
        offset = fl / own if own > 0 else float("inf")
        out.append(Stall(jm.name, float(fl), force, offset, band,
                         int(model.jnt_type[plant._jid[k]]) == hinge))
    return out


def law_force_maps(scenario, plant) -> np.ndarray | None:
    """``W`` (r, nv, n): the generalized force the actuators give per unit state near
    x = 0 under each rule's law ``u = -K_i x``.

    ``W_i = -M^T diag(g) S K_i + M^T diag(b_1) M P_q + M^T diag(b_2) M P_v``: ``M`` the
    actuator moment (nu, nv; the gear and the transmission), ``g`` each actuator's force
    per unit ctrl, ``S`` the inputs' columns of ctrl (the plant's mapped actuators), and
    the affine bias ``b_1 length + b_2 velocity`` of every actuator (a servo's stiffness
    and damping; zero for motors), with ``P_q``, ``P_v`` the state's positions and
    velocities on their dofs (sign applied). The gains are placed on the scenario's
    initial local models (A0, B0; the plant's own where the scenario takes the true
    ones). Rules whose placement fails are left out; None where all fail.
    """
    K = _gains(scenario, plant)
    if K is None:
        return None
    model, data = _at_origin(plant)
    M = moment_matrix(model, data)
    g = ctrl_gains(plant)
    act = np.asarray(plant._act, int)
    law = M[act].T * g[act]  # (nv, m): generalized force per unit input
    n, k = plant.n_states, len(plant._jid)
    P = np.zeros((model.nv, k))
    P[plant._vadr, np.arange(k)] = plant._sign
    affine = model.actuator_biastype == int(mujoco.mjtBias.mjBIAS_AFFINE)
    b1 = np.where(affine, model.actuator_biasprm[:, 1], 0.0)
    b2 = np.where(affine, model.actuator_biasprm[:, 2], 0.0)
    bias = np.zeros((model.nv, n))
    bias[:, :k] = M.T @ (b1[:, None] * (M @ P))
    bias[:, k:] = M.T @ (b2[:, None] * (M @ P))
    return np.stack([bias - law @ Ki for Ki in K])


def _gains(scenario, plant) -> np.ndarray | None:
    """The placed gains (r_ok, m, n) on A0, B0 (the plant's own models where the
    scenario has none), or None."""
    A0, B0 = scenario.A0, scenario.B0
    if A0 is None or B0 is None:
        A0, B0 = plant.linearize(scenario.x_ops, scenario.u_ops)
    A0, B0 = np.asarray(A0, float), np.asarray(B0, float)
    if not (np.isfinite(A0).all() and np.isfinite(B0).all()):
        return None
    try:
        K, ok = PolePlacer(scenario.poles, B0.shape[-1]).gains(A0, B0)
    except MjfuzzyError:
        return None
    ok = np.asarray(ok, bool)
    return K[ok] if ok.any() else None


def _at_origin(plant):
    """The plant's model (current parameters) and a fresh MjData posed at x = 0 (the
    other joints at the reference configuration), after ``mj_forward``."""
    model = plant.model
    data = mujoco.MjData(model)
    plant.reset_data(data, model)
    plant._write(data, np.zeros(plant.n_states))
    mujoco.mj_forward(model, data)
    return model, data


def moment_matrix(model, data) -> np.ndarray:
    """The actuator moment ``d length / d qpos`` as a dense (nu, nv) array: MuJoCo keeps
    ``data.actuator_moment`` sparse (``moment_rownnz``, ``moment_rowadr``,
    ``moment_colind``); a joint actuator's row holds its gear."""
    M = np.zeros((model.nu, model.nv))
    if model.nu and model.nv:
        mujoco.mju_sparse2dense(M, data.actuator_moment, data.moment_rownnz,
                                data.moment_rowadr, data.moment_colind)
    return M


def ctrl_gains(plant) -> np.ndarray:
    """Each actuator's force per unit ctrl at x = 0 (nu,): ``actuator_force`` at ctrl 1
    less at ctrl 0 (exact for MuJoCo's gains, linear in ctrl), on a copy of the model
    with the ctrl clamp and the forcerange lifted (a slope, not a cap)."""
    model = copy.copy(plant.model)
    model.actuator_forcelimited[:] = 0
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
    data = mujoco.MjData(model)
    plant.reset_data(data, model)
    plant._write(data, np.zeros(plant.n_states))
    mujoco.mj_forward(model, data)
    f0 = data.actuator_force.copy()
    data.ctrl[:] = 1.0
    mujoco.mj_fwdActuation(model, data)
    return data.actuator_force - f0


# ----------------------------------------------------------------------------- contacts

def contact_findings(scenario, plant, finding) -> list:
    """One warning per set of touching geom pairs, naming the rules whose operating
    points have it (the closest distance over those rules per pair)."""
    groups = {}
    for i, x in enumerate(np.asarray(scenario.x_ops, float)):
        found = contacts_at(plant, x)
        if found:
            rules, dist = groups.setdefault(tuple(found), ([], {}))
            rules.append(i + 1)
            for pair, d in found.items():
                dist[pair] = min(d, dist.get(pair, np.inf))
    included = plant.spec.linearize_options()["contacts"] == "include"
    out = []
    for rules, dist in groups.values():
        where = (f"rule {rules[0]}'s operating point" if len(rules) == 1 else
                 f"the operating points of rules {rules}")
        shown = [f"{a}/{b} (distance {d:.3g})" for (a, b), d in dist.items()]
        out.append(finding("warning", "contacts", f"at {where} {len(shown)} geom pair(s) "
                           f"touch, active or within their margin: {', '.join(shown[:4])}"
                           f"{' ...' if len(shown) > 4 else ''}: "
                           + ("the local models are linearized through the contact "
                              "([linearize] contacts = 'include'), which makes and breaks "
                              "as the state moves: they hold on one side of it only"
                              if included else "the local models leave the contact out "
                              "([linearize] contacts = 'exclude') while the true plant's "
                              "contact makes and breaks as the state moves")
                           + "; expected of a robot standing on the ground, otherwise move "
                           "the point off the contact"))
    return out


def contacts_at(plant, x) -> dict:
    """The geom pairs in contact with the plant at the paper state ``x``, the other joints
    at the reference configuration: ``{(label_1, label_2): smallest distance}`` over the
    contacts active or within their margin, distance 0 included (every margin raised by
    :data:`MARGIN_EPS` on a copy of the model). A label is the geom's name, else its
    body's (``body 'box'``)."""
    model = copy.copy(plant.model)
    model.geom_margin[:] += MARGIN_EPS
    if model.npair:
        model.pair_margin[:] += MARGIN_EPS
    data = mujoco.MjData(model)
    plant.reset_data(data, model)
    plant._write(data, np.asarray(x, float))
    mujoco.mj_forward(model, data)
    out = {}
    for c in data.contact[:data.ncon]:
        # includemargin here is the original margin plus the raise: dist 0 is kept
        if c.exclude != _ACTIVE or c.dist > c.includemargin:
            continue
        pair = tuple(_label(model, int(g)) if g >= 0 else "a flex" for g in c.geom)
        out[pair] = min(float(c.dist), out.get(pair, np.inf))
    return out


def _label(model, g: int) -> str:
    name = model.geom(g).name
    if name:
        return repr(name)
    body = int(model.geom_bodyid[g])
    return f"body {model.body(body).name or '#' + str(body)!r}"


def constraint_findings(scenario, plant, finding) -> list:
    """An error where an equality constraint cannot hold at x0 or a rule's operating point
    (the joints outside the state already solved for it); a note of the constraints
    otherwise (see the module's docstring)."""
    model = plant.model
    if model.neq == 0 or not model.eq_active0.any():
        return []
    names = equality_names(model)
    points = [("x0", np.asarray(scenario.x0, float))]
    points += [(f"rule {i + 1}'s operating point", np.asarray(x, float))
               for i, x in enumerate(scenario.x_ops)]
    out = []
    for where, x in points:
        d = mujoco.MjData(model)
        plant.reset_data(d, model)
        plant._write(d, x)  # the joints outside the state where the constraints put them
        r = equality_residual(model, d)
        if r.size and np.max(np.abs(r)) > 1e3 * RESIDUAL_TOL:
            rows = np.flatnonzero(d.efc_type[:d.nefc]
                                  == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY))
            worst = int(np.argmax(np.abs(r)))
            eq = names[int(d.efc_id[rows[worst]])]
            out.append(finding("error", "equality", f"at {where} the equality '{eq}' is "
                               f"violated by {abs(r[worst]):.3g} (m or rad) with every joint "
                               "outside the state solved for it: the state puts the chain "
                               "where it cannot close (a point beyond the linkage's reach, "
                               "or a joint the equality slaves in the state); move the point "
                               "or take the slaved joint out of [[states]]"))
    if not out:
        out.append(finding("note", "equality", f"{len(names)} equality constraint(s) "
                           f"({', '.join(names[:4])}{' ...' if len(names) > 4 else ''}) "
                           "hold at x0 and every operating point, the joints outside the "
                           "state solved for them"))
    return out
