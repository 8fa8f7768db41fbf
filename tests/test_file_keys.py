"""The keys of scenario files and sweep specs: one table (``mjfuzzy/scenario/keys.py``)
that the readers check against and the documentation is generated from.

What each test catches:

* ``test_every_key_of_the_table_is_accepted``: a key the table (and so the key reference)
  lists that the reader refuses or cannot read (the table grew, the reader did not; a
  reader that checks a section against a hand-written list again); also a key added to
  the table without an example here (the test fails naming it);
* ``test_every_free_section_takes_keys_of_the_users_choosing``: a section documented as
  taking the user's names (membership functions, pole sets, masses, ...) that refuses them;
* ``test_a_key_not_in_the_table_is_refused_naming_the_tables_keys``: a reader that accepts
  a key the table lacks (an undocumented key), or whose refusal names other keys than
  the table's (the reader's list and the table drifted apart, which matters most for the
  sections read by helpers outside the two readers: ``settle``, ``[linearize]``, a
  sweep's ``[plant]``);
* ``test_every_key_the_readers_read_is_in_the_table``: a key a reader reads (``.get("KEY")``,
  ``table["KEY"]``, ``"KEY" in table``) that no section of the table lists: the reader
  would refuse it as unknown before reading it (a key dropped from the table by mistake);
* ``test_a_required_key_left_out_is_refused``: a key the table calls required that the
  reader defaults (or a reader that stopped requiring it);
* ``test_the_tables_of_shared_helpers_are_their_keys``: drift between the table and the
  classes and constants the readers hand keys to (the membership functions' parameters
  and their order, ``Settle``, ``LINEARIZE_DEFAULTS``, ``JointMap``, ``SPEC_KEYS``, the
  paper's parameter dataclasses, the sweep's axis forms);
* ``test_keys_markdown_lists_exactly_the_tables_keys``: a generated reference page that
  misses a section or a key, shows one the table lacks, or loses what a free section's
  keys are;
* ``test_every_key_of_the_shipped_files_and_of_init_is_in_the_table``: a key used by a
  file in ``scenarios/`` or ``sweeps/``, or written by ``mjfuzzy init``, that the table
  (so the documentation) does not list.
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import dm_control
import pytest

from mjfuzzy.errors import ConfigError, MjfuzzyError
from mjfuzzy.onboard.init_file import scenario_text
from mjfuzzy.plants import ArmParams, PendulumParams
from mjfuzzy.plants.mjcf import LINEARIZE_DEFAULTS, SPEC_KEYS, JointMap
from mjfuzzy.scenario.keys import KINDS, SCENARIO, SWEEP, keys_markdown
from mjfuzzy.scenario.reader import MEMBERSHIP_TYPES, load_scenario_file
from mjfuzzy.scenario.registry import get_scenario
from mjfuzzy.scenario.settling import Settle
from mjfuzzy.studies.sweep import resolve
from mjfuzzy.studies.sweep import spec_axes as sweep_spec

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS, SWEEPS = ROOT / "scenarios", ROOT / "sweeps"
DMC_CARTPOLE = str(Path(dm_control.__file__).parent / "suite" / "cartpole.xml")
BOGUS = "bogus_key"
KEEP = object()  # the base file already uses the key at that place


# ------------------------------------------------------------------ files from dicts

def _toml(value) -> str:
    """``value`` as TOML (inline tables and arrays only: enough for these files)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def _scenario_raw(name: str) -> dict:
    # "floating": tests/robots/floating_base.toml (a free base and a joint outside the state)
    folder = SCENARIOS if name != "floating" else SCENARIOS.parent / "tests" / "robots"
    raw = tomllib.loads((folder / f"{'floating_base' if name == 'floating' else name}.toml")
                        .read_text())
    xml = raw["plant"].get("xml")
    if xml and not re.match(r"^[A-Za-z_][A-Za-z0-9_.]+:", xml):  # relative to its folder
        raw["plant"]["xml"] = str((folder / xml).resolve())
    return raw


