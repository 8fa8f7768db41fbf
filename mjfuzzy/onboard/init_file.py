"""``mjfuzzy init MODEL.xml``: a commented scenario file for any MJCF model that runs
unchanged.

The file lists every joint (type, range, damping, armature, frictionloss) and every
actuator (kind, gear, ctrlrange, transmission) of the model as comments, flags what the
paper's local models do not cover (unactuated joints, tendons, activation dynamics,
free and ball joints, frictionloss, servos), and writes a default map: the state is the
1-dof joints the actuators reach, the input those actuators, with limits from their
ctrlrange. One rule at the origin, or ``rules`` sets per premise over each premise
joint's range; the poles are a continuous-time bandwidth sampled at Te
(``z = exp(-2 pi f Te)``, spread by 5% so that they are distinct). Where the origin is
not an equilibrium (an arm under gravity) the file asks for the affine model with the
holding input (``[init] equilibrium = "hold"``).
"""

from __future__ import annotations

import datetime
import math
import os
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from ..errors import ConfigError, MjfuzzyError
from ..output.names import safe_output_name
from ..output.progress import progress_bar
from ..plants.equilibrium import holding_input
from ..plants.inventory import actuators_of, joints_of, state_joints
from ..plants.mjcf import JointMap, PlantSpec, keyframe_qpos, load_model, object_labels
from ..plants.mujoco_plant import MujocoPlant
from ..scenario.fileformat import FORMAT
from ..scenario.nominal import with_nominal
from ..scenario.reader import load_scenario_file
from ..scenario.registry import make_plant
from ..scenario.validate import check_dt
from .init_bounds import VELOCITY_RATE, outside_bounds, state_bound
from .init_poles import bandwidth_poles, fitting_bandwidth
from .init_state import (
    balance,
    closed_joints,
    left_out_reason,
    range_offset,
    reachable_only,
)
from .preflight import preflight

__all__ = ["scenario_text", "default_te", "bandwidth_poles", "MAX_RULES", "MARK",
           "written_by_init"]

#: More rules than this from ``--rules`` is refused (name premises with ``--premises``).
MAX_RULES = 64


#: How the first line of every file ``init`` writes begins and what it says, which
#: :func:`written_by_init` looks for (``init --force`` replaces only such a file).
MARK = ("# Scenario file for ", ", written by `mjfuzzy init` on ")


def written_by_init(path) -> bool:
    """Whether ``path`` is a regular file whose first line is the one ``init`` writes."""
    p = Path(path)
    if not p.is_file():
        return False
    try:
        with open(p, "rb") as f:
            first = f.readline(4096).decode("utf-8", errors="replace")
    except OSError:
        return False
    return first.startswith(MARK[0]) and MARK[1] in first


def default_te(timestep: float, target: float = 0.01) -> float:
    """The whole multiple of the model's timestep nearest to ``target`` (at least one
    timestep)."""
    k = max(1, round(target / timestep))
    return k * timestep


def _q(v: float) -> str:
    return f"{v:.6g}"


def _xml_ref(xml: Path, out: Path | None) -> str:
    """The model's path as the file should write it: ``PACKAGE:PATH`` inside an installed
    Python package (``dm_control:suite/reacher.xml``), else relative to the file's folder
    when that is short, else absolute."""

    xml = xml.resolve()
    parts = xml.parts
    if "site-packages" in parts:
        i = parts.index("site-packages")
        if i + 2 < len(parts):
            return f"{parts[i + 1]}:{Path(*parts[i + 2:]).as_posix()}"
    if out is None:
        return str(xml)
    rel = Path(os.path.relpath(xml, out.resolve().parent))
    return rel.as_posix() if rel.parts[:3] != ("..",) * 3 else str(xml)


