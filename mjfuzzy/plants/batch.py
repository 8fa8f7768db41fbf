"""Plants for many episodes in lock-step: the same plant, one row per episode.

A batch plant holds ``nsim`` states and parameter sets and advances the rows it is given
by one period Te:

* :class:`AnalyticBatch`: the paper's Euler maps evaluated on all rows at once (the
  transition functions are numpy; the parameters become per-row arrays).
* :class:`MujocoBatch`: MuJoCo 4's batched simulator ``mujoco.batch.Batch`` (native
  thread pool, GIL released, bit-identical to one MjData per simulation at any thread
  count) with one compiled model per episode (``set_models``), so any field a plant
  binding writes (masses with inertia, COM, gravity, ...) can differ per episode.
* :class:`SingleBatch`: any :class:`~mjfuzzy.plants.base.Plant` object as a batch of
  one (what :func:`mjfuzzy.loop.simulate.simulate` runs).

Why ``mujoco.batch`` and not ``mujoco.rollout`` once per Te: both run a native pool, but
a rollout call copies the initial states in and the whole trajectory out each period,
while the batch keeps the state rows between calls and exposes them as live arrays
(``python benchmarks/batch.py`` prints both).

Interface: ``reset(X0)``, ``step(U, ids) -> (X_next, errors)`` (``errors``: ``{row:
message}`` for rows whose physics failed), ``set_params(row, params)``,
``applied_input(U)``, ``physics_qpos()``, ``linearize(x_ops, u_ops, params)``.
"""

from __future__ import annotations

import dataclasses

import mujoco.batch
import numpy as np

from ..errors import ConfigError
from .base import AnalyticPlant, Plant
from .constraints import project
from .mjlog import take_messages
from .mujoco_plant import BAD_WARNINGS

__all__ = ["stack_params", "AnalyticBatch", "MujocoBatch", "MujocoLane", "SingleBatch"]


def stack_params(params: list):
    """One parameter object whose fields are per-row arrays, shape (N,).

    Built without the dataclass's checks (each row's own object was checked), so the
    derived properties (e.g. ``ArmParams.coefficients``) evaluate on arrays.
    """
    cls = type(params[0])
    if any(type(p) is not cls for p in params):
        raise ConfigError("every episode of a batch needs parameters of the same kind; got "
                          f"{sorted({type(p).__name__ for p in params})}")
    obj = object.__new__(cls)
    for f in dataclasses.fields(cls):
        object.__setattr__(obj, f.name, np.array([getattr(p, f.name) for p in params],
                                                  dtype=float))
    return obj


class _Rows:
    """Per-row parameters and what every batch plant shares."""

    def __init__(self, proto: Plant, params: list):
        self.proto = proto
        self.name = proto.name
        self.dt = proto.dt
        self.n_states, self.n_inputs = proto.n_states, proto.n_inputs
        self.state_names, self.input_names = proto.state_names, proto.input_names
        self.bounds = proto.bounds
        self.params = list(params)
        self.nsim = len(self.params)

    def linearize(self, x_ops, u_ops, params):
        """The plant's own local models (eq. 6) with ``params`` (the monitor's truth)."""
        return self.proto.linearize(x_ops, u_ops, params=params)

    def input_limits(self):
        """``(lo, hi)`` the plant applies to each input (see ``Plant.input_limits``)."""
        return self.proto.input_limits()

    def step_map(self, x, u, params):
        """The one-period map f(x, u) the local models linearize, with ``params``
        (batched over x, u): a MuJoCo plant's :meth:`~MujocoPlant.local_map`."""
        if isinstance(self.proto, AnalyticPlant):
            return self.proto.transition(x, u, params, self.dt)
        return self.proto.local_map(x, u, params)

    def describe(self) -> dict:
        return self.proto.describe()


