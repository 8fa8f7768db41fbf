"""``mjfuzzy init`` -> ``check`` -> the four controllers on third-party robots the project does
not ship, with the failures the harness counts: the bounds ``init`` wrote, the poles it
chose and their first command against the input limits, each controller's status, and
what ``check`` says.

Run: ``python benchmarks/failures.py`` (about a minute on 2 cores). To compare with an
earlier version, run the same script with that version first on ``PYTHONPATH`` (the
columns that version cannot fill show ``-``).
"""

from __future__ import annotations

import re
import sys
import tempfile
from pathlib import Path

from mjfuzzy import __version__
from mjfuzzy.errors import MjfuzzyError
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.onboard.init_file import scenario_text
from mjfuzzy.onboard.preflight import preflight
from mjfuzzy.scenario.nominal import with_nominal
from mjfuzzy.scenario.reader import load_scenario_file, resolve_xml
from mjfuzzy.scenario.registry import make_plant

#: (model, what it shows)
MODELS = [("dm_control:suite/acrobot.xml", "unactuated unlimited shoulder"),
          ("gymnasium:envs/mujoco/assets/hopper.xml", "planar base (root slides and hinge)"),
          ("dm_control:suite/cheetah.xml", "planar base, 6 actuators"),
          ("gymnasium:envs/mujoco/assets/walker2d.xml", "planar base, 6 actuators"),
          ("gymnasium:envs/mujoco/assets/inverted_double_pendulum.xml",
           "tight input limits (ctrlrange 1 at gear 500)")]
CONTROLLERS = ("adaptive", "fixed", "oracle", "lqr")


def _bounds(text: str) -> str:
    states = re.findall(r'^joint = "([^"]+)".*\n(?:(?!\[).*\n)*?bound = ([^ \n]+)', text, re.M)
    outside = re.findall(r'^\[\[outside\]\].*\njoint = "([^"]+)"\n((?:[a-z_]+ = .*\n)+)', text,
                         re.M)
    parts = [f"{j} {b}" for j, b in states]
    parts += [f"{j}: " + ", ".join(v.strip() for v in body.strip().splitlines())
              for j, body in outside]
    return "; ".join(parts) or "none"


def _poles(text: str) -> str:
    m = re.search(r"^# Poles: (.*)\.$", text, re.M)
    if m:
        return m.group(1)
    m = re.search(r"from ([0-9.]+) Hz", text)
    return f"{m.group(1)} Hz" if m else "-"


def row(model: str, note: str, folder: Path) -> str:
    xml = resolve_xml(model, folder)
    path = folder / f"{xml.stem}.toml"
    try:
        text = scenario_text(xml, path)
    except MjfuzzyError as exc:
        return f"| {model} | {note} | init refuses: {str(exc)[:80]} | - | - | - |"
    path.write_text(text, encoding="utf-8")
    sc = load_scenario_file(path)
    plant = make_plant(sc, "mjcf")
    sc = with_nominal(sc, plant)
    found = preflight(sc, plant)
    said = "; ".join(f"{f.level} {f.topic}" for f in found if f.level != "note") or "ok"
    statuses = []
    for c in CONTROLLERS:
        try:
            tr = simulate(sc.replace(controller=c), make_plant(sc, "mjcf"), monitor="off")
        except MjfuzzyError as exc:
            statuses.append(f"{c}: refused ({str(exc)[:40]})")
            continue
        m = tr.metrics()
        what = m["status"] + (f" k={m['settle_step']}" if m["settle_step"] is not None else "")
        if m["status"] == "diverged":
            what += f" k={m['diverged_step']}"
            why = m.get("outside_state")
            if why:
                what += f" ({why.replace('outside the state: ', '')})"
        statuses.append(f"{c}: {what}")
    return (f"| {model.split(':')[-1].split('/')[-1]} | {note} | {_bounds(text)} | "
            f"{_poles(text)} | {'; '.join(statuses)} | {said} |")


def main() -> int:
    print(f"mjfuzzy {__version__}")
    print("| model | shows | bounds init wrote | poles (first command / limit) | status per "
          "controller | check says |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for model, note in MODELS:
            print(row(model, note, Path(tmp)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
