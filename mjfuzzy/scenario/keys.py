"""The keys of the files users write, scenario files and sweep specs, in one table.

Every table (section) a reader accepts is a :class:`Section` here, with each of its
keys: name, whether it is required, one line on what it means. The readers
(:mod:`mjfuzzy.scenario.reader`, :mod:`mjfuzzy.studies.sweep.spec`) take the keys
they allow and require from this table, and :func:`keys_markdown` turns it into the
reference pages of the documentation site (``docs/hooks.py``), so that the keys a reader
accepts, the keys the table lists and the keys the documentation shows are the same.

Sections whose keys the user chooses (names of membership functions, of pole sets, of
parameters) say what their keys are in :attr:`Section.free`; a section can have both
fixed keys and free ones (a ``[[schedule.change]]`` has ``step`` and parameter names).
Some sections are read by helpers shared with other inputs (``settle`` by
:func:`mjfuzzy.scenario.settling.settle_from`, ``[linearize]`` by
:func:`mjfuzzy.plants.mjcf.check_linearize`, the entries of a sweep's ``[plant] joints``
by :class:`mjfuzzy.plants.mjcf.JointMap`); ``tests/test_file_keys.py`` holds them to
this table.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Key", "Section", "SCENARIO", "SWEEP", "KINDS", "section", "keys_markdown"]


@dataclass(frozen=True)
class Key:
    """One key of a section.

    Attributes
    ----------
    name : str
        The key as written in the file.
    description : str
        One line: what its value means, and its default where it has one.
    required : bool
        A file without it is refused.
    """

    name: str
    description: str
    required: bool = False


@dataclass(frozen=True)
class Section:
    """One table of a file (or the top level) and its keys.

    Attributes
    ----------
    title : str
        How the documentation names it, e.g. ``"[plant]"`` or ``"[[states]] (xml plants)"``.
    about : str
        One line on the section as a whole (where it is, what holds it together).
    keys : tuple of Key
        Its fixed keys, in the order the documentation lists them.
    free : str
        Empty where every key is fixed; else what the keys the user chooses are (the
        section takes them besides its fixed keys, or instead of any).
    """

    title: str
    about: str
    keys: tuple[Key, ...] = ()
    free: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        """The fixed keys' names, in order."""
        return tuple(k.name for k in self.keys)

    @property
    def required(self) -> tuple[str, ...]:
        """The required keys' names, in order."""
        return tuple(k.name for k in self.keys if k.required)

    def allowed(self, free=()) -> tuple[str, ...]:
        """The keys a reader accepts here: the fixed ones, then ``free``.

        Parameters
        ----------
        free : iterable of str
            The free keys valid in this file (a free section's own keys, the plant's
            parameter names, ...); only a section with :attr:`free` takes any.

        Raises
        ------
        ValueError
            ``free`` is not empty for a section without free keys (a reader and this
            table disagree).
        """
        free = tuple(free)
        if free and not self.free:
            raise ValueError(f"{self.title} has no free keys; got {list(free)}")
        return self.names + free


def _k(name: str, description: str, required: bool = False) -> Key:
    return Key(name, " ".join(description.split()), required)


_FORMAT = _k("format", "the file format it is written for (`CHANGELOG.md`); a file without "
             "it is read as 1; a newer format than this mjfuzzy reads is refused in one line, "
             "naming the upgrade")

_SETTLE = Section(
    "`settle`", "When a run counts as settled, an inline table `settle = { tol = 0.02, norm = "
    "\"max\", scale = \"x0\", hold = 10 }` (missing keys take these defaults, defined in "
    "`mjfuzzy/scenario/settling.py`).",
    (_k("tol", "the band: a fraction of |x(0)| (`scale = \"x0\"`; 1e-3 when x(0) = 0) or its "
        "size (`scale = \"absolute\"`), a finite number > 0 (default 0.02)"),
     _k("norm", "the norm of x: `\"max\"` (the largest entry, the default) or `\"2\"` (the "
        "Euclidean norm)"),
     _k("scale", "`\"x0\"` (tol times |x(0)|, the default) or `\"absolute\"` (tol itself): "
        "velocities count like positions, so a fast start wants `\"absolute\"`"),
     _k("hold", "samples the state must stay in the band for the run to count as settled, "
        "a whole number >= 1 (default 10)")))