class AnalyticBatch(_Rows):
    """``nsim`` copies of an analytic plant, stepped with one vectorized transition."""

    def __init__(self, proto: AnalyticPlant, params: list):
        super().__init__(proto, params)
        self._stack = stack_params(self.params)
        self.X = np.zeros((self.nsim, self.n_states))

    def reset(self, X0) -> np.ndarray:
        self.X = np.array(X0, dtype=float).reshape(self.nsim, self.n_states)
        return self.X.copy()

    def set_params(self, row: int, params) -> None:
        self.params[row] = params
        self._stack = stack_params(self.params)

    def step(self, U, ids):
        p = self._stack if len(ids) == self.nsim else _take(self._stack, ids)
        try:
            X = self.proto.transition(self.X[ids], U, p, self.dt)
        except FloatingPointError:  # find the rows that overflow; advance the others
            return self._step_rows(U, ids)
        self.X[ids] = X
        return X, {}

    def _step_rows(self, U, ids):
        errors, good = {}, []
        for j, i in enumerate(ids):
            try:
                self.proto.transition(self.X[i:i + 1], U[j:j + 1], _take(self._stack, [i]),
                                      self.dt)
                good.append(j)
            except FloatingPointError as exc:
                errors[int(i)] = f"plant: {exc}"
        out = np.full((len(ids), self.n_states), np.nan)
        if good:
            g = np.asarray(good)
            out[g] = self.proto.transition(self.X[ids[g]], U[g], _take(self._stack, ids[g]),
                                           self.dt)
            self.X[ids[g]] = out[g]
        return out, errors

    def applied_input(self, U, ids):
        return np.asarray(U)

    def physics_qpos(self, ids):
        return None


def _take(stack, ids):
    obj = object.__new__(type(stack))
    for f in dataclasses.fields(stack):
        object.__setattr__(obj, f.name, getattr(stack, f.name)[ids])
    return obj


class SingleBatch(_Rows):
    """A plant object as a batch of one row (it keeps its own state and parameters)."""

    def __init__(self, plant: Plant):
        super().__init__(plant, [plant.params])

    def reset(self, X0) -> np.ndarray:
        return self.proto.reset(np.asarray(X0, float).reshape(-1))[None]

    def set_params(self, row: int, params) -> None:
        changes = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)
                   if getattr(params, f.name) != getattr(self.proto.params, f.name)}
        self.proto.set_params(**changes)
        self.params[0] = self.proto.params

    def step(self, U, ids):
        try:
            return self.proto.step(U[0])[None], {}
        except FloatingPointError as exc:  # numpy overflow, or a MuJoCo warning
            return np.full((1, self.n_states), np.nan), {0: str(exc)}

    def applied_input(self, U, ids):
        return self.proto.applied_input(U[0])[None]

    def set_applied(self, ids, bodies, F, dofs, Q) -> None:
        """External forces on the row of a MuJoCo plant, kept until set again (see
        :meth:`MujocoBatch.set_applied`)."""
        data = self.proto.data
        data.xfrc_applied[bodies] = F[0]
        data.qfrc_applied[dofs] = Q[0]

    def physics_qpos(self, ids):
        q = self.proto.physics_qpos()
        return None if q is None else q[None]