def _sweep_raw(name: str) -> dict:
    if name == "own":  # your own MJCF as the swept plant (dm_control's cart-pole)
        return {"scenario": "pendulum", "steps": 40, "seeds": 1, "x0_spread": 0.0,
                "plant": {"xml": DMC_CARTPOLE, "joints": ["hinge_1"], "actuators": ["slide"],
                          "masses": {"m": "pole_1", "M": "cart"}},
                "axes": {"m": {"scale": [1.0, 2.0]}}}
    if name == "own_keyed":  # your own MJCF with a keyframe (tests/robots/floating_base.xml)
        return {"scenario": "pendulum", "steps": 40, "seeds": 1, "x0_spread": 0.0,
                "plant": {"xml": str(SCENARIOS.parent / "tests" / "robots" /
                                     "floating_base.xml"),
                          "joints": ["arm"], "actuators": ["arm_motor"],
                          "masses": {"m": "link", "M": "base"}},
                "axes": {"m": {"scale": [1.0, 2.0]}}}
    if name == "lhs":  # a random design
        return {"scenario": "pendulum", "plant": "mujoco", "steps": 100, "seeds": 1,
                "design": {"kind": "lhs", "n": 4},
                "axes": {"m": {"range": [1.0, 4.0]}, "M": {"logrange": [4.0, 16.0]}}}
    return tomllib.loads((SWEEPS / f"{name}.toml").read_text())


def _read(kind: str, raw: dict, tmp_path: Path):
    if kind == "sweep":
        return resolve(copy.deepcopy(raw))
    p = tmp_path / "s.toml"
    p.write_text("".join(f"{json.dumps(k)} = {_toml(v)}\n" for k, v in raw.items()))
    return load_scenario_file(p)


def _at(raw: dict, path: tuple) -> dict:
    """The table at ``path`` in ``raw``, made where it is missing (a name in a list of
    names becomes ``{ name = ... }``)."""
    node = raw
    for i, step in enumerate(path):
        if isinstance(step, int):
            while len(node) <= step:
                node.append({})
            if isinstance(node[step], str):
                node[step] = {"name": node[step]}
        elif not isinstance(node.get(step), (dict, list)):  # missing, or a number
            node[step] = [] if i + 1 < len(path) and isinstance(path[i + 1], int) else {}
        node = node[step]
    return node


@dataclass(frozen=True)
class Use:
    """A file that uses one key: ``base`` with ``top`` set at its top level, then at
    ``path`` the keys ``drop`` removed, ``also`` set and the key set to ``value`` (KEEP:
    already there)."""

    value: object = KEEP
    base: str | None = None
    path: tuple | None = None
    drop: tuple = ()
    top: dict = field(default_factory=dict)
    also: dict = field(default_factory=dict)


#: Per kind and section: (base file, path of the section in it, {key: Use or value}).
#: A plain value is ``Use(value)``; the section's base and path apply where a Use has none.
_ALL_MF_PARAMS = ("low", "high", "slope")  # the base's about0 (a sigmoid_band) to drop
_MF = {"gaussian": {"center": 0.0, "sigma": 0.5},
       "sigmoid": {"center": 0.0, "slope": -5.0},
       "sigmoid_band": {"low": "-pi/4", "high": "pi/4", "slope": 7.0},
       "triangular": {"a": -1.0, "b": 0.0, "c": 1.0},
       "trapezoidal": {"a": "-inf", "b": "-inf", "c": 0.0, "d": 1.0},
       "complement": {"of": "near"}}


def _mf_uses(kind: str) -> dict:
    """The base's ``about0`` (a sigmoid band) made a function of type ``kind``."""
    top = {}
    if kind == "complement":  # about0 = 1 - near
        top = {"membership": {**_scenario_raw("pendulum")["membership"],
                              "near": {"type": "gaussian", "center": 0.0, "sigma": 0.5}}}
    return {k: Use(v, drop=_ALL_MF_PARAMS, also={"type": kind, **_MF[kind]}, top=top)
            for k, v in _MF[kind].items()}