def scenario_text(xml, out=None, rules: int = 1, bandwidth: float | None = None,
                  premises: tuple[str, ...] | None = None, te: float | None = None,
                  affine: bool | None = None, findings: list | None = None,
                  progress: bool = False, keyframe: str | None = None) -> str:
    """The scenario file for ``xml`` (see the module docstring).

    Parameters
    ----------
    xml : str or Path
        The MJCF model.
    out : Path, optional
        Where the file will be written (its ``xml`` is then relative to it).
    rules : int
        1: one rule at the origin; N >= 2: N Gaussian sets per premise joint, spread
        over its range, and the grid of their rules.
    bandwidth : float, optional
        Closed-loop bandwidth in Hz (1 Hz: poles 0.939 at Te = 0.01 s). Default: the
        fastest up to 1 Hz whose first command from x0 fits the input limits
        (:func:`~mjfuzzy.onboard.init_poles.fitting_bandwidth`).
    premises : tuple of str, optional
        The joints the rules are on (default: every state joint).
    te : float, optional
        Te (default: the multiple of the model's timestep nearest 0.01 s).
    affine : bool, optional
        False: the paper's linear model; True: the affine model with the holding inputs
        (``[init] equilibrium = "hold"``). Default: chosen by what ``mjfuzzy check``
        (:func:`~mjfuzzy.onboard.preflight.preflight`) finds: linear where the origin and
        every operating point are equilibria; else affine with the holding inputs where
        that file checks clean; else affine without them (its offsets from the local
        models).
    findings : list, optional
        Filled with ``check``'s findings on the file returned (its errors are also
        listed in the file's header).
    progress : bool
        A progress bar on stderr over the drafts and checks (at most eight; shown once
        they take :data:`~mjfuzzy.output.progress.DEFAULT_DELAY` s: a large model's).
    keyframe : str, optional
        A ``<key>`` of the model (name or ``#K``): the operating point is its pose (the
        state joints' offsets are its qpos; the file's ``[plant] keyframe`` starts every
        episode's other joints there). Default: the model's ``qpos0``.
    """
    # one draft and one check per model choice tried (up to 3), the final check and text
    with progress_bar(8, f"init {Path(xml).name}", unit="stage", enabled=progress) as bar:
        mode = {False: "linear", True: "hold", None: None}[affine]
        if mode is None:
            for mode in ("linear", "hold", "affine"):
                bar.set_postfix_str(f"{mode} model", refresh=False)
                text = _draft(xml, None, rules, bandwidth, premises, te, mode, keyframe=keyframe)
                bar.update()
                found = _check_text(text, strict=False)
                bar.update()
                if found is not None and not any(
                        f.level in ("error", "warning") and f.topic == "equilibrium"
                        or f.level == "error" for f in found):
                    break
            else:
                mode = "affine"
        bar.set_postfix_str(f"check, {mode}", refresh=False)
        probe = _check_text(_draft(xml, None, rules, bandwidth, premises, te, mode,
                                    keyframe=keyframe))
        bar.update(max(1, bar.total - 1 - bar.n))
        if findings is not None:
            findings[:] = probe
        problems = [f for f in probe if f.level == "error"]
        text = _draft(xml, out, rules, bandwidth, premises, te, mode, problems, keyframe)
        bar.update(bar.total - bar.n)
        return text


def no_input_text(xml, acts) -> str:
    """Why no actuator of ``xml`` can be an input, and what to change: an actuator with
    activation dynamics (a muscle, a filter, an integrator) applies a force that follows
    its own state (``data.act``), which the state does not hold (mjfuzzy does not yet put
    activations in the state); one on no hinge or slide moves no state joint."""
    dyn = {}
    for a in acts:
        if a.dyntype != "none":
            dyn.setdefault(a.dyntype, []).append(a.label)
    if not dyn:
        return (f"{xml}: none of its {len(acts)} actuators drives a hinge or slide, so none "
                "can form the input; add a <motor joint=\"NAME\"> on a joint to drive")
    kinds = "; ".join(f"{k}: {', '.join(v[:6])}{' ...' if len(v) > 6 else ''}"
                      for k, v in dyn.items())
    return (f"{xml}: its actuators have activation dynamics ({kinds}): their force follows "
            "an internal state (data.act) that the state does not hold (mjfuzzy does not "
            "yet put activations in it), so none can form the input; to control the model, "
            "make them act at once (dyntype=\"none\" on a <general>, keeping their gain and "
            "transmission) or add a <motor> on the "
            "joints to drive")


