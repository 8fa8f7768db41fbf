"""Real robots through scenario files: the shipped 4-state and underactuated scenarios and
dm_control's suite models, each with the actuator limits its model declares
(``mjfuzzy robots``; the documentation quotes ``docs/robots.md``, which ``--update-docs``
rewrites and a test regenerates)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..loop.results import when
from ..loop.simulate import simulate
from ..plants.assets import model_path
from ..plants.mjcf import JointMap, PlantSpec
from ..scenario.byo import adapt_scenario, mjcf_plant
from ..scenario.reader import resolve_xml
from ..scenario.registry import get_scenario, make_plant
from .numerics import path_phrase
from .pages import provenance

__all__ = ["ROBOT_RUNS", "RobotRun", "robot_runs", "robots_markdown"]


@dataclass(frozen=True)
class RobotRun:
    """One row: a scenario, optionally with changes, and what the row shows."""

    scenario: str
    changes: tuple = ()  # (field, value) pairs for Scenario.replace
    note: str = ""
    #: your own MJCF (the paper's scenario on a foreign model): ``xml`` (a path or
    #: ``PACKAGE:PATH``) or ``bundled`` (a model of ``models/``), joints, actuators, masses
    plant: dict | None = None
    offsets: tuple = ()  # (joint, offset) pairs replacing the file's


def _suite(name: str) -> str:
    import dm_control  # deferred: dm_control: ~1 s to import, only for its bundled models

    return str(Path(dm_control.__file__).parent / "suite" / name)


#: The rows of the study, in order.
ROBOT_RUNS = (
    RobotRun("cartpole4", note="the cart in the state: it stays off the ±1 m stops"),
    RobotRun("pendulum", note="the paper's 2-state law on the same railed model: the cart "
             "runs into its stop", plant={"bundled": "cartpole_rail",
                                          "joints": ("pole_hinge",),
                                          "actuators": ("cart_force",),
                                          "masses": {"m": "pole", "M": "cart"}}),
    RobotRun("acrobot", note="underactuated (elbow only), 0.01 rad from upright"),
    RobotRun("acrobot", (("x0", (0.02, 0.0, 0.0, 0.0)),), "from 0.02 rad: beyond what "
             "±40 N m and these poles hold"),
    RobotRun("acrobot", (("delta", 1e-9),), "adaptation off (delta = 1e-9): the initial "
             "gains do not survive the masses' x1.5 at k = 30"),
    RobotRun("acrobot", (("delta", 1e-9), ("schedule", {})), "adaptation off and no mass "
             "change"),
    RobotRun("dmc_cartpole", note="dm_control's cart-pole, cart in the state"),
    RobotRun("pendulum", note="the paper's 2-state law on dm_control's cart-pole (masses as "
             "ratios): the pole settles, the cart is not controlled",
             plant={"xml": "dm_control:suite/cartpole.xml", "joints": ("hinge_1",),
                    "actuators": ("slide",), "masses": {"m": "pole_1", "M": "cart"}}),
    RobotRun("dmc_pendulum", note="dm_control's pendulum, 0.1 rad from upright"),
    RobotRun("dmc_acrobot", note="dm_control's acrobot (elbow only)"),
    RobotRun("dmc_reacher", note="dm_control's reacher: 2 inputs, horizontal plane"),
    RobotRun("gym_inverted_pendulum", note="Gymnasium's inverted pendulum, upright taken "
             "where the model draws its pole (offset -atan(0.001/0.6))"),
    RobotRun("gym_inverted_pendulum", (("steps", 1000),), "the same with offset 0: x = 0 is "
             "no equilibrium, the loop cycles around it and the estimator diverges",
             offsets=(("hinge", 0.0),)),
    RobotRun("gym_double_pendulum", note="Gymnasium's inverted double pendulum: 6 states, "
             "1 input"),
)


def _build(run: RobotRun):
    sc = get_scenario(run.scenario)
    if run.changes:
        sc = sc.replace(**dict(run.changes))
    if run.offsets:


        new = dict(run.offsets)
        joints = tuple(JointMap(j.name, new.get(j.name, j.offset), j.sign)
                       for j in sc.plant_spec.joints)
        sc = dataclasses.replace(sc, plant_spec=dataclasses.replace(sc.plant_spec,
                                                                    joints=joints))
    if run.plant is None:
        return sc, make_plant(sc, "mjcf")

    xml = (model_path(run.plant["bundled"]) if "bundled" in run.plant  # checkout or wheel
           else resolve_xml(run.plant["xml"], Path.cwd()))
    spec = PlantSpec(xml,
                     tuple(JointMap(j) for j in run.plant["joints"]), run.plant["actuators"],
                     sc.dt, masses=dict(run.plant["masses"]))
    plant = mjcf_plant(spec)
    return adapt_scenario(sc, plant), plant


def robot_runs(progress=None) -> list:
    """``[(RobotRun, Scenario, plant, Trajectory)]`` for :data:`ROBOT_RUNS`."""
    out = []
    for run in ROBOT_RUNS:
        sc, plant = _build(run)
        out.append((run, sc, plant, simulate(sc, plant)))
        if progress:
            progress()
    return out


def _mapping(plant) -> str:
    spec = plant.spec
    joints = ", ".join(j.name for j in spec.joints)
    return f"{joints} → {', '.join(spec.actuators)}"


def _range(plant) -> str:
    lo, hi = plant.input_limits()
    return ", ".join(f"[{a:g}, {b:g}]" for a, b in zip(lo, hi, strict=True))


def robots_markdown(rows) -> str:
    """The study as markdown, every number from ``rows``."""
    out = ["# Real robots through scenario files", "",
           f"Generated by `mjfuzzy robots` (mjfuzzy/studies/robots.py) on {path_phrase('robots')}"
           ". Every row runs on MuJoCo with the actuator limits the model "
           "itself declares (its ctrlrange) and no limit set by hand; the estimator learns "
           "from the applied input. The scenario files are in `scenarios/`. Integers and "
           "verdicts are exact; a decimal may move by one unit of its last digit on another "
           "machine.", "", provenance(), "",
           "Mapping: the joints whose positions and velocities form the state → the "
           "actuators that form the input (`#K`: the model's K-th actuator, found from the "
           "joint it drives). Status: settled, bounded (finished without settling), diverged, "
           "or limit (a MuJoCo joint reached its range).", "",
           "| scenario | model | n, m | mapping | status | settle step | max abs(u applied) | "
           "ctrlrange | note |", "|---|---|---|---|---|---|---|---|---|"]
    for run, _sc, plant, tr in rows:
        m = tr.metrics()
        u = np.abs(tr.arrays["u_applied"]).max(axis=0)
        settle = m["settle_step"] if m["status"] == "settled" else "–"
        if m["status"] == "diverged":
            settle = f"– (diverged at k = {m['diverged_step']})"
        label = run.scenario + "".join(
            f", {k} = {v if k != 'x0' else v[0]}" if k != "schedule" else ", no schedule"
            for k, v in run.changes) + "".join(f", {j} offset {v:g}" for j, v in run.offsets)
        out.append(f"| {label} | {Path(plant.spec.xml).name} | {plant.n_states}, "
                   f"{plant.n_inputs} | {_mapping(plant)} | {m['status']} | {settle} | "
                   f"{', '.join(f'{v:.3g}' for v in u)} | {_range(plant)} | {run.note} |")
    extra = ["", "The cart-poles' carts (state x, the first) against their rails:", ""]
    for run, sc, plant, tr in rows:
        if sc.state_names[:1] == ("x",):
            rail = plant.model.jnt_range[plant.model.joint(plant.spec.joints[0].name).id]
            x = tr.arrays["x"][:, 0]
            extra.append(f"- {run.scenario}: the cart between {x.min():.3g} and {x.max():.3g} m "
                         f"on a rail of [{rail[0]:g}, {rail[1]:g}] m; it "
                         f"{when(tr.metrics())}")
    return "\n".join(out + extra) + "\n"
