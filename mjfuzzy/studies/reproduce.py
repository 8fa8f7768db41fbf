"""``mjfuzzy reproduce``: both paper examples on every plant kind, figures and a report."""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import signal
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from ..loop.batch import perturbed, simulate_batch
from ..loop.results import describe_outcome
from ..loop.simulate import simulate
from ..output.progress import progress_bar
from ..plants.mjcf import JointMap, PlantSpec
from ..scenario.byo import adapt_scenario, mjcf_plant
from ..scenario.registry import PAPER_PLANTS, get_scenario, make_plant
from ..viz.figures import overlay, paper_figures
from ..viz.video import make_video
from .compare import difference_table, markdown_table
from .findings import findings_markdown
from .numerics import describe_pinning
from .pages import provenance
from .report import errata_checks, write_report

__all__ = ["reproduce", "RUNS", "run_label", "perturbed_outcomes", "foreign_cartpole",
           "figure_pool"]

#: (scenario, layout) pairs reproduced.
RUNS = (("pendulum", "paper"), ("arm", "pairs"), ("arm", "grid"))
#: Perturbed starts per arm run (the arm's loop is very sensitive to its initial state).
ENSEMBLE = 10


def perturbed_outcomes(sc, kind, n=ENSEMBLE, scale=1e-4, seed=0, tick=None) -> dict:
    """The arm from ``n`` starts within ``scale`` rad of x0 (in q), run as one batch: how
    many diverge or settle, on the default engine and (``"reference"``) on the numpy one:
    the two compute the same math to round-off, so where their counts differ the
    outcome from these starts is decided by round-off."""
    starts = perturbed(sc, n, scale, seed, states=[0, 1])
    out = _outcomes(simulate_batch(starts, kind))
    out.update(runs=n, scale=scale,
               reference=_outcomes(simulate_batch(starts, kind, engine="numpy")))
    if tick is not None:
        tick(n)
    return out


def _outcomes(batch) -> dict:
    out = {"diverged": [], "settled": 0, "bounded": 0,
           "engine": batch.configs[0]["engine"]}
    for m in batch.metrics():
        if m["status"] == "diverged":
            out["diverged"].append(m["diverged_step"])
        elif m["settle_step"] is not None:
            out["settled"] += 1
        else:
            out["bounded"] += 1
    return out


#: Starts of the foreign (dm_control) cart-pole run, rad.
FOREIGN_X0 = {"small": 0.02, "large": 0.3}


def foreign_cartpole(tick=None) -> dict | None:
    """The pendulum scenario on dm_control's suite cart-pole (no schedule), from a small
    and a large start; None if dm_control's model is not installed."""
    try:
        import dm_control  # deferred: dm_control: ~1 s to import, only for its bundled models
    except ImportError:  # pragma: no cover - dm_control is a dependency
        return None

    xml = Path(dm_control.__file__).parent / "suite" / "cartpole.xml"
    out = {}
    for label, x0 in FOREIGN_X0.items():
        plant = mjcf_plant(PlantSpec(xml, (JointMap("hinge_1"),), ("slide",), 0.01))
        sc = adapt_scenario(get_scenario("pendulum").replace(x0=(x0, 0.0)), plant,
                            keep_schedule=False)
        tr = simulate(sc, plant)
        rail = float(plant.model.jnt_range[plant.model.joint("slider").id][1])
        cart = np.abs(tr.qpos[:, plant.model.joint("slider").qposadr[0]])
        hit = np.nonzero(cart >= 0.99 * rail)[0]
        out[label] = {"x0": x0, "metrics": tr.metrics(), "rail": rail,
                      "rail_step": int(hit[0]) if hit.size else None,
                      "max_cart": float(cart.max())}
        if tick is not None:
            tick()
    return out


def run_label(key) -> str:
    """``("arm", "pairs", "mujoco", "no-gravity")`` -> ``"arm/pairs on mujoco, g = 0"``."""
    extra = {"no-change": ", no mass change", "no-gravity": ", g = 0",
             "printed-sign": ", eq. (28) as printed (+ a cos(x1) u)"}
    return f"{key[0]}/{key[1]} on {key[2]}" + (extra[key[3]] if len(key) > 3 else "")


def _count_runs(plants) -> int:
    per_plant = sum(1 + (1 if name == "pendulum" else ENSEMBLE) + (layout == "pairs")
                    for name, layout in RUNS)
    return (per_plant * len(plants) + ("mujoco" in plants) * len(FOREIGN_X0)
            + ("analytic" in plants))


def _quiet_worker() -> None:
    """A figure worker ignores SIGINT: Ctrl-C reaches the whole process group, and the
    command answers it in one line; the pool is shut down with it."""

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def figure_pool(workers: int | None = None):
    """A process pool that draws figures while the runs simulate, or None (draw in this
    process) where ``workers`` <= 1 or processes cannot be forked. Default: the CPUs, at
    most 2 (matplotlib's layout and PNG encoding take ~60% of ``reproduce``).

    The workers are forked at once, before any simulation starts threads: ``spawn`` would
    re-run a calling script that lacks an ``if __name__ == "__main__"`` guard.
    """

    workers = min(2, os.cpu_count() or 1) if workers is None else workers
    if workers <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        return None
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_quiet_worker,
                               mp_context=multiprocessing.get_context("fork"))
    pool.submit(int).result()  # fork every worker now (a fork pool starts them all at once)
    return pool


