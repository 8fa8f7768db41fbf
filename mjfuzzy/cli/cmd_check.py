"""``mjfuzzy check SCENARIO``: judge a scenario on its plant without simulating it."""

from __future__ import annotations

from .build import build
from .options import plant_options, scenario_options

__all__ = ["add_command", "cmd_check"]


def add_command(sub) -> None:
    """Add ``check``: the scenario and plant options, ``--quiet``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    sp = sub.add_parser("check", help="judge a scenario without simulating it: ranges, "
                        "controllability, equilibria, servos, thresholds (exit 1 on an error)")
    scenario_options(sp)
    plant_options(sp)
    sp.add_argument("--quiet", action="store_true", help="only errors and warnings")
    sp.set_defaults(func=cmd_check)


def cmd_check(args) -> int:
    """Print the preflight findings of the scenario on its plant.

    Parameters
    ----------
    args : argparse.Namespace
        ``check``'s options.

    Returns
    -------
    int
        1 if a finding is an error, else 0.
    """
    # deferred: the preflight check (MuJoCo), only when the command runs
    from ..loop.preflight import preflight

    sc, plant = build(args, preflight_run=False)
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