def _check_text(text: str, strict: bool = True):
    """``check``'s findings on a scenario text. Where it does not load (a hold the limits
    cannot give, physics that go non-finite): None, or with ``strict`` the error itself
    (the model is at fault, whatever the file says)."""


    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "probe.toml"
        path.write_text(text, encoding="utf-8")
        try:
            sc = load_scenario_file(path)
            plant = make_plant(sc, "mjcf")
            return preflight(with_nominal(sc, plant), plant)
        except MjfuzzyError as exc:
            if strict:
                text = str(exc).replace(f"{path}: ", "")
                raise type(exc)(text) from None
            return None


def _draft(xml, out, rules, bandwidth, premises, te, mode, problems=(),
           keyframe=None) -> str:
    """The file's text for one model choice (``linear``, ``hold``, ``affine``)."""

    xml = Path(xml)
    model = load_model(xml)
    if keyframe is not None:  # (init's own copy: the offsets read from its qpos0)
        try:
            model.qpos0[:] = keyframe_qpos(model, keyframe)
        except MjfuzzyError as exc:
            raise ConfigError(f"--keyframe: {exc}") from None
    if isinstance(rules, bool) or not isinstance(rules, int) or rules < 1:
        raise ConfigError(f"--rules must be a whole number >= 1; got {rules!r}")
    joints, acts = state_joints(model)
    all_joints, all_acts = joints_of(model), actuators_of(model)
    name = safe_output_name(xml.stem)  # a scenario's name is part of its output paths
    if model.nu == 0:
        raise ConfigError(f"{xml} has no actuators: mjfuzzy drives a model through its "
                          "<actuator> elements; add one per joint you want to control, e.g. "
                          f"<motor joint=\"{(all_joints[0].label if all_joints else 'NAME')}"
                          "\" gear=\"1\" ctrlrange=\"-1 1\"/>")
    if not acts:
        raise ConfigError(no_input_text(xml, all_acts))
    step = float(model.opt.timestep)
    if not (math.isfinite(step) and step > 0):
        raise ConfigError(f"{xml}: the model's timestep must be > 0 s; got {step:g}")
    if te is None:
        te = default_te(step)
    else:
        te = check_dt(te, "--te")
        k = te / step
        if not (math.isfinite(k) and k >= 1 - 1e-9 and abs(k - round(k)) <= 1e-9 * k):
            raise ConfigError(f"--te must be a whole multiple of the model's timestep "
                              f"{step:g} s (e.g. {step:g}, {2 * step:g}, {5 * step:g}); got "
                              f"{te:g}")
    if premises is not None and rules == 1:
        raise ConfigError("--premises picks the joints of the rules' grid; give --rules N "
                          "(N >= 2) with it")
    if premises is not None and len(set(premises)) != len(premises):
        raise ConfigError(f"--premises names a joint twice: {list(premises)}")
    closed = closed_joints(model, acts)  # an equality puts them: no states of their own
    joints = [j for j in joints if j.label not in closed]
    joints, unreachable = reachable_only(xml, joints, acts, te, round(te / step), keyframe,
                                          model)
    n = 2 * len(joints)
    if bandwidth is not None:
        bandwidth_poles(n, bandwidth, te)  # (a bad one refused before anything is built)

    offsets, x0 = [], []
    for j in joints:
        lo, hi = j.range if j.range is not None else (-math.inf, math.inf)
        off = range_offset(j, model if keyframe is not None else None)
        offsets.append(off)
        size = 0.1 if j.type == "hinge" else 0.05
        if j.range is not None:
            size = min(size, 0.25 * (hi - lo))
            if off + size > hi:  # 0 at the top of the range: start below it
                size = -size
        x0.append(size)
    balanced = balance(xml, joints, acts, offsets, te, round(te / step), keyframe)
    shifted = {j.label for j, a, b in zip(joints, offsets, balanced, strict=True) if a != b}
    offsets = balanced
    spec = PlantSpec(xml, tuple(JointMap(j.label, o) for j, o in zip(joints, offsets,
                                                                      strict=True)),
                     tuple(a.label for a in acts), te, round(te / step), keyframe=keyframe)
    plant = MujocoPlant(spec)
    eq = holding_input(plant, np.zeros(n))
    dofs = plant._vadr
    if bandwidth is None:  # the fastest of the family the actuators can follow from x0
        A, B = plant.linearize(np.zeros((1, n)), np.zeros((1, len(acts))))
        lo, hi = plant.input_limits()
        hz, why = fitting_bandwidth(A[0], B[0], np.r_[x0, np.zeros(len(joints))], te, lo, hi,
                                    eq.u if mode == "hold" else None)
    else:
        hz, why = bandwidth, f"{bandwidth:g} Hz, as asked (--bandwidth)"
    poles = bandwidth_poles(n, hz, te)

    L = []
    w = L.append
    w(f"{MARK[0]}{xml.name}{MARK[1]}{datetime.date.today().isoformat()}.")
    if problems:
        w("# `mjfuzzy check` finds problems with it that no default fixes; read them, edit:")
        for f in problems:
            w(f"#   {f.topic}: {f.text}")
        w("# Every key is documented in docs/scenario-files.md.")
    else:
        w("# It runs unchanged (`mjfuzzy check FILE`, then `mjfuzzy run FILE`); every key is")
        w("# documented in docs/scenario-files.md. Edit the map, the rules and the poles to "
          "taste.")
    w("#")
    w(f"# Model: {model.nq} qpos, {model.nv} dofs, {model.nu} actuator(s); timestep {step:g} s, "
      f"integrator {_integrator(model)}; Te = {te:g} s = {round(te / step)} x timestep.")
    if model.nkey:
        keys = object_labels(model, "keyframe")
        w(f"# Keyframes: {', '.join(keys)}"
          + (f"; this file starts from {keyframe!r}" if keyframe is not None else
             " (mjfuzzy init --keyframe NAME takes the operating point from one)"))
    w("# Joints (type, range, damping, armature, frictionloss):")
    state = {j.label for j in joints}
    outside = outside_bounds(model, state)
    watched = {b.joint for b, _ in outside}
    for j in all_joints:
        rng = "unlimited" if j.range is None else f"[{_q(j.range[0])}, {_q(j.range[1])}]"
        flags = []
        if not j.one_dof:
            flags.append(f"{j.type} joint: not a state (hinge and slide only)"
                         + ("; its failure bound: [[outside]]" if j.label in watched else ""))
        elif j.label not in state:
            flags.append("left out of the state: "
                         + left_out_reason(model, j.label, state, unreachable, closed)
                         + ("; its failure bound: [[outside]]" if j.label in watched else ""))
        elif not any(j.label in a.joints for a in acts):
            flags.append("unactuated, in the state: it moves with the actuated chain")
        if j.frictionloss > 0:
            flags.append("frictionloss: left out of the local models ([linearize])")
        w(f"#   {j.label:18s} {j.type:6s} {rng:26s} damping {_q(j.damping)}, armature "
          f"{_q(j.armature)}, frictionloss {_q(j.frictionloss)}"
          + (f"  <- {'; '.join(flags)}" if flags else ""))
    w("# Actuators (kind, gear, ctrlrange, transmission):")
    used = {a.index for a in acts}
    for a in all_acts:
        rng = "unlimited" if a.ctrlrange is None else f"[{_q(a.ctrlrange[0])}, " \
              f"{_q(a.ctrlrange[1])}]"
        flags = []
        if a.dyntype != "none":
            flags.append(f"activation dynamics ({a.dyntype}): refused as an input")
        elif a.index not in used:
            flags.append("reaches no hinge or slide: not an input")
        if a.servo:
            flags.append(f"{a.kind} servo: u is a setpoint of {a.setpoint}, not a force")
            if a.gear != 1:
                flags.append(f"gear {_q(a.gear)} on a servo (inherited from a default?): its "
                             "force is kp x gear^2; give it gear=\"1\" unless you mean it")
        if a.transmission == "tendon":
            flags.append(f"tendon {a.target!r} over joints {list(a.joints)}")
        gear = _gear(model, a.index)
        w(f"#   {a.label:18s} {a.kind:8s} gear {gear:8s} ctrlrange {rng:18s} "
          f"{a.transmission} {a.target}" + (f"  <- {'; '.join(flags)}" if flags else ""))
    if mode != "linear":
        w("#")
        w("# The origin or an operating point is not an equilibrium: holding the origin takes "
          f"generalized force {np.round(eq.needed[dofs], 4).tolist()} on the state joints "
          "(mj_inverse).")
        w("# The affine model carries the force" + (
            f"; each rule's input is the one that holds it (the origin: u = "
            f"{np.round(eq.u, 4).tolist()})." if mode == "hold" else
            " in its offsets (the holding inputs would lie outside the ctrlrange)."))
    w("")
    w(f"format = {FORMAT}   # the scenario-file format this was written for")
    w(f'name = "{name}"')
    w(f'description = "{name} ({xml.name}) regulated to the origin, written by mjfuzzy init"')
    w(f"dt = {_q(te)}")
    w("steps = 500")
    w(f"x0 = [{', '.join(_q(v) for v in x0)}{', 0.0' * len(joints)}]   "
      "# positions a little off (at most 0.1 rad, 0.05 m or a quarter of the range), "
      "then velocities")
    if mode != "linear":
        w('model = "affine"   # local models with offsets: the force that holds each point')
    w("# When a run counts as settled (these are the defaults):")
    w('settle = { tol = 0.02, norm = "max", scale = "x0", hold = 10 }')
    w("")
    w("[plant]")
    w(f'xml = "{_xml_ref(xml, out)}"')
    if keyframe is not None:
        w(f'keyframe = "{keyframe}"   # every episode starts from this <key> (the state from x0)')
    w("")
    w("[linearize]   # what the local models leave out (the true plant keeps all of it)")
    w('frictionloss = "exclude"')
    w('limits = "exclude"')
    w('contacts = "exclude"')
    actuated = {name for a in acts for name in a.joints}
    for j, off in zip(joints, offsets, strict=True):
        w("")
        w("[[states]]")
        rng = "unlimited" if j.range is None else f"range [{_q(j.range[0])}, {_q(j.range[1])}]"
        w(f'joint = "{j.label}"   # {j.type}, {rng}')
        if j.label in shifted:
            w(f"offset = {off!r}   # where gravity's torque on this unactuated joint vanishes "
              "(mj_inverse): the state's origin is its balance")
        elif off:
            w(f"offset = {off!r}   # 0 is outside or at the edge of the range: the state is "
              "qpos - offset (mid-range)")
        bound, reason = state_bound(j, off, j.label in actuated, float(model.stat.extent))
        w(f"bound = {_number(bound)}   # diverged beyond it: {reason}")
        w(f"velocity_bound = {_number(VELOCITY_RATE * bound)}   # {VELOCITY_RATE:g} x the "
          "bound per second")
    for a in acts:
        w("")
        w("[[inputs]]")
        if a.name:
            w(f'actuator = "{a.name}"   # {a.kind}, gear {_q(a.gear)}, {a.transmission} '
              f"{a.target}")
        else:
            w(f"index = {a.index}   # unnamed {a.kind}, gear {_q(a.gear)}, {a.transmission} "
              f"{a.target}")
        if a.ctrlrange is not None:
            w(f"limits = [{_q(a.ctrlrange[0])}, {_q(a.ctrlrange[1])}]   # its ctrlrange")
    for b, reason in outside:
        w("")
        w(f"[[outside]]   # {reason}")
        w(f'joint = "{b.joint}"')
        if math.isfinite(b.min_height) or math.isfinite(b.max_tilt):
            w(f"min_height = {_number(b.min_height)}")
            w(f"max_tilt = {_number(b.max_tilt)}")
        else:
            w(f"range = [{_number(b.lo)}, {_number(b.hi)}]")
    free = [j.label for j in all_joints if j.label not in state and j.label not in watched]
    if free:
        w("")
        w(f"# No bound for {free}: limited (reaching the range is the `limit` status), "
          "free to travel (a base's slide along the ground) or a separate body's (not the "
          "robot's).")
    L += _rules_text(joints, offsets, rules, premises, poles, hz, te, why)
    if mode == "hold":
        w("")
        w("[init]")
        w('equilibrium = "hold"   # each rule\'s input: the one that holds its operating point')
    return "\n".join(L) + "\n"


