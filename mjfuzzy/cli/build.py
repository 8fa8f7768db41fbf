"""The scenario and plant a simulating command runs, from the shared options.

:func:`scenario_from_args` reads :func:`~mjfuzzy.cli.options.scenario_options`;
:func:`build` adds the plant of :func:`~mjfuzzy.cli.options.plant_options` (the bundled
models, or your own MJCF) and the preflight check; :func:`simulate_run` runs the result
with a progress bar. Every refusal is a :class:`~mjfuzzy.errors.ConfigError` naming the
option.
"""

from __future__ import annotations

import contextlib
import sys

from ..errors import ConfigError, MjfuzzyError
from ..scenario.validate import (
    check_dead_zone,
    check_dt,
    check_limits,
    check_noise,
    check_u_max,
    check_x0,
    whole,
)
from .values import parse_delta, parse_floats

__all__ = ["build", "check_steps", "report_findings", "scenario_from_args", "simulate_run",
           "status_line"]


def scenario_from_args(args):
    """The scenario of ``args.scenario`` with the options' changes applied.

    Parameters
    ----------
    args : argparse.Namespace
        A command's parsed options (:func:`~mjfuzzy.cli.options.scenario_options`).

    Returns
    -------
    Scenario
        The named or file scenario, ``--rules`` and ``--init`` applied, then every other
        option given.

    Raises
    ------
    ConfigError
        An option's value is out of range or does not fit the scenario.
    """
    # deferred: the scenario registry (MuJoCo, bundled models), only when a command runs
    from ..scenario.controller_choice import names_only
    from ..scenario.registry import get_scenario, with_init
    from ..ts.estimator import DeltaSchedule

    # --controller replaces the file's controller: that one is never imported, so the
    # file is read for names only and needs no consent
    replaced = getattr(args, "controller", None) is not None
    try:
        with names_only() if replaced else contextlib.nullcontext():
            sc = get_scenario(args.scenario, args.rules,
                              allow_python=getattr(args, "allow_python", False))
    except MjfuzzyError as exc:
        text = str(exc)
        if args.rules is None or "unknown rule layout" not in text:
            raise
        # the layout came from --rules, not from the file the loader names
        raise type(exc)(f"--rules: {text[text.index('unknown rule layout'):]}") from None
    sc = with_init(sc, args.init)
    changes = {}
    if args.delta is not None:
        changes["delta"] = parse_delta(args.delta)
        try:
            DeltaSchedule(changes["delta"])  # 0 < delta < 2, checked now
        except ConfigError as exc:  # the file's `delta` is named as "FILE: delta must ..."
            raise ConfigError(f"--delta: {exc}") from None
    if args.x0 is not None:
        changes["x0"] = check_x0(parse_floats(args.x0, "--x0"), "--x0", len(sc.x0))
    if args.seed is not None:
        changes["seed"] = whole(args.seed, "--seed")
    if args.noise is not None:
        changes["noise_std"] = check_noise(args.noise, "--noise")
    if args.u_max is not None:
        changes["u_max"] = check_u_max(args.u_max, "--u-max")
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
            pairs.append(check_limits(lo, hi, "--u-limits"))
        changes["u_limits"] = tuple(pairs)
    if getattr(args, "no_schedule", False):
        changes["schedule"] = {}
    if getattr(args, "model", "linear") != "linear":
        changes["model"] = args.model
    if getattr(args, "eps_form", "paper") != "paper":
        changes["eps_form"] = args.eps_form
    if getattr(args, "dead_zone", None) is not None:
        changes["dead_zone"] = check_dead_zone(args.dead_zone, "--dead-zone")
    if getattr(args, "controller", None) is not None:
        # deferred: the controllers (python:MODULE:CLASS imports yours), for --controller
        from ..scenario.controller_choice import check_controller

        try:
            changes["controller"] = check_controller(args.controller)
        except ConfigError as exc:  # a file's is named as "FILE: unknown controller ..."
            raise ConfigError(f"--controller: {exc}") from None
    if getattr(args, "estimates", None) is not None:
        changes["estimates"] = args.estimates
    return sc.replace(**changes) if changes else sc


def check_steps(args) -> None:
    """Refuse a ``--steps`` below 1.

    Parameters
    ----------
    args : argparse.Namespace
        The command's options.
    """
    if args.steps is not None:
        whole(args.steps, "--steps", low=1)


def _plant_spec(args):
    # deferred: the MJCF reader (MuJoCo), only for --plant mjcf
    from ..plants.mjcf import INTEGRATORS, PlantSpec, parse_joint_maps, parse_spec_file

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
    te = check_dt(args.te, "--te") if args.te is not None else 0.01
    substeps = whole(args.substeps, "--substeps", low=1) if args.substeps is not None else None
    if args.integrator is not None and args.integrator.lower() not in INTEGRATORS:
        raise ConfigError(f"--integrator must be one of {sorted(INTEGRATORS)}; got "
                          f"{args.integrator!r}")
    return PlantSpec(args.mjcf, parse_joint_maps(args.joints), actuators, te, substeps,
                     args.integrator, masses)


def _byo_flags(args) -> list[str]:
    """The your-own-MJCF options given, as flags (``["--mjcf", "--joints"]``)."""
    return [f"--{n.replace('_', '-')}" for n in ("plant_spec", "mjcf", "joints", "actuators",
                                                "te", "substeps", "integrator", "mass",
                                                "schedule_mode")
            if getattr(args, n, None) is not None]


