"""A margin study's files: ``margin.json`` (the record), ``episodes.npz`` (every
evaluation's per-episode numbers), ``margin.md`` (the tables) and ``margin.png``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ...viz.margin import margin_plot

__all__ = ["write_margin", "margin_markdown", "summary_lines", "brackets", "read_margin"]

RECORD, EPISODES = "margin.json", "episodes.npz"


def _g(v) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.4g}"


def _interval(br) -> str:
    if br is None:
        return "(not searched)"
    if br["last_pass"] is None:
        return f"fails at the nominal value {_g(br['first_fail'])}"
    if br["first_fail"] is None:
        return f"none in the range (passes at {_g(br['last_pass'])})"
    return f"{_g(br['first_fail'])} [{_g(br['last_pass'])} passes, {_g(br['first_fail'])} fails]"


def brackets(br, predicted, tol: float) -> bool | None:
    """Whether the search's interval ``[last_pass, first_fail]``, widened by ``tol``
    (relative), holds the ``predicted`` value (None: nothing to compare)."""
    if br is None or predicted is None or br["last_pass"] is None or br["first_fail"] is None:
        return None
    a, b = sorted((br["last_pass"], br["first_fail"]))
    return a * (1 - tol) <= predicted <= b * (1 + tol) if a > 0 else \
        a - tol * abs(b) <= predicted <= b * (1 + tol)


def margin_markdown(record: dict, title: str) -> str:
    """The study as markdown: what was searched, a breaking point per controller and
    direction, and the linear prediction beside the fixed gains and LQR."""
    unit = "a scale of its nominal value" if record["scale"] else "its own value"
    lines = [f"# Breaking points: {record['axis']} on {title}", "",
             f"`{record['axis']}` searched as {unit} over [{_g(record['range'][0])}, "
             f"{_g(record['range'][1])}], nominal {_g(record['nominal'])}. A value passes when "
             f"the settled fraction's Wilson 95% lower bound is at least {record['target']:g} "
             f"({record['episodes_per_value']} episodes per value, the same starts for every "
             f"value and controller); bracketing outwards from the nominal value, then "
             f"bisection to a relative {record['tolerance']:g}. The breaking point is the "
             "first value that fails; the interval is [last that passed, first that failed].",
             "", "| controller | settled at nominal | down: breaking point | up: breaking point "
             "| episodes |", "|---|---|---|---|---|"]
    for name, e in record["controllers"].items():
        nom = e["nominal"]
        lines.append(f"| {name} | {nom['settled']}/{nom['episodes']} | "
                     f"{_interval(e.get('down'))} | {_interval(e.get('up'))} | {e['episodes']} |")
    lin = record.get("linear") or {}
    if lin:
        lines += ["", "## The linear loop's prediction", "",
                  "rho(A(v) - B(v) K): the true plant linearized at the origin at each value v, "
                  "the law's gain K at the origin. `rho = 1` is the stability boundary; "
                  "`settle` is where the linear loop's own response from x0 (powers of A - B K) "
                  "no longer stays in the settle band over the run's last samples: the point a run "
                  "of N steps from small starts stops settling. \"in\": the search's interval "
                  "(widened by the tolerance) holds the settle prediction; \"**no**\": the "
                  "runs break for a reason the linear loop lacks (the median saturated share "
                  "at the first failing value is in margin.json), large starts, a scheduled "
                  "change, or a run short against the slowest mode.", "",
                  "| controller | rho at nominal | down: settle / rho = 1 | in | "
                  "up: settle / rho = 1 | in |", "|---|---|---|---|---|---|"]
        for name, p in lin.items():
            if not p.get("predicted"):
                lines.append(f"| {name} | not predicted: {p['why']} | | | | |")
                continue
            cells = []
            for d in ("down", "up"):
                if d not in p:
                    cells += ["-", "-"]
                    continue
                ok = brackets(record["controllers"][name].get(d), p[d]["settle"],
                              record["tolerance"])
                cells += [f"{_g(p[d]['settle'])} / {_g(p[d]['rho_one'])}",
                          "-" if ok is None else ("yes" if ok else "**no**")]
            lines.append(f"| {name} | {_g(p['rho_nominal'])} | " + " | ".join(cells) + " |")
    replays = [(name, d, e[d]["first_fail"]) for name, e in record["controllers"].items()
               for d in ("down", "up") if e.get(d) and e[d]["first_fail"] is not None]
    if replays:
        lines += ["", "## Replay an episode", "",
                  "The first failing value of each breaking point, episode 0 (any of its "
                  f"{record['episodes_per_value']} seeds, and any value the study ran, as "
                  "margin.json lists them):", "", "```bash"]
        lines += [f"mjfuzzy replay DIR --cell {record['axis']}={v!r} --controller {name} "
                  f"--seed 0 --out replay-{name}-{d}" for name, d, v in replays]
        lines += ["```"]
    prov = record["provenance"]
    lines += ["", f"Wall time {prov['wall_s']:.1f} s; mjfuzzy {prov['versions'].get('mjfuzzy')}, "
              f"MuJoCo {prov['versions'].get('mujoco')}.", ""]
    return "\n".join(lines)


def summary_lines(record: dict) -> list[str]:
    """One line per controller for the terminal."""
    out = []
    for name, e in record["controllers"].items():
        parts = [f"{d} {_interval(e[d])}" for d in ("down", "up") if d in e]
        out.append(f"{name}: " + "; ".join(parts) + f" ({e['episodes']} episodes)")
    return out


def write_margin(folder, record: dict, arrays: dict, title: str, figures: bool,
                 log: bool) -> None:
    """Write the study's files into ``folder`` (a staging folder)."""
    folder = Path(folder)
    (folder / RECORD).write_text(json.dumps(record, indent=2, default=float) + "\n")
    np.savez(folder / EPISODES, **arrays)
    (folder / "margin.md").write_text(margin_markdown(record, title))
    if figures:
        margin_plot(record, folder / "margin.png", log)


def read_margin(folder) -> tuple[dict, dict]:
    """``(record, arrays)`` of a margin folder (no pickled objects are read)."""
    folder = Path(folder)
    record = json.loads((folder / RECORD).read_text())
    with np.load(folder / EPISODES, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return record, arrays
