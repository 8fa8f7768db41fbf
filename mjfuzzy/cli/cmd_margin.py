"""``mjfuzzy margin SCENARIO --axis KEY --controllers a,b --out DIR``: each controller's
breaking point along one axis."""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from .options import allow_python_option, wait_option

__all__ = ["add_command", "cmd_margin"]


def add_command(sub) -> None:
    """Add ``margin``: the scenario, ``--axis``, ``--controllers``, ``--target``,
    ``--episodes``, ``--steps``, ``--plant``, ``--x0-spread``, ``--seed``, ``--range``,
    ``--tolerance``, ``--out``, ``--no-figures``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    sp = sub.add_parser("margin", help="each controller's breaking point along one axis "
                        "(bracketing and bisection on batched, paired episodes)")
    sp.add_argument("scenario", help="a scenario name (mjfuzzy list) or file (.toml)")
    sp.add_argument("--axis", required=True, help="any numeric sweep axis: a parameter (m), "
                    "a model field (body_mass:pole, actuator_gear:slide), delay, noise, "
                    "u_max, delta, a disturbance's size (disturbances.0.force), ...")
    sp.add_argument("--controllers", required=True, help="comma-separated, e.g. "
                    "adaptive,fixed,lqr")
    sp.add_argument("--target", type=float, default=0.9, help="a value passes when the "
                    "settled fraction's Wilson 95%% lower bound is at least this (default 0.9)")
    sp.add_argument("--episodes", type=int, default=64, help="episodes per value, the same "
                    "starts for every value and controller (default 64)")
    sp.add_argument("--steps", type=int, help="steps per episode (default: the scenario's)")
    sp.add_argument("--plant", choices=("analytic", "mujoco"), help="the true plant "
                    "(default: a scenario file's own MJCF, else the analytic model)")
    sp.add_argument("--x0-spread", type=float, default=0.05, help="the starts: x0 perturbed "
                    "uniformly within +-this per state (default 0.05)")
    sp.add_argument("--seed", type=int, default=0, help="the starts' and noise's seed")
    sp.add_argument("--range", help="LOW,HIGH: the search range in the axis's units (a "
                    "scale for parameters, model fields and whole disturbances; default "
                    "0.01,100 for scales, 0,100 for a push, 0,50 for delay)")
    sp.add_argument("--tolerance", type=float, default=0.02, help="stop bisecting at this "
                    "relative width (default 0.02)")
    sp.add_argument("--out", required=True, help="the folder to write")
    sp.add_argument("--no-figures", action="store_true", help="no margin.png")
    allow_python_option(sp)
    sp.set_defaults(func=cmd_margin)
    wait_option(sp)


def _range(text):
    if text is None:
        return None
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 2:
        raise ConfigError(f"--range takes LOW,HIGH (two numbers); got {text!r}")
    try:
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise ConfigError(f"--range takes LOW,HIGH (two numbers); got {text!r}") from None


def cmd_margin(args) -> int:
    """Search, then write ``margin.json``, ``episodes.npz``, ``margin.md`` and (unless
    ``--no-figures``) ``margin.png`` into ``--out``.

    Parameters
    ----------
    args : argparse.Namespace
        ``margin``'s options.

    Returns
    -------
    int
        0.
    """
    # deferred: the sweep stack and the figures, only when the command runs
    from ..output.staging import check_dir, staged_dir
    from ..studies.margin.report import summary_lines, write_margin
    from ..studies.margin.run import run_margin
    from ..studies.margin.setup import resolve_margin

    out = check_dir(Path(args.out))
    ms = resolve_margin(args.scenario, args.axis, args.controllers.split(","),
                        plant=args.plant, steps=args.steps, episodes=args.episodes,
                        x0_spread=args.x0_spread, seed=args.seed, value_range=_range(args.range),
                        target=args.target, tol=args.tolerance,
                        allow_python=args.allow_python)
    lines = ms.lines()
    print(f"margin of {', '.join(ms.controllers)} along {ms.axis} "
          f"({'scale' if ms.scale else 'value'}, nominal {ms.nominal:g}; "
          f"{' and '.join(lines)} to {ms.low:g} .. {ms.high:g}): {ms.episodes} episodes per "
          f"value, target {ms.target:g} -> {out}", flush=True)
    record, evals = run_margin(ms)
    record["command"] = ["mjfuzzy", *getattr(args, "argv", [])]
    log = any(line.log for line in lines.values())
    with staged_dir(out) as tmp:
        write_margin(tmp, record, evals.arrays(), args.scenario, not args.no_figures, log)
    for line in summary_lines(record):
        print(line)
    print(f"wrote {out}/ (margin.md, margin.json{'' if args.no_figures else ', margin.png'})")
    return 0
