"""Many episodes at once: :func:`simulate_batch` and the batch plants it builds.

Each episode is a :class:`~mjfuzzy.scenario.registry.Scenario`; they share the rule base,
the poles and Te, and may differ in anything else: x0, noise and its seed, the physical
parameters and their schedule, delta, the actuator limit, the initial estimates. All run
in lock-step through the loop that :func:`~mjfuzzy.loop.simulate.simulate` runs for one
(:mod:`mjfuzzy.loop.lockstep`), so episode i of a batch equals ``simulate`` of scenario i.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import ConfigError
from ..plants.base import AnalyticPlant
from ..plants.batch import AnalyticBatch, MujocoBatch
from ..plants.mujoco_plant import MujocoPlant
from ..scenario.registry import Scenario, make_plant
from .lockstep import run_lockstep
from .results import BatchTrajectory

__all__ = ["simulate_batch", "make_batch_plant", "perturbed"]


def make_batch_plant(scenarios: Sequence[Scenario], kind="analytic", nthread: int = 0):
    """The batch plant of ``kind`` ("analytic", "mujoco", or a plant object to copy, e.g.
    your own MJCF's :class:`~mjfuzzy.plants.mujoco_plant.MujocoPlant`) for ``scenarios``,
    each row with its scenario's parameters."""
    proto = make_plant(scenarios[0], kind) if isinstance(kind, str) else kind
    params = [sc.params for sc in scenarios]
    if isinstance(proto, AnalyticPlant):
        return AnalyticBatch(proto, params)

    if isinstance(proto, MujocoPlant):
        return MujocoBatch(proto, params, nthread=nthread)
    raise ConfigError(f"no batched version of plant {getattr(proto, 'name', proto)!r}; batch "
                      "an analytic or a MuJoCo plant, or loop over simulate()")


def simulate_batch(scenarios: Sequence[Scenario] | Scenario, kind="analytic", *,
                   steps: int | None = None, monitor: str = "full", nthread: int = 0,
                   placer=None, progress=None, engine: str = "auto") -> BatchTrajectory:
    """Run episodes in lock-step.

    Parameters
    ----------
    scenarios : Scenario or sequence of Scenario
        One per episode.
    kind : str or plant
        ``"analytic"`` (numpy, all rows in one transition), ``"mujoco"``
        (``mujoco.batch.Batch``), or a plant object whose model the rows copy.
    steps : int, optional
        Default: the first scenario's.
    monitor : {"full", "summary", "off"}
    nthread : int
        MuJoCo threads (0: all CPUs); the results do not depend on it.
    engine : {"auto", "numpy", "numba"}
        See :func:`~mjfuzzy.loop.simulate.simulate`.

    Returns
    -------
    BatchTrajectory
    """
    scenarios = [scenarios] if isinstance(scenarios, Scenario) else list(scenarios)
    if not scenarios:
        raise ConfigError("a batch needs at least 1 episode; got 0")
    steps = scenarios[0].steps if steps is None else int(steps)
    bplant = make_batch_plant(scenarios, kind, nthread)
    return run_lockstep(scenarios, bplant, steps=steps, placer=placer, progress=progress,
                        monitor=monitor, engine=engine)


def perturbed(scenario: Scenario, n: int, spread, seed: int = 0, states=None) -> list:
    """``n`` copies of ``scenario`` with x0 perturbed uniformly by ``±spread`` (seeded) in
    ``states`` (default: all), each with its own noise seed ``seed + i``.

    Raises
    ------
    ConfigError
        n < 1, a state index outside x0, or a spread that is negative, not finite or of
        the wrong length.
    """
    if n < 1:
        raise ConfigError(f"--episodes must be >= 1; got {n}")
    x0 = np.asarray(scenario.x0, float)
    idx = np.arange(x0.size) if states is None else np.asarray(states)
    if idx.dtype.kind not in "iu" or ((idx < 0) | (idx >= x0.size)).any():
        raise ConfigError(f"states to perturb must be indices 0..{x0.size - 1} of x0 "
                          f"({x0.size} states); got {np.asarray(states).tolist()}")
    spread = np.broadcast_to(np.asarray(spread, float), idx.shape) \
        if np.ndim(spread) == 0 or len(np.atleast_1d(spread)) == idx.size else None
    if spread is None:
        raise ConfigError(f"--x0-spread needs 1 or {idx.size} values")
    if not (np.isfinite(spread).all() and (spread >= 0).all()):
        raise ConfigError(f"--x0-spread must be finite and >= 0; got {spread.tolist()}")
    rng = np.random.default_rng(seed)
    d = rng.uniform(-spread, spread, (n, idx.size))
    out = []
    for i in range(n):
        x = x0.copy()
        x[idx] += d[i]
        out.append(scenario.replace(x0=tuple(float(v) for v in x), seed=scenario.seed + i))
    return out