_MASSES_FREE = ("parameter names, each naming a body of the model (`m = \"pole\"`): the "
                "parameters the schedule and the sweeps' axes change; a body's inertia "
                "scales with its mass")


# ---------------------------------------------------------------- scenario files

_STATE_NAME = _k("name", "how premises and outputs call the position (default: the joint's "
                 "name; the paper's models: x1, x2, ...)")
_STATE_BOUNDS = (
    _k("bound", "a run whose abs(x_i) exceeds it ends as diverged (default none: `\"inf\"`)"),
    _k("velocity_bound", "the same for the position's velocity (default none)"))
_INPUT_LIMITS = _k("limits", "`[LO, HI]`: the input's limits, LO < HI (an xml plant's "
                   "ctrlrange always clips too); instead of the top-level `u_max`")
_INPUT_NAME = _k("name", "a name for the input (accepted; nothing reads it)")

#: The membership functions' types and their parameters, in the order their classes take
#: them (``mjfuzzy.scenario.reader.MEMBERSHIP_TYPES`` pairs each with its class).
_MEMBERSHIP = {
    "gaussian": ("`exp(-(z - center)^2 / (2 sigma^2))`",
                 (("center", "the peak (degree 1)"), ("sigma", "the width, > 0"))),
    "sigmoid": ("`1 / (1 + exp(-slope (z - center)))`",
                (("center", "the point of degree 1/2"),
                 ("slope", "the steepness, nonzero; a negative slope gives the falling side"))),
    "sigmoid_band": ("a rising and a falling sigmoid, \"z is about (low + high)/2\" (the "
                     "Wang-Tanaka \"about 0\")",
                     (("low", "where the rising side is at 1/2"),
                      ("high", "where the falling side is at 1/2, > low"),
                      ("slope", "the steepness of both sides, > 0"))),
    "triangular": ("a triangle, a <= b <= c and a < c",
                   (("a", "the left foot"), ("b", "the peak"), ("c", "the right foot"))),
    "trapezoidal": ("a trapezoid, a <= b <= c <= d; infinite feet give open shoulders",
                    (("a", "the left foot"), ("b", "the left shoulder"),
                     ("c", "the right shoulder"), ("d", "the right foot"))),
    "complement": ("1 minus another function's degree",
                   (("of", "the name of another function of `[membership]`"),)),
}

