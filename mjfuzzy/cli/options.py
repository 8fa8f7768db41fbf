"""The option groups several commands share, each defined once.

* :func:`scenario_options`: the scenario and its controller (``run``, ``check``,
  ``video``, ``compare``);
* :func:`plant_options`: ``--plant`` and your own MJCF (``run``, ``check``, ``video``);
* :func:`video_options`: offscreen rendering (``run``, ``video``, ``compare``,
  ``reproduce``);
* :func:`out_dir_option`: ``--out`` as an output directory (``run``, ``compare``,
  ``reproduce``, ``beyond``, ``robots``);
* :func:`update_docs_option`: ``--update-docs`` (``reproduce``, ``beyond``, ``robots``,
  ``sweep``);
* :func:`wait_option`: ``--wait`` (``run``, ``video``, ``compare``, ``reproduce``,
  ``beyond``, ``robots``, ``sweep``, ``sweep-report``);
* :func:`allow_python_option`: ``--allow-python`` (every command that reads a scenario
  file, a sweep file or a sweep's store: ``run``, ``check``, ``video``, ``compare``,
  ``sweep``, ``sweep-report``).

The order in which a command calls them is the order of its ``--help``.
"""

from __future__ import annotations

import argparse

__all__ = ["allow_python_option", "out_dir_option", "plant_options", "scenario_options",
           "update_docs_option", "video_options", "wait_option"]


def scenario_options(sp: argparse.ArgumentParser) -> None:
    """The scenario (a positional) and the options that change it or its controller.

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The command's parser; the options join its ungrouped ones. They are read back by
        :func:`mjfuzzy.cli.build.scenario_from_args`.
    """
    # deferred: the scenario registry (MuJoCo), not on `import mjfuzzy.cli` (parse_delta)
    from ..scenario.registry import INIT_CHOICES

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
    sp.add_argument("--step-timeout", type=float, metavar="SECONDS",
                    help="a python: controller's act() (and observe()) calls: each must "
                         "return within SECONDS, or the run stops in one line (default: "
                         "$MJFUZZY_STEP_TIMEOUT, else 10; 0: no limit)")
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
    allow_python_option(sp)


def allow_python_option(sp: argparse.ArgumentParser) -> None:
    """``--allow-python``: consent to a file's ``python:`` controller.

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The command's parser; read back as ``args.allow_python`` by the file loaders'
        callers (:func:`mjfuzzy.cli.build.scenario_from_args`, ``sweep``).
    """
    sp.add_argument("--allow-python", action="store_true",
                    help="let a scenario file, sweep file or sweep store that names a "
                         "python:MODULE:CLASS controller import and run that module "
                         "(default: refuse the file; MJFUZZY_ALLOW_PYTHON=1 in the "
                         "environment does the same, no other value; --controller "
                         "python:... on the command line needs no flag; check never "
                         "imports; see docs/security.md)")


def video_options(sp: argparse.ArgumentParser, flag: bool = True) -> None:
    """The group "video (offscreen, ...)": frame rate, size, camera, quality, ``--force``.

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The command's parser. The options are read back by
        :func:`mjfuzzy.cli.videos.render_options` and :func:`~mjfuzzy.cli.videos.prepare_video`.
    flag : bool
        Add ``--video`` (render a video besides the command's own output); ``video``
        itself, which always renders one, has none.
    """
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


def plant_options(sp: argparse.ArgumentParser, default: str = "analytic") -> None:
    """``--plant`` (ungrouped) and the group "your own MJCF (--plant mjcf)".

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The command's parser. The options are read back by
        :func:`mjfuzzy.cli.build.build`.
    default : str
        The plant when neither ``--plant`` nor the scenario file names one (kept as
        ``args.plant_default``).
    """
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


def out_dir_option(sp: argparse.ArgumentParser, shown: str, default: str | None = None) -> None:
    """``--out`` as the command's output directory.

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The command's parser.
    shown : str
        The default as the help names it (``"out/SCENARIO-PLANT"``).
    default : str or None
        The default value, where it does not depend on the scenario; None: the command
        derives it (``args.out`` stays None).
    """
    sp.add_argument("--out", default=default, help=f"output directory (default: {shown})")


def update_docs_option(sp: argparse.ArgumentParser, text: str) -> None:
    """``--update-docs``: also publish the output into the checkout's docs/.

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The command's parser.
    text : str
        Its help: what it writes, and where it must run from.
    """
    sp.add_argument("--update-docs", action="store_true", help=text)


def wait_option(sp: argparse.ArgumentParser) -> None:
    """``--wait``: queue behind another mjfuzzy writing the same output.

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The command's parser; ``--wait`` (no limit) or ``--wait SECONDS`` is its last
        option. :func:`mjfuzzy.cli.main` hands it to :func:`mjfuzzy.output.locks.owning`.
    """
    sp.add_argument("--wait", nargs="?", const=True, default=False, type=_seconds,
                    metavar="SECONDS", help="if another mjfuzzy is writing the same "
                    "output, wait for it to finish: without a limit, or at most SECONDS "
                    "(default: refuse, naming its pid)")


def _seconds(text: str) -> float:
    """``--wait``'s limit: a positive, finite number of seconds."""
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None:  # `run --wait pendulum`: the scenario read as the limit
        raise argparse.ArgumentTypeError(
            f"expected a number of seconds, got {text!r}; a --wait without a limit goes "
            "after the scenario (and the other names)")
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number of seconds > 0 (or nothing: no "
                                         f"limit), got {text!r}")
    return value
