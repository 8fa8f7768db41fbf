"""``mjfuzzy reproduce``: both paper examples on every plant kind, figures and a report."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..loop.scenarios import PLANT_KINDS, get_scenario, make_plant
from ..loop.simulate import simulate
from ..viz.figures import overlay, paper_figures
from .compare import difference_table, markdown_table
from .report import write_report

__all__ = ["reproduce", "RUNS"]

#: (scenario, layout) pairs reproduced.
RUNS = (("pendulum", "paper"), ("arm", "pairs"), ("arm", "grid"))
#: Perturbed starts per arm run (the arm's loop is very sensitive to its initial state).
ENSEMBLE = 10


def perturbed_outcomes(sc, kind, n=ENSEMBLE, scale=1e-4, seed=0) -> dict:
    """The arm from ``n`` starts within ``scale`` rad of x0: how many diverge or settle."""
    rng = np.random.default_rng(seed)
    out = {"runs": n, "scale": scale, "diverged": [], "settled": 0, "bounded": 0}
    for d in rng.uniform(-scale, scale, (n, 2)):
        x0 = (sc.x0[0] + d[0], sc.x0[1] + d[1]) + tuple(sc.x0[2:])
        m = simulate(sc.replace(x0=x0), make_plant(sc, kind)).metrics()
        if m["status"] == "diverged":
            out["diverged"].append(m["diverged_step"])
        elif m["settle_step"] is not None:
            out["settled"] += 1
        else:
            out["bounded"] += 1
    return out


def reproduce(out_dir, plants=None, log=print, video=None, progress: bool = False) -> Path:
    """Run every paper scenario on each plant kind, save runs and figures, write the report.

    ``video = (folder, VideoOptions)`` also renders each paper example on MuJoCo (the
    default rule layout) with the analytic run as its ghost. ``progress``: a bar over the
    runs (on stderr, once the work takes more than ~2 s).

    Returns
    -------
    pathlib.Path
        The report's path.
    """
    out = Path(out_dir)
    plants = sorted(PLANT_KINDS) if plants is None else plants
    runs, figures, ensembles = {}, {}, {}
    for kind in plants:
        for name, layout in RUNS:
            sc = get_scenario(name, layout)
            tr = simulate(sc, make_plant(sc, kind))
            d = out / f"{name}-{layout}-{kind}"
            tr.save(d)
            figures[f"{name}/{layout} on {kind}"] = paper_figures(tr, d)
            runs[(name, layout, kind)] = tr
            m = tr.metrics()
            log(f"{name}/{layout} on {kind}: {m['status']}, settle k={m['settle_step']}, final "
                f"|x|={m['final_norm_x']:.3g}, max |u|={m['max_abs_u']:.4g}")
            if name == "pendulum":
                ref = sc.replace(schedule={})
                runs[(name, layout, kind, "no-change")] = simulate(ref, make_plant(ref, kind))
            else:
                if layout == "pairs":
                    # Diagnosis of the residual motion (NOTES §1): the run without gravity.
                    ref = sc.replace(params=dataclasses.replace(sc.params, g=0.0))
                    runs[(name, layout, kind, "no-gravity")] = simulate(ref,
                                                                        make_plant(ref, kind))
                ensembles[(name, layout, kind)] = perturbed_outcomes(sc, kind)
    sections = []
    if "analytic" in plants and "mujoco" in plants:
        for name, layout in RUNS:
            a, b = runs[(name, layout, "analytic")], runs[(name, layout, "mujoco")]
            md = markdown_table(difference_table(a, b), ("analytic", "mujoco"),
                                names=a.config["plant"]["states"])
            fig = overlay({"analytic": a, "mujoco": b}, out / f"compare-{name}-{layout}.png",
                          f"{name}/{layout}: analytic (Euler) vs MuJoCo")
            sections.append(f"### {name}/{layout}\n\n{md}\n\n![overlay]({fig.name})\n")
    if video is not None and "mujoco" in plants:
        from ..viz.video import make_video

        folder, opts = video
        for name, layout in (("pendulum", "paper"), ("arm", "pairs")):
            path = make_video(runs[(name, layout, "mujoco")], Path(folder) / f"{name}-mujoco.mp4",
                              opts, ghost=runs.get((name, layout, "analytic")),
                              show_progress=True)
            log(f"video: {path}")
    return write_report(out, runs, figures, comparison="\n".join(sections) or None,
                        ensembles=ensembles)
