"""Command line: a thin layer over the scenario registry (no logic of its own).

``mjfuzzy list | run SCENARIO | reproduce``; ``mjfuzzy COMMAND --help`` for options.
Usage and input errors print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import re
import signal
import sys
from pathlib import Path

import numpy as np

from .errors import ConfigError, MjfuzzyError

__all__ = ["main", "parse_delta", "parse_floats"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse prints the usage block)
        sys.stderr.write(f"{self.prog}: error: {message} (see '{self.prog} --help')\n")
        sys.exit(2)


def parse_floats(text: str, name: str) -> tuple[float, ...]:
    """``"0.3,0"`` -> ``(0.3, 0.0)``; NaN and infinities are refused."""
    try:
        values = tuple(float(v) for v in text.replace(" ", "").split(",") if v != "")
    except ValueError:
        raise ConfigError(f"{name} must be comma-separated numbers like 0.3,0; got {text!r}") \
            from None
    if not all(math.isfinite(v) for v in values):
        raise ConfigError(f"{name} must be finite numbers; got {text!r}")
    return values


def parse_delta(text: str):
    """``"1.0"`` -> 1.0; ``"1.5,200=0.5"`` -> ``{0: 1.5, 200: 0.5}`` (delta from k=200).

    Steps must be >= 0 and appear once; the values are checked (0 < delta < 2) by the
    estimator's schedule.
    """
    parts = [p for p in text.replace(" ", "").split(",") if p]
    usage = f"--delta must be a number in (0, 2) or a schedule like '1.5,200=0.5'; got {text!r}"
    if len(parts) == 1 and "=" not in parts[0]:
        try:
            return float(parts[0])
        except ValueError:
            raise ConfigError(usage) from None
    table = {}
    for i, p in enumerate(parts):
        try:
            if "=" in p:
                k, v = p.split("=")
                k, v = int(k), float(v)
            elif i == 0:
                k, v = 0, float(p)
            else:
                raise ValueError
        except ValueError:
            raise ConfigError(usage) from None
        if k < 0:
            raise ConfigError(f"--delta schedule steps must be >= 0; got {k} in {text!r}")
        if k in table:
            raise ConfigError(f"--delta schedule gives step {k} twice in {text!r}; give each "
                              "step once")
        table[k] = v
    return table


def _scenario_from_args(args):
    from .loop.scenarios import get_scenario, with_init
    from .ts.estimator import DeltaSchedule

    sc = with_init(get_scenario(args.scenario, args.rules), args.init)
    changes = {}
    if args.delta is not None:
        changes["delta"] = parse_delta(args.delta)
        DeltaSchedule(changes["delta"])  # 0 < delta < 2, checked now
    if args.x0 is not None:
        x0 = parse_floats(args.x0, "--x0")
        if len(x0) != len(sc.x0):
            raise ConfigError(f"--x0 needs {len(sc.x0)} values for {sc.name}; got {len(x0)}")
        changes["x0"] = x0
    if args.seed is not None:
        if args.seed < 0:
            raise ConfigError(f"--seed must be a whole number >= 0; got {args.seed}")
        changes["seed"] = args.seed
    if args.noise is not None:
        if not (args.noise >= 0 and math.isfinite(args.noise)):
            raise ConfigError(f"--noise must be a finite number >= 0; got {args.noise}")
        changes["noise_std"] = args.noise
    if args.u_max is not None:
        if not (args.u_max > 0):
            raise ConfigError(f"--u-max must be > 0; got {args.u_max}")
        changes["u_max"] = args.u_max
    if getattr(args, "u_limits", None) is not None:
        if args.u_max is not None:
            raise ConfigError("give --u-max or --u-limits, not both")
        pairs = []
        for item in (t for t in args.u_limits.split(",") if t.strip()):
            try:
                lo, hi = (float(v) for v in item.split(":"))
            except ValueError:
                raise ConfigError(f"--u-limits needs LO:HI per input, comma-separated "
                                  f"(e.g. -5:10,-2:2); got {item!r}") from None
            pairs.append((lo, hi))
        changes["u_limits"] = tuple(pairs)
    if getattr(args, "no_schedule", False):
        changes["schedule"] = {}
    if getattr(args, "model", "linear") != "linear":
        changes["model"] = args.model
    if getattr(args, "eps_form", "paper") != "paper":
        changes["eps_form"] = args.eps_form
    if getattr(args, "dead_zone", None) is not None:
        if not (math.isfinite(args.dead_zone) and args.dead_zone >= 0):
            raise ConfigError(f"--dead-zone must be a finite number >= 0; got {args.dead_zone}")
        changes["dead_zone"] = args.dead_zone
    if getattr(args, "controller", None) is not None:
        from .loop.controllers import check_controller

        changes["controller"] = check_controller(args.controller)
    if getattr(args, "estimates", None) is not None:
        changes["estimates"] = args.estimates
    return sc.replace(**changes) if changes else sc


def _check_steps(args) -> None:
    if args.steps is not None and args.steps < 1:
        raise ConfigError(f"--steps must be >= 1; got {args.steps}")


def _scene_for(args, sc) -> Path:
    """The scene a video of this run is rendered in (your own MJCF, or the bundled one)."""
    if args.plant == "mjcf":
        if sc.plant_spec is not None:
            return Path(sc.plant_spec.xml)
        if args.plant_spec:
            from .plants.mjcf import parse_spec_file

            return Path(parse_spec_file(args.plant_spec).xml)
        if args.mjcf:
            return Path(args.mjcf)
    return _default_scene(sc.system)


#: What each ``--plant`` kind is, for ``mjfuzzy list``.
PLANT_HELP = {
    "analytic": "the paper's explicit-Euler models (eq. 28, §4.2)",
    "mujoco": "the bundled MJCF models (models/cartpole, models/arm) simulated by MuJoCo",
    "mjcf": "an MJCF model: a scenario file's own (the default for those), or yours with "
            "--mjcf FILE --joints ... --actuators ... or --plant-spec",
}


def cmd_list(args) -> int:
    from .loop.scenario_file import shipped_scenarios
    from .loop.scenarios import get_scenario

    print("scenarios (scenarios/NAME.toml; 'mjfuzzy run PATH.toml' runs any scenario file):")
    for name in shipped_scenarios():
        try:
            sc = get_scenario(name)
        except MjfuzzyError as exc:  # one unreadable file (a missing model) is one line
            print(f"  {name:22s} cannot be read: {exc}")
            continue
        m = sc.u_ops.shape[-1]
        plant = ("its own MJCF " + Path(sc.plant_spec.xml).name if sc.plant_spec is not None
                 else "--plant analytic or mujoco")
        print(f"  {name:22s} {sc.summary()}")
        print(f"  {'':22s} {sc.rules.n_states} states, {m} input(s), {sc.rules.n_rules} rules; "
              f"layouts: {', '.join(sc.layouts)}; {sc.steps} steps; Te = {sc.dt} s; {plant}")
    print("plants (--plant):")
    for kind, text in PLANT_HELP.items():
        print(f"  {kind:10s} {text}")
    return 0


def _plant_spec(args):
    from .plants.mjcf import PlantSpec, parse_joint_maps, parse_spec_file

    if args.plant_spec:
        given = [f for f in _byo_flags(args) if f not in ("--plant-spec", "--schedule-mode")]
        if given:
            raise ConfigError(f"--plant-spec holds the whole plant spec; drop {given} or "
                              "put them into the file (xml, joints, actuators, dt, substeps, "
                              "integrator, masses)")
        return parse_spec_file(args.plant_spec)
    if not (args.mjcf and args.joints and args.actuators):
        raise ConfigError("--plant mjcf needs --plant-spec FILE, or --mjcf PATH with --joints "
                          "and --actuators")
    masses = {}
    for item in (t for t in (args.mass or "").split(",") if t.strip()):
        if "=" not in item:
            raise ConfigError(f"--mass must be NAME=BODY[,NAME=BODY]; got {item!r}")
        k, v = item.split("=", 1)
        if k.strip() in masses:
            raise ConfigError(f"--mass maps {k.strip()!r} twice; give each name once")
        masses[k.strip()] = v.strip()
    actuators = tuple(a.strip() for a in args.actuators.split(",") if a.strip())
    return PlantSpec(args.mjcf, parse_joint_maps(args.joints), actuators,
                     args.te if args.te is not None else 0.01, args.substeps, args.integrator,
                     masses)


def _byo_flags(args) -> list[str]:
    return [f"--{n.replace('_', '-')}" for n in ("plant_spec", "mjcf", "joints", "actuators",
                                                "te", "substeps", "integrator", "mass",
                                                "schedule_mode")
            if getattr(args, n, None) is not None]


def _build(args, preflight_run: bool = True):
    """Scenario and plant from the run/compare options; with ``preflight_run`` the
    :mod:`~mjfuzzy.loop.preflight` findings that make a run meaningless are refused and
    its errors and warnings printed to stderr."""
    sc, plant = _build_plant(args)
    if preflight_run:
        from .loop.preflight import preflight, refuse_problems

        findings = preflight(sc, plant)
        refuse_problems(findings, f"{sc.source}: " if sc.source else "")
        args.findings = [f for f in findings if f.level == "error"]
    return sc, plant


def _report_findings(args) -> None:
    """After a run: the check's errors it ran despite (one line each, on stderr), so a run
    that could not settle says why."""
    for f in getattr(args, "findings", ()):
        print(f"mjfuzzy: check found: {f.topic}: {f.text}", file=sys.stderr)


def _build_plant(args):
    """Scenario and plant from the run/compare options."""
    from .loop.scenarios import make_plant

    sc = _scenario_from_args(args)
    if sc.plant_spec is not None:  # a scenario file with its own MJCF plant
        if args.plant is None:
            args.plant = "mjcf"
        if args.plant != "mjcf" or _byo_flags(args):
            raise ConfigError(f"scenario {sc.name!r} brings its own MJCF plant ([plant] in "
                              f"{sc.source}); drop --plant {args.plant} "
                              f"{' '.join(_byo_flags(args))}".rstrip() + " or edit the file")
        # --init paper/analytic on such a file was refused by with_init already
        from .loop.simulate import check_start

        try:
            plant = make_plant(sc, "mjcf")
            check_start(sc, plant)
            sc = _nominal(sc, plant)
        except MjfuzzyError as exc:  # name the file whose contents are wrong
            raise type(exc)(f"{sc.source}: {exc}") from None
        return sc, plant
    if args.plant is None:
        args.plant = getattr(args, "plant_default", "analytic")
    if args.schedule_mode is not None and args.plant != "mjcf":
        raise ConfigError("--schedule-mode applies to --plant mjcf (your own MJCF)")
    if args.plant == "mjcf" and args.init not in ("scenario", "plant"):
        raise ConfigError(f"--init {args.init} describes the paper's own model; your own MJCF "
                          "starts from its own local models (--init plant, the default there)")
    if args.plant == "mjcf":
        from .loop.byo import adapt_scenario, mjcf_plant

        plant = mjcf_plant(_plant_spec(args))
        sc = adapt_scenario(sc, plant, keep_schedule=not args.no_schedule,
                            schedule_mode=args.schedule_mode or "relative")
    else:
        if args.mjcf or args.plant_spec:
            raise ConfigError("--mjcf/--plant-spec need --plant mjcf")
        ignored = [f for f in _byo_flags(args) if f != "--schedule-mode"]
        if ignored:
            raise ConfigError(f"{' '.join(ignored)} appl{'ies' if len(ignored) == 1 else 'y'} "
                              "to your own MJCF (--plant mjcf "
                              f"--mjcf FILE ...); --plant {args.plant} has its own timing and "
                              "masses: drop them")
        plant = make_plant(sc, args.plant)
    from .loop.simulate import check_start

    check_start(sc, plant)
    return _nominal(sc, plant), plant


def _nominal(sc, plant):
    """The scenario with the controller's models from the nominal plant (here the plant
    as built: a run changes it only through its schedule, after k = 0)."""
    from .loop.nominal import with_nominal

    return with_nominal(sc, plant)


def _simulate(sc, plant, steps, label, monitor="full", engine="auto", placer=None):
    """One run, with a progress bar once it takes more than ~2 s."""
    from .loop.progress import progress_bar
    from .loop.simulate import simulate

    n = sc.steps if steps is None else steps
    with progress_bar(n, label) as bar:
        return simulate(sc, plant, steps=steps, progress=lambda k, _: bar.update(k - bar.n),
                        monitor=monitor, engine=engine, placer=placer)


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
    from .ts.lmi import LmiDesigner

    rate = args.lmi_rate
    if rate is None:
        rate = float(np.max(np.abs(np.asarray(sc.poles, complex))))
    every = 50 if args.lmi_every is None else args.lmi_every
    return LmiDesigner(sc.rules.n_rules, plant.n_inputs, every=every, rate=rate)


def _certify(tr, every):
    """--certify: the LMI certificates along the run, into its arrays and events."""
    from .loop.certificates import certify_run, lmi_summary
    from .loop.progress import progress_bar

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


def _status_line(sc, plant, m) -> str:
    from .loop.results import describe_outcome

    return f"{sc.name}/{sc.layout} on {plant.name}: {describe_outcome(m)}"


def _episodes(args, sc, plant=None):
    """The --episodes starts (x0 perturbed by --x0-spread, seeded by --seed), or None."""
    if args.episodes is None and args.x0_spread is None:
        return None
    if args.episodes is None:
        raise ConfigError("--x0-spread perturbs the starts of a batch; add --episodes N")
    from .loop.batch import perturbed
    from .loop.lockstep import check_size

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
        from .loop.preflight import outside_ranges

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
    from .loop.batch import make_batch_plant
    from .loop.lockstep import run_lockstep
    from .loop.outputs import staged_dir
    from .loop.progress import progress_bar
    from .viz.figures import ensemble_figure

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
          f"{100 * a['settled_fraction']:.0f}% settled, {100 * a['diverged_fraction']:.0f}% "
          f"diverged, {100 * a['not_settled_fraction']:.0f}% not settled"
          + (f", {100 * a['limit_fraction']:.0f}% at a joint's range" if a["limit_fraction"]
             else "") + "; median settle "
          f"{med}; worst final |x| = {a['worst_final_norm_x']:.3g}; wrote {out}/")
    return 3 if args.strict and a["settled_fraction"] < 1 else 0


def cmd_run(args) -> int:
    from .loop.outputs import check_dir, staged_dir
    from .viz.figures import paper_figures

    _check_steps(args)
    sc, plant = _build(args)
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
        video = _prepare_video(args, Path(f"videos/{sc.name}-{args.plant}.mp4"),
                               _scene_for(args, sc), option="--video")
    tr = _simulate(sc, plant, args.steps, f"{sc.name} on {plant.name}", monitor=args.monitor,
                   engine=args.engine, placer=placer)
    if args.certify is not None:
        _certify(tr, args.certify)
    with staged_dir(out) as tmp:
        tr.save(tmp)
        if not args.no_figures:
            paper_figures(tr, tmp)
    args.wrote = [f"{out}/"]
    m = tr.metrics()
    print(f"{_status_line(sc, plant, m)}; wrote {out}/")
    _report_findings(args)
    if video is not None:
        _video_of(tr, *video)
    return 3 if args.strict and m["status"] != "settled" else 0


def cmd_compare(args) -> int:
    from .loop.outputs import check_dir, staged_dir
    from .loop.progress import progress_bar
    from .studies.compare import compare

    _check_steps(args)
    sc = _scenario_from_args(args)
    if sc.plant_spec is not None:
        raise ConfigError(f"compare runs the paper's models (analytic against the bundled "
                          f"MJCF); scenario {sc.name!r} brings its own MJCF: use run")
    out = check_dir(Path(args.out or f"out/compare-{sc.name}"))
    video = None
    if args.video:
        path, opts, option, force = _prepare_video(args, Path(f"videos/compare-{sc.name}.mp4"),
                                                   _default_scene(sc.system), option="--video")
        video = (path, dataclasses.replace(opts, ghost=True), option, force)
    n = 2 * (sc.steps if args.steps is None else args.steps)
    with progress_bar(n, f"compare {sc.name}") as bar, staged_dir(out) as tmp:
        result = compare(sc, tmp, steps=args.steps, progress=lambda k: bar.update(k),
                         engine=args.engine)
    args.wrote = [f"{out}/"]
    print(result["markdown"])
    print(f"wrote {out}/ (comparison.md, comparison.json, overlay.png, analytic/, mujoco/)")
    if video is not None:  # the MuJoCo run, with the analytic run as its ghost
        trajs = result["trajectories"]
        _video_of(trajs["mujoco"], *video, ghost=trajs["analytic"])
    return 0


def _video_options(args):
    from .viz.video import VideoOptions, parse_size

    return VideoOptions(fps=args.fps, size=parse_size(args.size), camera=args.camera,
                        ghost=getattr(args, "ghost", False), plot=getattr(args, "plot", False),
                        quality=args.quality)


def _prepare_video(args, path, scene, option="--out", gif=None):
    """Everything that can fail about a video, checked before any simulation."""
    from .viz.video import Renderer, check_output

    opts = _video_options(args)
    path = check_output(path, option, gif=gif, force=getattr(args, "force", False))
    Renderer(scene, opts.size, opts.quality, opts.camera).close()  # GL, camera, buffer size
    return path, opts, option, bool(getattr(args, "force", False))


def _default_scene(system):
    from .viz.video import bundled_scene

    return bundled_scene(system)


def _video_of(tr, path, opts, option="--out", force=False, ghost=None):
    from .viz.video import make_video

    out = make_video(tr, path, opts, ghost=ghost, show_progress=True, option=option,
                     force=force)
    print(f"video: {out}")
    return out


def cmd_video(args) -> int:
    _check_steps(args)
    if args.ghost and args.plant not in ("mujoco", None):
        raise ConfigError("--ghost draws the paper's analytic model beside the bundled MuJoCo "
                          "model; use it with --plant mujoco (a foreign MJCF has no analytic "
                          "twin)")
    sc, plant = _build(args)
    if args.ghost and sc.system not in ("pendulum", "arm"):
        raise ConfigError(f"--ghost draws the paper's analytic model; scenario {sc.name!r} has "
                          "none")
    suffix = ".gif" if args.gif else ".mp4"
    path = Path(args.out or f"videos/{sc.name}-{args.plant}{suffix}")
    video = _prepare_video(args, path, _scene_for(args, sc), gif=args.gif)
    tr = _simulate(sc, plant, args.steps, f"{sc.name} on {plant.name}", engine=args.engine)
    ghost = None
    if args.ghost:
        from .loop.scenarios import make_plant

        ghost = _simulate(sc, make_plant(sc, "analytic"), args.steps, f"{sc.name} on analytic")
    print(_status_line(sc, plant, tr.metrics()))
    _video_of(tr, *video, ghost=ghost)
    return 0


#: reproduce's figures that ``--update-docs`` copies into docs/ (shown by the README).
DOC_FIGURES = {"pendulum-paper-analytic/fig03_x1.png": "pendulum_fig03_x1.png",
               "arm-pairs-analytic/fig08_x3.png": "arm_fig08_x3.png"}


def _docs_run(args, writes: str) -> None:
    """``--update-docs``: check this is a checkout, then go on in a fresh process on the
    pinned floating-point path (the published numbers come from one path; numpy reads
    its dispatch settings only when it loads)."""
    from .studies.numerics import is_pinned, pinned_env

    if not Path("docs").is_dir() or not Path("README.md").is_file():
        raise ConfigError(f"--update-docs writes {writes}: run it from the top of an "
                          "mjfuzzy checkout")
    if not is_pinned():
        sys.stdout.flush()
        os.execve(sys.executable, [sys.executable, "-m", "mjfuzzy.cli", *args.argv],
                  pinned_env())


def cmd_reproduce(args) -> int:
    from .loop.outputs import check_dir, staged_dir
    from .studies.reproduce import reproduce

    out = check_dir(Path(args.out))
    if args.update_docs:
        from .studies.findings import readme_block

        _docs_run(args, "README.md and docs/findings.md")
        readme_block(Path("README.md").read_text())  # the markers are there
    vopts = None
    if args.video:
        for name in ("pendulum", "arm"):
            _, vopts, _, _ = _prepare_video(args, Path(f"videos/{name}-mujoco.mp4"),
                                         _default_scene(name), option="--video")
        vopts = dataclasses.replace(vopts, ghost=True)
    with staged_dir(out) as tmp:
        report = reproduce(tmp, log=lambda s: print(s, flush=True),
                           video=None if vopts is None else (Path("videos"), vopts),
                           progress=True)
    print(f"report: {out / report.name}")
    if args.update_docs:
        from .loop.outputs import staged_file
        from .studies.findings import findings_body, replace_readme_block

        text = (out / "findings.md").read_text()
        with staged_file(Path("docs/findings.md")) as tmp:
            tmp.write_text(text)
        replace_readme_block("README.md", findings_body(text))
        for src, dst in DOC_FIGURES.items():  # the figures the README shows
            with staged_file(Path("docs") / dst) as tmp:
                tmp.write_bytes((out / src).read_bytes())
        print("updated docs/findings.md, the README's findings and "
              + ", ".join(f"docs/{d}" for d in DOC_FIGURES.values()))
    return 0


def _study(args, name: str, n_runs: int, runs, markdown, show: bool = False) -> int:
    """A study command: ``runs(progress)`` -> ``markdown(result)`` into ``OUT/NAME.md``
    (and ``docs/NAME.md`` with ``--update-docs``, on the pinned path)."""
    from .loop.outputs import check_dir, staged_dir, staged_file
    from .loop.progress import progress_bar

    out = check_dir(Path(args.out))
    if args.update_docs:
        _docs_run(args, f"docs/{name}.md")
    with progress_bar(n_runs, name, unit="run") as bar:
        result = runs(progress=lambda: bar.update(1))
    text = markdown(result)
    with staged_dir(out) as tmp:
        (tmp / f"{name}.md").write_text(text)
    if show:
        print(text)
    print(f"wrote {out / f'{name}.md'}")
    if args.update_docs:
        with staged_file(Path(f"docs/{name}.md")) as tmp:
            tmp.write_text(text)
        print(f"updated docs/{name}.md")
    return 0


def cmd_beyond(args) -> int:
    from .studies.beyond import beyond_markdown, beyond_runs

    return _study(args, "beyond", 12, beyond_runs, beyond_markdown)


def cmd_robots(args) -> int:
    from .studies.robots import ROBOT_RUNS, robot_runs, robots_markdown

    return _study(args, "robots", len(ROBOT_RUNS), robot_runs, robots_markdown, show=True)


def cmd_sweep(args) -> int:
    from .studies.sweep import resolve, run_sweep
    from .studies.sweep.run import check_cells, prepare_out

    spec = resolve(args.spec)
    check_cells(spec, args.max_cells)
    out = Path(args.out) if args.out else Path("out") / f"sweep-{Path(args.spec).stem}"
    prepare_out(out)
    if args.update_docs:
        if args.no_report:
            raise ConfigError("--update-docs copies the report: drop --no-report")
        _docs_run(args, f"docs/sweep-{spec.name}-*")
    print(f"sweep {spec.name!r}: {spec.n_cells} cells x {spec.seeds} seeds over "
          f"{', '.join(spec.dims)} -> {out}", flush=True)
    ds = run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler,
                   force=args.force, report=not args.no_report, max_cells=args.max_cells)
    status = ds["status"].values
    print(f"{int((status >= 0).all(axis=-1).sum())} of {spec.n_cells} cells stored; "
          f"{(status == 0).mean():.1%} of {status.size} episodes settled, "
          f"{(status == 2).mean():.1%} diverged"
          + (f", {(status == 3).mean():.1%} at a joint's range" if (status == 3).any() else ""))
    print(f"store: {out / 'results.zarr'}")
    if not args.no_report:
        print(f"report: {out / 'report.md'}")
    if args.update_docs:
        from .loop.outputs import staged_file

        copied = []
        for old in Path("docs").glob(f"sweep-{spec.name}-*"):  # an earlier report's
            old.unlink()
        for src in sorted(out.glob("*.png")) + [out / "report.md"]:
            dst = Path("docs") / f"sweep-{spec.name}-{src.name}"
            text = src.read_bytes()
            if src.suffix == ".md":  # its figures under their docs/ names
                text = re.sub(rb"\]\((\w[^)]*\.png)\)",
                              lambda m: b"](sweep-" + spec.name.encode() + b"-" + m[1] + b")",
                              text)
            with staged_file(dst) as tmp:
                tmp.write_bytes(text)
            copied.append(str(dst))
        print("updated " + ", ".join(copied))
    return 0


def cmd_sweep_report(args) -> int:
    from .studies.sweep import sweep_report

    files = sweep_report(args.dir)
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def cmd_init(args) -> int:
    from .loop.init_file import scenario_text

    out = Path(args.out) if args.out else None
    if out is not None and out.is_dir():
        raise ConfigError(f"--out {out} is a folder; give the scenario file's name (e.g. "
                          f"{out / 'robot.toml'})")
    if out is not None and out.exists() and not args.force:
        raise ConfigError(f"{out} exists; give another --out or --force to replace it")
    premises = tuple(p.strip() for p in args.premises.split(",") if p.strip()) \
        if args.premises else None
    if out is not None and not out.parent.is_dir():
        raise ConfigError(f"--out {out}: folder {out.parent} does not exist")
    findings = []
    text = scenario_text(args.model, out, rules=args.rules, bandwidth=args.bandwidth,
                         premises=premises, te=args.te, findings=findings)
    if out is None:
        sys.stdout.write(text)
    else:
        from .loop.outputs import staged_file

        with staged_file(out) as tmp:
            tmp.write_text(text, encoding="utf-8")
    shown = [f for f in findings if f.level in ("error", "warning")]
    for f in shown:  # what no default fixed: said here, not only inside the file
        print(f"mjfuzzy init: check finds: {f.level} {f.topic}: {f.text}", file=sys.stderr)
    if out is not None:
        verdict = "it runs unchanged" if not shown else \
            f"check finds {len(shown)} problem(s) above, also listed in its header"
        print(f"wrote {out} ({verdict}); next: mjfuzzy check {out}", file=sys.stderr)
    return 0


def cmd_check(args) -> int:
    from .loop.preflight import preflight

    sc, plant = _build(args, preflight_run=False)
    findings = preflight(sc, plant)
    errors = [f for f in findings if f.level == "error"]
    warnings = [f for f in findings if f.level == "warning"]
    where = sc.source or sc.name
    print(f"{where} on {plant.name}:")
    for f in findings:
        if args.quiet and f.level == "note":
            continue
        print("  " + f.line())
    verdict = "problems" if errors else "ok"
    print(f"{verdict}: {len(errors)} error(s), {len(warnings)} warning(s); nothing was "
          "simulated")
    return 1 if errors else 0


def build_parser() -> argparse.ArgumentParser:
    from .loop.scenarios import INIT_CHOICES

    p = _Parser(prog="mjfuzzy", description="Indirect adaptive T-S fuzzy control of the paper's "
                "examples, on analytic and MuJoCo plants.")
    from . import __version__

    p.add_argument("--version", action="version", version=f"mjfuzzy {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True
    sp = sub.add_parser("list", help="list scenarios, rule layouts and plant kinds")
    sp.set_defaults(func=cmd_list)

    def controller_options(sp):
        sp.add_argument("scenario", help="scenario name (see 'mjfuzzy list') or the path of a "
                        "scenario file (.toml)")
        sp.add_argument("--steps", type=int, help="number of steps (default: the scenario's)")
        sp.add_argument("--delta", help="adaptation gain in (0, 2), or a schedule '1.5,200=0.5'")
        sp.add_argument("--x0", help="initial state, comma-separated (e.g. 0.3,0)")
        sp.add_argument("--rules", help="rule layout (pendulum: paper; arm: pairs, grid)")
        sp.add_argument("--init", default="scenario", choices=INIT_CHOICES,
                        help="initial estimates: the scenario's default, the paper's printed "
                             "matrices, the analytic Euler Jacobians, or the plant's own "
                             "(the MJCF's Te-step Jacobians on MuJoCo plants)")
        sp.add_argument("--seed", type=int, help="seed of the measurement noise (and, with "
                        "--episodes, of the perturbed starts)")
        sp.add_argument("--noise", type=float, help="measurement noise standard deviation")
        sp.add_argument("--u-max", type=float, help="actuator limit |u| <= U (default: none; "
                        "an MJCF actuator's own ctrlrange always applies)")
        sp.add_argument("--u-limits", help="asymmetric limits per input, LO:HI[,LO:HI...] "
                        "(instead of --u-max); write --u-limits=-5:10, so that -5 is not "
                        "read as an option")
        sp.add_argument("--no-schedule", action="store_true",
                        help="run without the scenario's parameter changes")
        sp.add_argument("--model", default="linear", choices=("linear", "affine"),
                        help="T-S local models: the paper's x+ = A_i x + B_i u (default), or "
                             "affine x+ = A_i x + B_i u + d_i with d_i estimated too and the "
                             "PDC offset that holds the origin (beyond the paper)")
        sp.add_argument("--eps-form", default="paper", choices=("paper", "regularized"),
                        help="eq. (15)'s step: as printed (default), or normalized by "
                             "1 + x'x + u'u, bounded near the origin (beyond the paper)")
        sp.add_argument("--dead-zone", type=float, help="no estimator update while "
                        "max |e_j| <= E (beyond the paper; default 0: none)")
        sp.add_argument("--controller", help="the controller: adaptive (the paper's law, "
                        "default), fixed (the same PDC on the nominal models, no update), "
                        "oracle (the PDC on the true plant's models), lqr (on the nominal "
                        "model at the origin; Q, R from the scenario's [controller]) or "
                        "python:MODULE:CLASS (yours)")
        sp.add_argument("--estimates", choices=("nominal", "true"),
                        help="where the controller's models come from: the nominal model "
                             "(default) or the true plant (an oracle start)")
        sp.add_argument("--engine", default="auto", choices=("auto", "numpy", "numba"),
                        help="the loop's math: compiled by numba (numba: equal to the "
                             "reference to round-off, 4-5x faster; the first run after an "
                             "install compiles for ~20 s, later runs load a cache in <1 s), "
                             "numpy calls (numpy: the reference), or auto (default): numba "
                             "where the run has a compiled version (the PDC controllers, "
                             "linear model, paper's eps), else numpy")

    def video_options(sp, flag=True):
        g = sp.add_argument_group("video (offscreen, MUJOCO_GL=egl by default)")
        if flag:
            g.add_argument("--video", action="store_true", help="also render a video into "
                           "videos/")
        g.add_argument("--fps", type=int, default=30, help="frames per second (default 30)")
        g.add_argument("--size", default="640x480", help="render size WxH (default 640x480)")
        g.add_argument("--camera", help="a camera of the scene by name (default: one framed "
                       "on the model's reach, from the side or from above)")
        g.add_argument("--force", action="store_true", help="replace a video file that "
                       "mjfuzzy did not write (default: refuse)")
        g.add_argument("--quality", default="auto", choices=("auto", "fast", "full"),
                       help="fast: no shadows, reflections, skybox or multisampling; auto: "
                            "fast on a software renderer (default)")

    def plant_options(sp, default="analytic"):
        sp.add_argument("--plant", choices=("analytic", "mujoco", "mjcf"),
                        help="analytic Euler model, the bundled MJCF in MuJoCo, or an MJCF "
                             f"model (default: {default}; a scenario file's own MJCF plant "
                             "where it has one)")
        sp.set_defaults(plant_default=default)
        byo = sp.add_argument_group("your own MJCF (--plant mjcf)")
        byo.add_argument("--plant-spec", help="JSON plant spec: xml, joints, actuators, dt, "
                         "substeps, integrator, masses")
        byo.add_argument("--mjcf", help="MJCF file")
        byo.add_argument("--joints", help="state joints NAME[:OFFSET[:SIGN]], comma-separated")
        byo.add_argument("--actuators", help="input actuators, comma-separated")
        byo.add_argument("--te", type=float, help="sampling period Te in s (default 0.01)")
        byo.add_argument("--substeps", type=int, help="physics steps per Te (default: Te / "
                         "the model's timestep)")
        byo.add_argument("--integrator", help="override the model's integrator (Euler, RK4, "
                         "implicit, implicitfast)")
        byo.add_argument("--mass", help="map scheduled masses to bodies: NAME=BODY[,...]")
        byo.add_argument("--schedule-mode", choices=("relative", "absolute"),
                         help="the scenario's mass changes as ratios of the model's own masses "
                              "(default: the paper's m 2 -> 4 kg doubles the model's) or as "
                              "the scenario's absolute values")

    sp = sub.add_parser("run", help="run one scenario and save trajectory, summary and figures")
    controller_options(sp)
    plant_options(sp)
    video_options(sp)
    sp.add_argument("--out", help="output directory (default: out/SCENARIO-PLANT)")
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

    sp = sub.add_parser("init", help="write a commented scenario file for an MJCF model "
                        "(joints, actuators, a default map, rules and poles)")
    sp.add_argument("model", help="the MJCF model (.xml)")
    sp.add_argument("--out", help="the scenario file to write (default: print it)")
    sp.add_argument("--force", action="store_true", help="replace --out if it exists")
    sp.add_argument("--rules", type=int, default=1, help="1: one rule at the origin "
                    "(default); N: N sets per premise joint over its range, all their rules")
    sp.add_argument("--premises", help="with --rules N: the joints the rules are on, "
                    "comma-separated (default: every state joint)")
    sp.add_argument("--bandwidth", type=float, default=1.0, help="closed-loop bandwidth in Hz; "
                    "the poles are exp(-2 pi f Te) (default 1)")
    sp.add_argument("--te", type=float, help="Te in s (default: the multiple of the model's "
                    "timestep nearest 0.01 s)")
    sp.set_defaults(func=cmd_init)

    sp = sub.add_parser("check", help="judge a scenario without simulating it: ranges, "
                        "controllability, equilibria, servos, thresholds (exit 1 on an error)")
    controller_options(sp)
    plant_options(sp)
    sp.add_argument("--quiet", action="store_true", help="only errors and warnings")
    sp.set_defaults(func=cmd_check)

    sp = sub.add_parser("video", help="simulate a scenario and render it offscreen to "
                        "videos/ (mp4 or gif)")
    controller_options(sp)
    plant_options(sp, default="mujoco")
    video_options(sp, flag=False)
    sp.add_argument("--out", help="video file, .mp4 or .gif (default: "
                    "videos/SCENARIO-PLANT.mp4)")
    sp.add_argument("--gif", action="store_true", help="write a gif instead of an mp4")
    sp.add_argument("--ghost", action="store_true", help="draw the analytic plant's run as a "
                    "translucent second copy")
    sp.add_argument("--plot", action="store_true", help="add a live plot panel (x, x_hat, u)")
    sp.set_defaults(func=cmd_video)

    sp = sub.add_parser("compare", help="the same controller on the analytic and the MuJoCo "
                        "plant: overlay figures, difference table, both trajectories")
    controller_options(sp)
    video_options(sp)
    sp.add_argument("--out", help="output directory (default: out/compare-SCENARIO)")
    sp.set_defaults(func=cmd_compare)

    sp = sub.add_parser("reproduce", help="both paper examples, all figures and a report")
    sp.add_argument("--out", default="out/reproduce", help="output directory "
                    "(default: out/reproduce)")
    sp.add_argument("--update-docs", action="store_true", help="also copy findings.md to "
                    "docs/findings.md and into the README (run from a checkout)")
    video_options(sp)
    sp.set_defaults(func=cmd_reproduce)

    def study_parser(name, func, text):  # the commands that run _study
        sp = sub.add_parser(name, help=text)
        sp.add_argument("--out", default=f"out/{name}", help="output directory (default: "
                        f"out/{name})")
        sp.add_argument("--update-docs", action="store_true", help=f"also write "
                        f"docs/{name}.md (run from a checkout; pinned numerics)")
        sp.set_defaults(func=func)

    study_parser("beyond", cmd_beyond, "beyond the paper on its examples: LMI certificates vs "
                 "eq. (22), LMI gain design vs placement, affine vs linear T-S")
    study_parser("robots", cmd_robots, "the shipped 4-state and underactuated scenarios and "
                 "dm_control's suite models, with the limits their models declare")

    sp = sub.add_parser("sweep", help="run (or resume) a model-mismatch sweep from a TOML file")
    sp.add_argument("spec", help="sweep file (TOML; see sweeps/*.toml)")
    sp.add_argument("--out", help="sweep folder (default: out/sweep-SPECNAME); rerun the same "
                    "command to resume it")
    where = sp.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="run on a local Dask cluster of N worker "
                       "processes (default: in this process)")
    where.add_argument("--scheduler", help="run on an existing Dask cluster: its scheduler "
                       "address, e.g. tcp://10.0.0.5:8786")
    sp.add_argument("--force", action="store_true", help="discard a store that holds another "
                    "sweep")
    sp.add_argument("--no-report", action="store_true", help="skip the figures and report.md")
    sp.add_argument("--max-cells", type=int, help="refuse sweeps of more cells than N "
                    "(default 100000: a grid's cells multiply)")
    sp.add_argument("--update-docs", action="store_true", help="also copy the report and "
                    "figures to docs/sweep-NAME-* (run from a checkout; pinned numerics)")
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("sweep-report", help="redraw a sweep's figures and report.md from its "
                        "store")
    sp.add_argument("dir", help="sweep folder (holding results.zarr)")
    sp.set_defaults(func=cmd_sweep_report)
    for name in ("run", "video", "compare", "reproduce", "beyond", "robots", "sweep",
                 "sweep-report"):
        sub.choices[name].add_argument(
            "--wait", action="store_true", help="if another mjfuzzy is writing the same "
            "output, wait for it to finish (default: refuse, naming its pid)")
    return p


class _Interrupt:
    """SIGINT: remember it, then raise KeyboardInterrupt as Python does.

    A terminal's Ctrl-C also reaches ffmpeg, which may die first; the failure that then
    surfaces (a broken pipe, a RenderError) is still reported as the interruption.
    """

    seen = False

    def __call__(self, signum, frame):
        type(self).seen = True
        raise KeyboardInterrupt


def main(argv=None) -> int:
    """Entry point of the ``mjfuzzy`` console script.

    Exit status: 0 done (whatever the run's outcome), 2 bad input (one line on stderr),
    3 ``run --strict`` and the run did not settle, 130 interrupted (Ctrl-C; no partial
    file is left under a final name), 141 the output's reader closed the pipe.
    """
    try:  # every command imports MuJoCo: a MUJOCO_GL that cannot load is one line
        from .plants.gl import import_mujoco

        import_mujoco()
    except MjfuzzyError as exc:
        sys.stderr.write(f"mjfuzzy: error: {exc}\n")
        return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    if getattr(args, "out", None) is not None and not str(args.out).strip():
        # an empty --out would fall back to the default folder, which was not asked for
        sys.stderr.write(f"mjfuzzy {args.command}: error: --out needs a folder or file name; "
                         f"got {args.out!r} (see 'mjfuzzy {args.command} --help')\n")
        return 2
    _Interrupt.seen = False
    previous = signal.signal(signal.SIGINT, _Interrupt())
    try:
        from .loop.outputs import owning

        with owning(getattr(args, "wait", False), args.command):  # one writer per target
            rc = args.func(args)
        sys.stdout.flush()  # a closed pipe fails here, inside the handler below
        return rc
    except BrokenPipeError:  # the reader went away (mjfuzzy list | head): no traceback
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # Python's flush at exit must not fail again
        return 141  # 128 + SIGPIPE, as a shell reports a command killed by it
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt) or _Interrupt.seen:
            wrote = getattr(args, "wrote", [])
            kept = ("the cells stored so far are kept; rerun the same command to resume"
                    if args.command == "sweep" else
                    f"{', '.join(map(str, wrote))} had been written whole; nothing else was "
                    "left under a final name" if wrote else
                    "nothing was left under a final name")
            sys.stderr.write(f"mjfuzzy {args.command}: interrupted; {kept}\n")
            return 130
        if isinstance(exc, MjfuzzyError):
            sys.stderr.write(f"mjfuzzy {args.command}: error: {exc}\n")
            return 2
        raise
    finally:
        signal.signal(signal.SIGINT, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