USES = {
    "scenario": {
        "top": ("pendulum", (), {
            "format": 1, "name": KEEP, "description": KEEP, "headline": KEEP, "dt": KEEP,
            "steps": KEEP, "delta": KEEP, "x0": KEEP, "model": "affine",
            "eps_form": "regularized", "dead_zone": 0.001, "noise": 0.001, "seed": 3,
            "delay": 1, "u_max": 100.0, "layout": "paper", "plant": KEEP, "params": KEEP,
            "states": KEEP, "inputs": [{"name": "force"}], "membership": KEEP,
            "premises": KEEP, "layouts": KEEP, "poles": {"fast": [0.8, 0.6]}, "init": KEEP,
            "schedule": KEEP, "choices": KEEP, "estimates": "true",
            "controller": {"name": "fixed"}, "settle": {"hold": 5},
            "linearize": Use({"contacts": "include"}, base="cartpole4"),
            "outside": Use(base="floating"),
            "disturbances": [{"on": "measurement", "shape": "bias", "size": [0.01, 0.0]}]}),
        "disturbances": ("pendulum", ("disturbances", 0), {
            "on": Use("input", also={"shape": "step", "size": [1.0]}),
            "shape": Use("sine", also={"on": "input", "size": [1.0], "freq": 2.0}),
            "start": Use(5, also={"on": "input", "shape": "step", "size": [1.0]}),
            "steps": Use(3, also={"on": "input", "shape": "step", "size": [1.0]}),
            "force": Use([1.0, 0.0, 0.0], also={"on": "body:pole", "shape": "impulse"}),
            "torque": Use([0.0, 0.1, 0.0], also={"on": "body:pole", "shape": "impulse"}),
            "size": Use([1.0], also={"on": "input", "shape": "bias"}),
            "freq": Use(1.0, also={"on": "input", "shape": "sine", "size": [1.0]}),
            "phase": Use(0.5, also={"on": "input", "shape": "sine", "size": [1.0],
                                    "freq": 1.0})}),
        "outside": ("floating", ("outside", 0), {
            "joint": KEEP, "min_height": KEEP, "max_tilt": KEEP,
            "range": Use(path=("outside", 1))}),
        "plant": ("cartpole4", ("plant",), {
            "system": Use(base="pendulum"), "xml": KEEP, "substeps": 5,
            "integrator": "rk4", "masses": KEEP, "keyframe": Use("tail_out", base="floating")}),
        "states": ("cartpole4", ("states", 0), {
            "joint": KEEP, "offset": 0.001, "sign": -1, "name": KEEP, "bound": 0.9,
            "velocity_bound": 50.0}),
        "states.paper": ("pendulum", ("states", 0), {
            "name": KEEP, "bound": KEEP, "velocity_bound": 50.0}),
        "inputs": ("cartpole4", ("inputs", 0), {
            "actuator": KEEP, "index": Use(0, drop=("actuator",)),
            "joint": Use("cart_slide", drop=("actuator",)), "limits": [-100.0, 100.0],
            "name": "force"}),
        "inputs.paper": ("pendulum", ("inputs", 0), {
            "limits": [-100.0, 100.0], "name": "force"}),
        "membership.NAME": ("pendulum", ("membership", "about0"), {"type": KEEP}),
        **{f"membership.{t}": ("pendulum", ("membership", "about0"), _mf_uses(t))
           for t in _MF},
        "premises": ("pendulum", ("premises", 0), {"state": KEEP, "sets": KEEP}),
        "premises.sets": ("pendulum", ("premises", 0, "sets", 0), {
            "name": KEEP, "mf": KEEP, "center": KEEP}),
        "layouts.NAME": ("pendulum", ("layouts", "paper"), {
            "rules": KEEP, "poles": KEEP, "x_ops": [[0.0, 0.0], [1.5, 0.0]],
            "u_ops": [[0.0], [0.0]]}),
        "init": ("pendulum", ("init",), {
            "from": KEEP, "A": KEEP, "B": KEEP,
            "D": Use([[0.0, 0.0], [0.0, 0.0]], top={"model": "affine"}),
            "equilibrium": "none"}),
        "schedule": ("pendulum", ("schedule",), {"mode": KEEP, "change": KEEP}),
        "schedule.change": ("pendulum", ("schedule", "change", 0), {"step": KEEP}),
        "controller": ("pendulum", ("controller",), {
            "name": "lqr", "Q": [1.0, 1.0], "R": [1.0]}),
        "settle": ("pendulum", ("settle",), {
            "tol": 0.05, "norm": "2", "scale": "absolute", "hold": 3}),
        "linearize": ("cartpole4", ("linearize",), {
            "frictionloss": "include", "limits": "exclude", "contacts": "exclude"}),
    },
    "sweep": {
        "top": ("pendulum_mass", (), {
            "format": 1, "name": KEEP, "description": KEEP, "scenario": KEEP,
            "layout": "paper", "plant": KEEP, "steps": KEEP, "seeds": KEEP,
            "x0_spread": KEEP, "seed": 2, "axes": KEEP, "design": {"kind": "grid"},
            "estimates": "true", "controller": "fixed", "settle": {"tol": 0.05}}),
        "plant": ("own", ("plant",), {
            "xml": KEEP, "joints": KEEP, "actuators": KEEP, "dt": 0.01, "substeps": 1,
            "integrator": "rk4", "masses": KEEP, "bounds": [3.0, 50.0],
            "keyframe": Use("tail_out", base="own_keyed")}),
        "plant.joints": ("own", ("plant", "joints", 0), {
            "name": KEEP, "offset": 0.001, "sign": 1.0}),
        "axes": ("pendulum_mass", ("axes",), {
            "u_max": [50.0], "noise": [0.0, 0.01], "delay": [0, 1], "plant_dt": [0.01],
            "change_step": [10], "delta": [0.5], "layout": ["paper"],
            "init": ["paper", "plant"], "controller": ["adaptive", "lqr"]}),
        "axes.scale": ("pendulum_mass", ("axes", "m"), {"scale": KEEP}),
        "axes.values": ("pendulum_mass", ("axes", "M"), {
            "linspace": Use([1.0, 4.0, 3], drop=("scale",)),
            "logspace": Use([1.0, 4.0, 3], drop=("scale",)),
            "range": Use(base="lhs", path=("axes", "m")),
            "logrange": Use(base="lhs")}),
        "design": ("lhs", ("design",), {"kind": KEEP, "n": KEEP, "seed": 3}),
        "settle": ("pendulum_mass", ("settle",), {
            "tol": 0.05, "norm": "2", "scale": "absolute", "hold": 3}),
    },
}

