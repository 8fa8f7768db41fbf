"""``mjfuzzy check SCENARIO``: judge a scenario on its plant without simulating it.

``check`` runs no code of the file's: a ``python:MODULE:CLASS`` controller is reported
(what a run would import), never imported, with ``--allow-python`` or without.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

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
    from ..onboard.preflight import Finding, preflight
    from ..scenario.controller_choice import names_only

    with names_only():  # no user controller is imported, whatever names one
        sc, plant = build(args, preflight_run=False, progress=True)  # a large model: a bar
        findings = preflight(sc, plant)
    code = _python_finding(sc, args)
    if code is not None:
        findings.insert(0, Finding("warning", "controller", code))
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


def _python_finding(sc, args) -> str | None:
    """What a ``python:`` controller would import on a run (nothing for the others);
    looked up without importing it."""
    # deferred: the controllers, only when the command runs
    from ..scenario.controller_choice import ALLOW_PYTHON_ENV, python_allowed, user_target

    target = user_target(sc.controller)
    if target is None:
        return None
    module, cls_name = target
    if module.endswith(".py"):
        found = "found" if Path(module).is_file() else "not found: a run would fail"
        what = f"execute the file {module} ({found})"
    else:
        top = module.split(".")[0]
        try:  # the top-level package only: finding a submodule imports its parents
            known = importlib.util.find_spec(top) is not None
        except (ImportError, ValueError):
            known = False
        what = (f"import the module {module} ({top} is installed)" if known
                else f"import the module {module} ({top} is not installed: a run would fail)")
    text = (f"{sc.controller}: a run would {what} and run its class {cls_name}; check "
            "imported nothing")
    if getattr(args, "controller", None) is not None:
        return f"--controller {text}"
    if python_allowed(getattr(args, "allow_python", False)):
        return f"{text} (consent given: run, video and compare would)"
    return (f"{text}; run, video and compare refuse this file without --allow-python "
            f"(or {ALLOW_PYTHON_ENV}=1): read {module} first")