def reproduce(out_dir, plants=None, log=print, video=None, progress: bool = False,
              figure_workers: int | None = None) -> Path:
    """Run every paper scenario on each plant kind, save runs and figures, write the report
    and ``findings.md`` (what the README quotes).

    ``video = (folder, VideoOptions)`` also renders each paper example on MuJoCo (the
    default rule layout) with the analytic run as its ghost. ``progress``: a bar over the
    runs (on stderr, once the work takes more than ~2 s). ``figure_workers``: processes
    that draw the figures beside the simulations (:func:`figure_pool`; 0 or 1: none). The
    figures are the same bytes either way.

    Returns
    -------
    pathlib.Path
        The report's path.
    """
    out = Path(out_dir)
    plants = list(PAPER_PLANTS) if plants is None else plants
    pool = figure_pool(figure_workers)
    try:
        return _reproduce(out, plants, log, video, progress, pool)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _drawn(pool, fn, *args):
    """``fn(*args)`` now, or a future of it on ``pool``."""
    return fn(*args) if pool is None else pool.submit(fn, *args)


def _done(value):
    """A drawn figure's paths (waiting for the pool's future where it is one)."""
    return value.result() if hasattr(value, "result") else value


def _reproduce(out, plants, log, video, progress, pool) -> Path:

    runs, figures, ensembles = {}, {}, {}
    with progress_bar(_count_runs(plants), "reproduce", unit="run", enabled=progress) as bar:
        tick = lambda n=1: bar.update(n)  # noqa: E731
        for kind in plants:
            for name, layout in RUNS:
                sc = get_scenario(name, layout)
                tr = simulate(sc, make_plant(sc, kind))
                tick()
                d = out / f"{name}-{layout}-{kind}"
                tr.save(d)
                figures[run_label((name, layout, kind))] = _drawn(pool, paper_figures, tr, d)
                runs[(name, layout, kind)] = tr
                log(f"{run_label((name, layout, kind))}: {describe_outcome(tr.metrics())}")
                if name == "pendulum":
                    ref = sc.replace(schedule={})
                    runs[(name, layout, kind, "no-change")] = simulate(ref, make_plant(ref, kind))
                    tick()
                    if kind == "analytic":  # eq. (28) as printed: + a cos(x1) u
                        ref = sc.replace(params=dataclasses.replace(sc.params, input_sign=1.0))
                        runs[(name, layout, kind, "printed-sign")] = simulate(ref,
                                                                             make_plant(ref, kind))
                        tick()
                else:
                    if layout == "pairs":
                        # Diagnosis of the residual motion: the run without gravity.
                        ref = sc.replace(params=dataclasses.replace(sc.params, g=0.0))
                        runs[(name, layout, kind, "no-gravity")] = simulate(
                            ref, make_plant(ref, kind))
                        tick()
                    ensembles[(name, layout, kind)] = perturbed_outcomes(sc, kind, tick=tick)
        foreign = foreign_cartpole(tick) if "mujoco" in plants else None
    sections, overlays = [], []
    if "analytic" in plants and "mujoco" in plants:
        for name, layout in RUNS:
            a, b = runs[(name, layout, "analytic")], runs[(name, layout, "mujoco")]
            md = markdown_table(difference_table(a, b), ("analytic", "mujoco"),
                                names=a.config["plant"]["states"])
            fig = out / f"compare-{name}-{layout}.png"
            overlays.append(_drawn(pool, overlay, {"analytic": a, "mujoco": b}, fig,
                                   f"{name}/{layout}: analytic (Euler) vs MuJoCo"))
            sections.append(f"### {name}/{layout}\n\n{md}\n\n![overlay]({fig.name})\n")
        (out / "findings.md").write_text(
            "# Findings\n\nGenerated by `mjfuzzy reproduce` (mjfuzzy/studies/findings.py) on "
            f"{describe_pinning()}; the README quotes this text. Integers and verdicts are "
            "exact; a decimal may move by one unit of its last digit on another machine.\n\n"
            f"{provenance()}\n\n"
            + findings_markdown(runs, ensembles, foreign, errata_checks()[0]))
    if video is not None and "mujoco" in plants:
        folder, opts = video
        for name, layout in (("pendulum", "paper"), ("arm", "pairs")):
            path = make_video(runs[(name, layout, "mujoco")], Path(folder) / f"{name}-mujoco.mp4",
                              opts, ghost=runs.get((name, layout, "analytic")),
                              show_progress=progress, option="--video")
            log(f"video: {path}")
    figures = {k: _done(v) for k, v in figures.items()}
    for v in overlays:
        _done(v)
    return write_report(out, runs, figures, comparison="\n".join(sections) or None,
                        ensembles=ensembles, label=run_label)
