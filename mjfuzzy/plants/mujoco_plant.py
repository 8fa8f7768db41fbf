"""MuJoCo plants: an MJCF model simulated by MuJoCo as the true plant.

Same interface as the analytic plants. The input is held for Te over ``substeps``
physics steps; the paper's state is read from the listed joints (offset and sign
applied). Parameter changes are applied to the compiled model through a *binding*
(``binding(model, params)``) followed by ``mj_setConst`` with the state kept. MuJoCo
warnings (BADQACC, BADQPOS, BADQVEL: MuJoCo then resets the state by itself; BADCTRL: it
zeroes the control) raise
``FloatingPointError``, which the closed loop records and ends as ``diverged``.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from ..errors import ConfigError, ModelError, check_array
from .base import Plant, param_field
from .constraints import movable_joints, project
from .inventory import actuators_of
from .linearize import jacobians
from .mjcf import (
    INTEGRATORS,
    PlantSpec,
    actuator_indices,
    body_index,
    joint_indices,
    keyframe_qpos,
    linearize_flags,
    load_model,
    object_id,
)
from .mjlog import install as install_warning_handler
from .mjlog import take_messages
from .outside import resolve_outside

__all__ = ["MujocoPlant", "mass_params_for", "bind_masses"]

_SIG = mujoco.mjtState.mjSTATE_FULLPHYSICS
BAD_WARNINGS = _BAD = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
        mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADCTRL)
_BAD_IDX = np.array([int(w) for w in _BAD])


def mass_params_for(model, masses: dict):
    """A frozen parameter dataclass with one field per ``{name: body}``, valued at the
    model's current body masses (for models with no hand-written binding)."""
    fields = []
    for name, body in masses.items():
        bid = body_index(model, body)
        fields.append((name, float, param_field(float(model.body_mass[bid]), "kg",
                                                f"mass of body {body!r}")))

    def check(self):
        for f in dataclasses.fields(self):
            if not getattr(self, f.name) > 0:
                raise ConfigError(f"mass {f.name} must be > 0; got {getattr(self, f.name)}")

    cls = dataclasses.make_dataclass("MassParams", fields, frozen=True,
                                     namespace={"__post_init__": check})
    return cls()


def bind_masses(masses: dict, base_model):
    """Binding for :func:`mass_params_for`: set each body's mass and scale its inertia by
    the same ratio (same shape, uniform density)."""
    ids = {name: body_index(base_model, body) for name, body in masses.items()}
    m0 = {name: float(base_model.body_mass[i]) for name, i in ids.items()}
    I0 = {name: base_model.body_inertia[i].copy() for name, i in ids.items()}

    def bind(model, params):
        for name, bid in ids.items():
            value = getattr(params, name)
            model.body_mass[bid] = value
            model.body_inertia[bid] = I0[name] * (value / m0[name])
    return bind


def _as_slice(ix):
    """``ix`` (int indices) as the equal slice where they are consecutive, else as is."""
    ix = np.asarray(ix, int)
    if ix.size and np.array_equal(ix, np.arange(ix[0], ix[0] + ix.size)):
        return slice(int(ix[0]), int(ix[0]) + ix.size)
    return ix


