"""Compiled-model fields by name (``body_mass:pole``), and plants that hold them fixed.

A field reference is ``ATTRIBUTE:NAME``: an array attribute of ``mujoco.MjModel`` whose
rows belong to one kind of named object (``body_mass``, ``geom_friction``,
``actuator_gear``, ``jnt_range``, ...) and the name of that object. ``dof_*`` fields are
named by their joint (a hinge or slide has one dof). A scalar value sets the row's first
entry (``actuator_gear``: the gear ratio; ``geom_friction``: the sliding friction), except
``actuator_ctrlrange``, where v means the symmetric range [-v, v] with the limit switched
on. :func:`with_fields` makes a :class:`~mjfuzzy.plants.mujoco_plant.MujocoPlant` write the
values after its parameter binding on every model it compiles, so they hold for a whole
episode, through its parameter changes too.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import ConfigError, UnknownNameError
from .mjcf import object_id, object_labels, some_names

__all__ = ["FieldRef", "resolve_field", "check_field_value", "with_fields", "field_value"]

#: Field prefix -> the kind of object that names its rows.
_PREFIX = {"body": mujoco.mjtObj.mjOBJ_BODY, "jnt": mujoco.mjtObj.mjOBJ_JOINT,
           "dof": mujoco.mjtObj.mjOBJ_JOINT, "geom": mujoco.mjtObj.mjOBJ_GEOM,
           "site": mujoco.mjtObj.mjOBJ_SITE, "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR,
           "tendon": mujoco.mjtObj.mjOBJ_TENDON, "sensor": mujoco.mjtObj.mjOBJ_SENSOR}
_COUNT = {"body": "nbody", "jnt": "njnt", "dof": "nv", "geom": "ngeom", "site": "nsite",
          "actuator": "nu", "tendon": "ntendon", "sensor": "nsensor"}

#: Fields whose values must be > 0 or >= 0 (a physical model needs them so).
_POSITIVE = {"body_mass", "actuator_ctrlrange", "geom_size"}
_NONNEGATIVE = {"dof_damping", "dof_frictionloss", "dof_armature", "jnt_stiffness",
                "geom_friction", "body_inertia", "sensor_noise"}


@dataclass(frozen=True)
class FieldRef:
    """One model field entry: ``getattr(model, attr)[row]``."""

    text: str
    attr: str
    row: int

    def write(self, model, value: float) -> None:
        arr = getattr(model, self.attr)
        if self.attr == "actuator_ctrlrange":
            arr[self.row] = (-value, value)
            model.actuator_ctrllimited[self.row] = 1
        elif arr.ndim == 1:
            arr[self.row] = value
        else:
            arr[self.row, 0] = value

    def read(self, model) -> float:
        arr = getattr(model, self.attr)
        if self.attr == "actuator_ctrlrange":
            return float(arr[self.row, 1]) if model.actuator_ctrllimited[self.row] else np.inf
        return float(arr[self.row] if arr.ndim == 1 else arr[self.row, 0])


def resolve_field(model, text: str) -> FieldRef:
    """``"body_mass:pole"`` -> a :class:`FieldRef` on ``model``.

    Raises
    ------
    UnknownNameError
        Not ``ATTRIBUTE:NAME``, an attribute MjModel lacks or one not indexed by named
        objects, or a name the model does not have.
    """
    attr, sep, name = text.partition(":")
    if not sep or not attr or not name:
        raise UnknownNameError(f"a model field is ATTRIBUTE:NAME (e.g. body_mass:pole); got "
                               f"{text!r}")
    prefix = attr.split("_", 1)[0]
    arr = getattr(model, attr, None)
    if prefix not in _PREFIX or not isinstance(arr, np.ndarray) or arr.ndim < 1 \
            or arr.shape[0] != getattr(model, _COUNT[prefix]) or "_" not in attr:
        raise UnknownNameError(f"unknown model field {attr!r} in {text!r}: give an MjModel "
                               "array of named objects, e.g. body_mass, dof_damping, "
                               "geom_friction, actuator_gear, actuator_ctrlrange")
    obj = _PREFIX[prefix]
    kind = mujoco.mju_type2Str(obj)
    try:  # a name, or #K for an unnamed one (as mjfuzzy init writes it)
        idx = object_id(model, kind, name)
    except UnknownNameError:
        known = some_names(object_labels(model, kind))
        raise UnknownNameError(f"the model has no {kind} named {name!r} (in {text!r}); "
                               f"known: {known} (unnamed ones by index, #K)") from None
    if prefix == "dof":
        if int(model.jnt_type[idx]) not in (int(mujoco.mjtJoint.mjJNT_HINGE),
                                            int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise ConfigError(f"{text!r}: joint {name!r} has several dofs; give a hinge or slide")
        idx = int(model.jnt_dofadr[idx])
    return FieldRef(text, attr, int(idx))


def check_field_value(ref: FieldRef, value) -> float:
    """The value as a float, or a ConfigError saying what the field needs."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{ref.text} needs numbers; got {value!r}") from None
    if not np.isfinite(v):
        raise ConfigError(f"{ref.text} must be finite; got {value!r}")
    if ref.attr in _POSITIVE and v <= 0:
        raise ConfigError(f"{ref.text} must be > 0; got {v:g}")
    if ref.attr in _NONNEGATIVE and v < 0:
        raise ConfigError(f"{ref.text} must be >= 0; got {v:g}")
    return v


def field_value(plant, text: str) -> float:
    """The current value of a field on a plant's live model."""
    return resolve_field(plant.model, text).read(plant.model)


def with_fields(plant, values: dict) -> object:
    """Make ``plant`` (a MujocoPlant, changed in place and returned) write ``{field text:
    value}`` after its parameter binding on every model it compiles."""
    refs = [(resolve_field(plant.model, t), v) for t, v in values.items()]
    refs = [(r, check_field_value(r, v)) for r, v in refs]
    inner = plant._binding

    def binding(model, params):
        inner(model, params)
        for ref, v in refs:
            ref.write(model, v)
    plant._binding = binding
    plant._apply(plant.model, plant.data, plant.params)
    plant._refresh_limits()
    plant._base = copy.copy(plant.model)
    plant._models = {}
    plant._smooth = {}  # the local models' copies carried the old fields
    plant._actuator_table = None  # a gear or gain field changes what the config records
    plant.reset(np.zeros(plant.n_states))
    return plant
