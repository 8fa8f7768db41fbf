"""A scenario file's plant: the paper's Euler models by ``system`` (with their
parameters) or any MJCF by ``xml``, which joints form the state and which actuators the
input, their limits, and the bounds of joints outside the state."""

from __future__ import annotations

import dataclasses
import importlib.util
import re
from pathlib import Path

import numpy as np

from ..errors import ConfigError, ModelError, UnknownNameError
from ..plants import ArmParams, PendulumParams
from ..plants.inventory import actuators_of
from ..plants.mjcf import (
    JointMap,
    PlantSpec,
    actuator_indices,
    check_linearize,
    joint_indices,
    load_model,
    object_id,
    some_names,
)
from ..plants.mujoco_plant import mass_params_for
from ..plants.outside import OutsideBound
from .record import PLANT_CLASSES
from .toml_values import _check, _int, _list, _own, _str, _unique, parse_number
from .validate import check_limits

__all__ = ["PlantSections", "resolve_xml"]


def resolve_xml(text: str, folder: Path) -> Path:
    """An MJCF path from a scenario file: relative to the file, absolute, or
    ``PACKAGE:PATH`` inside an installed Python package (``dm_control:suite/cartpole.xml``)."""
    m = re.match(r"^([A-Za-z_][A-Za-z0-9_.]+):(.+)$", text)
    if m:
        return _package_file(text, m.group(1), m.group(2))
    p = Path(text)
    return p if p.is_absolute() else folder / p


def _package_file(text: str, package: str, rest: str) -> Path:
    """``rest`` inside the installed ``package`` (``dm_control.suite``), found without
    importing anything: only the top-level name is looked up (``find_spec`` of a dotted
    name imports its parents, which runs their code), the subpackages are its folders."""
    top, *subs = package.split(".")
    try:
        spec = importlib.util.find_spec(top) if all(p.isidentifier() for p in subs) else None
    except (ImportError, ValueError):
        spec = None
    if spec is None or not spec.submodule_search_locations:
        raise ModelError(f"xml {text!r}: no installed Python package {package!r}")
    folder = Path(list(spec.submodule_search_locations)[0]).joinpath(*subs)
    if not folder.is_dir():
        raise ModelError(f"xml {text!r}: the package {top!r} has no folder {folder}")
    return folder / rest


