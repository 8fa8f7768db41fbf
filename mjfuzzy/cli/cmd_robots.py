"""``mjfuzzy robots``: the shipped 4-state and underactuated scenarios and dm_control's
suite models, with the limits their models declare, as ``OUT/robots.md``."""

from __future__ import annotations

from .study import add_study_parser, run_study

__all__ = ["add_command", "cmd_robots"]


def add_command(sub) -> None:
    """Add ``robots`` (a study: ``--out``, ``--update-docs``, ``--wait``).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    add_study_parser(sub, "robots", cmd_robots, "the shipped 4-state and underactuated "
                     "scenarios and dm_control's suite models, with the limits their models "
                     "declare")


def cmd_robots(args) -> int:
    """Run the study's runs, write its page and print it.

    Parameters
    ----------
    args : argparse.Namespace
        ``robots``'s options.

    Returns
    -------
    int
        0.
    """
    # deferred: the study (MuJoCo, dm_control), only when the command runs
    from ..studies.robots import ROBOT_RUNS, robot_runs, robots_markdown

    return run_study(args, "robots", len(ROBOT_RUNS), robot_runs, robots_markdown, show=True)
