"""Loading MJCF models and describing how their joints and actuators form the paper's
state and input (a "plant spec"), with one-line errors for every bad input."""

from __future__ import annotations

import copy
import json
import math
import numbers
import re
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree

import mujoco
import numpy as np

from ..errors import ConfigError, ModelError, UnknownNameError, not_a_file, read_text_file
from . import mjlog  # noqa: F401 - MuJoCo's warnings go to logging, not MUJOCO_LOG.TXT

__all__ = ["object_id", "object_labels", "keyframe_qpos", "JointMap", "PlantSpec",
           "load_model", "parse_joint_maps", "parse_spec_file", "spec_from_dict",
           "LINEARIZE_DEFAULTS", "check_linearize", "linearize_flags"]


@dataclass(frozen=True)
class JointMap:
    """One joint's contribution to the state: ``sign * (qpos - offset)`` and ``sign * qvel``."""

    name: str
    offset: float = 0.0
    sign: float = 1.0

    def __post_init__(self):
        if self.sign not in (1.0, -1.0):
            raise ConfigError(f"joint {self.name!r}: sign must be +1 or -1; got {self.sign}")
        if not np.isfinite(self.offset):  # NaN reached MuJoCo as a position
            raise ConfigError(f"joint {self.name!r}: offset must be a finite number; got "
                              f"{self.offset}")


#: The longest Te (s) a plant spec may have: :data:`mjfuzzy.scenario.validate.MAX_DT`, which
#: checks the same ``dt`` of a scenario file and ``--te`` (the plants cannot import the loop;
#: ``tests/test_hostile_files.py`` holds the two equal).
MAX_TE = 1.0


@dataclass(frozen=True)
class PlantSpec:
    """How an MJCF model becomes a sampled plant of the paper's form.

    The state is ``[positions of joints..., velocities of joints...]`` (each joint must have
    one degree of freedom: hinge or slide); the input u drives ``actuators`` (ctrl units,
    so a model's gear and ctrlrange apply). Joints not listed evolve freely.

    Parameters
    ----------
    xml : str or Path
        MJCF file.
    joints : tuple of JointMap
    actuators : tuple of str
    dt : float
        Sampling period Te (s).
    substeps : int, optional
        Physics steps per Te; the model's timestep becomes Te / substeps. Default: Te
        divided by the model's own timestep, which must then be an integer.
    integrator : str, optional
        Override the model's integrator ("Euler", "RK4", "implicit", "implicitfast").
    masses : dict
        Paper parameter name -> body name, so that scheduled mass changes (e.g. ``m``)
        act on that body (its inertia scales with the mass).
    linearize : dict
        Which non-smooth terms the local models (eq. 6) leave out: ``{"frictionloss",
        "limits", "contacts"}`` -> ``"exclude"`` or ``"include"``; missing keys take
        :data:`LINEARIZE_DEFAULTS` (all excluded). The true plant always keeps them.
    outside : tuple of OutsideBound
        Joints outside the state that can fail a run (:mod:`mjfuzzy.plants.outside`).
    keyframe : str, optional
        A ``<key>`` of the model (its name, or ``#K``): every episode starts from its qpos
        for the joints outside the state (the state's come from x and their offsets),
        with velocities 0; None: the model's ``qpos0``.
    """

    xml: str | Path
    joints: tuple[JointMap, ...]
    actuators: tuple[str, ...]
    dt: float = 0.01
    substeps: int | None = None
    integrator: str | None = None
    masses: dict = field(default_factory=dict)
    linearize: dict = field(default_factory=dict)
    outside: tuple = ()
    keyframe: str | None = None

    def __post_init__(self):
        if not self.joints:
            raise ConfigError("a plant spec needs at least one joint for the state")
        if not self.actuators:
            raise ConfigError("a plant spec needs at least one actuator for the input")
        for what, names in (("joint", [j.name for j in self.joints]),
                            ("actuator", list(self.actuators))):
            repeated = sorted({n for n in names if names.count(n) > 1})
            if repeated:
                raise ConfigError(f"{what}s may appear once each in a plant spec; "
                                  f"repeated: {repeated}")
        bodies = list(self.masses.values())
        shared = sorted({b for b in bodies if bodies.count(b) > 1})
        if shared:
            raise ConfigError(f"masses map several parameters to the same body {shared}; "
                              "give each parameter its own body")
        dt = self.dt
        if isinstance(dt, bool) or not isinstance(dt, numbers.Real) \
                or not (0 < dt <= MAX_TE):  # (NaN fails the comparison)
            raise ConfigError(f"dt must be a finite number in (0, {MAX_TE:g}] s; got {dt!r}")
        s = self.substeps
        if s is not None and (isinstance(s, bool) or not isinstance(s, numbers.Real)
                              or not math.isfinite(s) or s != int(s) or s < 1):
            raise ConfigError(f"substeps must be a whole number >= 1; got {s!r}")
        check_linearize(self.linearize)

    def linearize_options(self) -> dict:
        """:data:`LINEARIZE_DEFAULTS` with this spec's choices."""
        return {**LINEARIZE_DEFAULTS, **self.linearize}

    def describe(self) -> dict:
        """JSON-ready description."""
        return {"xml": str(self.xml), "joints": [j.__dict__ for j in self.joints],
                "actuators": list(self.actuators), "dt": self.dt, "substeps": self.substeps,
                "integrator": self.integrator, "masses": dict(self.masses),
                "linearize": self.linearize_options(),
                **({"outside": [b.describe() for b in self.outside]} if self.outside else {}),
                **({"keyframe": self.keyframe} if self.keyframe is not None else {})}


