"""``mjfuzzy run SCENARIO``: one run (or a batch of episodes in lock-step), saved with its
summary and figures; LMI certificates and the LMI gain design beyond the paper."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..loop.results import partition_text
from .build import build, check_steps, report_findings, simulate_run, status_line
from .options import out_dir_option, plant_options, scenario_options, video_options, wait_option
from .values import parse_floats
from .videos import patchable, scene_for

__all__ = ["add_command", "cmd_run"]


def add_command(sub) -> None:
    """Add ``run``: the scenario, plant and video options, episodes, monitor, LMIs.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    sp = sub.add_parser("run", help="run one scenario and save trajectory, summary and figures")
    scenario_options(sp)
    plant_options(sp)
    video_options(sp)
    out_dir_option(sp, "out/SCENARIO-PLANT")
    sp.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ens = sp.add_argument_group("many episodes in lock-step (one batch)")
    ens.add_argument("--episodes", type=int, help="run N episodes at once (x0 perturbed "
                     "by --x0-spread, noise seeds SEED+i); arrays gain a leading episode "
                     "dimension and summary.json 'episodes' and 'aggregate'")
    ens.add_argument("--x0-spread", help="perturb x0 uniformly by ±S (one value, or one "
                     "per state); seeded by --seed (default 0)")
    sp.add_argument("--monitor", default="full", choices=("full", "summary", "off"),
                    help="stability monitor: every per-step array, only the numbers in the "
                         "metrics, or none (default full)")
    sp.add_argument("--strict", action="store_true", help="exit 3 unless the run settled "
                    "(every episode, with --episodes); any finished run exits 0 otherwise")
    lmi = sp.add_argument_group("beyond the paper: LMIs (cvxpy + Clarabel)")
    lmi.add_argument("--certify", type=int, metavar="N", help="LMI stability certificate of "
                     "the frozen estimates and gains (and of the plant's own local models) "
                     "at k = 0, every N steps and at each parameter change")
    lmi.add_argument("--design", default="place", choices=("place", "lmi"),
                     help="gains by the paper's per-step pole placement (default) or by the "
                          "PDC LMI synthesis, recomputed every --lmi-every steps and at "
                          "each parameter change")
    lmi.add_argument("--lmi-every", type=int, metavar="N",
                     help="--design lmi: steps between designs (default 50)")
    lmi.add_argument("--lmi-rate", type=float, metavar="RHO",
                     help="--design lmi: decay rate V(k+1) <= RHO^2 V(k), in (0, 1] "
                          "(default: the largest requested pole modulus of the scenario)")
    sp.set_defaults(func=cmd_run)
    wait_option(sp)


def _placer(args, sc, plant):
    """The gain design of --design: None (the scenario's pole placement) or an LMI one."""
    if args.certify is not None and args.certify < 1:
        raise ConfigError(f"--certify needs a period >= 1 step; got {args.certify}")
    if args.design == "place":
        for opt in ("lmi_rate", "lmi_every"):
            if getattr(args, opt) is not None:
                raise ConfigError(f"--{opt.replace('_', '-')} applies to --design lmi")
        return None
    if args.engine == "numba":
        raise ConfigError("--design lmi runs on the numpy engine; drop --engine numba (auto "
                          "picks numpy for it)")
    # deferred: the LMI designer (cvxpy, Clarabel), only for --design lmi
    from ..ts.lmi import LmiDesigner

    rate = args.lmi_rate
    if rate is None:
        rate = float(np.max(np.abs(np.asarray(sc.poles, complex))))
    every = 50 if args.lmi_every is None else args.lmi_every
    return LmiDesigner(sc.rules.n_rules, plant.n_inputs, every=every, rate=rate)


def _certify(tr, every):
    """--certify: the LMI certificates along the run, into its arrays and events."""
    # deferred: the LMI certificates (cvxpy, Clarabel), only for --certify
    from ..loop.certificates import certify_run, lmi_summary
    from ..output.progress import progress_bar

    with progress_bar(1, "LMI certificates", unit="run"):
        tr.arrays.update(certify_run(tr, every, events=tr.events))
    s = lmi_summary(tr.arrays)
    n = len(s["steps"])
    line = (f"LMI certificate (estimates and gains at {n} steps): {s['certified']} certified"
            + (f" (rate {s['best_rate']:.3g}-{s['worst_rate']:.3g})" if s["certified"] else "")
            + f", {s['infeasible']} infeasible, {s['no_answer']} without an answer")
    if "certified_but_eq22_fails" in s:
        line += (f"; eq. (22) disagrees at {len(s['certified_but_eq22_fails'])} certified "
                 f"and {len(s['eq22_holds_but_not_certified'])} uncertified steps")
    if "true_models_certified" in s:
        line += f"; the plant's own models certified at {s['true_models_certified']} of {n}"
    print(line)


