"""The compiled engine's steps: the same phases, events and stops as the numpy reference
(:mod:`mjfuzzy.loop.numpy_steps`), two compiled calls per step (:mod:`mjfuzzy.loop.compiled`:
the controller; the estimator, with one MuJoCo episode's state read inside)."""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING

import numpy as np
from mujoco import mj_step

from ..plants.batch import SingleBatch
from ..plants.mujoco_plant import MujocoPlant
from .compiled import (
    BAD_COMMAND,
    NEEDS_NUMPY,
    SingleMujoco,
    estimate_step,
    mujoco_estimate_step,
    warm,
)
from .events import record_event
from .numpy_steps import delayed_input, diverge

if TYPE_CHECKING:  # (the run's class, for the annotations only)
    from .run_setup import Run

__all__ = ["fused_steps"]


def bind(run: Run, fc) -> None:
    """The run's arrays bound to a compiled controller's calls."""
    lo, hi = np.ascontiguousarray(run.u_lo, float), np.ascontiguousarray(run.u_hi, float)
    fc.bind(run.Y, run.A, run.B, run.K_prev, lo, hi, run.limited, run.S)
    fc.bind_estimator(run.adapt, run.Y, run.A, run.B, run.K_prev,
                      np.ascontiguousarray(run.D, float), run.bounds, run.S)