#: Per kind and free section: a file using keys of the user's choosing there.
FREE_USES = {
    "scenario": {
        "plant.masses": ("cartpole4", ("plant", "masses"), {}),  # m, M
        "params": ("pendulum", ("params",), {"input_sign": -1.0}),
        "membership": ("pendulum", ("membership",), {
            "spare": {"type": "gaussian", "center": 0.0, "sigma": 1.0}}),
        "membership.NAME": ("pendulum", ("membership", "about0"), {}),  # its parameters
        "layouts": ("pendulum", ("layouts",), {"second": {"rules": "grid",
                                                          "poles": [0.8, 0.6]}}),
        "poles": ("pendulum", ("poles",), {"spare": [0.8, 0.6]}),
        "schedule.change": ("pendulum", ("schedule", "change", 0), {"l": 0.6}),
        "choices": ("pendulum", ("choices",), {"why not": "a note"}),
        "delta": ("pendulum", ("delta",), {"0": 1.0, "100": 0.5}),
    },
    "sweep": {
        "plant.masses": ("own", ("plant", "masses"), {}),  # m, M
        "axes": ("pendulum_mass", ("axes",), {"l": [0.5, 0.6], "body_mass:pole": [1.0]}),
    },
}


def _base(kind: str, name: str) -> dict:
    return _scenario_raw(name) if kind == "scenario" else _sweep_raw(name)


def _file_using(kind: str, section: str, key: str) -> tuple[dict, tuple]:
    """A valid file using ``key`` of ``section``, and the section's path in it."""
    base, path, uses = USES[kind][section]
    use = uses[key] if isinstance(uses[key], Use) else Use(uses[key])
    raw = _base(kind, use.base or base)
    raw.update(copy.deepcopy(use.top))
    path = use.path or path
    table = _at(raw, path)
    for k in use.drop:
        table.pop(k, None)
    table.update(copy.deepcopy(use.also))
    if use.value is not KEEP:
        table[key] = copy.deepcopy(use.value)
    assert key in table, f"the base of {kind} {section} {key} does not use it"
    return raw, path


ALL_KEYS = [(kind, name, k.name) for kind in KINDS for name, sec in KINDS[kind].items()
            for k in sec.keys]
REQUIRED = [(kind, name, k.name) for kind in KINDS for name, sec in KINDS[kind].items()
            for k in sec.keys if k.required]