SCENARIO: dict[str, Section] = {
    "top": Section(
        "Top level", "The file's own keys; the tables below are the values of some of them.",
        (_FORMAT,
         _k("name", "the scenario's name (outputs go to `out/NAME-PLANT`)", True),
         _k("description", "one line for `mjfuzzy list` (default: the name)"),
         _k("headline", "the parameters `mjfuzzy list` and the run's summary always show "
            "(default `[]`)"),
         _k("dt", "Te in s (default 0.01); the poles are discrete-time poles at this period"),
         _k("steps", "run length in control periods, >= 1 (default 500)"),
         _k("delta", "eq. (15)'s gain, 0 < delta < 2 (default 1.0), or a schedule "
            "`{ \"0\" = 1.5, \"200\" = 0.5 }` (`delta` as a schedule, below)"),
         _k("x0", "initial state, n values: positions, then velocities (default zeros)"),
         _k("model", "`\"linear\"` (the paper's T-S model, the default) or `\"affine\"` "
            "(local models with offsets, beyond the paper)"),
         _k("eps_form", "eq. (15)'s step: `\"paper\"` (the default) or `\"regularized\"` "
            "(`1 + x'x + u'u`)"),
         _k("dead_zone", "no update while max abs(e_j) <= dead_zone (default 0: the paper's "
            "law)"),
         _k("noise", "standard deviation of additive measurement noise, >= 0 (default 0)"),
         _k("seed", "the seed of the noise, >= 0 (default 0)"),
         _k("delay", "input delay in control periods, unknown to the controller (default 0)"),
         _k("u_max", "a symmetric limit > 0 on every input (default none); or `limits` per "
            "input in `[[inputs]]`, not both"),
         _k("layout", "which `[layouts.NAME]` runs by default (default: the first; `--rules "
            "NAME` picks another)"),
         _k("plant", "the plant: the `[plant]` table", True),
         _k("params", "the paper's models' physical parameters: the `[params]` table"),
         _k("states", "the state's positions: `[[states]]` tables, one per position "
            "(needed for xml plants)"),
         _k("inputs", "the inputs: `[[inputs]]` tables, one per input (needed for xml "
            "plants)"),
         _k("outside", "joints outside the state that can fail a run: `[[outside]]` "
            "tables (xml plants)"),
         _k("disturbances", "what acts on the run besides the controller: "
            "`[[disturbances]]` tables, one per disturbance (default none)"),
         _k("membership", "membership functions by name: the `[membership]` table"),
         _k("premises", "the premise variables: `[[premises]]` tables, at least one", True),
         _k("layouts", "rule layouts by name: `[layouts.NAME]` tables, at least one", True),
         _k("poles", "named pole sets: the `[poles]` table"),
         _k("init", "where the initial estimates come from: the `[init]` table"),
         _k("schedule", "the parameter changes during a run: the `[schedule]` table"),
         _k("choices", "what the file decided where the paper is silent: the `[choices]` "
            "table"),
         _k("estimates", "where the controller's models come from: `\"nominal\"` (the file's "
            "plant with its own parameters, the default) or `\"true\"` (the true plant's own "
            "local models: an oracle start)"),
         _k("controller", "which controller runs: the `[controller]` table"),
         _k("settle", "when a run counts as settled: `{ tol, norm, scale, hold }` (`settle`, "
            "below)"),
         _k("linearize", "what an xml plant's local models leave out: the `[linearize]` "
            "table"))),
    "plant": Section(
        "`[plant]`", "The plant. Give exactly one of `system` (the paper's Euler models, "
        "which take nothing else here) or `xml` (an MJCF model).",
        (_k("system", "`\"pendulum\"` or `\"arm\"`: the paper's Euler models (`--plant "
            "mujoco` runs their bundled MJCF twins)"),
         _k("xml", "an MJCF model is the plant: a path relative to the file, absolute, or "
            "`PACKAGE:PATH` inside an installed Python package "
            "(`\"dm_control:suite/cartpole.xml\"`)"),
         _k("substeps", "(xml) physics steps per control period, >= 1 (default: Te over the "
            "model's timestep)"),
         _k("integrator", "(xml) overrides the model's integrator: `\"euler\"`, `\"rk4\"`, "
            "`\"implicit\"` or `\"implicitfast\"`"),
         _k("masses", "(xml) the bodies the schedule's parameters change: `[plant] masses`, "
            "below"),
         _k("keyframe", "(xml) a `<key>` of the model, by name or `\"#K\"`: every episode "
            "starts from its qpos for the joints outside the state (the state's from x0 "
            "and their offsets), velocities 0; default: the model's qpos0"))),
    "plant.masses": Section(
        "`[plant] masses`", "An xml plant's parameters: `masses = { m = \"pole\" }`.",
        free=_MASSES_FREE),
    "params": Section(
        "`[params]`", "The physical parameters of the paper's models (a plant with `system`; "
        "an xml plant takes its own from the model). A parameter left out keeps the "
        "paper's value.",
        free="the parameters of the system's model: `pendulum`: `m`, `M`, `l`, `g`, "
        "`input_sign`; `arm`: `m1`, `m2`, `L1`, `L2`, `Lc1`, `Lc2`, `I1`, `I2`, `g`"),
    "states": Section(
        "`[[states]]` (xml plants)", "One table per position: the state is these joints' "
        "positions, in order, followed by their velocities.",
        (_k("joint", "a hinge or slide of the model; its qpos and qvel enter the state", True),
         _k("offset", "the state is `sign * (qpos - offset)` (default 0)"),
         _k("sign", "+1 or -1: the state is `sign * (qpos - offset)` and `sign * qvel` "
            "(default 1)"),
         _STATE_NAME) + _STATE_BOUNDS),
    "states.paper": Section(
        "`[[states]]` (the paper's models)", "Optional; if given, one table per position of "
        "the model.",
        (_STATE_NAME,) + _STATE_BOUNDS),
    "inputs": Section(
        "`[[inputs]]` (xml plants)", "One table per input, in ctrl units (the model's gear "
        "applies). Give exactly one of `actuator`, `index` or `joint`.",
        (_k("actuator", "the actuator's name (or `\"#K\"`, the model's K-th)"),
         _k("index", "the model's K-th actuator, K >= 0"),
         _k("joint", "the one actuator that reaches that joint alone (a joint transmission, "
            "or a tendon over that joint only)"),
         _INPUT_LIMITS, _INPUT_NAME)),
    "inputs.paper": Section(
        "`[[inputs]]` (the paper's models)", "Optional; if given, one table per input of the "
        "model.",
        (_INPUT_LIMITS, _INPUT_NAME)),
    "membership": Section(
        "`[membership]`", "The membership functions, by name: `NAME = { type = ..., "
        "parameters }`.",
        free="names of membership functions (your choice), each a table: `[membership] "
        "NAME`, below"),
    "membership.NAME": Section(
        "`[membership] NAME`", "One membership function: its type and that type's "
        "parameters (the next sections).",
        (_k("type", "one of " + ", ".join(f"`\"{t}\"`" for t in _MEMBERSHIP), True),),
        free="the parameters of its `type`, all required: the `type = ...` sections below"),
    **{f"membership.{t}": Section(
        f"`[membership] NAME` with `type = \"{t}\"`", f"{what[0].upper()}{what[1:]}"
        + ("." if t == "complement" else "; its parameters are numbers (`\"88 deg\"`, "
           "`\"-pi/4\"` and `\"inf\"` too)."),
        tuple(_k(p, text, True) for p, text in params))
       for t, (what, params) in _MEMBERSHIP.items()},
    "premises": Section(
        "`[[premises]]`", "One table per premise variable, at least one; no state twice.",
        (_k("state", "a position (its `name`) or any state as `x1` ... `xn`", True),
         _k("sets", "the fuzzy sets on that premise: a list of `{ name, mf, center }` "
            "tables, at least one (`[[premises]] sets`, below)", True))),
    "premises.sets": Section(
        "`[[premises]] sets`", "One fuzzy set of a premise; names unique within the premise.",
        (_k("name", "the set's name, as the rules give it", True),
         _k("mf", "the name of a function of `[membership]`", True),
         _k("center", "the premise's value at the rule's operating point (eq. 6; default "
            "0)"))),
    "layouts": Section(
        "`[layouts]`", "The rule layouts, at least one: `[layouts.NAME]` tables.",
        free="names of rule layouts (your choice; `layout` and `--rules NAME` pick one), "
        "each a `[layouts.NAME]` table"),
    "layouts.NAME": Section(
        "`[layouts.NAME]`", "One rule layout: its rules and their poles.",
        (_k("rules", "`\"grid\"` (every combination of one set per premise) or a list of "
            "rules, each a list of set names, one per premise", True),
         _k("poles", "one pole set per rule, each a list of numbers or complex strings "
            "(`\"0.7+0.02j\"`) or a name from `[poles]`; a single list or name gives every "
            "rule the same set. Each set: n poles inside the unit circle, conjugate pairs, "
            "a multiplicity of at most m", True),
         _k("x_ops", "state operating points (r x n) where the local models are taken "
            "(default: the premises' set centers, the other states at 0)"),
         _k("u_ops", "input operating points (r x m) (default 0)"))),
    "poles": Section(
        "`[poles]`", "Named pole sets, for `[layouts.NAME] poles`: `p1 = [0.8, 0.6]`.",
        free="names of pole sets (your choice), each a list of n poles (numbers or complex "
        "strings)"),
    "init": Section(
        "`[init]`", "Where the initial estimates come from.",
        (_k("from", "`\"plant\"` (the nominal plant's own Te-step Jacobians at the operating "
            "points; the default for xml plants), `\"analytic\"` (the paper's Euler model's "
            "Jacobians; the paper's systems only, their default), `\"matrices\"` or "
            "`\"paper\"` (`A`, `B` and optionally `D` given here)"),
         _k("A", "(from = matrices or paper, then required) the initial A_i, r x n x n"),
         _k("B", "(from = matrices or paper, then required) the initial B_i, r x n x m"),
         _k("D", "(from = matrices or paper) the initial affine offsets d_i, r x n"),
         _k("equilibrium", "`\"none\"` (the rules' inputs are zero, the default) or "
            "`\"hold\"` (xml plants with `model = \"affine\"`: each rule's input operating "
            "point is the input that holds its operating point at rest)"))),
    "schedule": Section(
        "`[schedule]`", "The parameter changes during a run.",
        (_k("mode", "`\"relative\"` (each value a multiple of the model's own; the default "
            "for xml plants) or `\"absolute\"` (the values themselves; the default for the "
            "paper's models)"),
         _k("change", "the changes, each in force from its step on: a list of `{ step, "
            "PARAMETER = VALUE, ... }` tables (`[[schedule.change]]`, below)"))),
    "schedule.change": Section(
        "`[[schedule.change]]`", "One change of the parameters; each step once.",
        (_k("step", "the step k from which the new values hold, >= 0", True),),
        free="the plant's parameters (the `[params]` names, or an xml plant's `[plant] "
        "masses` names), at least one, each a value (`mode = \"absolute\"`) or a "
        "multiple of the model's value (`\"relative\"`)"),
    "controller": Section(
        "`[controller]`", "Which controller runs; every controller's command is clipped to "
        "the same limits.",
        (_k("name", "`\"adaptive\"` (the paper's law, the default), `\"fixed\"` (the same "
            "PDC on the initial estimates), `\"oracle\"` (the same PDC on the true plant's "
            "own local models), `\"lqr\"` (discrete LQR on the nominal model at the origin) "
            "or `\"python:MODULE:CLASS\"` / `\"python:path/to/file.py:CLASS\"` (yours)"),
         _k("Q", "the LQR's state weight: an n x n matrix or n diagonal entries, symmetric "
            "positive semidefinite (default: Bryson's rule, diag(1 / x_max^2) with x_max the "
            "start's scale max abs(x0_i), capped by each state's divergence bound; `Q = [1, "
            "1, ...]` for the identity of mjfuzzy 0.6)"),
         _k("R", "the LQR's input weight: an m x m matrix or m diagonal entries, symmetric "
            "positive definite (default: Bryson's rule, diag(1 / u_max^2) with u_max each "
            "input's limit, or the PDC law's first command from x0 where it has none)"))),
    "choices": Section(
        "`[choices]`", "Free text: what the file decided where the paper is silent, and why. "
        "Every run saves it in `summary.json`.",
        free="topics (your choice), each a non-empty string"),
    "settle": _SETTLE,
    "outside": Section(
        "`[[outside]]` (xml plants)", "One table per joint outside the state that can fail "
        "a run: an episode whose joint leaves its bound is diverged at that step, the joint "
        "named (a fallen base, a swung-away unactuated joint). `mjfuzzy init` writes one for "
        "each joint outside the state.",
        (_k("joint", "a joint of the model that is not a state (`\"#K\"`: the model's K-th)",
            True),
         _k("range", "`[lo, hi]` (a hinge or slide): its qpos must stay inside; `\"inf\"` "
            "ends are no bound"),
         _k("min_height", "a free joint: the height of its body's frame (qpos z, m) must "
            "stay above it"),
         _k("max_tilt", "a free joint: the angle between its body's z axis and the "
            "world's (rad, e.g. `\"pi/4\"`) must stay below it"))),
    "disturbances": Section(
        "`[[disturbances]]`", "One table per disturbance: a push on a body, a force on a "
        "joint, or a disturbance of the input or of the measurement, with its time profile "
        "over a window of steps (zero outside it). A white one is seeded by the run's seed "
        "and its place in the file, so every controller of a sweep meets the same. Each "
        "run records them as its array `d` (one row per step, as x).",
        (_k("on", "`\"body:NAME\"` (a force and torque at the body's centre of mass, world "
            "frame; MuJoCo plants), `\"joint:NAME\"` (a generalized force on its dofs; MuJoCo "
            "plants), `\"input\"` (added to the command before the plant, then clipped like "
            "it; the estimator is not told) or `\"measurement\"` (added to y)", True),
         _k("shape", "`\"impulse\"`, `\"step\"` or `\"bias\"` (the amplitude held), "
            "`\"sine\"` (a sin(2 pi freq t + phase)), `\"white\"` (a times a standard "
            "normal draw per step and channel) or `\"drift\"` (a per second: a (t + Te)), "
            "t the time since `start`", True),
         _k("start", "the first step k it acts at, >= 0 (default 0)"),
         _k("steps", "how many steps it acts, >= 1 (default: an impulse 1, any other "
            "shape to the end of the run)"),
         _k("force", "a body's force `[fx, fy, fz]` (N, world frame)"),
         _k("torque", "a body's torque `[tx, ty, tz]` (N m, world frame)"),
         _k("size", "a joint's, the input's or the measurement's amplitude, one value per "
            "channel (the joint's dofs, the inputs, the states)"),
         _k("freq", "a sine's frequency (Hz, > 0)"),
         _k("phase", "a sine's phase (rad, default 0)"))),
    "linearize": Section(
        "`[linearize]`", "What an xml plant's local models leave out: MuJoCo's non-smooth "
        "terms, each `\"exclude\"` (the default) or `\"include\"`. The true plant always "
        "keeps them.",
        (_k("frictionloss", "joint friction loss (`\"include\"`: a joint at rest then looks "
            "stuck in the local models)"),
         _k("limits", "joint-range constraints"),
         _k("contacts", "contacts"))),
    "delta": Section(
        "`delta` as a schedule", "`delta = { \"0\" = 1.5, \"200\" = 0.5 }`: the gain of "
        "eq. (15) from each step on.",
        free="steps as strings (`\"0\"` is needed), each a gain 0 < delta < 2"),
}