def fused_steps(run: Run, progress, pipe=None, lane=None, shared=None) -> None:
    """The loop's steps on the compiled engine (:mod:`mjfuzzy.loop.compiled`): the same
    phases, events and stops as the numpy engine's
    (:class:`~mjfuzzy.loop.numpy_steps.NumpySteps`), two compiled calls per step (the
    controller; the estimator, with one MuJoCo episode's state read inside). With
    ``lane`` (:func:`~mjfuzzy.loop.lanes.laned_steps`), that lane's episodes, plant and
    controller."""
    T, S, A, B, Y = run.T, run.S, run.A, run.B, run.Y
    delays, measure, bounds, QP = run.delays, run.measure, run.bounds, run.QP
    disturb = run.disturb
    events, status, diverged, active, taken = run.events, run.status, run.diverged, \
        run.active, run.taken
    change_steps = run.change_steps
    if lane is None:
        fc, bplant, rows = run.fused, run.bplant, np.nonzero(active)[0]
        changes, guard = run.changes, contextlib.nullcontext()
    else:  # the lanes' shared Python state (the truth's linearization shares an MjData;
        # the numpy placer's fallbacks) is touched under their lock
        fc, bplant, rows, guard = lane.fc, lane.plant, lane.rows, shared.lock

        def changes(k, rows):
            with guard:
                run.changes(k, rows, bplant)
    bind(run, fc)
    est_args = fc.estimate_args
    delayed = bool(delays.any())
    S_u, S_applied, excited = S["u"], S["u_applied"], S["excited"]
    single = None
    # (the exact class: a subclass may step, clip or record otherwise)
    if type(bplant) is SingleBatch and type(bplant.proto) is MujocoPlant \
            and not delayed and not measure.any and QP is not None and disturb is None:
        single = SingleMujoco(bplant.proto, S, QP)
    if lane is None:
        warm(fc, Y, pipe, single)
    sel = slice(None) if rows.size == len(active) else rows  # a view while all run
    for k in range(T):
        if shared is not None and shared.stop.is_set():  # another lane failed
            return
        if k in change_steps:
            changes(k, rows)
        # Fig. 1, the controller: one compiled call; Python only for its rare events
        if fc.control(k, rows):
            nr = len(rows)
            fc.bad_text.clear()
            if (fc.flags[:nr] == NEEDS_NUMPY).any():
                with guard:
                    fc.finish(k, rows, A, B, S)
            bad = fc.flags[:nr] == BAD_COMMAND
            for j in np.nonzero(bad)[0]:  # numba does not raise on overflow
                i = rows[j]
                status[i], diverged[i] = "diverged", k
                text = fc.bad_text.get(j, "non-finite control (compiled engine)")
                record_event(events[i], k, "overflow", f"controller at k={k}: {text}")
                active[i] = False
                for key in ("alpha", "K", "u", "u_cmd"):
                    S[key][k, i] = np.nan
                S["placed"][k, i] = True
            vanished, ok = fc.vanished[:nr][~bad], fc.ok[:nr][~bad]
            if bad.any():
                rows = sel = rows[~bad]
                if not rows.size:
                    break
            for j in np.nonzero(vanished)[0]:
                record_event(events[rows[j]], k, "weights_vanished",
                             "all rule weights ~0; alpha set uniform")
            for j in np.nonzero(~ok.all(axis=-1))[0]:
                record_event(events[rows[j]], k, "placement_failed",
                             f"rules {np.nonzero(~ok[j])[0].tolist()} uncontrollable or "
                             "ill-conditioned; previous gain kept")
        # Fig. 1, the plant and the estimator: one MuJoCo episode's state is read inside
        # the estimator's kernel; any other plant steps in Python first
        code = -1
        if single is not None:
            single.ctrl[single.aix] = S_u[k, 0]
            mj_step(single.model, single.data, single.substeps)
            code = mujoco_estimate_step(k, *single.args, rows, *est_args)
            Xn = single.Xn
        if code < 0 or code == 2:  # the general path (or the step of a MuJoCo warning)
            U = S_u[k, sel]
            Up = delayed_input(U, S_u, delays[sel], rows, k) if delayed else U
            if disturb is not None:  # pushes, and what the input disturbance adds
                disturb.forces(bplant, k, rows)
                Up = disturb.command(Up, k, rows, run.u_lo[sel], run.u_hi[sel])
            if code == 2:
                Xn, errors = np.full((1, Y.shape[1]), np.nan), {0: single.error()}
            else:
                Xn, errors = bplant.step(Up, rows)
            for i, text in errors.items():
                record_event(events[i], k, "plant_error", text)
            Yn = measure(Xn, rows)
            if disturb is not None:
                Yn = disturb.measured(Yn, k + 1, rows)
            S_applied[k, sel] = bplant.applied_input(Up, rows)
            rare = estimate_step(k, rows, np.ascontiguousarray(Yn, float),
                                 np.ascontiguousarray(Xn, float), *est_args)
            if QP is not None:
                QP[k + 1, sel] = bplant.physics_qpos(rows)
        else:
            rare = code == 1
        # the bookkeeping: the kernels wrote the arrays; Python records the rare events
        taken[sel] = k + 1
        if rare:
            nr = len(rows)
            for j in np.nonzero(fc.bad[:nr])[0]:
                record_event(events[rows[j]], k, "overflow",
                             f"estimator at k={k}: non-finite estimate (compiled engine)")
            for j in np.nonzero(~excited[k, rows])[0]:
                record_event(events[rows[j]], k, "no_excitation",
                             "x'x + u'u = 0: eps undefined, no update (eq. 15)")
            out_of = fc.out_of[:nr]
            diverge(out_of, rows, k, Xn, bounds, status, diverged, events, active)
            if out_of.any():
                rows = sel = rows[~out_of]
                if not rows.size:
                    break
        if lane is not None:
            if pipe is not None:
                lane.monitored = pipe.inline(lane.plant.rows, lane.monitored, k + 1)
            shared.advance(lane, k + 1)
            continue
        if pipe is not None:
            pipe.feed(k + 1)
        if progress is not None and (k + 1) % 100 == 0:
            progress(k + 1, T)
    if lane is not None:  # the lane's last monitor steps (to T, as the pipe's result)
        if pipe is not None:
            pipe.inline(lane.plant.rows, lane.monitored, T, final=True)
        shared.advance(lane, T)
    if single is not None:  # the state it last read, as MujocoPlant.step keeps it
        x = S["x"][taken[0], 0]
        single.finish(x if np.isfinite(x).all() else S["x"][max(taken[0] - 1, 0), 0])
