"""A sweep file: read (TOML, ``tomllib``, no eval), checked whole, resolved to cells.

::

    scenario = "pendulum"            # a named scenario (see `mjfuzzy list`)
    plant = "mujoco"                 # analytic | mujoco | { xml = ..., joints = [...], ... }
    steps = 300
    seeds = 4                        # episodes per cell: x0 perturbed, noise seeded
    x0_spread = 0.05
    [axes]
    m = [1.0, 2.0, 4.0, 8.0]         # a parameter of the scenario, absolute values
    M = { scale = [0.5, 1.0, 2.0] }  # or scales of the scenario's values
    delay = [0, 1, 2]                # input delay in control periods
    "body_mass:pole" = { linspace = [1.0, 3.0, 5] }
    [design]                         # optional: kind = "grid" (default), "lhs" or "sobol"

Everything is checked by :func:`resolve` before anything runs or is written; each bad
entry is one :class:`~mjfuzzy.errors.ConfigError` line naming the key, what it needs and
what it got. The keys each table allows are those of :data:`mjfuzzy.scenario.keys.SWEEP`,
the table the documentation's key reference is generated from.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import ConfigError, MjfuzzyError, UnknownNameError, parse_toml, read_text_file
from ...loop.layout import check_size
from ...onboard.failures import first_command_ratios
from ...onboard.preflight import outside_ranges
from ...output.names import check_output_name
from ...plants.mjcf import spec_from_dict
from ...scenario.controller_choice import check_consent, check_controller
from ...scenario.fileformat import check_format
from ...scenario.keys import SWEEP as _SECTIONS
from ...scenario.nominal import check_estimates
from ...scenario.registry import get_scenario, scenario_names
from ...scenario.settling import settle_from
from .build import base_scenario, nominal_scenario, proto_plant
from .nominal import with_nominal_cell
from .spec_axes import AXIS_KINDS, GRID_FORMS, Axis, Probe, read_axis, sample_design

log = logging.getLogger("mjfuzzy.sweep")

__all__ = ["SweepSpec", "Axis", "resolve", "load_spec", "AXIS_KINDS", "cell_key", "MAX_CELLS",
           "check_limit", "too_many"]

# The keys of each table: the sections of mjfuzzy.scenario.keys.SWEEP.
_TOP_KEYS = set(_SECTIONS["top"].names)
_PLANT_KEYS = set(_SECTIONS["plant"].names)
_DESIGN_KEYS = set(_SECTIONS["design"].names)


#: The most cells a sweep runs unless told otherwise (``max_cells``, ``--max-cells``): a
#: grid's cells multiply, and a store is created for all of them before the first runs.
MAX_CELLS = 100_000


def check_limit(max_cells) -> int:
    """``max_cells`` (None: :data:`MAX_CELLS`) checked: a whole number >= 1."""
    limit = MAX_CELLS if max_cells is None else max_cells
    if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
        raise ConfigError(f"--max-cells must be a whole number >= 1; got {limit!r}")
    return limit


def too_many(n: int, dims, shape, seeds, limit: int) -> str:
    """The refusal of a sweep of ``n`` cells over the limit (its shape, the ways out)."""
    size = " x ".join(f"{d} {k:,}" for d, k in zip(dims, shape, strict=True))
    return (f"the sweep has {n:,} cells ({size}) x {seeds} seeds, more than the limit of "
            f"{limit:,}; use fewer axis values, a random design ([design] kind = 'lhs', n = "
            f"...), or raise the limit with --max-cells {n}")


def _axis_size(value) -> int | None:
    """How many values an ``[axes]`` entry will have, from its text alone (None: not a
    form whose size is known; its own check says what is wrong)."""
    if isinstance(value, dict) and set(value) == {"scale"}:
        value = value["scale"]
    if isinstance(value, list):
        return len(value)
    if isinstance(value, dict) and len(value) == 1:
        (form, args), = value.items()
        if form in GRID_FORMS and isinstance(args, list) and len(args) == 3:
            n = args[2]
            if isinstance(n, int) and not isinstance(n, bool) and n >= 1:
                return n
            if isinstance(n, float) and math.isfinite(n) and n >= 1:
                return int(n)  # refused later as not whole; its size is still too big
    return None


def _check_sizes(axes_raw: dict, kind: str, n, seeds: int, max_cells) -> None:
    """Refuse a sweep whose axes (a grid) or design (``n``) have more cells than the limit
    before any value is made or checked (``linspace = [1, 2, 100000000]`` is refused at
    once, not after building its 10^8 values)."""
    limit = check_limit(max_cells)
    if kind != "grid":
        if n > limit:
            raise ConfigError(too_many(n, ("sample",), (n,), seeds, limit))
        return
    sizes = {name: _axis_size(v) for name, v in axes_raw.items()}
    known = {k: v for k, v in sizes.items() if v is not None}
    total = math.prod(known.values())
    if total > limit:
        raise ConfigError(too_many(total, tuple(known), tuple(known.values()), seeds, limit))


@dataclass(frozen=True)
class SweepSpec:
    """A resolved sweep: the base every cell shares and the axes.

    ``base`` is JSON-ready (scenario, layout, plant, steps, seeds, x0_spread, seed, design);
    ``cells()`` yields ``(index, values)`` with ``index`` the cell's position in
    :attr:`dims` (without ``seed``).
    """

    base: dict
    axes: tuple
    design: str = "grid"
    name: str = "sweep"
    description: str = ""
    nominal: dict | None = None
    added: tuple = ()

    @property
    def dims(self) -> tuple:
        """The Dataset's cell dimensions: the axis names (grid) or ``("sample",)``."""
        return tuple(a.name for a in self.axes) if self.design == "grid" else ("sample",)

    @property
    def shape(self) -> tuple:
        if self.design == "grid":
            return tuple(len(a.values) for a in self.axes)
        return (len(self.axes[0].values),)

    @property
    def n_cells(self) -> int:
        return math.prod(self.shape)

    @property
    def seeds(self) -> int:
        return int(self.base["seeds"])

    def cells(self):
        """``(index, {axis: value})`` for every cell, in store order."""
        if self.design == "grid":
            for index in itertools.product(*(range(len(a.values)) for a in self.axes)):
                yield index, {a.name: a.values[i] for a, i in zip(self.axes, index, strict=True)}
        else:
            for s in range(self.shape[0]):
                yield (s,), {a.name: a.values[s] for a in self.axes}

    def describe(self) -> dict:
        """JSON-ready: everything that defines the sweep's results."""
        out = {"name": self.name, "description": self.description, "base": self.base,
               "design": self.design, "axes": [a.describe() for a in self.axes]}
        if self.nominal is not None:  # each axis's value with no mismatch (the reference)
            out["nominal"] = self.nominal
            out["nominal_added"] = [list(a) for a in self.added]
        return out