def _number(v: float) -> str:
    """A number for the file: ``"inf"``/``"-inf"`` quoted, pi and pi/2 by name."""
    if math.isinf(v):
        return '"inf"' if v > 0 else '"-inf"'
    for text, value in (("pi", math.pi), ("pi/2", math.pi / 2), ("pi/4", math.pi / 4)):
        if abs(v) == value:
            return f'"{"-" if v < 0 else ""}{text}"'
    return _q(v)


def _gear(model, a: int) -> str:
    """An actuator's gear for a comment: its first entry, or all six where the others
    matter (a site transmission's gear is a wrench direction)."""
    g = model.actuator_gear[a]
    return _q(float(g[0])) if not np.any(g[1:]) else "[" + " ".join(_q(float(v)) for v in g) + "]"


def _integrator(model) -> str:

    return mujoco.mjtIntegrator(model.opt.integrator).name[6:]


def _rules_text(joints, offsets, rules, premises, poles, bandwidth, te, why) -> list[str]:
    L = [""]
    w = L.append
    pole_text = ", ".join(f"{p:.6f}" for p in poles)
    if rules == 1:
        w("[membership]")
        w('everywhere = { type = "gaussian", center = 0.0, sigma = 1e3 }   # one rule: weight 1')
        w("")
        w("[[premises]]")
        w(f'state = "{joints[0].label}"')
        w('sets = [{ name = "all", mf = "everywhere" }]')
        w("")
        w("[layouts.origin]")
        w('rules = [["all"]]')
    else:
        names = list(premises) if premises else [j.label for j in joints]
        by = {j.label: (j, o) for j, o in zip(joints, offsets, strict=True)}
        unknown = [p for p in names if p not in by]
        if unknown:
            raise ConfigError(f"--premises {unknown} are not state joints; state joints: "
                              f"{list(by)}")
        total = rules ** len(names)
        if total > MAX_RULES:
            raise ConfigError(f"--rules {rules} on {len(names)} premise joints gives {total} "
                              f"rules (more than {MAX_RULES}); name fewer with --premises")
        w("[membership]")
        sets = {}
        for p in names:
            j, off = by[p]
            lo, hi = j.range if j.range is not None else (
                (-math.pi, math.pi) if j.type == "hinge" else (-1.0, 1.0))
            lo, hi = lo - off, hi - off
            centers = np.linspace(lo, hi, rules)
            centers[np.argmin(np.abs(centers))] = 0.0  # a rule at the origin, the target
            sigma = (hi - lo) / (rules - 1) / 2
            sets[p] = []
            for k, c in enumerate(centers):
                key = f"{p}_{k + 1}"
                w(f'{key} = {{ type = "gaussian", center = {float(c)!r}, sigma = '
                  f'{_q(sigma)} }}')
                sets[p].append((key, c))
        for p in names:
            w("")
            w("[[premises]]")
            w(f'state = "{p}"')
            w("sets = [" + ", ".join(f'{{ name = "{k}", mf = "{k}", center = {float(c)!r} }}'
                                     for k, c in sets[p]) + "]")
        w("")
        w("[layouts.grid]")
        w('rules = "grid"')
    w(f"# Poles: {why}.")
    w(f"poles = [{pole_text}]   # real, from {bandwidth:g} Hz: exp(-2 pi f (1 + 0.05 k) Te), "
      "k = 0, 1, ...")
    return L