# ---------------------------------------------------------------- sweep specs

SWEEP: dict[str, Section] = {
    "top": Section(
        "Top level", "The sweep's own keys: what every cell shares (its base) and the axes.",
        (_FORMAT,
         _k("name", "the sweep's name, recorded with the spec (default `\"sweep\"`)"),
         _k("description", "one line on what it sweeps, recorded with the spec (default "
            "empty)"),
         _k("scenario", "a named scenario (`mjfuzzy list`) or the path of a scenario file "
            "(.toml), relative to the sweep file", True),
         _k("layout", "the scenario's rule layout (default: the scenario's own)"),
         _k("plant", "`\"analytic\"` (the default), `\"mujoco\"` or a `[plant]` table for "
            "your own MJCF; a scenario file with its own MJCF takes only `\"mjcf\"` (the "
            "default there)"),
         _k("steps", "run length of every episode, >= 1 (default: the scenario's)"),
         _k("seeds", "episodes per cell, >= 1: x0 perturbed (common to all cells), noise "
            "seeded (default 1)"),
         _k("x0_spread", "each episode's x0 is perturbed uniformly by up to this in every "
            "entry, >= 0 (default 0)"),
         _k("seed", "the seed of the perturbed starts and the noise, >= 0 (default 0)"),
         _k("axes", "the swept quantities: the `[axes]` table, at least one axis", True),
         _k("design", "the grid of every combination (the default) or n random cells: the "
            "`[design]` table"),
         _k("estimates", "`\"nominal\"` or `\"true\"` (every cell starts from its own true "
            "plant's local models: an oracle start); default: the scenario's"),
         _k("controller", "the cells' controller (a `controller` axis overrides it); "
            "default: the scenario's"),
         _k("settle", "when an episode counts as settled, in every cell: `{ tol, norm, "
            "scale, hold }` (`settle`, below)"))),
    "plant": Section(
        "`[plant]` (your own MJCF)", "`plant` as a table: the scenario adapted to your own "
        "MJCF model (the keys of `--plant-spec`, and `bounds`).",
        (_k("xml", "the MJCF file, relative to the sweep file or absolute", True),
         _k("joints", "the state's joints, positions then velocities: names, or tables "
            "`{ name, offset, sign }` (`[plant] joints`, below)", True),
         _k("actuators", "the inputs' actuators, by name or (unnamed ones) `\"#K\"`", True),
         _k("dt", "Te in s (default 0.01)"),
         _k("substeps", "physics steps per control period (default: Te over the model's "
            "timestep)"),
         _k("integrator", "overrides the model's integrator: `\"euler\"`, `\"rk4\"`, "
            "`\"implicit\"` or `\"implicitfast\"`"),
         _k("masses", "the bodies the scenario's parameters change (`[plant] masses`, "
            "below)"),
         _k("bounds", "abs(x_i) beyond which an episode is diverged, one per state (default: "
            "none)"),
         _k("keyframe", "a `<key>` of the model every episode starts from (its qpos for the "
            "joints outside the state), by name or `\"#K\"`"))),
    "plant.joints": Section(
        "`[plant] joints` as tables", "A joint of `joints` given as a table instead of a "
        "name.",
        (_k("name", "the joint's name", True),
         _k("offset", "the state is `sign * (qpos - offset)` (default 0)"),
         _k("sign", "+1 or -1 (default 1)"))),
    "plant.masses": Section(
        "`[plant] masses`", "Your own MJCF's parameters: `masses = { m = \"pole\" }`.",
        free=_MASSES_FREE),
    "axes": Section(
        "`[axes]`", "The swept quantities, at least one, each `NAME = VALUES`: a list, or "
        "one of the tables below.",
        (_k("u_max", "actuator limit |u| <= u_max on every input (the controller's "
            "saturation)"),
         _k("noise", "standard deviation of additive measurement noise"),
         _k("delay", "input delay in control periods (the command reaches the plant d "
            "periods late)"),
         _k("plant_dt", "the plant's sampling period in s, while the controller keeps the "
            "scenario's Te"),
         _k("change_step", "the step k at which the scenario's parameter change takes "
            "effect"),
         _k("delta", "the adaptation gain delta (0 < delta < 2, eq. 15)"),
         _k("layout", "the rule layout (names: see `mjfuzzy list`)"),
         _k("init", "where the initial estimates come from: paper, analytic or plant"),
         _k("controller", "the controller: adaptive, fixed, oracle, lqr or "
            "python:MODULE:CLASS (episodes of one cell's other values share x0 and noise: "
            "paired)")),
        free="a physical parameter of the scenario (`m`, `M`, `l`, `g`; `m1`, `m2`, ...; "
        "its values set the true plant's, initially and in its scheduled change) or a "
        "compiled MuJoCo model field `\"ATTR:NAME\"` (`\"body_mass:pole\"`, "
        "`\"actuator_gear:slide\"`, ...), or a field of the scenario's I-th disturbance "
        "(from 0) `\"disturbances.I.FIELD\"`: `force`, `torque` or `size` as `{ scale = "
        "[...] }` of the file's vector (0, no push, is the nominal cell), one channel "
        "`\"disturbances.I.FIELD.J\"` or `start`, `steps`, `freq`, `phase` as values"),
    "axes.scale": Section(
        "An axis as `{ scale = ... }`", "A parameter, model field or disturbance vector axis "
        "whose values multiply the scenario's (or the model's) value.",
        (_k("scale", "the factors: a list or a table of the next section", True),)),
    "axes.values": Section(
        "An axis's values as a table", "Exactly one of these keys: the first two on a grid, "
        "the last two for `lhs`/`sobol` designs (integer axes are rounded down).",
        (_k("linspace", "`[lo, hi, n]`: n evenly spaced values from lo to hi (grids)"),
         _k("logspace", "`[lo, hi, n]`: n geometrically spaced values, lo > 0 (grids)"),
         _k("range", "`[lo, hi]`: a random design's bounds, uniform"),
         _k("logrange", "`[lo, hi]`: a random design's bounds, uniform in log, lo > 0"))),
    "design": Section(
        "`[design]`", "How the cells are chosen.",
        (_k("kind", "`\"grid\"` (every combination of the axes' values, the default), "
            "`\"lhs\"` (Latin hypercube) or `\"sobol\"`: n cells from `scipy.stats.qmc`"),
         _k("n", "(lhs, sobol: required) the number of cells, >= 1; a power of 2 for sobol"),
         _k("seed", "(lhs, sobol) the sampler's seed, >= 0 (default 0)"))),
    "settle": _SETTLE,
}