#: The non-smooth terms of MuJoCo's dynamics that the local models leave out by default
#: (``"exclude"``): they are constraints, so finite differences of a Te step at rest see
#: a stuck joint (frictionloss) or a one-sided force (a joint limit, a contact), not the
#: smooth dynamics the T-S model describes. ``"include"`` linearizes the model as it is.
LINEARIZE_DEFAULTS = {"frictionloss": "exclude", "limits": "exclude", "contacts": "exclude"}

#: The ``mjtDisableBit`` that leaves each term out.
LINEARIZE_FLAGS = {"frictionloss": mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS,
                   "limits": mujoco.mjtDisableBit.mjDSBL_LIMIT,
                   "contacts": mujoco.mjtDisableBit.mjDSBL_CONTACT}


def check_linearize(table, where: str = "[linearize]") -> dict:
    """``table`` checked: known keys, each ``"exclude"`` or ``"include"``."""
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table like {{ frictionloss = \"exclude\" }}; "
                          f"got {table!r}")
    unknown = sorted(set(table) - set(LINEARIZE_DEFAULTS))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; known: "
                          f"{sorted(LINEARIZE_DEFAULTS)}")
    for k, v in table.items():
        if v not in ("exclude", "include"):
            raise ConfigError(f"{where} {k} must be 'exclude' (left out of the local models, "
                              f"the default) or 'include'; got {v!r}")
    return dict(table)


def linearize_flags(options: dict) -> int:
    """The ``opt.disableflags`` bits that leave out the excluded terms."""
    return sum(int(LINEARIZE_FLAGS[k]) for k, v in options.items() if v == "exclude")


INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4,
               "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
               "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}


def load_model(xml) -> mujoco.MjModel:
    """Compile an MJCF file, turning MuJoCo's failures into :class:`ModelError`.

    The message keeps MuJoCo's own text (with file and line for malformed XML) on one
    line.
    """
    path = Path(xml)
    if path.is_dir():
        found = sorted(p.name for p in path.glob("*.xml"))[:5]
        raise ModelError(f"{path} is a folder; give the path of an .xml model"
                         + (f" in it (e.g. {found})" if found else ""))
    kind = not_a_file(path.stat().st_mode) if path.exists() else None
    if kind:  # MuJoCo would block on a FIFO's open
        raise ModelError(f"MJCF file {path} is {kind}, not a file; give the path of an .xml "
                         "model")
    if not path.is_file():
        raise ModelError(f"MJCF file not found: {path} (give the path of an .xml model)")
    if _is_binary_model(path):
        raise ModelError(f"{path} is a compiled binary MuJoCo model (.mjb), not MJCF: mjfuzzy "
                         "needs the model's XML source (the .xml it was compiled from; "
                         "mujoco.mj_saveLastXML writes one from a loaded model)")
    st = path.stat()
    key = (str(path.resolve()), st.st_ino, st.st_size, st.st_mtime_ns)
    if key not in _COMPILED:
        check_xml_numbers(path)
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:
            msg = " ".join(str(exc).split())
            raise ModelError(f"MuJoCo could not compile {path}: {msg}") from None
        check_finite_bodies(model, path)
        while len(_COMPILED) >= _COMPILED_KEPT:
            _COMPILED.pop(next(iter(_COMPILED)))
        _COMPILED[key] = model
    return copy.deepcopy(_COMPILED[key])  # callers change theirs (masses, integrator)