FIXED = [(kind, name) for kind in KINDS for name, sec in KINDS[kind].items() if sec.keys]
FREE = [(kind, name) for kind in KINDS for name, sec in KINDS[kind].items() if sec.free]


# ------------------------------------------------------------------ the readers and the table

@pytest.mark.parametrize("kind, section, key", ALL_KEYS)
def test_every_key_of_the_table_is_accepted(kind, section, key, tmp_path):
    assert section in USES[kind] and key in USES[kind][section][2], \
        f"write an example for {kind} {section} {key} in USES"
    raw, _ = _file_using(kind, section, key)
    _read(kind, raw, tmp_path)  # the whole file reads: nothing refused


@pytest.mark.parametrize("kind, section", FREE)
def test_every_free_section_takes_keys_of_the_users_choosing(kind, section, tmp_path):
    assert section in FREE_USES[kind], f"write an example for {kind} {section} in FREE_USES"
    base, path, keys = FREE_USES[kind][section]
    raw = _base(kind, base)
    table = _at(raw, path)
    table.update(copy.deepcopy(keys))
    free = set(table) - set(KINDS[kind][section].names)
    assert free  # keys that are not fixed names
    _read(kind, raw, tmp_path)


def _known(text: str) -> list:
    """The keys a refusal names: ``known: [...]`` or ``one of [...]``."""
    m = re.search(r"(?:known: |one of )(\[[^\]]*\])", text)
    assert m, text
    return ast.literal_eval(m.group(1))


#: Refusals that do not end with the ``known: [...]`` list, and what they say instead.
#: (Their texts are an interface: kept as they are.)
def _named_otherwise(kind, section, text):
    if (kind, section) == ("sweep", "plant.joints"):  # JointMap(**table) refuses it
        assert BOGUS in text and "needs 'xml', 'joints' and 'actuators'" in text
        return True
    if (kind, section) == ("sweep", "axes.scale"):
        assert "a scale table holds only 'scale'" in text
        return True
    if (kind, section) == ("sweep", "axes.values"):  # the message names 3 of the 4 forms
        named = set(re.findall(r"\{ (\w+) =", text))
        assert named and named <= set(SWEEP[section].names), text
        return True
    return False


@pytest.mark.parametrize("kind, section", FIXED + [("scenario", "params"),
                                                   ("scenario", "delta")])
def test_a_key_not_in_the_table_is_refused_naming_the_tables_keys(kind, section, tmp_path):
    sec = KINDS[kind][section]
    if sec.keys:
        raw, path = _file_using(kind, section, sec.names[0])
    else:
        base, path, _ = FREE_USES[kind][section]
        raw = _base(kind, base)
    wrong = BOGUS
    if section.startswith("membership.") and section != "membership.NAME":
        # a parameter of another type: known to [membership], not to this type
        wrong = next(k for _, ks in MEMBERSHIP_TYPES.values() for k in ks if k not in sec.names)
    _at(raw, path)[wrong] = 1.0
    with pytest.raises(ConfigError) as err:
        _read(kind, raw, tmp_path)
    text = str(err.value)
    if section == "delta":
        assert "delta schedule keys must be steps" in text
        return
    if _named_otherwise(kind, section, text):
        return
    assert f"{[wrong]}" in text or f"{wrong!r}" in text, text
    known = set(_known(text))
    if section == "params":
        assert known == {f.name for f in dataclasses.fields(PendulumParams)}
    elif section == "membership.NAME":
        assert known == {"type"} | {k for t in MEMBERSHIP_TYPES for k in
                                    SCENARIO[f"membership.{t}"].names}
    elif section.startswith("membership."):
        assert known == {"type", *sec.names}
    elif section == "axes":  # "one of" the fixed axes, after the scenario's parameters
        assert known == set(sec.names)
    elif sec.free:  # the fixed keys and the file's free ones
        assert set(sec.names) <= known
    else:
        assert known == set(sec.names), (known ^ set(sec.names))