class MujocoBatch(_Rows):
    """``nsim`` episodes of a :class:`~mjfuzzy.plants.mujoco_plant.MujocoPlant` on
    ``mujoco.batch.Batch``, one compiled model per parameter set.

    Parameters
    ----------
    proto : MujocoPlant
        The plant whose model, mapping, binding and substeps every row uses.
    params : list
        Each row's initial parameters.
    nthread : int
        Threads of the batch (0: all CPUs). The results do not depend on it.
    """

    def __init__(self, proto, params: list, nthread: int = 0):
        super().__init__(proto, params)
        self._models = [proto.model_for(p) for p in self.params]
        self.batch = mujoco.batch.Batch(proto.model, self.nsim, nthread=nthread)
        self.batch.set_models(self._models)
        self._dirty = False
        self._qpos, self._qvel = self.batch.bind("qpos"), self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        self._bad = np.array([int(w) for w in BAD_WARNINGS])
        self._bad_names = [w.name for w in BAD_WARNINGS]
        self._qadr, self._vadr, self._act = proto._qadr, proto._vadr, proto._act
        self._sign, self._offset = proto._sign, proto._offset
        self.substeps = proto.substeps

    def _read(self, ids) -> np.ndarray:
        # C order, as the one-episode plant's state: the batch's live views are laid out
        # episode-minor, and numpy's matmul sums a product of a non-contiguous operand in
        # another order than BLAS does (a batch row then differs from its single run by
        # round-off, which a chaotic loop amplifies; tests/test_properties_batch.py)
        return np.ascontiguousarray(np.concatenate(
            [self._sign * (self._qpos[ids][:, self._qadr] - self._offset),
             self._sign * self._qvel[ids][:, self._vadr]], axis=-1))

    def reset(self, X0) -> np.ndarray:
        X0 = np.asarray(X0, float).reshape(self.nsim, self.n_states)
        self.batch.reset()
        k = len(self._qadr)
        qpos, qvel = self._qpos.copy(), self._qvel.copy()
        if self.proto._key_qpos is not None:  # the spec's keyframe pose, as a reset has it
            qpos[:] = self.proto._key_qpos
        qpos[:, self._qadr] = self._offset + self._sign * X0[:, :k]
        qvel[:, self._vadr] = self._sign * X0[:, k:]
        if self.proto._movable.size:  # each start where the equality constraints put it
            d = mujoco.MjData(self.proto.model)
            for i in range(self.nsim):
                ref = (self._qpos[i] if self.proto._key_qpos is None
                       else self.proto._key_qpos)[self._qadr]  # the branch to stay on
                d.qpos[:], d.qvel[:] = qpos[i], qvel[i]
                project(self._models[i], d, self.proto._movable, self.proto._pinned, ref)
                qpos[i], qvel[i] = d.qpos, d.qvel
        self._qpos[:], self._qvel[:] = qpos, qvel
        return self._read(slice(None))

    def set_params(self, row: int, params) -> None:
        self.params[row] = params
        self._models[row] = self.proto.model_for(params)
        self._dirty = True  # handed to the batch once, before the next step

    def step(self, U, ids):
        return self._step_local(U, np.asarray(ids), np.asarray(ids))

    def _step_local(self, U, local, ids):
        """Rows ``local`` of this object's ``batch`` (the episodes ``ids``) one period:
        their states and ``{episode: message}`` for those whose physics failed."""
        if self._dirty:
            self.batch.set_models(self._models)
            self._dirty = False
        ctrl = self._ctrl[local]
        ctrl[:, self._act] = U
        self._ctrl[local] = ctrl
        before = self.batch.warning[local][:, self._bad, 0].copy()
        errors = {}
        try:
            self.batch.step(ids=local, nstep=self.substeps)
        except mujoco.batch.SimulationError as exc:  # a MuJoCo error in some rows
            failed = np.asarray(getattr(exc, "ids", local))
            for j in np.nonzero(np.isin(local, failed))[0]:
                errors[int(ids[j])] = f"MuJoCo error: {self.batch.error(int(local[j]))}"
        rose = self.batch.warning[local][:, self._bad, 0] != before
        if rose.any():
            # MuJoCo's texts do not name the simulation: those of this call, each once
            said = " ".join(dict.fromkeys(take_messages(own_thread=self.batch.nthread == 1)))
            for j in np.nonzero(rose.any(axis=1))[0]:
                names = [n for n, r in zip(self._bad_names, rose[j], strict=True) if r]
                errors[int(ids[j])] = (f"MuJoCo warning {', '.join(names)} (non-finite or huge "
                                       "value; MuJoCo reset the state or zeroed the control)"
                                       + (f": {said}" if said else ""))
        X = self._read(local)
        for i in errors:
            X[np.nonzero(ids == i)[0]] = np.nan
        return X, errors

    def lanes(self, count: int, block: int = 64) -> list:
        """The rows split into ``count`` :class:`MujocoLane` s, dealt in blocks of
        ``block`` rows (rows i with (i // block) % count == lane), each stepping its rows
        on a one-thread batch of its own, so that each lane can run its episodes' whole
        loop on a CPU of its own; :meth:`join` takes their states back."""
        if self._dirty:  # the lanes start from the models as they are
            self.batch.set_models(self._models)
            self._dirty = False
        deal = (np.arange(self.nsim) // max(int(block), 1)) % count
        return [MujocoLane(self, np.nonzero(deal == lane)[0]) for lane in range(count)]

    def join(self, lanes) -> None:
        """The lanes' states back into this batch, as if it had stepped them (their
        parameter changes went through its :meth:`set_params`)."""
        state = self.batch.state
        for lane in lanes:
            state[lane.rows] = lane.batch.state
        self._dirty = True

    def applied_input(self, U, ids):
        return self.proto.applied_input(U)

    def set_applied(self, ids, bodies, F, dofs, Q) -> None:
        """External forces on the episodes ``ids`` for their next steps (they persist until
        set again): ``F`` (len(ids), nb, 6), force then torque in the world frame at each
        body's centre of mass, on ``bodies`` (``xfrc_applied``); ``Q`` (len(ids), nd) on
        the generalized ``dofs`` (``qfrc_applied``)."""
        self._set_applied(self._local(ids), bodies, F, dofs, Q)

    def _local(self, ids):
        return np.asarray(ids)

    def _set_applied(self, local, bodies, F, dofs, Q) -> None:
        if not hasattr(self, "_xfrc"):  # bound on first use: most runs push nothing
            self._xfrc, self._qfrc = self.batch.bind("xfrc_applied"), \
                self.batch.bind("qfrc_applied")
        if len(bodies):
            x = self._xfrc[local]
            x[:, bodies] = F
            self._xfrc[local] = x
        if len(dofs):
            q = self._qfrc[local]
            q[:, dofs] = Q
            self._qfrc[local] = q

    def physics_qpos(self, ids):
        return self._qpos[ids].copy()


class MujocoLane(MujocoBatch):
    """Some rows of a :class:`MujocoBatch` (``rows``, the episodes' ids) on a one-thread
    ``mujoco.batch.Batch`` of their own, their state rows and models copied from it; the
    same interface, with the batch's episode ids. ``mujoco.batch`` results do not depend
    on the thread count or on which batch steps a row (its state row is all it keeps
    between calls), so a lane's rows evolve as the whole batch's would; and a batch must
    not be used from two Python threads at once, which lanes do not share."""

    def __init__(self, whole: MujocoBatch, rows: np.ndarray):  # (not MujocoBatch's setup)
        _Rows.__init__(self, whole.proto, [])
        self.whole, self.rows = whole, np.asarray(rows, np.int64)
        self.params, self.nsim = whole.params, whole.nsim  # (shared: lanes' rows are disjoint)
        self._pos = np.full(whole.nsim, -1, np.int64)
        self._pos[self.rows] = np.arange(len(self.rows))
        self._models = [whole._models[i] for i in self.rows]
        self.batch = mujoco.batch.Batch(whole.proto.model, len(self.rows), nthread=1)
        self.batch.set_models(self._models)
        self.batch.state[:] = whole.batch.state[self.rows]
        self._dirty = False
        self._qpos, self._qvel = self.batch.bind("qpos"), self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        for name in ("_bad", "_bad_names", "_qadr", "_vadr", "_act", "_sign", "_offset",
                     "substeps"):
            setattr(self, name, getattr(whole, name))

    def set_params(self, row: int, params) -> None:
        self.whole.set_params(row, params)
        self._models[self._pos[row]] = self.whole._models[row]
        self._dirty = True

    def step(self, U, ids):
        ids = np.asarray(ids)
        return self._step_local(U, self._pos[ids], ids)

    def physics_qpos(self, ids):
        return self._qpos[self._pos[np.asarray(ids)]].copy()

    def _local(self, ids):
        return self._pos[np.asarray(ids)]

    def reset(self, X0):
        raise NotImplementedError("a lane runs on from the batch's state; reset the batch")

    def lanes(self, count: int):
        raise NotImplementedError("a lane is not split further")
