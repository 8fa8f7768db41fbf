"""``mjfuzzy init`` -> ``check`` -> ``run`` on models the project does not ship, unedited.

Prints one markdown row per model: the lines edited by hand (0: the file is run as
written), check's verdict, the run's status and settle step, and the largest applied
input against the actuators' ctrlrange. Run: ``python benchmarks/onboarding.py``
(about two minutes on 2 cores).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from mjfuzzy.errors import MjfuzzyError
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.onboard.init_file import scenario_text
from mjfuzzy.onboard.preflight import preflight
from mjfuzzy.scenario.nominal import with_nominal
from mjfuzzy.scenario.reader import load_scenario_file, resolve_xml
from mjfuzzy.scenario.registry import make_plant

ROBOTS = Path(__file__).resolve().parent.parent / "tests" / "robots"
MODELS = ["dm_control:suite/cartpole.xml", "dm_control:suite/acrobot.xml",
          "dm_control:suite/reacher.xml", "dm_control:suite/point_mass.xml",
          "dm_control:suite/finger.xml", "dm_control:suite/manipulator.xml",
          "dm_control:suite/ball_in_cup.xml", "dm_control:third_party/kinova/jaco_arm.xml",
          "gymnasium:envs/mujoco/assets/reacher.xml", "gymnasium:envs/mujoco/assets/pusher.xml",
          "gymnasium:envs/mujoco/assets/inverted_pendulum.xml",
          "gymnasium:envs/mujoco/assets/inverted_double_pendulum.xml",
          # issue 34's kinds: unnamed actuators, filtered actuators with tendon couplings,
          # a driven chain (dm_control's lqr, generated below)
          "gymnasium:envs/mujoco/assets/swimmer.xml", "dm_control:suite/quadruped.xml",
          "lqr:2_1",
          *(str(ROBOTS / f"{n}.xml") for n in ("arm2_friction", "arm2_gravity", "arm2_servo",
                                               "arm2_servo_gear", "slide_two_motors",
                                               "twin_fingers", "four_bar", "unnamed_pole"))]


def _lqr_model(folder: Path) -> Path:
    """dm_control's suite ``lqr_2_1`` model, written out as its task generates it."""
    from dm_control.suite import lqr

    xml, assets = lqr.get_model_and_assets(2, 1, np.random.RandomState(0))
    (folder / "lqr.xml").write_bytes(xml if isinstance(xml, bytes) else xml.encode())
    for name, data in assets.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(data)
    return folder / "lqr.xml"


def row(model: str, folder: Path) -> str:
    xml = _lqr_model(folder) if model == "lqr:2_1" else resolve_xml(model, folder)
    if model == "lqr:2_1":
        model = "dm_control suite lqr_2_1 (generated)"
    model = model.replace(str(ROBOTS.parent.parent) + "/", "")  # shown from the checkout
    path = folder / f"{xml.stem}-{abs(hash(model)) % 10**6}.toml"
    try:
        path.write_text(scenario_text(xml, path), encoding="utf-8")
    except MjfuzzyError as exc:
        return f"| {model} | - | init refuses: {str(exc)[:90]}... | - | - | - |"
    try:
        sc = load_scenario_file(path)
        plant = make_plant(sc, "mjcf")
        sc = with_nominal(sc, plant)
        findings = preflight(sc, plant)
    except MjfuzzyError as exc:
        return f"| {model} | 0 | error: {str(exc)[:90]}... | - | - | - |"
    errors = [f for f in findings if f.level == "error"]
    warnings = [f for f in findings if f.level == "warning"]
    verdict = (f"{len(errors)} error(s)" if errors else "ok") + \
        (f", {len(warnings)} warning(s)" if warnings else "")
    try:
        tr = simulate(sc, plant, monitor="off")
    except MjfuzzyError as exc:
        return f"| {model} | 0 | {verdict} | run refuses: {str(exc)[:80]} | - | - |"
    m = tr.metrics()
    lo, hi = plant.input_limits()
    u = np.abs(tr.arrays["u_applied"]).max(axis=0)
    reach = np.maximum(np.abs(lo), np.abs(hi))
    used = ", ".join(f"{a:.3g}/{r:g}" for a, r in zip(u, reach, strict=True))
    settle = "-" if m["settle_step"] is None else m["settle_step"]
    return f"| {model} | 0 | {verdict} | {m['status']} | {settle} | {used} |"


def main() -> int:
    print("| model | lines edited | check | status | settle step | max abs(u_applied) / "
          "ctrlrange |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for model in MODELS:
            print(row(model, Path(tmp)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