class PlantSections:
    """The plant's sections of a scenario file: ``system`` or ``xml`` and its parameters,
    the ``[[outside]]`` bounds, the actuators that form the input, the joints that form
    the state and the input limits. Mixed into the reader (:mod:`mjfuzzy.scenario.reader`),
    which holds the file (``self.raw``, ``self.path``, ``self.folder``)."""

    # -- sections

    def _plant(self):
        plant = self.raw["plant"]
        _check(plant, "plant", "[plant]")
        if ("system" in plant) == ("xml" in plant):
            raise ConfigError("[plant] needs either system = 'pendulum' | 'arm' (the paper's "
                              "models) or xml = 'PATH' (an MJCF model), not both")
        if "system" in plant:
            system = plant["system"]
            if not isinstance(system, str) or system not in PLANT_CLASSES:
                raise UnknownNameError(f"[plant] system must be one of {sorted(PLANT_CLASSES)}; "
                                       f"got {system!r}")
            extra = sorted(set(plant) - {"system"})
            if extra:
                raise ConfigError(f"[plant] {extra} apply to an xml plant; the paper's "
                                  f"{system} model takes [params]")
            if "linearize" in self.raw:
                raise ConfigError("[linearize] chooses which MuJoCo terms an xml plant's local "
                                  f"models leave out; the paper's {system} model is smooth: "
                                  "drop it")
            return system, self._system_params(system), None, None
        if "params" in self.raw:
            raise ConfigError("[params] sets the paper's models' parameters; an xml plant "
                              "takes its own from the model ([plant] masses names bodies)")

        xml = resolve_xml(_str(plant["xml"], "[plant] xml"), self.folder)
        model = load_model(xml)
        masses = plant.get("masses", {})
        _check(masses, "plant.masses", "[plant] masses", free=_own(masses))
        for k, v in masses.items():
            _str(v, f"[plant] masses.{k}")
        states = _list(self.raw.get("states", []), "[[states]]")
        if not states:
            raise ConfigError("an xml plant needs [[states]] tables, one per joint "
                              "(joint = 'NAME')")
        joints = []
        for i, s in enumerate(states):
            where = f"[[states]] {i + 1}"
            _check(s, "states", where)
            sign = parse_number(s.get("sign", 1), f"{where} sign")
            joints.append(JointMap(_str(s["joint"], f"{where} joint"),
                                   parse_number(s.get("offset", 0.0), f"{where} offset"), sign))
        actuators = tuple(self._actuator(model, i, a)
                          for i, a in enumerate(_list(self.raw.get("inputs", []),
                                                      "[[inputs]]")))
        if not actuators:
            raise ConfigError("an xml plant needs [[inputs]] tables, one per input (actuator = "
                              "'NAME', index = K or joint = 'NAME')")
        substeps = plant.get("substeps")
        if substeps is not None:
            _int(substeps, "[plant] substeps", 1)

        keyframe = plant.get("keyframe")
        if keyframe is not None:
            try:
                object_id(model, "keyframe", _str(keyframe, "[plant] keyframe"))
            except UnknownNameError as exc:
                raise UnknownNameError(f"[plant] keyframe: {exc}") from None
        spec = PlantSpec(xml, tuple(joints), actuators, self.dt, substeps,
                         plant.get("integrator"), dict(masses),
                         check_linearize(self.raw.get("linearize", {})), self._outside(),
                         keyframe)

        joint_indices(model, spec.joints)  # unknown joints and actuators, named here
        actuator_indices(model, spec.actuators)
        return "mjcf", mass_params_for(model, spec.masses), spec, model

    def _outside(self) -> tuple:
        """The ``[[outside]]`` tables as :class:`~mjfuzzy.plants.outside.OutsideBound`."""
        out = []
        for i, t in enumerate(_list(self.raw.get("outside", []), "[[outside]]")):
            where = f"[[outside]] {i + 1}"
            _check(t, "outside", where)
            name = _str(t["joint"], f"{where} joint")
            lo, hi = (parse_number(v, f"{where} range") for v in
                      _list(t.get("range", ["-inf", "inf"]), f"{where} range", 2))
            out.append(OutsideBound(
                name, lo, hi, parse_number(t.get("min_height", "-inf"), f"{where} min_height"),
                parse_number(t.get("max_tilt", "inf"), f"{where} max_tilt")))
        return tuple(out)

    def _system_params(self, system):

        cls = {"pendulum": PendulumParams, "arm": ArmParams}[system]
        given = self.raw.get("params", {})
        names = [f.name for f in dataclasses.fields(cls)]
        _check(given, "params", "[params]", free=names)
        return cls(**{k: parse_number(v, f"params.{k}") for k, v in given.items()})

    def _actuator(self, model, i, table) -> str:

        where = f"[[inputs]] {i + 1}"
        _check(table, "inputs", where)
        how = [k for k in ("actuator", "index", "joint") if k in table]
        if len(how) != 1:
            raise ConfigError(f"{where} needs exactly one of actuator = 'NAME', index = K or "
                              f"joint = 'NAME'; got {how or 'none'}")
        if how == ["actuator"]:
            return _str(table["actuator"], f"{where} actuator")
        if how == ["index"]:
            return f"#{_int(table['index'], f'{where} index')}"
        joint = _str(table["joint"], f"{where} joint")

        try:  # a name, or #K for an unnamed joint
            object_id(model, "joint", joint)
        except UnknownNameError as exc:
            raise UnknownNameError(f"{where}: {exc}") from None
        if model.nu == 0:
            raise ConfigError(f"{where}: the model has no actuators at all, so nothing drives "
                              f"joint {joint!r}; add an <actuator> (e.g. <motor joint="
                              f"\"{joint}\" gear=\"1\" ctrlrange=\"-1 1\"/>) to the MJCF")

        # an actuator drives the joint if its force reaches that joint only: a joint
        # transmission, or a tendon over that one joint (dm_control's point_mass)
        acts = actuators_of(model)
        found = [a for a in acts if a.joints == (joint,)]
        if len(found) != 1:
            shown = [f"{a.label} ({a.transmission} {a.target}: joints {list(a.joints)})"
                     for a in acts]
            raise ConfigError(f"{where}: joint {joint!r} is driven by {len(found)} actuators "
                              f"that reach it alone; name the one you mean with actuator = "
                              f"'NAME' or index = K (the model's actuators: "
                              f"{some_names(shown)})")
        return found[0].label

    def _states(self, spec, n_joints):
        states = self.raw.get("states", [])
        _list(states, "[[states]]")
        if spec is None and states and len(states) != n_joints:
            raise ConfigError(f"the paper's {self.system} model has {n_joints} position(s); "
                              f"[[states]] gives {len(states)}")
        names, pos_b, vel_b = [], [], []
        for i in range(n_joints):
            s = states[i] if states else {}
            where = f"[[states]] {i + 1}"
            if spec is None:
                _check(s, "states.paper", where + " (the paper's model: no joint, offset or "
                       "sign)")
            names.append(_str(s["name"], f"{where} name") if "name" in s
                         else (spec.joints[i].name if spec is not None else f"x{i + 1}"))
            pos_b.append(parse_number(s.get("bound", "inf"), f"{where} bound"))
            vel_b.append(parse_number(s.get("velocity_bound", "inf"), f"{where} velocity_bound"))
        _unique(names, "[[states]] names")
        bounds = tuple(pos_b + vel_b)
        if any(not b > 0 for b in bounds):
            raise ConfigError(f"[[states]] bounds must be > 0; got {list(bounds)}")
        return tuple(names), (None if all(np.isinf(bounds)) else bounds)

    def _input_limits(self):
        inputs = self.raw.get("inputs", [])
        _list(inputs, "[[inputs]]")
        if self.system != "mjcf":
            if inputs and len(inputs) != self.m:
                raise ConfigError(f"the paper's {self.system} model has {self.m} input(s); "
                                  f"[[inputs]] gives {len(inputs)}")
            for i, t in enumerate(inputs):
                _check(t, "inputs.paper", f"[[inputs]] {i + 1} (the paper's model)")
        if not any("limits" in t for t in inputs):
            return None
        out = []
        for i, t in enumerate(inputs):
            lim = _list(t.get("limits", ["-inf", "inf"]), f"[[inputs]] {i + 1} limits", 2)
            lo, hi = (parse_number(v, f"[[inputs]] {i + 1} limits") for v in lim)
            out.append(check_limits(lo, hi, f"[[inputs]] {i + 1} limits"))
        return tuple(out)

    def _state_index(self, ref, where: str) -> int:
        if isinstance(ref, str):
            m = re.fullmatch(r"x(\d+)", ref)
            if m and 1 <= int(m.group(1)) <= self.n:
                return int(m.group(1)) - 1
            if ref in self.state_names:
                return self.state_names.index(ref)
        raise ConfigError(f"{where} must name a position ({list(self.state_names)}) or a state "
                          f"x1..x{self.n}; got {ref!r}")
