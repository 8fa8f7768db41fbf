"""Scenarios from TOML files: any number of states, inputs and rules.

A scenario file says everything a run needs: the plant (the paper's Euler models by
``system``, or any MJCF by ``xml``), which joints form the state and which actuators the
input, the membership functions by name, the premises and rules, the poles of each rule,
the initial estimates, the schedule, x0, delta, the run length and the limits. The
paper's own examples are files in this format (``scenarios/pendulum.toml`` and
``scenarios/arm.toml``); ``docs/scenario-files.md`` is the reference. Every key is checked:
an unknown or repeated name, a wrong type or a wrong size is a one-line
:class:`~mjfuzzy.errors.ConfigError` naming the file and the key. The keys each table
allows and requires are those of :data:`mjfuzzy.scenario.keys.SCENARIO`, the table the
documentation's key reference is generated from.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import re
from pathlib import Path

import mujoco
import numpy as np

from ..errors import (
    ConfigError,
    MjfuzzyError,
    ModelError,
    UnknownNameError,
    parse_toml,
    read_text_file,
)
from ..output.names import check_output_name
from ..plants import ArmParams, PendulumParams
from ..plants.inventory import actuators_of
from ..plants.mjcf import (
    JointMap,
    PlantSpec,
    actuator_indices,
    check_linearize,
    joint_indices,
    load_model,
    some_names,
)
from ..plants.mujoco_plant import mass_params_for
from ..plants.outside import OutsideBound
from ..ts import membership as mfs
from ..ts.affine import MODELS
from ..ts.estimator import EPS_FORMS, DeltaSchedule
from ..ts.fuzzy import FuzzySet, RuleBase
from ..ts.placement import validate_poles
from .controller_choice import check_file_controller, replace_weights
from .fileformat import check_format
from .keys import SCENARIO as _SECTIONS
from .nominal import check_estimates
from .record import PLANT_CLASSES, Scenario, analytic_init
from .settling import settle_from
from .validate import (
    check_dead_zone,
    check_delay,
    check_dt,
    check_limits,
    check_names,
    check_noise,
    check_schedule_steps,
    check_u_max,
    check_x0,
    one_of,
    whole,
)
from .weights import check_weights

__all__ = ["load_scenario_file", "scenarios_dir", "shipped_scenarios", "MEMBERSHIP_TYPES",
           "resolve_xml", "parse_number"]

_MEMBERSHIP_CLASSES = {"gaussian": mfs.Gaussian, "sigmoid": mfs.Sigmoid,
                       "sigmoid_band": mfs.SigmoidBand, "triangular": mfs.Triangular,
                       "trapezoidal": mfs.Trapezoidal, "complement": mfs.Complement}

#: ``type`` of a membership function -> (class, its parameters in the order the class
#: takes them: the ``membership.TYPE`` section of :mod:`mjfuzzy.scenario.keys`).
MEMBERSHIP_TYPES = {t: (cls, _SECTIONS[f"membership.{t}"].names)
                    for t, cls in _MEMBERSHIP_CLASSES.items()}


def scenarios_dir() -> Path:
    """The shipped ``scenarios/`` folder (inside the installed package, or at the top of
    a checkout)."""
    here = Path(__file__).resolve().parent.parent  # mjfuzzy/
    for cand in (here / "scenarios", here.parent / "scenarios"):
        if (cand / "pendulum.toml").is_file():
            return cand
    raise ModelError("the shipped scenarios/ folder was not found next to the mjfuzzy "
                     "package; reinstall mjfuzzy (pip install .)")


def shipped_scenarios() -> dict[str, Path]:
    """``{name: path}`` of the shipped scenario files (the paper's two first)."""
    files = sorted(scenarios_dir().glob("*.toml"))
    order = {"pendulum": 0, "arm": 1}
    files.sort(key=lambda p: (order.get(p.stem, 2), p.stem))
    return {p.stem: p for p in files}


# ------------------------------------------------------------------ small checked readers

_PI = re.compile(r"^\s*(-)?\s*(\d*\.?\d*)\s*\*?\s*pi\s*(?:/\s*(\d+\.?\d*))?\s*$")
_DEG = re.compile(r"^\s*(-?\d*\.?\d+(?:[eE][-+]?\d+)?)\s*deg\s*$")


def parse_number(value, where: str) -> float:
    """A number from TOML: an int or float, or a string ``"88 deg"`` or ``"-pi/4"``,
    ``"3*pi/2"`` (radians); ``"inf"`` and ``"-inf"`` too."""
    if isinstance(value, bool):
        raise ConfigError(f"{where} must be a number; got {value!r}")
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        text = value.strip()
        if text in ("inf", "+inf", "-inf"):
            return float(text)
        m = _DEG.match(text)
        if m:
            return float(np.deg2rad(float(m.group(1))))
        m = _PI.match(text)
        if m:
            k = float(m.group(2)) if m.group(2) not in ("", ".") else 1.0
            out = k * np.pi / (float(m.group(3)) if m.group(3) else 1.0)
            return -out if m.group(1) else out
    raise ConfigError(f"{where} must be a number, 'N deg' or a multiple of pi like '-pi/4'; "
                      f"got {value!r}")


def _complex(value, where: str) -> complex:
    if isinstance(value, str):
        try:
            return complex(value.replace(" ", ""))
        except ValueError:
            pass
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        return complex(value)
    raise ConfigError(f"{where} must be a number or a complex number like '0.7+0.02j'; got "
                      f"{value!r}")


def _is_complex(text: str) -> bool:
    try:
        complex(text.replace(" ", ""))
        return True
    except ValueError:
        return False


def _keys(table, allowed, where: str, required=()) -> None:
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table; got {table!r}")
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; known: {sorted(allowed)}")
    missing = [k for k in required if k not in table]
    if missing:
        raise ConfigError(f"{where} needs {missing}")


def _check(table, section: str, where: str, free=()) -> None:
    """``table`` against one section of the keys' table (:mod:`mjfuzzy.scenario.keys`):
    its fixed keys and the free keys ``free`` allowed, its required keys needed."""
    sec = _SECTIONS[section]
    _keys(table, sec.allowed(free), where, required=sec.required)


def _own(table) -> tuple:
    """A free section's keys: every key it has (none where it is not a table)."""
    return tuple(table) if isinstance(table, dict) else ()


def _list(value, where: str, n: int | None = None) -> list:
    if not isinstance(value, list):
        raise ConfigError(f"{where} must be a list; got {value!r}")
    if n is not None and len(value) != n:
        raise ConfigError(f"{where} needs {n} entries; got {len(value)}")
    return value


def _str(value, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where} must be a non-empty string; got {value!r}")
    return value


def _int(value, where: str, low: int = 0) -> int:
    return whole(value, where, low=low)


def _matrix(value, where: str, shape) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{where} must be nested lists of numbers of shape {shape}") from None
    if a.shape != tuple(shape) or not np.isfinite(a).all():
        raise ConfigError(f"{where} must be finite numbers of shape {tuple(shape)}; got shape "
                          f"{a.shape}")
    return a


def _unique(names, where: str) -> None:
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ConfigError(f"{where}: {repeated} appear more than once; give each once")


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


# ------------------------------------------------------------------------------- the loader

def load_scenario_file(path, layout: str | None = None, *,
                       allow_python: bool = False) -> Scenario:
    """Read a scenario file (TOML) into a :class:`Scenario`.

    Parameters
    ----------
    path : str or Path
    layout : str, optional
        Which ``[layouts.NAME]`` to use (default: the file's ``layout``, else its first).
    allow_python : bool
        Consent to a ``[controller] name = "python:MODULE:CLASS"``, which imports and
        runs that module (the CLI's ``--allow-python``; ``MJFUZZY_ALLOW_PYTHON=1`` in the
        environment gives it too). Without it such a file is refused before anything
        is imported: a file from elsewhere runs no code by default.

    Raises
    ------
    ConfigError
        Anything in the file that is unknown, repeated, of the wrong type or size, or
        inconsistent (the message names the file and the key).
    ModelError
        The file, or its MJCF model, cannot be read.
    """
    p = Path(path)
    text = read_text_file(p, "scenario file")
    raw = parse_toml(text, "scenario file", p)
    try:
        return _Reader(raw, p, allow_python).scenario(layout)
    except MjfuzzyError as exc:
        text = str(exc)
        if str(p) in text:
            raise
        raise type(exc)(f"{p}: {text}") from None


class _Reader:
    """One file's contents, read section by section (each method one section)."""

    def __init__(self, raw: dict, path: Path, allow_python: bool = False):
        check_format(raw, "the scenario file")  # before its keys: a newer file has new ones
        _check(raw, "top", "the file")
        self.raw, self.path, self.folder = raw, path, path.parent
        self.allow_python = allow_python
        self.dt = check_dt(parse_number(raw.get("dt", 0.01), "dt"), "dt")

    def scenario(self, layout):
        raw = self.raw
        name = check_output_name(_str(raw["name"], "name"), "name")  # out/NAME-PLANT
        system, params, spec, model = self._plant()
        self.system = system
        n_joints = len(spec.joints) if spec is not None else PLANT_CLASSES[system].n_states // 2
        self.n = n = 2 * n_joints
        self.state_names, bounds = self._states(spec, n_joints)
        self.m = m = len(spec.actuators) if spec is not None else PLANT_CLASSES[system].n_inputs
        u_limits = self._input_limits()
        premises, sets = self._premises()
        layouts = raw["layouts"]
        if not isinstance(layouts, dict) or not layouts:
            raise ConfigError("layouts must be a table of [layouts.NAME] tables (at least one)")
        default = raw.get("layout", next(iter(layouts)))
        chosen = default if layout is None else layout
        if not isinstance(chosen, str) or chosen not in layouts:  # (a list is unhashable)
            raise UnknownNameError(f"unknown rule layout {chosen!r} for {name}; known: "
                                   f"{list(layouts)}")
        rules, poles, x_ops, u_ops = self._layout(chosen, layouts[chosen], premises, sets)
        schedule = self._schedule(params)
        A0, B0, D0, init = self._init(rules.n_rules)
        x0 = check_x0([parse_number(v, f"x0[{i}]")
                       for i, v in enumerate(_list(raw.get("x0", [0.0] * n), "x0", n))], "x0", n)
        if "u_max" in raw and u_limits is not None:
            raise ConfigError("give u_max or limits on [[inputs]], not both")
        u_max = None
        if "u_max" in raw:
            u_max = check_u_max(parse_number(raw["u_max"], "u_max"), "u_max")
        choices = raw.get("choices", {})
        _check(choices, "choices", "choices", free=_own(choices))
        for k, v in choices.items():
            _str(v, f"choices.{k}")
        headline = check_names(raw.get("headline", []), "headline",
                               [f.name for f in dataclasses.fields(params)])
        steps = _int(raw.get("steps", 500), "steps", 1)
        sc = Scenario(
            name=name, description=_str(raw.get("description", name), "description"),
            system=system, params=params, schedule=schedule,
            dt=self.dt, rules=rules, layout=chosen, poles=poles, A0=A0, B0=B0,
            init=init, delta=self._delta(), x0=x0, steps=steps,
            u_max=u_max, u_limits=u_limits,
            noise_std=check_noise(parse_number(raw.get("noise", 0.0), "noise"), "noise"),
            seed=_int(raw.get("seed", 0), "seed"),
            delay=check_delay(raw.get("delay", 0), "delay", steps),
            model=one_of(raw.get("model", "linear"), "model", MODELS), D0=D0,
            eps_form=one_of(raw.get("eps_form", "paper"), "eps_form", EPS_FORMS),
            dead_zone=check_dead_zone(parse_number(raw.get("dead_zone", 0.0), "dead_zone"),
                                      "dead_zone"),
            bounds=bounds, choices=dict(choices), headline=headline,
            ops_x=x_ops, ops_u=u_ops, plant_spec=spec, source=str(self.path),
            state_names=self.state_names, n_inputs=m,
            layouts=tuple([default] + [k for k in layouts if k != default]))
        sc = self._controller(sc)
        sc = dataclasses.replace(sc, equilibrium=self.equilibrium,
                                 settle=(settle_from(raw["settle"], "settle")
                                         if "settle" in raw else None))
        if self.equilibrium == "hold" and sc.model != "affine":
            raise ConfigError("[init] equilibrium = 'hold' needs model = 'affine': the holding "
                              "input is the affine model's offset (the linear T-S model drops "
                              "it); add model = \"affine\" at the top of the file")
        if init == "analytic":
            sc = dataclasses.replace(analytic_init(sc), choices=sc.choices)
        return sc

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

        spec = PlantSpec(xml, tuple(joints), actuators, self.dt, substeps,
                         plant.get("integrator"), dict(masses),
                         check_linearize(self.raw.get("linearize", {})), self._outside())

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

        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        if jid < 0:
            known = [model.joint(k).name for k in range(model.njnt)]
            raise UnknownNameError(f"{where}: no joint named {joint!r} in the model; joints: "
                                   f"{some_names(known)}")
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

    def _membership(self):
        table = self.raw.get("membership", {})
        _check(table, "membership", "[membership]", free=_own(table))
        out = {}

        def build(name, spec, seen=()):
            if name in out:
                return out[name]
            where = f"membership.{name}"
            if name in seen:
                raise ConfigError(f"{where}: complements refer to each other in a loop")
            _check(spec, "membership.NAME", where,
                   free=tuple(k for _, ks in MEMBERSHIP_TYPES.values() for k in ks))
            kind = spec["type"]
            if not isinstance(kind, str) or kind not in MEMBERSHIP_TYPES:
                raise UnknownNameError(f"{where}: unknown type {kind!r}; known: "
                                       f"{sorted(MEMBERSHIP_TYPES)}")
            cls, params = MEMBERSHIP_TYPES[kind]
            _keys(spec, _SECTIONS["membership.NAME"].names + params, where,
                  required=_SECTIONS[f"membership.{kind}"].required)
            if kind == "complement":
                of = spec["of"]
                if not isinstance(of, str) or of not in table:
                    raise UnknownNameError(f"{where}: complement of unknown function {of!r}; "
                                           f"known: {sorted(table)}")
                out[name] = cls(build(of, table[of], seen + (name,)))
            else:
                out[name] = cls(*(parse_number(spec[k], f"{where}.{k}") for k in params))
            return out[name]
        for name, spec in table.items():
            build(name, spec)
        return out

    def _premises(self):
        functions = self._membership()
        premises, sets = [], []
        for i, p in enumerate(_list(self.raw["premises"], "[[premises]]")):
            where = f"[[premises]] {i + 1}"
            _check(p, "premises", where)
            premises.append(self._state_index(p["state"], f"{where} state"))
            row = []
            for j, s in enumerate(_list(p["sets"], f"{where} sets")):
                w = f"{where} set {j + 1}"
                _check(s, "premises.sets", w)
                mf = s["mf"]
                if isinstance(mf, str):
                    if mf not in functions:
                        raise UnknownNameError(f"{w}: unknown membership function {mf!r}; "
                                               f"[membership] defines {sorted(functions)}")
                    mf = functions[mf]
                else:
                    raise ConfigError(f"{w} mf must name a function of [membership]; got {mf!r}")
                row.append(FuzzySet(_str(s["name"], f"{w} name"), mf,
                                    parse_number(s.get("center", 0.0), f"{w} center")))
            if not row:
                raise ConfigError(f"{where} needs at least one set")
            _unique([s.name for s in row], f"{where} set names")
            sets.append(tuple(row))
        if not premises:
            raise ConfigError("[[premises]] needs at least one premise")
        _unique(premises, "[[premises]] states")
        return tuple(premises), tuple(sets)

    def _layout(self, name, table, premises, sets):
        where = f"layouts.{name}"
        _check(table, "layouts.NAME", where)
        given = table["rules"]
        if given == "grid":
            rules = RuleBase.grid(self.n, premises, sets)
        else:
            picked = []
            for i, rule in enumerate(_list(given, f"{where} rules")):
                rule = [rule] if isinstance(rule, str) else rule
                _list(rule, f"{where} rule {i + 1}", len(premises))
                idx = []
                for j, label in enumerate(rule):
                    labels = [s.name for s in sets[j]]
                    if label not in labels:
                        raise UnknownNameError(f"{where} rule {i + 1}: premise {j + 1} has no "
                                               f"set {label!r}; its sets: {labels}")
                    idx.append(labels.index(label))
                picked.append(tuple(idx))
            _unique(picked, f"{where} rules")
            rules = RuleBase(self.n, premises, sets, tuple(picked))
        r = rules.n_rules
        named = self.raw.get("poles", {})
        _check(named, "poles", "[poles]", free=_own(named))
        chosen = table["poles"]
        if isinstance(chosen, str):
            chosen = [chosen] * r  # one named pole set for every rule
        elif isinstance(chosen, list) and chosen and not any(isinstance(v, list) for v in chosen) \
                and not all(isinstance(v, str) and not _is_complex(v) for v in chosen):
            chosen = [chosen] * r  # one pole set (numbers) for every rule
        _list(chosen, f"{where} poles (one pole set per rule)", r)
        poles = []
        for i, row in enumerate(chosen):
            w = f"{where} poles of rule {i + 1}"
            if isinstance(row, str):
                if row not in named:
                    raise UnknownNameError(f"{w}: unknown pole set {row!r}; [poles] defines "
                                           f"{sorted(named)}")
                w, row = f"poles.{row}", named[row]
            values = tuple(_complex(v, w) for v in _list(row, w))
            validate_poles(values, self.n, self.m)
            poles.append(tuple(v if v.imag else v.real for v in values))
        x_ops = (None if "x_ops" not in table else
                 _matrix(table["x_ops"], f"{where} x_ops", (r, self.n)))
        u_ops = (None if "u_ops" not in table else
                 _matrix(table["u_ops"], f"{where} u_ops", (r, self.m)))
        return rules, tuple(poles), x_ops, u_ops

    def _schedule(self, params):
        table = self.raw.get("schedule", {})
        _check(table, "schedule", "[schedule]")
        mode = table.get("mode", "relative" if self.system == "mjcf" else "absolute")
        if mode not in ("relative", "absolute"):
            raise ConfigError(f"[schedule] mode must be 'relative' (scales of the model's own "
                              f"values) or 'absolute'; got {mode!r}")
        names = [f.name for f in dataclasses.fields(params)]
        out = {}
        for i, ch in enumerate(_list(table.get("change", []), "[[schedule.change]]")):
            where = f"[[schedule.change]] {i + 1}"
            _check(ch, "schedule.change", where, free=names)
            k = _int(ch["step"], f"{where} step")
            if k in out:
                raise ConfigError(f"{where}: step {k} appears twice; merge the changes")
            values = {n: parse_number(v, f"{where} {n}") for n, v in ch.items() if n != "step"}
            if not values:
                raise ConfigError(f"{where} changes nothing; give parameters ({names})")
            if mode == "relative":
                values = {n: getattr(params, n) * v for n, v in values.items()}
            try:
                dataclasses.replace(params, **values)
            except (MjfuzzyError, ValueError) as exc:
                raise ConfigError(f"{where}: {exc}") from None
            out[k] = values
        return out

    def _init(self, r):
        table = self.raw.get("init", {})
        _check(table, "init", "[init]")
        self.equilibrium = table.get("equilibrium", "none")
        if self.equilibrium not in ("none", "hold"):
            raise ConfigError(f"[init] equilibrium must be 'none' (the rules' inputs are zero) "
                              f"or 'hold' (the input that holds each operating point); got "
                              f"{self.equilibrium!r}")
        if self.equilibrium == "hold" and self.system != "mjcf":
            raise ConfigError("[init] equilibrium = 'hold' finds the holding inputs with "
                              "MuJoCo's inverse dynamics: it needs an xml plant")
        table = {k: v for k, v in table.items() if k != "equilibrium"}
        kind = table.get("from", "plant" if self.system == "mjcf" else "analytic")
        if kind not in ("plant", "analytic", "matrices", "paper"):
            raise ConfigError(f"[init] from must be 'plant', 'analytic', 'matrices' or 'paper' "
                              f"(matrices printed in the paper); got {kind!r}")
        if kind == "analytic" and self.system == "mjcf":
            raise ConfigError("[init] from = 'analytic' needs the paper's models (system); an "
                              "xml plant starts from its own local models (from = 'plant')")
        if kind not in ("matrices", "paper"):
            extra = sorted(set(table) - {"from"})
            if extra:
                raise ConfigError(f"[init] {extra} need from = 'matrices' (or 'paper')")
            return None, None, None, kind
        A = _matrix(table.get("A"), "[init] A", (r, self.n, self.n))
        B = _matrix(table.get("B"), "[init] B", (r, self.n, self.m))
        D = None if "D" not in table else _matrix(table["D"], "[init] D", (r, self.n))
        return A, B, D, kind

    def _controller(self, sc):
        """Top-level ``estimates`` and the ``[controller]`` table (name, Q, R)."""

        estimates = check_estimates(self.raw.get("estimates", "nominal"))
        table = self.raw.get("controller", {})
        if isinstance(table, str):  # the sweep file's form; nothing is imported here
            raise ConfigError(f"controller = {table!r}: a scenario file's controller is a "
                              f"table; write [controller] then name = {table!r}")
        _check(table, "controller", "[controller]")
        name = check_file_controller(table.get("name", "adaptive"), "[controller] name",
                                     self.allow_python)
        Q, R = (table.get(k) for k in ("Q", "R"))
        if Q is not None or R is not None:
            Q, R = check_weights(Q, R, self.n, self.m)
        sc = dataclasses.replace(sc, controller=name, estimates=estimates)
        return replace_weights(sc, Q, R) if "Q" in table or "R" in table else sc

    def _delta(self):
        value = self.raw.get("delta", 1.0)
        if isinstance(value, dict):
            try:
                out = {int(k): parse_number(v, f"delta.{k}") for k, v in value.items()}
            except ValueError:
                raise ConfigError(f"delta schedule keys must be steps like \"0\", \"200\"; got "
                                  f"{sorted(value)}") from None
            if 0 not in out:
                raise ConfigError("a delta schedule needs a value from step \"0\"")
            check_schedule_steps(out, "delta")  # as --delta's: steps >= 0
            delta = out
        else:
            delta = parse_number(value, "delta")

        DeltaSchedule(delta)
        return delta