#: Compiled models by (path, inode, size, mtime): ``init`` builds a model's plant about ten
#: times, and a 1500-body model takes 1.4 s to compile where a copy takes 10 ms. Each
#: caller gets its own deep copy.
_COMPILED: dict = {}
_COMPILED_KEPT = 4


#: An attribute value with a NaN or infinity in it, or a negative mass or density: the
#: cheap test on the text before the XML is parsed to name the element.
_SUSPECT = re.compile(r'(?i)=\s*["\'][^"\']*\b(nan|inf|infinity)\b'
                      r'|\b(mass|density)\s*=\s*["\']\s*-')


def check_xml_numbers(path) -> None:
    """Refuse an MJCF whose attributes hold NaN (MuJoCo reads ``mass="nan"`` as not
    given and substitutes a default from the density, warning only), or whose masses
    or densities are infinite or negative, naming the body and the element.

    Only the file itself is read (not the files it includes, which MuJoCo checks as it
    compiles them).

    Raises
    ------
    ModelError
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return  # MuJoCo's own open reports it
    if not _SUSPECT.search(text):
        return
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError:
        return  # malformed: MuJoCo's message names the line
    parents = {child: parent for parent in root.iter() for child in parent}
    for el in root.iter():
        for key, value in el.attrib.items():
            words = value.lower().replace(",", " ").split()
            bad = any(w.lstrip("+-") in ("nan", "inf", "infinity") for w in words)
            if key in ("mass", "density"):
                try:
                    bad = bad or any(float(w) < 0 for w in words)
                except ValueError:
                    pass
            elif not any(w.lstrip("+-") == "nan" for w in words):
                bad = False  # an infinity elsewhere (a range) may be meant
            if bad:
                raise ModelError(f"{path}: {_where(el, parents)} has {key}=\"{value}\": "
                                 + ("masses and densities must be finite numbers >= 0"
                                    if key in ("mass", "density") else
                                    "MuJoCo reads NaN as not given and puts a default in "
                                    "its place") + "; give a number")


def _where(el, parents) -> str:
    """``body 'pole', its geom 'rod'``: an element and the body that holds it."""
    def label(e):
        name = e.get("name")
        return f"{e.tag} {name!r}" if name else f"unnamed {e.tag}"

    body = el if el.tag == "body" else None
    up = parents.get(el)
    while body is None and up is not None:
        if up.tag in ("body", "worldbody"):
            body = up
        up = parents.get(up)
    if body is None or body is el:
        return label(el)
    return f"{label(body)} (its {label(el)})"


#: The first four bytes of a binary model (``mj_saveModel``): the int 54321, little-endian.
_MJB_MAGIC = (54321).to_bytes(4, "little")


def _is_binary_model(path: Path) -> bool:
    """Whether ``path`` holds a compiled model (``.mjb``) rather than XML text: its
    suffix, its magic number, or a NUL byte in its first KB."""
    if path.suffix.lower() == ".mjb":
        return True
    try:
        with open(path, "rb") as f:
            head = f.read(1024)
    except OSError:
        return False  # MuJoCo's own open reports it
    return head.startswith(_MJB_MAGIC) or b"\0" in head


def check_finite_bodies(model, path) -> None:
    """Refuse a model whose bodies' masses or inertias MuJoCo compiled to NaN or infinity
    (``mass="nan"`` compiles; every step would then be NaN), naming the first such body.

    Raises
    ------
    ModelError
    """
    bad = ~(np.isfinite(model.body_mass) & np.isfinite(model.body_inertia).all(axis=1)
            & np.isfinite(model.body_ipos).all(axis=1))
    if not bad.any():
        return
    ids = np.flatnonzero(bad)
    b = int(ids[0])
    name = model.body(b).name or f"#{b} (unnamed)"
    more = f" (and {len(ids) - 1} more bod{'y' if len(ids) == 2 else 'ies'})" \
        if len(ids) > 1 else ""
    raise ModelError(f"{path}: body {name!r} has mass {model.body_mass[b]:g} and inertia "
                     f"{np.round(model.body_inertia[b], 6).tolist()}{more}: masses and "
                     "inertias must be finite numbers; fix the mass= (or inertial) of its "
                     "geoms in the XML")


def some_names(names, limit: int = 20) -> str:
    """A list of names for a message, cut to ``limit`` (a 20k-body model must not make a
    189 KB line): ``['a', 'b', ... and 19980 more]``."""
    names = list(names)
    if len(names) <= limit:
        return str(names)
    return str(names[:limit])[:-1] + f", ... and {len(names) - limit} more]"


#: ``(object type, its count on MjModel, the word for it)`` by kind.
_OBJECTS = {"joint": (mujoco.mjtObj.mjOBJ_JOINT, "njnt", "joints"),
            "body": (mujoco.mjtObj.mjOBJ_BODY, "nbody", "bodies"),
            "actuator": (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu", "actuators"),
            "geom": (mujoco.mjtObj.mjOBJ_GEOM, "ngeom", "geoms"),
            "site": (mujoco.mjtObj.mjOBJ_SITE, "nsite", "sites"),
            "tendon": (mujoco.mjtObj.mjOBJ_TENDON, "ntendon", "tendons"),
            "sensor": (mujoco.mjtObj.mjOBJ_SENSOR, "nsensor", "sensors"),
            "keyframe": (mujoco.mjtObj.mjOBJ_KEY, "nkey", "keyframes")}


def object_labels(model, kind: str) -> list[str]:
    """Every ``kind`` (joint, body, actuator, geom, site, tendon) of ``model`` as files name
    it: its name, or ``#K`` (its index from 0) where it has none."""
    obj, count, _ = _OBJECTS[kind]
    return [mujoco.mj_id2name(model, obj, i) or f"#{i}" for i in range(getattr(model, count))]


