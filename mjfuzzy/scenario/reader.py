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
from pathlib import Path

from ..errors import (
    ConfigError,
    MjfuzzyError,
    ModelError,
    UnknownNameError,
    parse_toml,
    read_text_file,
)
from ..output.names import check_output_name
from ..ts.affine import MODELS
from ..ts.estimator import EPS_FORMS, DeltaSchedule
from .controller_choice import check_file_controller, replace_weights
from .disturbances import Disturbance, check_disturbance
from .fileformat import check_format, check_not_a_sweep
from .nominal import check_estimates
from .read_plant import PlantSections, resolve_xml
from .read_rules import MEMBERSHIP_TYPES, RuleSections
from .record import PLANT_CLASSES, Scenario, analytic_init
from .settling import settle_from
from .toml_values import _check, _int, _list, _matrix, _own, _str, parse_number
from .validate import (
    check_dead_zone,
    check_delay,
    check_dt,
    check_names,
    check_noise,
    check_schedule_steps,
    check_u_max,
    check_x0,
    one_of,
)
from .weights import check_weights

__all__ = ["load_scenario_file", "scenarios_dir", "shipped_scenarios", "MEMBERSHIP_TYPES",
           "resolve_xml", "parse_number"]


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
    check_not_a_sweep(raw, p)
    try:
        return _Reader(raw, p, allow_python).scenario(layout)
    except MjfuzzyError as exc:
        text = str(exc)
        if str(p) in text:
            raise
        raise type(exc)(f"{p}: {text}") from None


class _Reader(PlantSections, RuleSections):
    """One file's contents, read section by section (each method one section; the plant's
    in :class:`~mjfuzzy.scenario.read_plant.PlantSections`, the rule base's in
    :class:`~mjfuzzy.scenario.read_rules.RuleSections`)."""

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
        disturbances = self._disturbances(steps)
        if disturbances:  # (only where given: a file without any builds what it built)
            sc = dataclasses.replace(sc, disturbances=disturbances)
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

    def _disturbances(self, steps: int) -> tuple:
        """The ``[[disturbances]]`` tables as checked
        :class:`~mjfuzzy.scenario.disturbances.Disturbance` records (their targets are
        resolved against the plant when a run starts)."""
        out = []
        for i, t in enumerate(_list(self.raw.get("disturbances", []), "[[disturbances]]")):
            where = f"[[disturbances]] {i + 1}"
            _check(t, "disturbances", where)
            num = {k: parse_number(t[k], f"{where} {k}") for k in ("freq", "phase") if k in t}
            vec = {k: tuple(parse_number(v, f"{where} {k}[{j}]")
                            for j, v in enumerate(_list(t[k], f"{where} {k}")))
                   for k in ("force", "torque", "size") if k in t}
            d = check_disturbance(Disturbance(
                on=_str(t["on"], f"{where} on"), shape=_str(t["shape"], f"{where} shape"),
                start=_int(t.get("start", 0), f"{where} start", 0),
                steps=_int(t["steps"], f"{where} steps", 1) if "steps" in t else None,
                **vec, **num), where)
            if d.start >= steps:
                raise ConfigError(f"{where}: start = {d.start} is past the run's last step "
                                  f"({steps - 1}); start it earlier or give more steps")
            out.append(d)
        return tuple(out)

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
