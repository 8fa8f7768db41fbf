"""``mjfuzzy list``: the shipped scenarios, their rule layouts, and the plant kinds."""

from __future__ import annotations

from pathlib import Path

from ..errors import MjfuzzyError

__all__ = ["PLANT_HELP", "add_command", "cmd_list"]

#: What each ``--plant`` kind is, for ``mjfuzzy list``.
PLANT_HELP = {
    "analytic": "the paper's explicit-Euler models (eq. 28, §4.2)",
    "mujoco": "the bundled MJCF models (models/cartpole, models/arm) simulated by MuJoCo",
    "mjcf": "an MJCF model: a scenario file's own (the default for those), or yours with "
            "--mjcf FILE --joints ... --actuators ... or --plant-spec",
}


def add_command(sub) -> None:
    """Add ``list`` (no options).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    sp = sub.add_parser("list", help="list scenarios, rule layouts and plant kinds")
    sp.set_defaults(func=cmd_list)


def cmd_list(args) -> int:
    """Print every shipped scenario (two lines each) and the plant kinds.

    Parameters
    ----------
    args : argparse.Namespace
        ``list``'s options (none).

    Returns
    -------
    int
        0; a scenario file that cannot be read is one line of the listing.
    """
    # deferred: the scenario files and registry (MuJoCo), only when the command runs
    from ..scenario.reader import shipped_scenarios
    from ..scenario.registry import get_scenario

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