def object_id(model, kind: str, name: str) -> int:
    """The id of the ``kind`` named ``name``, or given as ``#K`` (the K-th, from 0: what
    ``mjfuzzy init`` writes for an unnamed one).

    Raises
    ------
    UnknownNameError
        No such object (the message lists the model's, unnamed ones as ``#K``).
    """
    obj, count, plural = _OBJECTS[kind]
    n = getattr(model, count)
    if name.startswith("#") and name[1:].isdigit():
        if int(name[1:]) < n:
            return int(name[1:])
        raise UnknownNameError(f"no {kind} {name} in the model: it has {n} (#0 to #{n - 1})")
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        raise UnknownNameError(f"no {kind} named {name!r} in the model; {plural}: "
                               f"{some_names(object_labels(model, kind))} (unnamed ones by "
                               "index, #K)")
    return int(i)


def keyframe_qpos(model, name: str | None) -> np.ndarray | None:
    """The qpos of ``model``'s keyframe ``name`` (a name or ``#K``; None: None). The model
    is not changed: its ``qpos0`` is also what joint equalities and the compiled lengths
    (tendons, actuators) are measured from, so a plant writes the key's pose after each
    reset instead (:meth:`~mjfuzzy.plants.mujoco_plant.MujocoPlant.reset_data`)."""
    if name is None:
        return None
    return np.array(model.key_qpos[object_id(model, "keyframe", name)], float)


