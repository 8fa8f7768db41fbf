"""The same controller configuration on two plants (analytic Euler vs MuJoCo), side by side."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..loop.simulate import simulate
from ..scenario.registry import Scenario, make_plant
from ..viz.figures import overlay

__all__ = ["compare", "difference_table", "markdown_table"]


def difference_table(a, b) -> dict:
    """Max and RMS over time of the differences between two runs, and both runs' metrics.

    Compared over the steps both runs have (a diverged run is shorter).
    """
    n = min(a.n_steps, b.n_steps)
    rows = {}
    for key in ("x", "x_hat", "u", "e", "sum_rho", "V"):
        if key not in a.arrays or key not in b.arrays:  # no monitor (lqr, a user's law)
            continue
        da, db = a.arrays[key], b.arrays[key]
        m = n + 1 if da.shape[0] == a.n_steps + 1 else n
        diff = np.asarray(da[:m] - db[:m], float)
        diff = diff.reshape(m, -1)
        finite = np.isfinite(diff)
        per = []
        for j in range(diff.shape[1]):
            col = diff[finite[:, j], j]
            per.append({"max": float(np.max(np.abs(col))) if col.size else None,
                        "rms": float(np.sqrt(np.mean(col**2))) if col.size else None})
        rows[key] = per
    ma, mb = a.metrics(), b.metrics()
    summary = {k: [ma[k], mb[k]] for k in ("outcome", "diverged_step", "settle_step",
                                            "final_norm_x", "max_abs_u", "rms_e", "max_sum_rho",
                                            "cond22_rho_fraction")}
    return {"steps_compared": n, "differences": rows, "metrics": summary}


def markdown_table(table: dict, labels=("analytic", "mujoco"), names=None) -> str:
    """The comparison as markdown: per-quantity differences, then both runs' metrics."""
    lines = [f"Differences {labels[1]} - {labels[0]} over {table['steps_compared']} steps:", "",
             "| quantity | max abs difference | RMS difference |", "|---|---|---|"]
    for key, per in table["differences"].items():
        for j, d in enumerate(per):
            label = key if len(per) == 1 else f"{key}[{j + 1}]"
            if names and key in ("x", "x_hat") and j < len(names):
                label += f" ({names[j]})"
            fmt = (lambda v: "n/a" if v is None else f"{v:.3g}")  # noqa: E731
            lines.append(f"| {label} | {fmt(d['max'])} | {fmt(d['rms'])} |")
    lines += ["", f"| metric | {labels[0]} | {labels[1]} |", "|---|---|---|"]
    missing = {"settle_step": "never", "diverged_step": "-"}  # what None means there

    def show(k, v):
        if v is None:
            return missing.get(k, "n/a")
        return f"{v:.4g}" if isinstance(v, float) else str(v)
    for k, (va, vb) in table["metrics"].items():
        lines.append(f"| {k} | {show(k, va)} | {show(k, vb)} |")
    return "\n".join(lines)


def compare(scenario: Scenario, out_dir, kinds=("analytic", "mujoco"), steps=None,
            figures: bool = True, progress=None, engine: str = "auto") -> dict:
    """Run ``scenario`` on two plant kinds; save both runs, overlay figures and the table.

    ``progress(n)`` is called with the number of steps just simulated (for a bar).

    Returns
    -------
    dict
        ``{"table", "markdown", "trajectories", "paths"}``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trajs = {}
    for kind in kinds:
        done = [0]

        def step(k, _n, done=done):
            if progress is not None:
                progress(k - done[0])
                done[0] = k
        tr = simulate(scenario, make_plant(scenario, kind), steps=steps, progress=step,
                      engine=engine)
        tr.save(out / kind)
        trajs[kind] = tr
    a, b = (trajs[k] for k in kinds)
    table = difference_table(a, b)
    md = markdown_table(table, kinds, names=a.config["plant"]["states"])
    (out / "comparison.json").write_text(json.dumps(table, indent=2))
    (out / "comparison.md").write_text(f"# {scenario.name}/{scenario.layout}: "
                                       f"{kinds[0]} vs {kinds[1]}\n\n{md}\n")
    paths = []
    if figures:
        paths.append(overlay(trajs, out / "overlay.png",
                             f"{scenario.name}/{scenario.layout}: {kinds[0]} vs {kinds[1]}"))
    return {"table": table, "markdown": md, "trajectories": trajs, "paths": paths}
