"""The disturbances of a lock-step run, resolved against its plant and applied step by
step (the records and their profiles: :mod:`mjfuzzy.scenario.disturbances`).

At step k, before the plant's period: a body's force and torque (``xfrc_applied``) and a
joint's generalized force (``qfrc_applied``) are set for the episode's row (zero outside
their windows); an input disturbance is added to the command that reaches the plant, then
clipped to the input limits like it (the estimator is fed the command the controller
computed: it is not told); a measurement disturbance is added to y(k) after the noise.
The run's array ``d`` (T + 1, channels) holds each disturbance's value at every step the
episode ran: row k is what acted at step k (on y(k) for a measurement; what reached the
plant's input after the clip is ``u_applied``), its channels in the file's order
(:attr:`Disturbances.channels` names them).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError, UnknownNameError
from ..plants.mjcf import body_index, object_id
from ..plants.mujoco_plant import MujocoPlant
from ..scenario.disturbances import describe, profile

__all__ = ["Disturbances", "resolve_disturbances"]

def _model(bplant):
    """The MuJoCo model a batch plant steps, or None (an analytic plant)."""
    proto = getattr(bplant, "proto", None)
    if not isinstance(proto, MujocoPlant) or not hasattr(bplant, "set_applied"):
        return None
    return proto.model


def _joint_dofs(model, name: str, where: str) -> np.ndarray:
    try:  # a name, or #K for an unnamed joint
        jid = object_id(model, "joint", name)
    except UnknownNameError as exc:
        raise UnknownNameError(f"{where}: {exc}") from None
    return np.nonzero(np.asarray(model.dof_jntid) == jid)[0]  # MuJoCo's own dof map


class Disturbances:
    """A batch's disturbances, resolved: their profiles per episode and where each acts.

    Attributes
    ----------
    channels : list of str
        What each column of the run's ``d`` is, e.g. ``"body:pole fx"``.
    width : int
        The number of columns of ``d``.
    any_force : bool
        Whether some disturbance pushes a body or forces a joint.
    """

    def __init__(self, scenarios, bplant, steps: int, n: int, m: int):
        first = scenarios[0].disturbances
        targets = [d.on for d in first]
        for i, sc in enumerate(scenarios[1:], 1):
            theirs = [d.on for d in sc.disturbances]
            if theirs != targets:
                raise ConfigError(f"episode {i} has disturbances on {theirs}, episode 0 on "
                                  f"{targets}; a batch's episodes disturb the same targets "
                                  "(their sizes, windows and shapes may differ)")
        E, T = len(scenarios), steps
        model = _model(bplant)
        self.channels, self.records = [], [[describe(d) for d in sc.disturbances]
                                           for sc in scenarios]
        self.bodies, self.F = [], []  # body id, (T + 1, E, 6)
        self.dofs, self.Q = [], []  # dof addresses, (T + 1, E, nd)
        self.inp = np.zeros((T + 1, E, m)) if any(d.kind == "input" for d in first) else None
        self.meas = np.zeros((T + 1, E, n)) if any(d.kind == "measurement" for d in first) \
            else None
        self._blocks = []  # each disturbance's (T + 1, E, width), in the file's order
        for j, d0 in enumerate(first):
            where = f"disturbance {j + 1} ({d0.on})"
            if d0.kind in ("body", "joint") and model is None:
                raise ConfigError(f"{where} acts on a MuJoCo {d0.kind}; run it on a MuJoCo "
                                  "plant (--plant mujoco, or an xml plant)")
            if d0.kind == "body":
                bid = body_index(model, d0.target)
                if bid == 0:
                    raise ConfigError(f"{where}: the world body cannot be pushed; name a "
                                      "moving body")
                width, names = 6, [f"{d0.on} {c}" for c in ("fx", "fy", "fz", "tx", "ty",
                                                            "tz")]
            elif d0.kind == "joint":
                dofs = _joint_dofs(model, d0.target, where)
                width, names = len(dofs), [f"{d0.on} dof {i}" for i in range(len(dofs))]
            else:
                width = m if d0.kind == "input" else n
                names = [f"{d0.on} {i}" for i in range(width)]
            block = np.zeros((T + 1, E, width))
            for i, sc in enumerate(scenarios):
                d = sc.disturbances[j]
                if d.start >= T:
                    raise ConfigError(f"{where}: starts at k = {d.start}, after the run's "
                                      f"last step ({T - 1}); start it earlier or run longer")
                amp = d.amplitude()
                if amp.size != width:
                    raise ConfigError(f"{where} needs {width} values (its "
                                      f"{'dofs' if d.kind == 'joint' else 'channels'}); got "
                                      f"{amp.size}")
                rng = np.random.default_rng((int(sc.seed), 0x6D6A66, j)) \
                    if d.shape == "white" else None
                block[:, i] = profile(d, T + 1, float(sc.dt), rng)
            if d0.kind == "body":
                self.bodies.append(bid)
                self.F.append(block)
            elif d0.kind == "joint":
                self.dofs.append(dofs)
                self.Q.append(block)
            elif d0.kind == "input":
                self.inp += block
            else:
                self.meas += block
            self._blocks.append(block)
            self.channels += names
        self.width = len(self.channels)
        self.any_force = bool(self.bodies or self.dofs)
        self._bodies = np.asarray(self.bodies, int)
        self._dofs = np.concatenate(self.dofs) if self.dofs else np.zeros(0, int)

    def forces(self, bplant, k: int, rows) -> None:
        """Set the bodies' and joints' forces of step k on the episodes ``rows``."""
        if not self.any_force:
            return
        R = len(rows)
        F = np.stack([f[k, rows] for f in self.F], axis=1) if self.F \
            else np.zeros((R, 0, 6))
        Q = np.concatenate([q[k, rows] for q in self.Q], axis=1) if self.Q \
            else np.zeros((R, 0))
        bplant.set_applied(rows, self._bodies, F, self._dofs, Q)

    def command(self, U, k: int, rows, lo, hi):
        """What reaches the plant at step k: ``U`` plus the input disturbance, clipped to
        the rows' limits ``lo``, ``hi`` (``U`` itself where there is none)."""
        if self.inp is None:
            return U
        return np.clip(U + self.inp[k, rows], lo, hi)

    def measured(self, Y, k: int, rows):
        """y(k) with the measurement disturbance of step k added."""
        return Y if self.meas is None else Y + self.meas[k, rows]

    def recorded(self, taken) -> np.ndarray:
        """The run's ``d`` (T + 1, E, width): every disturbance's value at each step an
        episode ran (k <= its ``taken``), NaN after (what reached the plant's input, after
        the clip, is ``u_applied``)."""
        D = np.concatenate(self._blocks, axis=-1)
        D[np.arange(D.shape[0])[:, None] > np.asarray(taken)[None, :]] = np.nan
        return D

    def describe(self, i: int) -> list:
        """Episode i's disturbances as its configuration records them."""
        return self.records[i]


def resolve_disturbances(scenarios, bplant, steps: int, n: int, m: int):
    """The run's :class:`Disturbances`, or None where no episode has any."""
    if not any(sc.disturbances for sc in scenarios):
        return None
    if not all(sc.disturbances for sc in scenarios):
        raise ConfigError("some episodes of the batch have disturbances and some none; "
                          "a batch's episodes disturb the same targets")
    return Disturbances(scenarios, bplant, steps, n, m)
