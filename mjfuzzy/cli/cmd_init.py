"""``mjfuzzy init MODEL``: write a commented scenario file for an MJCF model."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ..errors import ConfigError

__all__ = ["add_command", "cmd_init"]


def add_command(sub) -> None:
    """Add ``init``: the model, ``--out``, ``--force`` and what the file's defaults are.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the top-level parser.
    """
    sp = sub.add_parser("init", help="write a commented scenario file for an MJCF model "
                        "(joints, actuators, a default map, rules and poles)")
    sp.add_argument("model", help="the MJCF model (.xml)")
    sp.add_argument("--out", help="the scenario file to write (default: print it)")
    sp.add_argument("--force", action="store_true", help="replace --out if it exists")
    sp.add_argument("--rules", type=int, default=1, help="1: one rule at the origin "
                    "(default); N: N sets per premise joint over its range, all their rules")
    sp.add_argument("--premises", help="with --rules N: the joints the rules are on, "
                    "comma-separated (default: every state joint)")
    sp.add_argument("--bandwidth", type=float, help="closed-loop bandwidth in Hz; the poles "
                    "are exp(-2 pi f Te) (default: the fastest up to 1 Hz whose first command "
                    "from x0 fits the input limits)")
    sp.add_argument("--te", type=float, help="Te in s (default: the multiple of the model's "
                    "timestep nearest 0.01 s)")
    sp.add_argument("--keyframe", help="a <key> of the model (name, or #K): the operating "
                    "point is its pose and every episode starts from it (default: qpos0; "
                    "the file's header lists the model's keyframes)")
    sp.set_defaults(func=cmd_init)


def cmd_init(args) -> int:
    """Write (or print) the scenario file; the check's errors and warnings go to stderr.

    Parameters
    ----------
    args : argparse.Namespace
        ``init``'s options.

    Returns
    -------
    int
        0 (a file with problems is still written, its header listing them).
    """
    # deferred: the scenario-file writer (MuJoCo), only when the command runs
    from ..onboard.init_file import scenario_text

    out = Path(args.out) if args.out else None
    if out is not None and out.is_dir():
        raise ConfigError(f"--out {out} is a folder; give the scenario file's name (e.g. "
                          f"{out / 'robot.toml'})")
    if out is not None and (out.exists() or out.is_symlink()):
        _check_replaceable(out, Path(args.model), args.force)
    premises = tuple(p.strip() for p in args.premises.split(",") if p.strip()) \
        if args.premises else None
    if out is not None and not out.parent.is_dir():
        raise ConfigError(f"--out {out}: folder {out.parent} does not exist")
    findings = []
    text = scenario_text(args.model, out, rules=args.rules, bandwidth=args.bandwidth,
                         premises=premises, te=args.te, findings=findings,
                         progress=True, keyframe=args.keyframe)
    if out is None:
        sys.stdout.write(text)
    else:
        # deferred: the output folders, only when a file is written
        from ..output.staging import staged_file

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


def _check_replaceable(out: Path, model: Path, force: bool) -> None:
    """Refuse an existing ``--out`` that is the model itself (even with ``--force``: the
    scenario would replace the model it points at), that is not a scenario file ``init``
    wrote (its first line says so: :data:`~mjfuzzy.onboard.init_file.MARK`), or, without
    ``--force``, any existing file."""
    # deferred: the mark init writes (loop.init_file imports MuJoCo)
    from ..onboard.init_file import written_by_init

    try:
        same = model.exists() and os.path.samefile(out, model)
    except OSError:
        same = False
    if same:
        raise ConfigError(f"--out {out} is the model {model} itself: the scenario would "
                          "replace the model it points at (--force does not apply); give "
                          f"the scenario its own name, e.g. --out {model.with_suffix('.toml')}")
    if not force:
        raise ConfigError(f"{out} exists; give another --out or --force to replace it")
    if not written_by_init(out):
        raise ConfigError(f"--out {out} exists and is not a scenario file mjfuzzy init "
                          "wrote (its first line would say so), so --force does not replace "
                          "it; give another --out, or move the file away yourself")