#: Both kinds of file: ``{"scenario": SCENARIO, "sweep": SWEEP}``.
KINDS: dict[str, dict[str, Section]] = {"scenario": SCENARIO, "sweep": SWEEP}


def section(kind: str, name: str) -> Section:
    """One section of the table.

    Parameters
    ----------
    kind : {"scenario", "sweep"}
    name : str
        The section's key in :data:`SCENARIO` or :data:`SWEEP` (``"top"``, ``"plant"``,
        ``"states"``, ...).

    Raises
    ------
    KeyError
        An unknown kind or section.
    """
    return KINDS[kind][name]


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def keys_markdown(kind: str) -> str:
    """The keys of one kind of file as Markdown: per section a heading, one line on it,
    and a table of its keys (key, required, description); a section with free keys says
    what they are.

    Parameters
    ----------
    kind : {"scenario", "sweep"}

    Returns
    -------
    str
        Markdown with ``##`` headings (the page's title is the caller's).

    Raises
    ------
    KeyError
        An unknown kind.
    """
    lines = []
    for sec in KINDS[kind].values():
        lines += [f"## {sec.title}", "", sec.about, ""]
        if sec.keys:
            lines += ["| key | required | description |", "|---|---|---|"]
            lines += [f"| `{k.name}` | {'yes' if k.required else 'no'} | {_cell(k.description)} |"
                      for k in sec.keys]
            lines.append("")
        if sec.free:
            lines += [("Other keys: " if sec.keys else "Keys: ") + sec.free + ".", ""]
    return "\n".join(lines)