class MujocoPlant(Plant):
    """An MJCF model as a sampled plant ``x(k+1) = f(x(k), u(k))``.

    Parameters
    ----------
    spec : PlantSpec
    params : dataclass, optional
        Physical parameters; applied to the model with ``binding``. Default: a mass
        dataclass from ``spec.masses`` (possibly empty) with :func:`bind_masses`.
    binding : callable, optional
        ``binding(model, params)`` writes ``params`` into a compiled model.
    bounds : array_like, optional
        |x_i| beyond which a run is diverged.
    name : str
    model : mujoco.MjModel, optional
        An already compiled model (e.g. a variant built through MjSpec) to use instead of
        loading ``spec.xml``.
    """

    def __init__(self, spec: PlantSpec, params=None, binding=None, bounds=None,
                 name: str = "mujoco", state_names=None, input_names=None, model=None):
        # ours again: a library imported since (dm_control's wrapper does at import) may
        # have put its own in place, and MuJoCo's texts would then miss the run's events
        install_warning_handler()
        model = load_model(spec.xml) if model is None else model
        if spec.integrator is not None:
            key = spec.integrator.lower()
            if key not in INTEGRATORS:
                raise ConfigError(f"integrator must be one of {sorted(INTEGRATORS)}; got "
                                  f"{spec.integrator!r}")
            model.opt.integrator = INTEGRATORS[key]
        step = float(model.opt.timestep)
        if spec.substeps is None and not (np.isfinite(step) and step > 0):
            raise ConfigError(f"the model's timestep must be > 0 s; {Path(spec.xml).name} "
                              f"gives {step:g}: fix <option timestep> or give substeps")
        if spec.substeps is None:
            ratio = spec.dt / model.opt.timestep
            if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
                raise ConfigError(f"Te = {spec.dt} s is not a whole multiple of the model's "
                                  f"timestep {model.opt.timestep} s; give substeps")
            self.substeps = int(round(ratio))
        else:
            self.substeps = int(spec.substeps)
            model.opt.timestep = spec.dt / self.substeps
        self._key_qpos = keyframe_qpos(model, spec.keyframe)  # every reset starts there
        self.spec = spec
        self.model = model
        self.data = mujoco.MjData(model)
        self._warnings = self.data.warning.number
        self._qadr, self._vadr = joint_indices(model, spec.joints)
        self._jid = np.array([object_id(model, "joint", j.name) for j in spec.joints])
        # the joints outside the state that equality constraints pin (none without them)
        self._movable = movable_joints(model, self._jid)
        self._pinned = np.stack([self._qadr, self._vadr], axis=1)
        self._act = actuator_indices(model, spec.actuators)
        self.outside = resolve_outside(model, spec.outside, self._jid)
        for a in self._act:  # an activation state would be a state the T-S model lacks
            dyn = int(model.actuator_dyntype[a])
            if dyn != int(mujoco.mjtDyn.mjDYN_NONE):
                name = model.actuator(int(a)).name or f"#{a}"
                raise ConfigError(
                    f"actuator {name!r} has activation dynamics (dyntype "
                    f"{mujoco.mjtDyn(dyn).name[6:].lower()}): its activation is a state outside "
                    "x that the T-S model cannot hold; map another actuator or give this one "
                    "dyntype=\"none\" in the model")
        self._sign = np.array([j.sign for j in spec.joints])
        self._offset = np.array([j.offset for j in spec.joints])
        # the same map over [q; qd] (qd has no offset): sign (x - offset)
        self._sign2 = np.concatenate([self._sign, self._sign])
        self._offset2 = np.concatenate([self._offset, np.zeros_like(self._offset)])
        self._plain = bool((self._sign == 1).all() and (self._offset == 0).all())
        # The data's arrays as views kept once, and contiguous addresses as slices: a step
        # reads and writes them through basic indexing (each property access and fancy
        # index costs ~0.5 us, a tenth of a step's physics).
        d = self.data
        self._views = (d.qpos, d.qvel, d.ctrl)
        self._qix, self._vix, self._aix = (_as_slice(ix) for ix in
                                           (self._qadr, self._vadr, self._act))
        self.n_states = 2 * len(spec.joints)
        self.n_inputs = len(spec.actuators)
        self.name = name
        self.state_names = tuple(state_names or [f"q {j.name}" for j in spec.joints]
                                 + [f"qd {j.name}" for j in spec.joints])
        self.input_names = tuple(input_names or [f"u {a}" for a in spec.actuators])
        if binding is None:
            binding = bind_masses(spec.masses, model)
            params = mass_params_for(model, spec.masses) if params is None else params
        self._binding = binding
        self._scratch = mujoco.MjData(model)
        self._refresh_limits()
        self._state_size = mujoco.mj_stateSize(model, _SIG)
        super().__init__(params, spec.dt, bounds)
        self._apply(model, self.data, params)
        # Models for other parameter sets (the monitor's true local models). The live model
        # is never stored here: set_params changes it in place, so a cached reference to it
        # would silently carry the new parameters under the old key.
        self._base = copy.copy(model)
        self._models = {}
        self._smooth = {}
        self._smooth_flags = linearize_flags(spec.linearize_options())
        self.reset(np.zeros(self.n_states))

    def _refresh_limits(self) -> None:
        """The actuators' ctrlrange as the input limits :meth:`applied_input` clips to."""
        model = self.model
        limited = model.actuator_ctrllimited[self._act].astype(bool)
        rng = model.actuator_ctrlrange[self._act]
        self._ulo = np.where(limited, rng[:, 0], -np.inf)
        self._uhi = np.where(limited, rng[:, 1], np.inf)
        self._limited = bool(limited.any())

    # ------------------------------------------------------------------ state mapping
    def _read(self, d) -> np.ndarray:
        k = len(self._qadr)
        x = np.empty(self.n_states)
        if d is self.data:
            qpos, qvel, _ = self._views
            x[:k] = qpos[self._qix]
            x[k:] = qvel[self._vix]
        else:
            x[:k] = d.qpos[self._qadr]
            x[k:] = d.qvel[self._vadr]
        if self._plain:  # sign 1, offset 0: the joints are the state (no arithmetic)
            return x
        return self._sign2 * (x - self._offset2)

    def _write(self, d, x, model=None) -> None:
        """Put the state ``x`` into ``d``; with equality constraints, the joints outside
        the state then where the constraints put them (:func:`~.constraints.project`,
        on ``model``: default the plant's)."""
        k = len(self._qadr)
        start = d.qpos[self._qadr].copy() if self._movable.size else None
        d.qpos[self._qadr] = self._offset + self._sign * x[:k]
        d.qvel[self._vadr] = self._sign * x[k:]
        if self._movable.size:  # closed on the branch of the pose it had (qpos0)
            project(self.model if model is None else model, d, self._movable, self._pinned,
                    start)

    def _apply(self, model, data, params) -> None:
        """Write params into model; ``mj_setConst`` with the physics state kept."""
        self._binding(model, params)
        state = np.empty(self._state_size)
        mujoco.mj_getState(model, data, state, _SIG)
        mujoco.mj_setConst(model, data)
        mujoco.mj_setState(model, data, state, _SIG)
        mujoco.mj_forward(model, data)

    # ------------------------------------------------------------------ Plant interface
    def reset_data(self, d, model=None) -> None:
        """``mj_resetData`` on ``d`` (of ``model``: default the plant's), then the spec's
        keyframe pose where it has one: where every state is written."""
        mujoco.mj_resetData(self.model if model is None else model, d)
        if self._key_qpos is not None:
            d.qpos[:] = self._key_qpos

    def reset(self, x0) -> np.ndarray:
        x0 = check_array("x0", x0, (self.n_states,))
        self.reset_data(self.data)
        self._write(self.data, x0)
        mujoco.mj_forward(self.model, self.data)
        self.state = self._read(self.data)
        return self.state.copy()

    def set_params(self, **changes) -> None:
        self.params = dataclasses.replace(self.params, **changes)
        self._apply(self.model, self.data, self.params)

    def step(self, u) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if u.shape != (self.n_inputs,):
            u = check_array("u", u, (self.n_inputs,))
        d = self.data
        warnings = self._warnings  # a live view of d.warning.number
        before = warnings[_BAD_IDX]
        self._views[2][self._aix] = u
        mujoco.mj_step(self.model, d, self.substeps)
        after = warnings[_BAD_IDX]
        if after.tobytes() != before.tobytes():  # 0.3 us; (after != before).any() 2 us
            raise FloatingPointError(self.warning_message(before, after))
        self.state = self._read(d)
        return self.state.copy()

    def warning_message(self, before, after) -> str:
        """What :meth:`step` says of the bad-value warnings whose counters (the entries of
        ``d.warning.number`` at :data:`BAD_WARNINGS`) went from ``before`` to ``after``."""
        names = [w.name for w, b, a in zip(_BAD, before, after, strict=True) if a != b]
        said = " ".join(take_messages())
        return (f"MuJoCo warning {', '.join(names)} at t = {self.data.time:.4f} s (non-finite "
                "or huge value; MuJoCo reset the state or zeroed the control)"
                + (f": {said}" if said else ""))

    def physics_qpos(self) -> np.ndarray:
        """MuJoCo's qpos (all joints, the ones outside the state included)."""
        return self.data.qpos.copy()

    def input_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The actuators' ctrlrange (``-inf``/``inf`` where an actuator is not limited)."""
        return self._ulo.copy(), self._uhi.copy()

    def applied_input(self, u) -> np.ndarray:
        """The command clipped to the actuators' ctrlrange (as MuJoCo applies it)."""
        if not self._limited:
            return np.asarray(u)
        return np.clip(u, self._ulo, self._uhi)

    def model_for(self, params):
        """A compiled model carrying ``params``: the live model for the current parameters,
        otherwise a private copy (cached per parameter set; the live model is not touched)."""
        if params == self.params:
            return self.model
        if params not in self._models:
            m = copy.copy(self._base)
            self._apply(m, mujoco.MjData(m), params)
            self._models[params] = m
        return self._models[params]

    def smooth_model(self, params=None):
        """The model the local models are taken from: :meth:`model_for` with the
        non-smooth terms the spec excludes (``linearize``: frictionloss, joint limits,
        contacts) disabled, a private copy cached per parameter set; where the spec
        excludes nothing, :meth:`model_for` itself. The true plant keeps every term."""
        params = self.params if params is None else params
        if not self._smooth_flags:
            return self.model_for(params)
        if params not in self._smooth:  # a copy made now carries ``params`` for good
            m = copy.copy(self.model_for(params))
            m.opt.disableflags |= self._smooth_flags
            self._smooth[params] = m
        return self._smooth[params]

    def transition(self, x, u, params=None, smooth: bool = False):
        """The Te-step map f(x, u) for a batch of paper states, from the model's reference
        configuration for the joints outside the state (velocities zero).

        Parameters
        ----------
        x : array_like, shape (..., n)
        u : array_like, shape (..., m)
        params : dataclass, optional
            Parameters (default: the plant's current ones).
        smooth : bool
            Step :meth:`smooth_model` (the local models' map) instead of the true plant.

        Returns
        -------
        numpy.ndarray, shape (..., n)
        """
        if smooth:
            model = self.smooth_model(params)
        else:
            model = self.model if params is None else self.model_for(params)
        x = np.asarray(x, float)
        u = np.asarray(u, float)
        batch = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        X = np.broadcast_to(x, batch + x.shape[-1:]).reshape(-1, self.n_states)
        U = np.broadcast_to(u, batch + u.shape[-1:]).reshape(-1, self.n_inputs)
        out = _step_rows(self, model, X, U)
        return out.reshape(batch + (self.n_states,))

    def local_map(self, x, u, params=None):
        """The map the local models linearize: :meth:`transition` on
        :meth:`smooth_model` (the affine model's offsets come from it too)."""
        return self.transition(x, u, params, smooth=True)

    def linearize(self, x_ops, u_ops, params=None):
        """Jacobians of the whole Te step (all substeps, the model's integrator) by centred
        finite differences at the operating points (eq. 6), on :meth:`smooth_model`."""
        return jacobians(lambda x, u: self.local_map(x, u, params), x_ops, u_ops,
                         method="central")

    def actuator_table(self) -> list[dict]:
        """What u drives, per input: the actuator's kind (a force for a motor, a setpoint
        for a servo), gear, gain, bias, ctrlrange and transmission (computed once; model
        field changes through :func:`~mjfuzzy.plants.fields.with_fields` reset it)."""
        if getattr(self, "_actuator_table", None) is None:
            acts = actuators_of(self.model)
            self._actuator_table = [
                {"name": acts[int(a)].label, "kind": acts[int(a)].kind,
                 "gear": acts[int(a)].gear, "gain": list(acts[int(a)].gain),
                 "bias": list(acts[int(a)].bias), "ctrlrange": acts[int(a)].ctrlrange,
                 "transmission": f"{acts[int(a)].transmission} {acts[int(a)].target}".strip()}
                for a in self._act]
        return [dict(t) for t in self._actuator_table]

    def describe(self) -> dict:
        d = super().describe()
        d["actuators"] = self.actuator_table()
        d.update({"spec": self.spec.describe(), "substeps": self.substeps,
                  "timestep": float(self.model.opt.timestep),
                  "integrator": mujoco.mjtIntegrator(self.model.opt.integrator).name})
        return d


