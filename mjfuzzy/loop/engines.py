"""The loop's engines and monitors: which a run may ask for, and which it gets (the
compiled engine where the run has a compiled version, else the numpy reference)."""

from __future__ import annotations

from ..errors import ConfigError
from ..scenario.controller_choice import PDC_CONTROLLERS
from ..ts import kernels
from ..ts.placement import PolePlacer

__all__ = ["ENGINES", "MONITORS", "compiled_reason", "resolve_engine"]


#: ``full``: every per-step monitor array; ``summary``: only what the metrics and the
#: report use (per-episode numbers, computed exactly, no per-step arrays); ``off``: none.
MONITORS = ("full", "summary", "off")


#: ``numpy``: the package's numpy functions (the reference); ``numba``: the same math
#: compiled (:mod:`mjfuzzy.loop.compiled`), equal to round-off; ``auto`` (the default):
#: ``numba`` where the run has a compiled version, else ``numpy`` (the configuration
#: records which ran).
ENGINES = ("auto", "numpy", "numba")


def compiled_reason(scenarios, placer) -> str | None:
    """Why the runs ``scenarios`` (one controller) have no compiled version, or None."""

    sc0 = scenarios[0]
    if not kernels.available():
        return "numba is not installed"
    if sc0.controller not in PDC_CONTROLLERS:
        return f"controller {sc0.controller!r} runs on the numpy engine"
    if sc0.model == "affine":
        return "--model affine runs on the numpy engine"
    if any(sc.eps_form != "paper" or sc.dead_zone > 0 for sc in scenarios):
        return "--eps-form and --dead-zone run on the numpy engine"
    if placer is not None and type(placer) is not PolePlacer:
        return "a placer other than mjfuzzy's PolePlacer runs on the numpy engine"
    try:
        kernels.CompiledRules(sc0.rules)
    except ConfigError:
        return "a membership function without a compiled version runs on the numpy engine"
    return None


def resolve_engine(engine: str, scenarios, placer=None) -> str:
    """The engine a run uses: ``auto`` as ``numba`` where :func:`compiled_reason` finds
    nothing against it, else ``numpy``; ``numba`` where it cannot run is refused.

    Raises
    ------
    ConfigError
        An unknown engine, or ``numba`` for a run without a compiled version.
    """
    if engine not in ENGINES:
        raise ConfigError(f"engine must be one of {list(ENGINES)}; got {engine!r}")
    if engine == "numpy":
        return engine
    why = compiled_reason(scenarios, placer)
    if engine == "numba" and why is not None:
        raise ConfigError(f"{why}; drop --engine numba (the default, auto, picks numpy "
                          "there)")
    return "numpy" if why is not None else "numba"