def cell_key(base: dict, values: dict) -> int:
    """A cell's identity: 63 bits of the SHA-256 of its canonical configuration (never 0,
    which marks a cell not done in the store)."""
    key = {"base": _keyed(base), "cell": values}
    if values.get("controller", base.get("controller")) == "lqr":
        # 0.7: LQR cells stored with identity weights rerun; 0.7.1: on the affine model R is
        # measured from u_eq and the model taken at the holding input, so those rerun too
        key["lqr_weights"] = "bryson-u_eq"
    text = json.dumps(key, sort_keys=True, default=str)
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big") >> 1 | 1


def _keyed(base: dict) -> dict:
    """The base without what does not change results (the design's description)."""
    return {k: v for k, v in base.items() if k not in ("name", "description")}


# ---------------------------------------------------------------- reading


def load_spec(source) -> tuple[dict, Path | None]:
    """The raw table of a sweep file (path) or a dict, and the folder relative paths use."""
    if isinstance(source, dict):
        return dict(source), None
    path = Path(source)
    text = read_text_file(path, "sweep file", missing=ConfigError)
    return parse_toml(text, "sweep file", path), path.parent


def resolve(source, *, allow_python: bool = False, max_cells: int | None = None,
            command: str = "sweep") -> SweepSpec:
    """Read and check a sweep (a TOML path or a dict) without running anything.

    Parameters
    ----------
    source : str, Path or dict
        The sweep file or its table.
    allow_python : bool
        Consent to the ``python:MODULE:CLASS`` controllers the sweep names (``controller``,
        ``[axes] controller``, its scenario file's ``[controller] name``), which import
        and run those modules (the CLI's ``--allow-python``; ``MJFUZZY_ALLOW_PYTHON=1``
        gives it too). Without it such a sweep is refused before anything is imported
        or checked.
    max_cells : int, optional
        The cell limit (default :data:`MAX_CELLS`): axes whose sizes (or a design's
        ``n``) multiply past it are refused before their values are made.
    command : str
        The command its warnings name (``margin`` resolves its evaluations as a sweep).

    Raises
    ------
    ConfigError
        The first problem found, in one line.
    """
    raw, folder = load_spec(source)
    check_format(raw, "the sweep")  # before its keys: a newer file has new ones
    _python_consent(raw, source, allow_python)  # before anything could import one
    unknown = sorted(set(raw) - _TOP_KEYS)
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} in the sweep; known: {sorted(_TOP_KEYS)}")

    name = raw.get("scenario")
    if not isinstance(name, str):
        raise ConfigError(f"scenario must be a scenario name ({scenario_names()}) or the path "
                          "of a scenario file (.toml)")
    if name.endswith(".toml") or "/" in name:  # a scenario file, relative to the sweep's
        name = str((Path(folder or Path.cwd()) / name).resolve())
    layout = raw.get("layout")
    try:
        scenario = get_scenario(name, layout, allow_python=allow_python)
    except UnknownNameError as exc:
        raise ConfigError(str(exc)) from None
    steps = _int(raw, "steps", scenario.steps, 1)
    for i, d in enumerate(scenario.disturbances):  # (an axis may move a start: its values)
        if d.start >= steps:
            raise ConfigError(f"the scenario's disturbance {i} ({d.on}) starts at k = "
                              f"{d.start}, past the sweep's {steps} steps; give more steps "
                              "or start it earlier")
    seeds = _int(raw, "seeds", 1, 1)
    seed = _int(raw, "seed", 0, 0)
    spread = raw.get("x0_spread", 0.0)
    if isinstance(spread, bool) or not isinstance(spread, (int, float)) \
            or not (math.isfinite(spread) and spread >= 0):
        raise ConfigError(f"x0_spread must be a number >= 0; got {spread!r}")
    own = scenario.plant_spec is not None
    plant = _plant(raw.get("plant", "mjcf" if own else "analytic"), folder, own)

    estimates = check_estimates(raw.get("estimates", scenario.estimates))
    controller = check_controller(raw.get("controller", scenario.controller))

    try:  # a cell's batch must fit in memory (seeds = 10**9 would not)
        check_size(steps, seeds, len(scenario.x0), scenario.u_ops.shape[-1],
                   scenario.rules.n_rules, "summary", scenario.model == "affine")
    except ConfigError as exc:
        raise ConfigError(f"seeds x steps: {exc}") from None
    base = {"scenario": name, "layout": scenario.layout, "plant": plant, "steps": steps,
            "seeds": seeds, "seed": seed, "x0_spread": float(spread),
            "estimates": estimates, "controller": controller}
    if "settle" in raw:  # only when given: the cells of older files keep their keys

        base["settle"] = settle_from(raw["settle"], "settle").describe()
    axes_raw = raw.get("axes")
    if not isinstance(axes_raw, dict) or not axes_raw:
        raise ConfigError("the sweep needs an [axes] table with at least one axis, e.g. "
                          "[axes] m = [1.0, 2.0]")
    sweep_name = check_output_name(str(raw.get("name", "sweep")),  # docs/sweep-NAME-*
                                   "the sweep: name" if folder is None else f"{source}: name")
    design = raw.get("design", {"kind": "grid"})
    if not isinstance(design, dict):
        raise ConfigError("design must be a table: [design] kind = 'grid' | 'lhs' | 'sobol'")
    kind, n, dseed = _design(design)
    _check_sizes(axes_raw, kind, n, seeds, max_cells)  # before any value is made
    base["design"] = {"kind": kind} if kind == "grid" else {"kind": kind, "n": n, "seed": dseed}
    if isinstance(plant, dict):  # the axes apply to the scenario adapted to that model
        try:
            scenario = base_scenario(base, allow_python=allow_python)
        except MjfuzzyError as exc:
            raise ConfigError(f"[plant]: {exc}") from None
    probe = Probe(scenario, plant, base)
    if plant != "analytic":  # every start of every cell inside the joints' ranges
        _check_starts(scenario, proto_plant(base, scenario, params=False), float(spread))
    names = axes_raw.get("controller", [controller])
    _warn_first_commands(scenario, base, float(spread), command,
                         set(names) if isinstance(names, list) else {controller})
    axes = []
    for axis_name, value in axes_raw.items():
        axes.append(read_axis(axis_name, value, kind, probe))
    nominal, added = None, ()
    if kind != "grid":
        axes = sample_design(axes, kind, n, dseed)
    else:  # the reference cell: every axis at the base's own value, added where missing
        axes, added, nominal = with_nominal_cell(axes, scenario, probe, probe.limits())
    return SweepSpec(base, tuple(axes), kind, sweep_name,
                     str(raw.get("description", "")), nominal, tuple(added))