def _keys_read(path: Path) -> set:
    """String keys the module reads: ``x.get("K")``, ``x.pop("K")``, ``x["K"]`` (loads, not of
    the keys' table itself), ``"K" in x``, ``_int(raw, "K", ...)``."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Subscript) and isinstance(node.ctx, ast.Load) \
                and isinstance(node.slice, ast.Constant) \
                and not (isinstance(node.value, ast.Name) and node.value.id == "_SECTIONS"):
            found.add(node.slice.value)
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.func, ast.Attribute) and node.func.attr in ("get", "pop"):
            found.add(node.args[0].value)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id == "_int" and len(node.args) > 1 \
                and isinstance(node.args[1], ast.Constant):
            found.add(node.args[1].value)
        elif isinstance(node, ast.Compare) and isinstance(node.left, ast.Constant) \
                and isinstance(node.ops[0], (ast.In, ast.NotIn)):
            found.add(node.left.value)
    return {k for k in found if isinstance(k, str) and k.isidentifier()}


@pytest.mark.parametrize("kind, modules", [
    ("scenario", "mjfuzzy/scenario/read*.py"), ("sweep", "mjfuzzy/studies/sweep/spec*.py")])
def test_every_key_the_readers_read_is_in_the_table(kind, modules):
    paths = sorted(ROOT.glob(modules))
    assert paths  # the reader's modules (the file by section)
    read = set().union(*(_keys_read(p) for p in paths))
    assert len(read) > 15  # the scan sees the reader's keys
    listed = set().union(*(sec.names for sec in KINDS[kind].values()))
    assert read - listed == set()


@pytest.mark.parametrize("kind, section, key", REQUIRED)
def test_a_required_key_left_out_is_refused(kind, section, key, tmp_path):
    raw, path = _file_using(kind, section, key)
    del _at(raw, path)[key]
    with pytest.raises((ConfigError, MjfuzzyError)):
        _read(kind, raw, tmp_path)


def test_the_tables_of_shared_helpers_are_their_keys():
    # the membership functions: the table's types, each with its class's parameters in the
    # order the class takes them (the reader passes them positionally)
    types = {s.split(".", 1)[1] for s in SCENARIO if s.startswith("membership.")} - {"NAME"}
    assert types == set(MEMBERSHIP_TYPES)
    for t, (cls, params) in MEMBERSHIP_TYPES.items():
        assert params == tuple(f.name for f in dataclasses.fields(cls)), t
        assert f'"{t}"' in SCENARIO["membership.NAME"].keys[0].description
    # sections read by helpers outside the two readers
    for kind in KINDS:
        assert KINDS[kind]["settle"].names == tuple(f.name for f in dataclasses.fields(Settle))
    assert set(SCENARIO["linearize"].names) == set(LINEARIZE_DEFAULTS)
    assert SWEEP["plant.joints"].names == tuple(f.name for f in dataclasses.fields(JointMap))
    # a sweep's [plant]: --plant-spec's keys and bounds, but not linearize (refused there)
    assert set(SWEEP["plant"].names) == (set(SPEC_KEYS) | {"bounds"}) - {"linearize"}
    # the axis forms the sweep reader tells apart
    assert set(sweep_spec.GRID_FORMS + sweep_spec.RANDOM_FORMS) == \
        set(SWEEP["axes.values"].names)
    assert set(sweep_spec.AXIS_KINDS) == set(SWEEP["axes"].names)
    # the paper's parameters, as the free keys of [params] say
    for cls in (PendulumParams, ArmParams):
        for f in dataclasses.fields(cls):
            assert f"`{f.name}`" in SCENARIO["params"].free, f.name


# ------------------------------------------------------------------ the documentation

def _markdown_sections(text: str) -> list:
    """``[(heading, [(key, required)], body)]`` of keys_markdown's output."""
    out = []
    for chunk in re.split(r"^## ", text, flags=re.M)[1:]:
        heading, _, body = chunk.partition("\n")
        rows = re.findall(r"^\| `([^`]+)` \| (yes|no) \|", body, flags=re.M)
        out.append((heading, [(k, r == "yes") for k, r in rows], body))
    return out


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_keys_markdown_lists_exactly_the_tables_keys(kind):
    text = keys_markdown(kind)
    got = _markdown_sections(text)
    table = list(KINDS[kind].values())
    assert [h for h, _, _ in got] == [s.title for s in table]
    for (heading, rows, body), sec in zip(got, table, strict=True):
        assert rows == [(k.name, k.required) for k in sec.keys], heading
        assert body.count("\n| `") == len(sec.keys), heading  # no other rows
        if sec.free:
            assert " ".join(sec.free.split()) in " ".join(body.split()), heading
        else:
            assert "Keys: " not in body and "Other keys: " not in body, heading
    rows = [line for line in text.splitlines() if line.startswith("| `")]
    assert len(rows) == sum(len(s.keys) for s in table)