def build(args, preflight_run: bool = True, progress: bool = False):
    """Scenario and plant from the run/compare options.

    Parameters
    ----------
    args : argparse.Namespace
        The command's options (:func:`~mjfuzzy.cli.options.scenario_options` and
        :func:`~mjfuzzy.cli.options.plant_options`). ``args.plant`` is set to the plant
        kind used; with ``preflight_run``, ``args.findings`` to the check's errors the run
        goes on despite (see :func:`report_findings`).
    preflight_run : bool
        Refuse the :mod:`~mjfuzzy.onboard.preflight` findings that make a run meaningless,
        and print its errors and warnings to stderr.
    progress : bool
        A progress bar on stderr over the stages (the scenario, the plant, the nominal
        models), shown once they take two seconds (a large model: ``check``).

    Returns
    -------
    tuple
        ``(scenario, plant)``: the scenario with the controller's models from the
        nominal plant, and the plant it runs on.
    """
    # deferred: the progress bar (tqdm), only when a command builds a plant
    from ..output.progress import progress_bar

    with progress_bar(3, f"reading {args.scenario}", unit="stage", enabled=progress) as bar:
        sc, plant = _build_plant(args, bar.update)
    if preflight_run:
        # deferred: the preflight check (MuJoCo), only when a command runs
        from ..onboard.preflight import preflight, refuse_problems

        findings = preflight(sc, plant)
        refuse_problems(findings, f"{sc.source}: " if sc.source else "")
        args.findings = [f for f in findings if f.level == "error"]
    return sc, plant


def report_findings(args) -> None:
    """After a run: the check's errors it ran despite (one line each, on stderr), so a run
    that could not settle says why.

    Parameters
    ----------
    args : argparse.Namespace
        The options :func:`build` stored ``findings`` into.
    """
    for f in getattr(args, "findings", ()):
        print(f"mjfuzzy: check found: {f.topic}: {f.text}", file=sys.stderr)


def _build_plant(args, stage=lambda: None):
    """Scenario and plant from the run/compare options."""
    # deferred: the scenario registry and the plants (MuJoCo), only when a command runs
    from ..scenario.registry import make_plant

    sc = scenario_from_args(args)
    stage()
    if sc.plant_spec is not None:  # a scenario file with its own MJCF plant
        if args.plant is None:
            args.plant = "mjcf"
        if args.plant != "mjcf" or _byo_flags(args):
            raise ConfigError(f"scenario {sc.name!r} brings its own MJCF plant ([plant] in "
                              f"{sc.source}); drop --plant {args.plant} "
                              f"{' '.join(_byo_flags(args))}".rstrip() + " or edit the file")
        # --init paper/analytic on such a file was refused by with_init already
        # deferred: the closed loop (MuJoCo), only when a command runs
        from ..loop.simulate import check_start

        try:
            plant = make_plant(sc, "mjcf")
            stage()
            check_start(sc, plant)
            sc = _nominal(sc, plant)
            stage()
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
        # deferred: your own MJCF as a plant (MuJoCo), only for --plant mjcf
        from ..scenario.byo import adapt_scenario, mjcf_plant

        plant = mjcf_plant(_plant_spec(args))
        stage()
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
        stage()
    # deferred: the closed loop (MuJoCo), only when a command runs
    from ..loop.simulate import check_start

    check_start(sc, plant)
    sc = _nominal(sc, plant)
    stage()
    return sc, plant


def _nominal(sc, plant):
    """The scenario with the controller's models from the nominal plant (here the plant
    as built: a run changes it only through its schedule, after k = 0)."""
    # deferred: the nominal models (MuJoCo linearization), only when a command runs
    from ..scenario.nominal import with_nominal

    return with_nominal(sc, plant)


def simulate_run(sc, plant, steps, label, monitor="full", engine="auto", placer=None):
    """One run, with a progress bar once it takes more than ~2 s.

    Parameters
    ----------
    sc : Scenario
        What to run.
    plant : Plant
        What it runs on.
    steps : int or None
        The number of steps (None: the scenario's).
    label : str
        The progress bar's label.
    monitor, engine, placer
        As :func:`mjfuzzy.loop.simulate.simulate` takes them.

    Returns
    -------
    Trajectory
        The run.
    """
    # deferred: the closed loop (MuJoCo) and its progress bar (tqdm), only for a run
    from ..loop.simulate import simulate
    from ..output.progress import progress_bar

    n = sc.steps if steps is None else steps
    with progress_bar(n, label) as bar:
        return simulate(sc, plant, steps=steps, progress=lambda k, _: bar.update(k - bar.n),
                        monitor=monitor, engine=engine, placer=placer)


def status_line(sc, plant, m) -> str:
    """``"pendulum/paper on pendulum-analytic: settled at k=28 ..."``: one run's outcome.

    Parameters
    ----------
    sc : Scenario
        The scenario run.
    plant : Plant
        The plant it ran on.
    m : dict
        The run's metrics (:meth:`~mjfuzzy.loop.results.Trajectory.metrics`).

    Returns
    -------
    str
        The line a command prints.
    """
    # deferred: the run records (loop.results), only after a run
    from ..loop.results import describe_outcome

    return f"{sc.name}/{sc.layout} on {plant.name}: {describe_outcome(m)}"