def _python_consent(raw: dict, source, allow_python: bool) -> None:
    """Refuse a sweep whose ``controller`` or ``[axes] controller`` names a ``python:``
    controller without consent, importing nothing (its scenario file's own is refused
    by the scenario loader, also before any import)."""
    where = "the sweep" if isinstance(source, dict) else str(source)
    axes = raw.get("axes")
    named = [("controller", raw.get("controller"))]
    if isinstance(axes, dict):
        values = axes.get("controller")
        named += [("[axes] controller", v)
                  for v in (values if isinstance(values, list) else [values])]
    for key, value in named:
        if isinstance(value, str) and value.startswith("python:"):
            check_consent(value, f"{where}: {key}", allow_python)


def _int(raw, key, default, low):
    v = raw.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise ConfigError(f"{key} must be a whole number >= {low}; got {v!r}")
    return v


def _plant(value, folder, own: bool = False):
    if own:  # the scenario file brings its MJCF plant
        if value != "mjcf":
            raise ConfigError(f"the scenario file brings its own MJCF plant; drop plant (or "
                              f"set plant = 'mjcf'); got {value!r}")
        return value
    if value in ("analytic", "mujoco"):
        return value
    if isinstance(value, str):
        raise ConfigError(f"plant must be 'analytic', 'mujoco' or a table for your own MJCF "
                          f"(xml, joints, actuators, ...); got {value!r}")
    if not isinstance(value, dict):
        raise ConfigError(f"plant must be a name or a table; got {value!r}")
    unknown = sorted(set(value) - _PLANT_KEYS)
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} in [plant]; known: {sorted(_PLANT_KEYS)}")

    spec = spec_from_dict(value, folder or Path.cwd(), "[plant]", extra=("bounds",))
    if "bounds" in value:  # |x_i| beyond which an episode counts as diverged
        b = value["bounds"]
        ok = isinstance(b, list) and all(isinstance(v, int | float) and not isinstance(v, bool)
                                         and v > 0 for v in b)
        if not ok:
            raise ConfigError(f"[plant] bounds must be a list of numbers > 0, one per state "
                              f"(|x_i| beyond which an episode counts as diverged); got {b!r}")
    xml = Path(spec.xml).resolve()
    digest = hashlib.sha256(xml.read_bytes()).hexdigest()[:16] if xml.is_file() else None
    if digest is None:
        raise ConfigError(f"[plant] xml file not found: {xml}")
    out = dict(value)
    out["xml"] = str(xml)
    out["xml_sha256"] = digest
    return out