def _step_rows(plant, model, X, U) -> np.ndarray:
    """One Te of ``model`` from each paper state ``X[i]`` under input ``U[i]``
    (:meth:`MujocoPlant.transition`'s rows): every start from the reset pose (the spec's
    keyframe, the equality constraints closed), rolled out over the substeps in one
    ``rollout`` call; returns the paper states after it, (rows, n)."""
    d = plant._scratch
    plant.reset_data(d, model)
    base = np.empty(plant._state_size)
    mujoco.mj_getState(model, d, base, _SIG)  # [time, qpos, qvel, act, ...]
    init = np.repeat(base[None], X.shape[0], axis=0)
    k = len(plant._qadr)
    init[:, 1 + plant._qadr] = plant._offset + plant._sign * X[:, :k]
    init[:, 1 + model.nq + plant._vadr] = plant._sign * X[:, k:]
    if plant._movable.size:  # each start where the equality constraints put it
        ref = base[1 + plant._qadr]
        for row in init:
            mujoco.mj_setState(model, d, row, _SIG)
            project(model, d, plant._movable, plant._pinned, ref)
            mujoco.mj_getState(model, d, row, _SIG)
    ctrl = np.zeros((X.shape[0], 1, model.nu))
    ctrl[:, 0, plant._act] = U
    take_messages()  # stale texts; what follows is this call's
    state, _ = rollout.rollout(model, d, init, np.repeat(ctrl, plant.substeps, axis=1),
                               nstep=plant.substeps)
    bad = [t for t in take_messages() if "unstable" in t or "Nan" in t]
    if bad:  # MuJoCo reset the state: the map's values are not the physics'
        raise ModelError(f"{Path(plant.spec.xml).name}: the physics became non-finite "
                         f"within one Te from the states {np.round(X, 4).tolist()[:2]}"
                         f"{'...' if len(X) > 2 else ''} (MuJoCo: {bad[0]}); a servo's "
                         "gear or gain far too large (a <default><motor gear> inherited "
                         "by a <position>?), or a timestep too long for the model")
    final = state[:, -1]
    qpos = final[:, 1:1 + model.nq]
    qvel = final[:, 1 + model.nq:1 + model.nq + model.nv]
    out = np.concatenate([plant._sign * (qpos[:, plant._qadr] - plant._offset),
                          plant._sign * qvel[:, plant._vadr]], axis=-1)
    return out