def _episodes(args, sc, plant=None):
    """The --episodes starts (x0 perturbed by --x0-spread, seeded by --seed), or None."""
    if args.episodes is None and args.x0_spread is None:
        return None
    if args.episodes is None:
        raise ConfigError("--x0-spread perturbs the starts of a batch; add --episodes N")
    # deferred: the batch runs (MuJoCo), only for --episodes
    from ..loop.batch import perturbed
    from ..loop.layout import check_size

    if args.episodes >= 1:  # the arrays' size, before a billion starts are even drawn
        check_size(sc.steps if args.steps is None else args.steps, args.episodes,
                   len(sc.x0), sc.u_ops.shape[-1], sc.rules.n_rules, args.monitor,
                   sc.model == "affine")

    n = args.episodes
    spread = parse_floats(args.x0_spread, "--x0-spread") if args.x0_spread else (0.0,)
    if len(spread) not in (1, len(sc.x0)):
        raise ConfigError(f"--x0-spread needs 1 or {len(sc.x0)} values for {sc.name}; got "
                          f"{len(spread)}")
    if plant is not None:  # every start inside the joints' ranges: x0 +- the spread
        # deferred: the preflight check (MuJoCo), only for --episodes
        from ..onboard.preflight import outside_ranges

        x0, s = np.asarray(sc.x0, float), np.broadcast_to(np.asarray(spread, float),
                                                           (len(sc.x0),))
        for corner in (x0 - s, x0 + s):
            bad = outside_ranges(plant, corner)
            if bad:
                raise ConfigError(f"--x0-spread: a start x0 +- {list(s)} puts {bad[0]}; "
                                  "give a smaller spread or move x0")
    return perturbed(sc, n, spread if len(spread) > 1 else spread[0],
                     seed=args.seed if args.seed is not None else 0)


def _run_batch(args, sc, plant, starts, out, placer=None) -> int:
    # deferred: the batch runs (MuJoCo) and their figure (matplotlib), only for --episodes
    from ..loop.batch import make_batch_plant
    from ..loop.lockstep import run_lockstep
    from ..output.progress import progress_bar
    from ..output.staging import staged_dir
    from ..viz.figures import ensemble_figure

    # run_lockstep checks every episode's start ("episode i: ...") before it simulates
    steps = sc.steps if args.steps is None else args.steps
    bplant = make_batch_plant(starts, plant)
    with progress_bar(steps, f"{len(starts)} x {sc.name} on {plant.name}") as bar:
        batch = run_lockstep(starts, bplant, steps=steps, monitor=args.monitor,
                             engine=args.engine, placer=placer,
                             progress=lambda k, _: bar.update(k - bar.n))
    with staged_dir(out) as tmp:
        batch.save(tmp)
        if not args.no_figures:
            ensemble_figure(batch, tmp / "episodes.png")
    a = batch.aggregate()
    med = "never" if a["median_settle_step"] is None else f"k={a['median_settle_step']:g}"
    print(f"{len(starts)} x {sc.name}/{sc.layout} on {plant.name}: "
          f"{partition_text(a['status_counts'])}; median settle "
          f"{med}; worst final |x| = {a['worst_final_norm_x']:.3g}; wrote {out}/")
    return 3 if args.strict and a["settled_fraction"] < 1 else 0


def cmd_run(args) -> int:
    """Run the scenario (or ``--episodes`` of it) and save it under ``--out``.

    Parameters
    ----------
    args : argparse.Namespace
        ``run``'s options.

    Returns
    -------
    int
        0 when the run finished; 3 with ``--strict`` unless it (every episode) settled.
    """
    # deferred: the output folders and the figures (matplotlib), only when the command runs
    from ..output.staging import check_dir, staged_dir
    from ..viz.figures import paper_figures

    check_steps(args)
    sc, plant = build(args)
    out = check_dir(Path(args.out or f"out/{sc.name}-{args.plant}"))
    placer = _placer(args, sc, plant)  # checks the LMI options before anything runs
    starts = _episodes(args, sc, plant)
    if starts is not None:
        if args.video:
            raise ConfigError("--video renders one run; drop it with --episodes")
        if args.certify is not None:
            raise ConfigError("--certify certifies one run; drop it with --episodes")
        return _run_batch(args, sc, plant, starts, out, placer)
    video = None
    if args.video:
        video = patchable()._prepare_video(args, Path(f"videos/{sc.name}-{args.plant}.mp4"),
                                           scene_for(args, sc), option="--video")
    tr = simulate_run(sc, plant, args.steps, f"{sc.name} on {plant.name}",
                      monitor=args.monitor, engine=args.engine, placer=placer)
    if args.certify is not None:
        _certify(tr, args.certify)
    with staged_dir(out) as tmp:
        tr.save(tmp)
        if not args.no_figures:
            paper_figures(tr, tmp)
    args.wrote = [f"{out}/"]
    m = tr.metrics()
    print(f"{status_line(sc, plant, m)}; wrote {out}/")
    report_findings(args)
    if video is not None:
        patchable()._video_of(tr, *video)
    return 3 if args.strict and m["status"] != "settled" else 0