def _design(design):
    unknown = sorted(set(design) - _DESIGN_KEYS)
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} in [design]; known: "
                          f"{sorted(_DESIGN_KEYS)}")
    kind = design.get("kind", "grid")
    if kind not in ("grid", "lhs", "sobol"):
        raise ConfigError(f"design kind must be 'grid', 'lhs' or 'sobol'; got {kind!r}")
    if kind == "grid":
        if "n" in design:
            raise ConfigError("a grid design takes no n (the axes give the cells); use kind = "
                              "'lhs' or 'sobol' for n random cells")
        return kind, None, None
    n = design.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"[design] n must be a whole number >= 1; got {n!r}")
    if kind == "sobol" and n & (n - 1):
        raise ConfigError(f"a Sobol design needs n a power of 2 (its balance); got {n}")
    seed = design.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"[design] seed must be a whole number >= 0; got {seed!r}")
    return kind, n, seed


def _check_starts(scenario, plant, spread: float) -> None:
    """x0 and x0 +- x0_spread (the cells' starts lie in that box) inside the state
    joints' ranges: a start outside one ends as ``limit`` at k = 0."""

    x0 = np.asarray(scenario.x0, float)
    for corner, what in ((x0, "x0"), (x0 - spread, "x0 - x0_spread"),
                         (x0 + spread, "x0 + x0_spread")):
        bad = outside_ranges(plant, corner)
        if bad:
            raise ConfigError(f"{what} puts {bad[0]}; give a smaller x0_spread or move x0")


def _warn_first_commands(scenario, base, spread: float, command: str,
                         controllers=None) -> None:
    """A warning (never a refusal) where a linear controller the sweep runs
    (``controllers``: names; None: all) has a first command from the sweep's starts beyond
    the input limits: its cells then say more about the actuator than about the law."""
    try:
        ratios = first_command_ratios(*nominal_scenario(base, scenario), spread)
    except (MjfuzzyError, np.linalg.LinAlgError, ValueError):
        return  # (the run says what is wrong with the scenario)
    names = {"pdc": "the PDC gains' (adaptive, fixed, oracle)", "lqr": "LQR's"}
    fix = {"pdc": "slower poles fit (mjfuzzy init picks the fastest that do)",
           "lqr": "a larger R in [controller] fits (the default, Bryson's rule, weighs u "
                  "by 1 / u_max^2 but does not bound the first command)"}
    runs = {"pdc": controllers is None or bool(set(controllers) & {"adaptive", "fixed",
                                                                    "oracle"}),
            "lqr": controllers is None or bool(set(controllers) & {"lqr"})}
    for who, r in ratios.items():
        if r > 1 and runs[who]:
            log.warning("mjfuzzy %s: %s first command from the %s's starts (x0 +- "
                        "x0_spread) reaches %.3g x the input limits: those episodes saturate "
                        "from the start; %s", command, names[who], command, r, fix[who])
