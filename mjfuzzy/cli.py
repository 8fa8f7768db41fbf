"""Command line: a thin layer over the scenario registry (no logic of its own).

``mjfuzzy list | run SCENARIO | reproduce``; ``mjfuzzy COMMAND --help`` for options.
Usage and input errors print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import ConfigError, MjfuzzyError

__all__ = ["main", "parse_delta", "parse_floats"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse prints the usage block)
        sys.stderr.write(f"{self.prog}: error: {message} (see '{self.prog} --help')\n")
        sys.exit(2)


def parse_floats(text: str, name: str) -> tuple[float, ...]:
    """``"0.3,0"`` -> ``(0.3, 0.0)``."""
    try:
        return tuple(float(v) for v in text.replace(" ", "").split(",") if v != "")
    except ValueError:
        raise ConfigError(f"{name} must be comma-separated numbers like 0.3,0; got {text!r}") \
            from None


def parse_delta(text: str):
    """``"1.0"`` -> 1.0; ``"1.5,200=0.5"`` -> ``{0: 1.5, 200: 0.5}`` (delta from k=200)."""
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        if len(parts) == 1 and "=" not in parts[0]:
            return float(parts[0])
        table = {}
        for i, p in enumerate(parts):
            if "=" in p:
                k, v = p.split("=")
                table[int(k)] = float(v)
            elif i == 0:
                table[0] = float(p)
            else:
                raise ValueError
        return table
    except ValueError:
        raise ConfigError(f"--delta must be a number in (0, 2) or a schedule like "
                          f"'1.5,200=0.5'; got {text!r}") from None


def _scenario_from_args(args):
    from .scenarios import get_scenario, with_init

    sc = with_init(get_scenario(args.scenario, args.rules), args.init)
    changes = {}
    if args.delta is not None:
        changes["delta"] = parse_delta(args.delta)
    if args.x0 is not None:
        x0 = parse_floats(args.x0, "--x0")
        if len(x0) != len(sc.x0):
            raise ConfigError(f"--x0 needs {len(sc.x0)} values for {sc.name}; got {len(x0)}")
        changes["x0"] = x0
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.noise is not None:
        if args.noise < 0:
            raise ConfigError(f"--noise must be >= 0; got {args.noise}")
        changes["noise_std"] = args.noise
    if args.u_max is not None:
        if args.u_max <= 0:
            raise ConfigError(f"--u-max must be > 0; got {args.u_max}")
        changes["u_max"] = args.u_max
    return sc.replace(**changes) if changes else sc


def _check_writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"cannot write to output directory {out}: {exc.strerror}; choose "
                          "another --out") from None


def cmd_list(args) -> int:
    from .scenarios import PLANT_KINDS, SCENARIO_LAYOUTS, get_scenario

    for name, layouts in SCENARIO_LAYOUTS.items():
        sc = get_scenario(name)
        print(f"{name:10s} {sc.description}")
        print(f"{'':10s} rule layouts: {', '.join(layouts)} (default {sc.layout}); "
              f"{sc.steps} steps; Te = {sc.dt} s")
    print(f"plants: {', '.join(sorted(PLANT_KINDS))}")
    return 0


def _plant_spec(args):
    from .mjcf import PlantSpec, parse_joint_maps, parse_spec_file

    if args.plant_spec:
        return parse_spec_file(args.plant_spec)
    if not (args.mjcf and args.joints and args.actuators):
        raise ConfigError("--plant mjcf needs --plant-spec FILE, or --mjcf PATH with --joints "
                          "and --actuators")
    masses = {}
    for item in (t for t in (args.mass or "").split(",") if t.strip()):
        if "=" not in item:
            raise ConfigError(f"--mass must be NAME=BODY[,NAME=BODY]; got {item!r}")
        k, v = item.split("=", 1)
        masses[k.strip()] = v.strip()
    actuators = tuple(a.strip() for a in args.actuators.split(",") if a.strip())
    return PlantSpec(args.mjcf, parse_joint_maps(args.joints), actuators,
                     args.te if args.te is not None else 0.01, args.substeps, args.integrator,
                     masses)


def _build(args):
    """Scenario and plant from the run/compare options."""
    from .scenarios import make_plant

    sc = _scenario_from_args(args)
    if args.plant == "mjcf":
        from .byo import adapt_scenario, mjcf_plant

        plant = mjcf_plant(_plant_spec(args))
        sc = adapt_scenario(sc, plant, keep_schedule=not args.no_schedule)
    else:
        if args.mjcf or args.plant_spec:
            raise ConfigError("--mjcf/--plant-spec need --plant mjcf")
        if args.no_schedule:
            sc = sc.replace(schedule={})
        plant = make_plant(sc, args.plant)
    return sc, plant


def cmd_run(args) -> int:
    from .figures import paper_figures
    from .simulate import simulate

    if args.steps is not None and args.steps < 1:
        raise ConfigError(f"--steps must be >= 1; got {args.steps}")
    out = Path(args.out or f"out/{args.scenario}-{args.plant}")
    _check_writable(out)
    sc, plant = _build(args)
    tr = simulate(sc, plant, steps=args.steps)
    tr.save(out)
    if not args.no_figures:
        paper_figures(tr, out)
    m = tr.metrics()
    print(f"{sc.name}/{sc.layout} on {plant.name}: {m['status']}"
          + (f" at k={m['diverged_step']}" if m["diverged_step"] is not None else "")
          + f", settle k={m['settle_step']}, final |x|={m['final_norm_x']:.3g}, "
            f"max |u|={m['max_abs_u']:.4g}; wrote {out}/")
    return 0


def cmd_compare(args) -> int:
    from .compare import compare

    if args.steps is not None and args.steps < 1:
        raise ConfigError(f"--steps must be >= 1; got {args.steps}")
    out = Path(args.out or f"out/compare-{args.scenario}")
    _check_writable(out)
    sc = _scenario_from_args(args)
    if args.no_schedule:
        sc = sc.replace(schedule={})
    result = compare(sc, out, steps=args.steps)
    print(result["markdown"])
    print(f"wrote {out}/ (comparison.md, comparison.json, overlay.png, analytic/, mujoco/)")
    return 0


def cmd_reproduce(args) -> int:
    from .reproduce import reproduce

    out = Path(args.out)
    _check_writable(out)
    report = reproduce(out, log=lambda s: print(s, flush=True))
    print(f"report: {report}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .scenarios import INIT_CHOICES

    p = _Parser(prog="mjfuzzy", description="Indirect adaptive T-S fuzzy control of the paper's "
                "examples, on analytic and MuJoCo plants.")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True
    sp = sub.add_parser("list", help="list scenarios, rule layouts and plant kinds")
    sp.set_defaults(func=cmd_list)

    def controller_options(sp):
        sp.add_argument("scenario", help="scenario name (see 'mjfuzzy list')")
        sp.add_argument("--steps", type=int, help="number of steps (default: the scenario's)")
        sp.add_argument("--delta", help="adaptation gain in (0, 2), or a schedule '1.5,200=0.5'")
        sp.add_argument("--x0", help="initial state, comma-separated (e.g. 0.3,0)")
        sp.add_argument("--rules", help="rule layout (pendulum: paper; arm: pairs, grid)")
        sp.add_argument("--init", default="scenario", choices=INIT_CHOICES,
                        help="initial estimates: the scenario's default, the paper's printed "
                             "matrices, the analytic Euler Jacobians, or the plant's own "
                             "(the MJCF's Te-step Jacobians on MuJoCo plants)")
        sp.add_argument("--seed", type=int, help="seed of the measurement noise")
        sp.add_argument("--noise", type=float, help="measurement noise standard deviation")
        sp.add_argument("--u-max", type=float, help="actuator limit |u| <= U (default: none)")
        sp.add_argument("--no-schedule", action="store_true",
                        help="run without the scenario's parameter changes")

    sp = sub.add_parser("run", help="run one scenario and save trajectory, summary and figures")
    controller_options(sp)
    sp.add_argument("--plant", default="analytic", choices=("analytic", "mujoco", "mjcf"),
                    help="analytic Euler model, the bundled MJCF in MuJoCo, or your own MJCF "
                         "(default: analytic)")
    byo = sp.add_argument_group("your own MJCF (--plant mjcf)")
    byo.add_argument("--plant-spec", help="JSON plant spec: xml, joints, actuators, dt, "
                     "substeps, integrator, masses")
    byo.add_argument("--mjcf", help="MJCF file")
    byo.add_argument("--joints", help="state joints NAME[:OFFSET[:SIGN]], comma-separated")
    byo.add_argument("--actuators", help="input actuators, comma-separated")
    byo.add_argument("--te", type=float, help="sampling period Te in s (default 0.01)")
    byo.add_argument("--substeps", type=int, help="physics steps per Te (default: Te / the "
                     "model's timestep)")
    byo.add_argument("--integrator", help="override the model's integrator (Euler, RK4, "
                     "implicit, implicitfast)")
    byo.add_argument("--mass", help="map scheduled masses to bodies: NAME=BODY[,NAME=BODY]")
    sp.add_argument("--out", help="output directory (default: out/SCENARIO-PLANT)")
    sp.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("compare", help="the same controller on the analytic and the MuJoCo "
                        "plant: overlay figures, difference table, both trajectories")
    controller_options(sp)
    sp.add_argument("--out", help="output directory (default: out/compare-SCENARIO)")
    sp.set_defaults(func=cmd_compare)

    sp = sub.add_parser("reproduce", help="both paper examples, all figures and a report")
    sp.add_argument("--out", default="out/reproduce", help="output directory "
                    "(default: out/reproduce)")
    sp.set_defaults(func=cmd_reproduce)
    return p


def main(argv=None) -> int:
    """Entry point of the ``mjfuzzy`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except MjfuzzyError as exc:
        sys.stderr.write(f"mjfuzzy {args.command}: error: {exc}\n")
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