def joint_indices(model, joints) -> tuple[np.ndarray, np.ndarray]:
    """qpos and qvel addresses of single-dof joints, with clear errors for bad names."""
    qadr, vadr = [], []
    for j in joints:
        jid = object_id(model, "joint", j.name)
        if int(model.jnt_type[jid]) not in (int(mujoco.mjtJoint.mjJNT_HINGE),
                                            int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise ConfigError(f"joint {j.name!r} must be a hinge or slide (one degree of "
                              "freedom) to be a state variable")
        qadr.append(model.jnt_qposadr[jid])
        vadr.append(model.jnt_dofadr[jid])
    return np.asarray(qadr), np.asarray(vadr)


def actuator_indices(model, names) -> np.ndarray:
    """Actuator ids, with clear errors for bad names. ``#K`` is the K-th actuator (from
    0), for models whose actuators have no names."""
    ids = []
    for name in names:
        if name.startswith("#") and not name[1:].isdigit():
            raise ConfigError(f"an actuator by index is #K (e.g. #0); got {name!r}")
        ids.append(object_id(model, "actuator", name))
    if len(set(ids)) != len(ids):
        raise ConfigError(f"the actuators {list(names)} name one actuator twice")
    return np.asarray(ids)


def body_index(model, name) -> int:
    """Body id (a name, or ``#K``), with a clear error for a bad name."""
    return object_id(model, "body", name)


def parse_joint_maps(text: str) -> tuple[JointMap, ...]:
    """``"hinge_1"``, ``"hinge_1:3.14159:-1,slider"`` -> JointMaps (name[:offset[:sign]])."""
    out = []
    for item in (t for t in text.split(",") if t.strip()):
        parts = item.strip().split(":")
        try:
            offset = float(parts[1]) if len(parts) > 1 and parts[1] else 0.0
            sign = float(parts[2]) if len(parts) > 2 else 1.0
        except ValueError:
            raise ConfigError(f"joint map must be NAME[:OFFSET[:SIGN]]; got {item!r}") from None
        if len(parts) > 3:
            raise ConfigError(f"joint map must be NAME[:OFFSET[:SIGN]]; got {item!r}")
        out.append(JointMap(parts[0], offset, sign))
    if not out:
        raise ConfigError("give at least one joint (NAME[:OFFSET[:SIGN]], comma-separated)")
    return tuple(out)


def parse_spec_file(path) -> PlantSpec:
    """Read a plant spec from JSON: ``{"xml", "joints": [{"name", "offset", "sign"}] or
    ["name", ...], "actuators": [...], "dt", "substeps", "integrator", "masses"}``.
    A relative ``xml`` is taken relative to the spec file."""
    p = Path(path)
    text = read_text_file(p, "plant spec file")
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"plant spec {p} is not valid JSON: {exc}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"plant spec {p} must be a JSON object; got {type(raw).__name__}")
    return spec_from_dict(raw, p.parent, f"plant spec {p}")


#: The keys of a plant spec (JSON file or TOML table).
SPEC_KEYS = ("xml", "joints", "actuators", "dt", "substeps", "integrator", "masses",
             "linearize", "keyframe")


def spec_from_dict(raw: dict, folder, where: str = "the plant spec",
                   extra: tuple = ()) -> PlantSpec:
    """A :class:`PlantSpec` from a table (JSON or TOML): ``xml`` (relative to ``folder``),
    ``joints``, ``actuators`` and optionally ``dt``, ``substeps``, ``integrator``,
    ``masses``, ``linearize``, ``keyframe``."""
    unknown = sorted(set(raw) - set(SPEC_KEYS) - set(extra))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; known: "
                          f"{sorted(SPEC_KEYS + tuple(extra))}")
    for key in ("joints", "actuators"):
        if key in raw and not isinstance(raw[key], list):
            raise ConfigError(f"{where}: {key} must be a list of names (e.g. [\"hinge\"]); "
                              f"got {raw[key]!r}")
    if "masses" in raw and not (isinstance(raw["masses"], dict) and all(
            isinstance(v, str) for v in raw["masses"].values())):
        raise ConfigError(f"{where}: masses must map parameter names to bodies (e.g. "
                          f"{{\"m\": \"pole\"}}); got {raw['masses']!r}")
    for key in ("joints", "actuators"):  # names (a joint may also be {name, offset, sign})
        for item in raw.get(key, []):
            name = item.get("name") if key == "joints" and isinstance(item, dict) else item
            if not isinstance(name, str):
                form = "a name, or { name, offset, sign }" if key == "joints" else "a name"
                raise ConfigError(f"{where}: each of {key} must be {form}; got {item!r}")
    if "keyframe" in raw and not isinstance(raw["keyframe"], str):
        raise ConfigError(f"{where}: keyframe must be a <key>'s name (or #K); got "
                          f"{raw['keyframe']!r}")
    if "integrator" in raw and not isinstance(raw["integrator"], str):
        raise ConfigError(f"{where}: integrator must be a name (e.g. \"rk4\"); got "
                          f"{raw['integrator']!r}")
    try:
        xml = Path(raw["xml"])
        joints = tuple(JointMap(j) if isinstance(j, str) else JointMap(**j) for j in raw["joints"])
        return PlantSpec(xml if xml.is_absolute() else Path(folder) / xml, joints,
                         tuple(raw["actuators"]), float(raw.get("dt", 0.01)),
                         raw.get("substeps"), raw.get("integrator"), dict(raw.get("masses", {})),
                         check_linearize(raw.get("linearize", {}), f"{where} linearize"),
                         keyframe=raw.get("keyframe"))
    except ConfigError as exc:  # a value PlantSpec refused: say which
        raise ConfigError(f"{where}: {exc}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{where} needs 'xml', 'joints' and 'actuators' ({exc})") from None