# ------------------------------------------------------------------ the files users have

def _scenario_tables(raw: dict) -> list:
    """``[(section, table)]`` of a parsed scenario file, as its reader reads them."""
    plant = raw.get("plant", {})
    xml = "xml" in plant
    out = [("top", raw), ("plant", plant)]
    if "masses" in plant:
        out.append(("plant.masses", plant["masses"]))
    out += [("states" if xml else "states.paper", s) for s in raw.get("states", [])]
    out += [("inputs" if xml else "inputs.paper", t) for t in raw.get("inputs", [])]
    for name in ("params", "membership", "poles", "init", "schedule", "controller",
                 "choices", "settle", "linearize", "layouts"):
        if name in raw:
            out.append((name, raw[name]))
    if isinstance(raw.get("delta"), dict):
        out.append(("delta", raw["delta"]))
    for f in raw.get("membership", {}).values():
        out.append(("membership.NAME", {"type": f["type"]}))
        out.append((f"membership.{f['type']}", {k: v for k, v in f.items() if k != "type"}))
    for p in raw.get("premises", []):
        out.append(("premises", p))
        out += [("premises.sets", s) for s in p["sets"]]
    out += [("layouts.NAME", t) for t in raw.get("layouts", {}).values()]
    out += [("schedule.change", c) for c in raw.get("schedule", {}).get("change", [])]
    return out


def _sweep_tables(raw: dict) -> list:
    out = [("top", raw)]
    plant = raw.get("plant")
    if isinstance(plant, dict):
        out.append(("plant", plant))
        out += [("plant.joints", j) for j in plant.get("joints", []) if isinstance(j, dict)]
        if "masses" in plant:
            out.append(("plant.masses", plant["masses"]))
    for name in ("axes", "design", "settle"):
        if name in raw:
            out.append((name, raw[name]))
    for value in raw.get("axes", {}).values():
        if isinstance(value, dict) and "scale" in value:
            out.append(("axes.scale", value))
            value = value["scale"]
        if isinstance(value, dict):
            out.append(("axes.values", value))
    return out


def _unlisted(kind: str, tables: list, free_ok) -> list:
    bad = []
    for section, table in tables:
        sec = KINDS[kind][section]
        for key in set(table) - set(sec.names):
            if not (sec.free and free_ok(section, key)):
                bad.append(f"{section}: {key}")
    return bad


def _scenario_unlisted(raw: dict, sc) -> list:
    params = {f.name for f in dataclasses.fields(sc.params)}

    def free_ok(section, key):
        # the parameters are the plant's; every other free section takes any name
        return key in params if section in ("params", "schedule.change") else True
    return _unlisted("scenario", _scenario_tables(raw), free_ok)


def test_every_key_of_the_shipped_files_and_of_init_is_in_the_table(tmp_path):
    files = sorted(SCENARIOS.glob("*.toml"))
    assert len(files) >= 10
    for path in files:
        raw = tomllib.loads(path.read_text())
        assert _scenario_unlisted(raw, load_scenario_file(path)) == [], path.name
    for model in (ROOT / "models" / "cartpole_rail" / "cartpole_rail.xml",
                  ROOT / "models" / "acrobot" / "acrobot.xml"):
        out = tmp_path / f"{model.stem}.toml"
        out.write_text(scenario_text(model, out))  # what `mjfuzzy init` writes
        raw = tomllib.loads(out.read_text())
        assert _scenario_unlisted(raw, load_scenario_file(out)) == [], model.name
    sweeps = sorted(SWEEPS.glob("*.toml"))
    assert len(sweeps) >= 4
    for path in sweeps:
        raw = tomllib.loads(path.read_text())
        params = {f.name for f in dataclasses.fields(get_scenario(raw["scenario"]).params)}

        def free_ok(section, key, params=params):
            # an axis: a parameter of the scenario, a model field ATTR:NAME or a field of
            # one of its disturbances
            return (key in params or ":" in key or key.startswith("disturbances.")) \
                if section == "axes" else True
        assert _unlisted("sweep", _sweep_tables(raw), free_ok) == [], path.name
