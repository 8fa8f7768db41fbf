"""The scene a saved run is drawn in (the bundled scene of the paper's models, built with
the run's parameters, or a foreign MJCF itself) and the positions along the run (stored by
MuJoCo plants, rebuilt for the analytic ones)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..plants import ArmParams, PendulumParams
from ..plants.assets import model_path
from ..plants.mujoco_models import variant_for
from ..plants.pendulum import cart_positions

__all__ = ["params_history", "bundled_scene", "scene_path", "run_system", "scene_model",
           "trajectory_qpos"]


def params_history(traj) -> list[dict]:
    """Parameter values in force at each step of a saved run (config + schedule)."""
    base = {k: v["value"] for k, v in traj.config["params"].items()}
    changes = {int(k): v for k, v in traj.config.get("schedule", {}).items()}
    out, cur = [], dict(base)
    for k in range(traj.n_steps + 1):
        cur.update(changes.get(k, {}))
        out.append(dict(cur))
    return out


def bundled_scene(system: str) -> Path:
    """The bundled scene file a paper model (``"pendulum"`` or ``"arm"``) is rendered in."""
    return model_path("cartpole" if system == "pendulum" else "arm", scene=True)


def scene_path(traj) -> Path:
    """The scene file of a run: the bundled scene, or a foreign MJCF itself."""
    spec = traj.config["plant"].get("spec")
    if spec and traj.config["plant"]["name"].startswith("mjcf:"):
        return Path(spec["xml"])
    return bundled_scene(run_system(traj))


def run_system(traj) -> str:
    """The paper's model a run was on (``"pendulum"`` or ``"arm"``): its config's
    ``system``, not the scenario's name (a copy of the pendulum's file under another name
    is still the pendulum). A run saved without one: by its parameters' names.

    Raises
    ------
    ConfigError
        Neither model's parameters.
    """
    system = traj.config.get("system")
    if system in ("pendulum", "arm"):
        return system
    names = set(traj.config.get("params", {}))
    for system, cls in (("pendulum", PendulumParams), ("arm", ArmParams)):
        if names and names <= {f.name for f in dataclasses.fields(cls)}:
            return system
    raise ConfigError(f"the run's system {system!r} is neither the paper's pendulum nor its "
                      f"arm, and it names no MJCF model to render it in (parameters "
                      f"{sorted(names)})")


def scene_model(traj):
    """The scene to render a run in, as a compiled model: for the paper's systems the
    bundled scene built through MjSpec with the run's initial parameters (a pole drawn 2l
    long, links L1, L2 long); a foreign MJCF as it is."""
    spec = traj.config["plant"].get("spec")
    if spec and traj.config["plant"]["name"].startswith("mjcf:"):
        return scene_path(traj)

    system = run_system(traj)
    values = {k: v["value"] for k, v in traj.config["params"].items()}
    params = (PendulumParams if system == "pendulum" else ArmParams)(**values)
    if system == "pendulum" and params.input_sign != -1.0:
        params = dataclasses.replace(params, input_sign=-1.0)  # drawing only
    return variant_for(system, params, scene=True)


def trajectory_qpos(traj, nq: int) -> np.ndarray:
    """Generalized positions along a run: stored by MuJoCo plants, rebuilt for analytic ones
    (the arm's q directly; the cart-pole's cart from :func:`cart_positions`)."""
    if "qpos" in traj.arrays:
        return traj.arrays["qpos"]
    x = traj.arrays["x"]
    if run_system(traj) == "pendulum":
        hist = [PendulumParams(**p) for p in params_history(traj)]
        s = cart_positions(x, traj.arrays["u"], hist, traj.config["dt"])
        q = np.stack([s, x[:, 0]], axis=-1)
    else:
        q = x[:, : x.shape[1] // 2]
    if q.shape[1] != nq:
        raise ConfigError(f"the run has {q.shape[1]} positions but the scene model has {nq}")
    return q
