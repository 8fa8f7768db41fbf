"""``mjfuzzy beyond``: beyond the paper on its examples (LMI certificates vs eq. (22), LMI
gain design vs placement, affine vs linear T-S), as ``OUT/beyond.md``."""

from __future__ import annotations

from .study import add_study_parser, run_study

__all__ = ["add_command", "cmd_beyond"]


def add_command(sub) -> None:
    """Add ``beyond`` (a study: ``--out``, ``--update-docs``, ``--wait``).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    add_study_parser(sub, "beyond", cmd_beyond, "beyond the paper on its examples: LMI "
                     "certificates vs eq. (22), LMI gain design vs placement, affine vs "
                     "linear T-S")


def cmd_beyond(args) -> int:
    """Run the study's 12 runs and write its page.

    Parameters
    ----------
    args : argparse.Namespace
        ``beyond``'s options.

    Returns
    -------
    int
        0.
    """
    # deferred: the study (MuJoCo, cvxpy), only when the command runs
    from ..studies.beyond import beyond_figures, beyond_markdown, beyond_runs

    return run_study(args, "beyond", 12, beyond_runs, beyond_markdown,
                     figures=beyond_figures)
