"""Mutation run: plausible one-line bugs, each applied to a temporary copy of the package,
and the tests that should catch it run against that copy. Prints which survive.

Each mutation is a small, believable mistake (a sign flip, an off-by-one step, the
commanded instead of the applied input, x instead of y, a dropped inertia scaling, a
transpose, the wrong axis of a reduction); a mutation that survives names a test that
is missing. Not part of CI (it runs the relevant tests once per mutation: a few minutes).

    python benchmarks/mutation.py [--only NAME ...] [--list]

Exit status 1 if any mutation survives (or a baseline run fails).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str
    old: str
    new: str
    tests: tuple


M = Mutation
LOCK = "mjfuzzy/loop/lockstep.py"
NUMPY_STEPS = "mjfuzzy/loop/numpy_steps.py"
RUN_SETUP = "mjfuzzy/loop/run_setup.py"
SCENARIO_FILE = "mjfuzzy/scenario/reader.py"
_DIST = ("tests/test_disturbances.py",)
_PERF = ("tests/test_performance.py",)
_MARGIN = ("tests/test_margin.py",)
_EQ = ("tests/test_equality.py",)
_CHAIN = ("tests/test_driven_chain.py",)

MUTATIONS = [
    # ---- the loop (Fig. 1)
    M("PDC on the true state x instead of the measurement y", NUMPY_STEPS,
      "u = pdc_control(alpha, K, Ya[j])", "u = pdc_control(alpha, K, S['x'][k, sel][j])",
      ("tests/test_rederived.py", "tests/test_engine_reference.py")),
    M('parameter change applied one step late',
      'mjfuzzy/plants/base.py',
      '        self.changes = {int(k): dict(v) for k, v in (changes or {}).items()}',
      '        self.changes = {int(k) + 1: dict(v) for k, v in (changes or {}).items()}',
      ('tests/test_rederived.py',)),
    M("estimator fed the applied (delayed) input instead of the commanded one", NUMPY_STEPS,
      "xh = predict_next_state(alpha[j], Aa[j], Ba[j], Ya[j], U[j])",
      "xh = predict_next_state(alpha[j], Aa[j], Ba[j], Ya[j], Up[j])",
      ("tests/test_rederived.py", "tests/test_engine_reference.py")),
    M("estimator regressor on the new measurement y(k+1) instead of y(k)", NUMPY_STEPS,
      "An, Bn = update_consequents(Aa[j], Ba[j], eps, alpha[j], e, Ya[j], U[j])",
      "An, Bn = update_consequents(Aa[j], Ba[j], eps, alpha[j], e, Yn[j], U[j])",
      ("tests/test_rederived.py", "tests/test_engine_reference.py")),
    M("input delay one period short", NUMPY_STEPS,
      "late = (d > 0) & (k - d >= 0)\n    Up[late] = u_past[k - d[late], rows[late]]",
      "late = (d > 0) & (k - d + 1 >= 0)\n    Up[late] = u_past[k - d[late] + 1, rows[late]]",
      ("tests/test_sweep.py",)),
    M("saturation applied only on the upper side", "mjfuzzy/ts/pdc.py",
      "return np.clip(u, -np.asarray(u_max), np.asarray(u_max))",
      "return np.clip(u, -np.inf, np.asarray(u_max))",
      ("tests/test_simulate.py", "tests/test_pdc.py")),
    M("the loop's input limits: the lower one dropped", NUMPY_STEPS,
      "np.clip(u, ul[j], ua[j])", "np.clip(u, -np.inf, ua[j])",
      ("tests/test_rederived.py", "tests/test_cli_options.py", "tests/test_engine_reference.py")),
    M("the plant's ctrlrange not applied to the command", RUN_SETUP,
      "return np.maximum(lo, plo), np.minimum(hi, phi)", "return lo, hi",
      ("tests/test_cli_options.py",)),
    # ---- the controller's math
    M("PDC sign: u = +sum alpha_i K_i x (batched form)", "mjfuzzy/ts/pdc.py",
      "return -np.matmul(Kbar, x[..., :, None])[..., 0]",
      "return np.matmul(Kbar, x[..., :, None])[..., 0]",
      ("tests/test_simulate.py", "tests/test_pdc.py")),
    M("PDC sign on the one-episode path", "mjfuzzy/ts/pdc.py",
      "return -((alpha @ K.reshape(r, m * n)).reshape(m, n) @ x)",
      "return ((alpha @ K.reshape(r, m * n)).reshape(m, n) @ x)",
      ("tests/test_pdc.py",)),
    M("prediction error sign flipped (e = y - x_hat)", "mjfuzzy/ts/estimator.py",
      "return np.asarray(x_hat_next) - np.asarray(x_next)",
      "return np.asarray(x_next) - np.asarray(x_hat_next)",
      ("tests/test_estimator.py",)),
    M("eps without alpha_i^2 in the normalization (eq. 15)", "mjfuzzy/ts/estimator.py",
      "denom = (alpha * alpha).sum(axis=-1) * ((x * x).sum(axis=-1) + (u * u).sum(axis=-1))",
      "denom = alpha.sum(axis=-1) * ((x * x).sum(axis=-1) + (u * u).sum(axis=-1))",
      ("tests/test_estimator.py",)),
    M("B not updated (eq. 14 forgotten)", "mjfuzzy/ts/estimator.py",
      "B_next = B_hat - g * (e * np.asarray(u)[..., None, None, :])",
      "B_next = B_hat - 0.0 * g * (e * np.asarray(u)[..., None, None, :])",
      ("tests/test_estimator.py",)),
    M("weights normalized over the wrong axis", "mjfuzzy/ts/fuzzy.py",
      "s = w.sum(axis=-1, keepdims=True)",
      "s = w.sum(axis=0, keepdims=True)",
      ("tests/test_fuzzy.py",)),
    M("complement membership not complemented", "mjfuzzy/ts/membership.py",
      "return 1.0 - self.of(z)", "return self.of(z)", ("tests/test_membership.py",)),
    M("Ackermann: first row of C^-1 instead of the last", "mjfuzzy/ts/placement.py",
      "K = np.matmul(Cinv[..., -1:, :], P)", "K = np.matmul(Cinv[..., :1, :], P)",
      ("tests/test_placement.py",)),
    M("parametric placement: B f_j not transposed into columns", "mjfuzzy/ts/placement.py",
      "rhs = np.swapaxes(np.matmul(B, self._F), -1, -2)", "rhs = np.matmul(B, self._F)",
      ("tests/test_placement.py",)),
    M("eq. (22): max over rules instead of the alpha-weighted sum", "mjfuzzy/ts/stability.py",
      "total = np.sum(np.asarray(alpha) * np.asarray(lam), axis=-1)",
      "total = np.max(np.asarray(lam), axis=-1)",
      ("tests/test_stability.py",)),
    M("lambda_max as the smallest eigenvalue modulus", "mjfuzzy/ts/stability.py",
      "rho = np.abs(np.linalg.eigvals(Gs)).max(axis=-1)",
      "rho = np.abs(np.linalg.eigvals(Gs)).min(axis=-1)",
      ("tests/test_stability.py",)),
    # ---- plants
    M("pendulum: input term with the printed + sign", "mjfuzzy/plants/pendulum.py",
      "+ p.input_sign * a * np.cos(x1) * u)", "- p.input_sign * a * np.cos(x1) * u)",
      ("tests/test_plants.py", "tests/test_fidelity.py")),
    M("arm: gravity of link 2 with sin instead of cos", "mjfuzzy/plants/arm.py",
      "    g12 = b2 * np.cos(q1 + q2)\n    bias", "    g12 = b2 * np.sin(q1 + q2)\n    bias",
      ("tests/test_plants.py", "tests/test_fidelity.py")),
    M("MuJoCo cart-pole: pole mass changed without its inertia", "mjfuzzy/plants/mujoco_models.py",
      "    model.body_inertia[pole] = _pole_inertia(p)\n",
      "    model.body_inertia[pole] = _pole_inertia(PendulumParams())\n",
      ("tests/test_mujoco_plant.py",)),
    M("MuJoCo batch: joint offset added instead of subtracted", "mjfuzzy/plants/batch.py",
      "self._sign * (self._qpos[ids][:, self._qadr] - self._offset)",
      "self._sign * (self._qpos[ids][:, self._qadr] + self._offset)",
      ("tests/test_batch.py",)),
    M("central differences divided by one step instead of two", "mjfuzzy/plants/linearize.py",
      "J = (fp - fm) / (2.0 * np.sum(dz, axis=-1, keepdims=True))",
      "J = (fp - fm) / (np.sum(dz, axis=-1, keepdims=True))",
      ("tests/test_linearize.py",)),
    M("pendulum Euler step: x1 advanced with the new velocity", "mjfuzzy/plants/pendulum.py",
      "return np.stack([x1 + dt * x2, x2 + dt * pendulum_accel(x1, x2, u[..., 0], p)], axis=-1)",
      "v = x2 + dt * pendulum_accel(x1, x2, u[..., 0], p)\n    "
      "return np.stack([x1 + dt * v, v], axis=-1)",
      ("tests/test_plants.py", "tests/test_linearize.py")),
    M("MuJoCo plant one physics substep short per Te", "mjfuzzy/plants/mujoco_plant.py",
      "mujoco.mj_step(self.model, d, self.substeps)",
      "mujoco.mj_step(self.model, d, self.substeps - 1)",
      ("tests/test_mujoco_plant.py", "tests/test_fidelity.py")),
    # ---- results, video, sweeps
    M("sweep: the delay axis not applied", "mjfuzzy/studies/sweep/build.py",
      "sc = sc.replace(delay=int(v))", "sc = sc.replace(delay=0)", ("tests/test_sweep.py",)),
    M("settle step one early",
      "mjfuzzy/scenario/settling.py",
      "return 0 if outside.size == 0 else int(outside[-1] + 1)",
      "return 0 if outside.size == 0 else int(outside[-1])",
      ("tests/test_simulate.py",)),
    M("video one frame short", "mjfuzzy/viz/options.py",
      "n_frames = int(np.floor(duration * fps + 1e-9)) + 1",
      "n_frames = int(np.floor(duration * fps + 1e-9))",
      ("tests/test_video.py",)),
    M("sweep: a scale applied to the initial value only",
      "mjfuzzy/studies/sweep/build.py",
      "ch[name] = ch[name] * v if scale else float(v)",
      "ch[name] = ch[name] if scale else float(v)",
      ("tests/test_sweep.py",)),
    M("sweep: settled fraction counts the diverged", "mjfuzzy/studies/sweep/cell.py",
      'return {"settled_fraction": float(np.mean(status == STATUS_CODES["settled"])),',
      'return {"settled_fraction": float(np.mean(status != STATUS_CODES["diverged"])),',
      ("tests/test_sweep.py",)),
    # ---- scenario files
    M("scenario file: a relative schedule taken as absolute values", SCENARIO_FILE,
      "values = {n: getattr(params, n) * v for n, v in values.items()}",
      "values = dict(values)", ("tests/test_scenario_files.py",)),
    M("scenario file: a joint's offset dropped", "mjfuzzy/scenario/read_plant.py",
      'parse_number(s.get("offset", 0.0), f"{where} offset"), sign))',
      '0.0, sign))', ("tests/test_scenario_files.py",)),
    M("scenario: the file's operating points ignored",
      "mjfuzzy/scenario/record.py",
      "        if self.ops_x is not None:\n            return np.asarray(self.ops_x, float)",
      "        if False:\n            return np.asarray(self.ops_x, float)",
      ("tests/test_scenario_files.py",)),
    M("sweep report: the limit fraction counts the diverged", "mjfuzzy/studies/sweep/report.py",
      '"limit_fraction": (status == STATUS_CODES["limit"]).mean(axis=-1),',
      '"limit_fraction": (status == STATUS_CODES["diverged"]).mean(axis=-1),',
      ("tests/test_scenario_files.py",)),
    # ---- controllers, the nominal model, saturation and the cells' statistics (issue 17)
    M('fixed controller: the estimator still updates',
      'mjfuzzy/loop/numpy_steps.py',
      "            if not adapt:  # fixed, oracle: the models' predictions, no update",
      "            if False:  # fixed, oracle: the models' predictions, no update",
      ('tests/test_controllers.py',)),
    M('oracle: the k = 0 models kept after a scheduled change',
      'mjfuzzy/loop/run_setup.py',
      '                if self.oracle:  # the oracle knows the true plant at once',
      '                if False:  # the oracle knows the true plant at once',
      ('tests/test_controllers.py',)),
    M("oracle starts from the nominal estimates", RUN_SETUP,
      'return sc.A0 is None or sc.estimates == "true" or sc.controller == "oracle"',
      'return sc.A0 is None or sc.estimates == "true"',
      ("tests/test_controllers.py",)),
    M("estimates = 'true' ignored where the nominal ones are given", RUN_SETUP,
      'return sc.A0 is None or sc.estimates == "true" or sc.controller == "oracle"',
      'return sc.A0 is None or sc.controller == "oracle"',
      ("tests/test_mismatch.py",)),
    M("LQR: the Riccati solution P used as the gain", "mjfuzzy/loop/controllers.py",
      "return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)",
      "return np.linalg.solve(R + B.T @ P @ B, B.T @ P)[:, :A.shape[0]]",
      ("tests/test_controllers.py",)),
    M("LQR: Q and R swapped", "mjfuzzy/loop/controllers.py",
      "self.K = np.stack([lqr_gain(A, B, context.Q, context.R)",
      "self.K = np.stack([lqr_gain(A, B, np.eye(len(A)) * context.R.trace(), "
      "np.eye(B.shape[1]) * context.Q.trace())",
      ("tests/test_controllers.py",)),
    M("LQR on the true plant instead of the nominal one", RUN_SETUP,
      'if sc.nominal_origin is not None and sc.estimates == "nominal":',
      'if False:', ("tests/test_controllers.py",)),
    M("external controller: its command not clipped to the limits", NUMPY_STEPS,
      "(ul, ua) if limited else None)", "None)",
      ("tests/test_controllers.py",)),
    M('user controller state indexed by row position',
      'mjfuzzy/loop/numpy_steps.py',
      'ctl.act, k, np.array(episodes), Y.copy())',
      'ctl.act, k, np.arange(len(episodes)), Y.copy())',
      ('tests/test_controllers.py',)),
    M('sweep cell: initial estimates from the true (changed) plant',
      'mjfuzzy/studies/sweep/build.py',
      '    sc, nominal = nominal_scenario(base, sc)',
      '    nominal = proto_plant(base, sc)',
      ('tests/test_mismatch.py',)),
    M("sweep cell: the estimates choice not reaching the cells", "mjfuzzy/studies/sweep/build.py",
      'estimates=base.get("estimates", "nominal"))', 'estimates="nominal")',
      ("tests/test_mismatch.py",)),
    M("u_cmd saved after the clipping", NUMPY_STEPS,
      "return alpha, vanished, K, ok, (np.clip(u, ul[j], ua[j]) if limited else u), u",
      "return alpha, vanished, K, ok, (np.clip(u, ul[j], ua[j]) if limited else u), "
      "(np.clip(u, ul[j], ua[j]) if limited else u)",
      ("tests/test_controllers.py", "tests/test_engine_reference.py")),
    M("saturated fraction counts inputs, not steps", "mjfuzzy/loop/results.py",
      '"saturated_fraction": float(np.mean(np.any(cmd != u, axis=-1)))}',
      '"saturated_fraction": float(np.mean(cmd != u))}', ("tests/test_controllers.py",)),
    # Not here, argued equivalent: "cell intervals over every episode, not-run included"
    # (a stored cell has every episode run: cells are written whole), and "bootstrap seeded
    # by the clock" (the percentile bootstrap of a median of integer settle steps lands on
    # the same atoms for any seed at 2000 resamples; tests/test_stats.py shows the seed
    # matters on a spread sample).
    M("bootstrap over every episode's settle step (never = -1 included)",
      "mjfuzzy/studies/sweep/stats.py",
      "steps = ss[(st == _SETTLED) & (ss >= 0)]", "steps = ss[run]",
      ("tests/test_mismatch.py",)),
    M("paired difference against the cell itself, not the reference",
      "mjfuzzy/studies/sweep/report.py",
      "        ref_index = index[:c_axis] + (ref,) + index[c_axis + 1:]",
      "        ref_index = index", ("tests/test_mismatch.py",)),
    # ---- sweep identity, resume and crash order (tests/test_properties_sweep.py)
    M("store: a cell's key written before its variables", "mjfuzzy/studies/sweep/store.py",
      "        name = \".\".join(str(i) for i in index)\n"
      "        for k, (dtype, _, _) in EPISODE_VARS.items():",
      "        name = \".\".join(str(i) for i in index)\n"
      "        _put(self.path / \"cell_key\" / name,\n"
      "             np.asarray(self.keys[index], dtype=\"<u8\").tobytes())\n"
      "        for k, (dtype, _, _) in EPISODE_VARS.items():",
      ("tests/test_properties_sweep.py",)),
    M("sweep: the sweep's seed not reaching the perturbed starts",
      "mjfuzzy/studies/sweep/cell.py",
      'perturbed(sc, base["seeds"], base["x0_spread"], seed=base["seed"])',
      'perturbed(sc, base["seeds"], base["x0_spread"], seed=0)',
      ("tests/test_properties_sweep.py",)),
    M('sweep: the cell key ignores the base (seed, steps, plant)',
      'mjfuzzy/studies/sweep/spec.py',
      '    key = {"base": _keyed(base), "cell": values}',
      '    key = {"cell": values}',
      ('tests/test_properties_sweep.py',)),
    M("batch: the MuJoCo batch's state left in Fortran order", "mjfuzzy/plants/batch.py",
      "        return np.ascontiguousarray(np.concatenate(",
      "        return np.asfortranarray(np.concatenate(",
      ("tests/test_properties_batch.py",)),
    M("make_plant('mjcf'): a scenario's own masses ignored", "mjfuzzy/scenario/registry.py",
      "        plant.set_params(**values)\n    return plant",
      "        pass\n    return plant", ("tests/test_properties_batch.py",)),
    # ---- results without a monitor (lqr, a user's law, --monitor off/summary)
    M("figures: the stability figure drawn without the monitor's arrays",
      "mjfuzzy/viz/figures.py",
      '    if "sum_rho" in tr.arrays:  # the monitor', '    if True:  # the monitor',
      ("tests/test_controllers.py",)),
    M("compare: the table asks for the monitor's sum under any controller",
      "mjfuzzy/studies/compare.py",
      "        if key not in a.arrays or key not in b.arrays:", "        if False:",
      ("tests/test_controllers.py",)),
    # ---- bad input refused before anything runs (issue 19)
    M("memory guard: a run's arrays not checked against the available memory",
      "mjfuzzy/loop/layout.py",
      "    if have is not None and need > 0.8 * have:", "    if False:",
      ("tests/test_bad_inputs.py",)),
    M("an MJCF plant's timing flags silently ignored on the paper's plants", "mjfuzzy/cli/build.py",
      '        ignored = [f for f in _byo_flags(args) if f != "--schedule-mode"]',
      "        ignored = []", ("tests/test_bad_inputs.py",)),
    M('sweep: a second writer let into a folder another sweep is writing',
      'mjfuzzy/output/locks.py',
      '        try:\n            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)',
      '        try:\n            pass',
      ('tests/test_sweep.py',)),
    # ---- statuses
    M("status: a run held at a joint's range reported as settled or bounded",
      "mjfuzzy/loop/results.py",
      '    if status in ("diverged", "limit"):\n        return status\n    return "settled"',
      '    if status == "diverged":\n        return status\n    return "settled"',
      ("tests/test_scenario_files.py",)),
    M("store: the status flags without code 3 (limit)", "mjfuzzy/studies/sweep/store.py",
      "attrs.update(flag_values=[0, 1, 2, 3],", "attrs.update(flag_values=[0, 1, 2],",
      ("tests/test_properties_sweep.py",)),
    # ---- scenario-file and sweep values off the shipped path (issue 22)
    M("scenario file: a schedule without a mode taken as absolute on an xml plant",
      SCENARIO_FILE,
      'mode = table.get("mode", "relative" if self.system == "mjcf" else "absolute")',
      'mode = table.get("mode", "absolute")', ("tests/test_scenario_defaults.py",)),
    M("MuJoCo plant: a joint's sign dropped when writing the state",
      "mjfuzzy/plants/mujoco_plant.py",
      "        d.qpos[self._qadr] = self._offset + self._sign * x[:k]",
      "        d.qpos[self._qadr] = self._offset + x[:k]", ("tests/test_scenario_defaults.py",)),
    M("sweep: a model-field scale read as the absolute value", "mjfuzzy/studies/sweep/build.py",
      'fields[name] = ("scale", v) if scale else v', "fields[name] = v",
      ("tests/test_scenario_defaults.py",)),
    # ---- engines and what a video shows (issue 22)
    M('compiled engine: the loop fed the true state x, not the measurement',
      'mjfuzzy/loop/fused.py',
      '            rare = estimate_step(k, rows, np.ascontiguousarray(Yn, float),',
      '            rare = estimate_step(k, rows, np.ascontiguousarray(Xn, float),',
      ('tests/test_engine_reference.py',)),
    M("video: a frame draws the previous step's pose",
      'mjfuzzy/viz/frames.py',
      '        frame = self.r.frame(self.qpos[k], g)',
      '        frame = self.r.frame(self.qpos[max(k - 1, 0)], g)',
      ('tests/test_video.py',)),
    M("video: the overlay's time one step late", "mjfuzzy/viz/overlay.py",
      '    t = k * traj.config["dt"]', '    t = (k + 1) * traj.config["dt"]',
      ("tests/test_video.py",)),
    M("eq. (22) holds at equality", "mjfuzzy/ts/stability.py",
      "    return total, total < 1.0", "    return total, total <= 1.0",
      ("tests/test_stability.py",)),
    M("McNemar one-sided", "mjfuzzy/studies/sweep/stats.py",
      'return float(stats.binomtest(b, b + c, 0.5).pvalue)',
      'return float(stats.binomtest(b, b + c, 0.5, alternative="less").pvalue)',
      ("tests/test_stats.py", "tests/test_mismatch.py")),
    # ---- every failure counted (issue 29)
    M("joints outside the state never checked", RUN_SETUP,
      "            outside_state(self.bplant, QP, S, taken, self.status, self.diverged, "
      "self.events)\n", "", ("tests/test_outside.py",)),
    M("an outside-the-state failure one step late", "mjfuzzy/plants/outside.py",
      "                    t = int(idx[0]) + 1\n", "                    t = int(idx[0]) + 2\n",
      ("tests/test_outside.py",)),
    M("an episode stopped outside the state keeps its later entries",
      "mjfuzzy/loop/post_checks.py",
      "            v[start:, i] = True if v.dtype == bool else np.nan\n", "",
      ("tests/test_outside.py",)),
    M("a base's tilt from the wrong quaternion entries", "mjfuzzy/plants/outside.py",
      "1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)",
      "1.0 - 2.0 * (q[..., 2] ** 2 + q[..., 3] ** 2)", ("tests/test_outside.py",)),
    M("init: an unactuated unlimited hinge bounded by half a turn",
      "mjfuzzy/onboard/init_bounds.py",
      "        return UNSTABLE_HINGE, \"an unlimited unactuated hinge: past horizontal\"",
      "        return ACTUATED_HINGE, \"an unlimited unactuated hinge: past horizontal\"",
      ("tests/test_outside.py",)),
    M("init: no bound for a floating base", "mjfuzzy/onboard/init_bounds.py",
      "        if kind == \"free\":", "        if kind == \"free\" and False:",
      ("tests/test_outside.py",)),
    M("init: a vertical root slide's axis read upside down", "mjfuzzy/onboard/init_bounds.py",
      "drop = (1 - BASE_HEIGHT) * z0 * float(np.sign(axis[2]))",
      "drop = -(1 - BASE_HEIGHT) * z0 * float(np.sign(axis[2]))", ("tests/test_outside.py",)),
    M("init: poles chosen one grid point too fast", "mjfuzzy/onboard/init_poles.py",
      "    slow, fast = math.log(grid[fits]), math.log(grid[fits - 1])",
      "    slow, fast = math.log(grid[max(fits - 1, 0)]), math.log(grid[max(fits - 2, 0)])",
      ("tests/test_outside.py",)),
    M("check: a first command judged against the upper limit only", "mjfuzzy/scenario/nominal.py",
      "        ratio = np.where(u >= 0, u / hi, u / lo)",
      "        ratio = u / hi", ("tests/test_outside.py",)),
    M("check: a limited joint's missing bound warned about", "mjfuzzy/onboard/failures.py",
      "if not np.isfinite(bounds[i]) and i not in limited]",
      "if not np.isfinite(bounds[i])]", ("tests/test_outside.py",)),
    M("check: an equilibrium judged at rest although a base moves freely",
      "mjfuzzy/onboard/preflight.py", "        if base:  # held at rest in the air",
      "        if False:  # held at rest in the air", ("tests/test_outside.py",)),
    M("statuses: a limit episode that settled counted as settled", "mjfuzzy/loop/results.py",
      '    counts = status_counts(m["status"] for m in metrics)',
      '    counts = status_counts("settled" if m["outcome"] == "settled" else m["status"] '
      'for m in metrics)', ("tests/test_outside.py",)),
    M("oracle: the saved estimates at the change are the old models", RUN_SETUP,
      '                    self.S["A_hat"][k, i], self.S["B_hat"][k, i] = At, Bt\n', "",
      ("tests/test_controllers.py",)),
    M("sweep report: a saturated cell not flagged", "mjfuzzy/studies/sweep/report.py",
      "if not (np.isfinite(sat[index]) and sat[index] > share):",
      "if not (np.isfinite(sat[index]) and sat[index] > 1.0):", ("tests/test_sweep.py",)),
    M("monitor: the true models after an episode's end kept", "mjfuzzy/loop/monitor.py",
      "            v[j, int(t) + 1 if v.shape[1] == T + 1 else int(t):] = np.nan\n",
      "            pass\n", ("tests/test_batch.py",)),
    # ---- 0.7: fair comparisons (issue 30)
    M("Bryson: x_max the larger of the start's scale and the bound", "mjfuzzy/scenario/weights.py",
      "x_max = np.minimum(scale, np.where(bounds > 0, bounds, np.inf))",
      "x_max = np.maximum(scale, np.where(bounds > 0, bounds, 0.0))",
      ("tests/test_baselines.py",)),
    M("Bryson: R = 1 / u_max instead of 1 / u_max^2", "mjfuzzy/scenario/weights.py",
      "    return np.diag(1.0 / x_max ** 2), np.diag(1.0 / u_max ** 2)",
      "    return np.diag(1.0 / x_max ** 2), np.diag(1.0 / u_max)", ("tests/test_baselines.py",)),
    M("Bryson: an unlimited input weighed 1, not by the PDC's first command",
      "mjfuzzy/scenario/weights.py",
      "    fallback = np.where(np.isfinite(first) & (first > 0), first, 1.0)",
      "    fallback = np.ones(lim.shape)", ("tests/test_baselines.py",)),
    M("Bryson: the input room read from 0 on the affine model", "mjfuzzy/scenario/weights.py",
      "        lim = np.minimum(c - lo, hi - c)", "        lim = np.minimum(-lo, hi)",
      ("tests/test_baselines.py",)),
    M("Bryson: the farther limit from the holding input", "mjfuzzy/scenario/weights.py",
      "        lim = np.minimum(c - lo, hi - c)", "        lim = np.maximum(c - lo, hi - c)",
      ("tests/test_baselines.py",)),
    M("Bryson: with_weights blind to the affine offset", "mjfuzzy/scenario/nominal.py",
      "    center = holding_origin(scenario)", "    center = None",
      ("tests/test_baselines.py",)),
    M("affine LQR: the origin's model at u = 0, not at the holding input",
      "mjfuzzy/scenario/nominal.py", "    u0 = origin_input(scenario, plant)",
      "    u0 = np.zeros(plant.n_inputs)", ("tests/test_baselines.py",)),
    M("affine LQR: the offset about u0 without - B u0", "mjfuzzy/scenario/nominal.py",
      "f0 - np.asarray(B) @ u0)", "f0)", ("tests/test_baselines.py",)),
    M("affine LQR: the feedforward's sign flipped", "mjfuzzy/loop/controllers.py",
      "u_eq[i] = -np.linalg.pinv(B0[i]) @ np.asarray(offset(i), float)",
      "u_eq[i] = np.linalg.pinv(B0[i]) @ np.asarray(offset(i), float)",
      ("tests/test_baselines.py",)),
    M("affine LQR: no feedforward", "mjfuzzy/loop/controllers.py",
      "        return self.u_eq[episodes] - np.einsum(\"emn,en->em\", self.K[episodes], y)",
      "        return -np.einsum(\"emn,en->em\", self.K[episodes], y)",
      ("tests/test_baselines.py",)),
    M("sweep cell: the LQR's R kept on the base's limit, not the cell's",
      "mjfuzzy/studies/sweep/build.py", "    if given != (sc.lqr_Q, sc.lqr_R):",
      "    if False:", ("tests/test_fair_sweeps.py",)),
    M('sweep store: LQR cells of 0.6 (identity weights) kept as done',
      'mjfuzzy/studies/sweep/spec.py',
      '        key["lqr_weights"] = "bryson-u_eq"',
      '        pass',
      ('tests/test_fair_sweeps.py',)),
    M("significance: the stored interval is Newcombe's, not the test's own",
      "mjfuzzy/studies/sweep/report.py",
      '("paired_ci_low", d["exact_low"]),\n'
      '                     ("paired_ci_high", d["exact_high"])',
      '("paired_ci_low", d["ci_low"]),\n                     ("paired_ci_high", d["ci_high"])',
      ("tests/test_fair_sweeps.py",)),
    M("exact interval: not scaled by the discordant share", "mjfuzzy/studies/sweep/stats.py",
      "    scale = N / n\n", "    scale = 1.0\n", ("tests/test_fair_sweeps.py",)),
    M("fewest discordant pairs off by one", "mjfuzzy/studies/sweep/stats.py",
      "    return int(math.floor(math.log2(2 / alpha))) + 1",
      "    return int(math.floor(math.log2(2 / alpha)))", ("tests/test_fair_sweeps.py",)),
    M("nominal failure: the settled fraction's bound compared with 0.05",
      "mjfuzzy/studies/sweep/nominal.py",
      "settled_ci_high < 0.5)", "settled_ci_high < 0.05)", ("tests/test_fair_sweeps.py",)),
    M("nominal cell: said to be added but not added", "mjfuzzy/studies/sweep/nominal.py",
      "        values = sorted([*a.values, nom])", "        values = list(a.values)",
      ("tests/test_fair_sweeps.py",)),
    M("nominal u_max: compared as numbers, not as what is clipped",
      "mjfuzzy/studies/sweep/nominal.py",
      '    if axis.kind == "u_max" and limits is not None:', "    if False:",
      ("tests/test_fair_sweeps.py",)),
    M("sweep checked on its first combination only", "mjfuzzy/studies/sweep/precheck.py",
      "        for values in combos:", "        for values in combos[:1]:",
      ("tests/test_fair_sweeps.py",)),
    M("stiction force from the first m actuators' moment rows, not the plant's mapped ones",
      "mjfuzzy/onboard/operating_checks.py",
      "    law = M[act].T * g[act]", "    law = M[:len(act)].T * g[:len(act)]",
      ("tests/test_operating_checks.py",)),
    M("stiction band taken as the bare tol, not scaled by |x0|",
      "mjfuzzy/onboard/operating_checks.py",
      "    band = rule.band(np.asarray(scenario.x0, float))", "    band = rule.tol",
      ("tests/test_operating_checks.py",)),
    M("contacts at distance 0 missed (no margin raise)", "mjfuzzy/onboard/operating_checks.py",
      "MARGIN_EPS = 1e-6", "MARGIN_EPS = 0.0", ("tests/test_operating_checks.py",)),
    M("stiction: a servo's bias left out of the force map", "mjfuzzy/onboard/operating_checks.py",
      "    return np.stack([bias - law @ Ki for Ki in K])",
      "    return np.stack([-law @ Ki for Ki in K])", ("tests/test_operating_checks.py",)),
    M("sweep heatmap numbers coloured as if the map were viridis (white on magma_r's pale "
      "low end)", "mjfuzzy/viz/sweep_figures.py",
      "colour = readable_text_colour(im.to_rgba(v)) if np.isfinite(v) else _NAN_TEXT",
      'colour = readable_text_colour(plt.get_cmap("viridis")(im.norm(v))) if np.isfinite(v) '
      "else _NAN_TEXT", ("tests/test_sweep_figures.py",)),
    M("line plot: episodes not run (status -1) counted as not settled",
      "mjfuzzy/viz/sweep_figures.py", "run, settled = S[a] >= 0, S[a] == _SETTLED",
      "run, settled = S[a] >= -1, S[a] == _SETTLED", ("tests/test_sweep_figures.py",)),
    M("paired heatmap: a controller failing at the nominal cell not marked",
      "mjfuzzy/viz/sweep_figures.py", "if name in failing:", "if name in ():",
      ("tests/test_sweep_figures.py",)),
    # ---- disturbances (issue 33)
    M("disturbance: a body's or joint's force set one step late", "mjfuzzy/loop/disturb.py",
      "F = np.stack([f[k, rows] for f in self.F], axis=1)",
      "F = np.stack([f[max(k - 1, 0), rows] for f in self.F], axis=1)", _DIST),
    M("disturbance: forces left on after their windows", "mjfuzzy/loop/disturb.py",
      "        bplant.set_applied(rows, self._bodies, F, self._dofs, Q)",
      "        if F.any() or Q.any():\n"
      "            bplant.set_applied(rows, self._bodies, F, self._dofs, Q)", _DIST),
    M("disturbance: the input's not clipped like the command", "mjfuzzy/loop/disturb.py",
      "return np.clip(U + self.inp[k, rows], lo, hi)", "return U + self.inp[k, rows]", _DIST),
    M("disturbance: the measurement's left out of y", "mjfuzzy/loop/disturb.py",
      "return Y if self.meas is None else Y + self.meas[k, rows]", "return Y", _DIST),
    M("disturbance: white draws the same for every episode", "mjfuzzy/loop/disturb.py",
      "np.random.default_rng((int(sc.seed), 0x6D6A66, j))",
      "np.random.default_rng((0x6D6A66, j))", _DIST),
    M("disturbance: a window after the run's end let through", "mjfuzzy/loop/disturb.py",
      "                if d.start >= T:", "                if False:", _DIST),
    M("disturbance: a sine's time from k = 0, not from its start",
      "mjfuzzy/scenario/disturbances.py",
      "t = (np.arange(first, end) - first) * dt", "t = np.arange(first, end) * dt", _DIST),
    M("disturbance: a drift one step behind", "mjfuzzy/scenario/disturbances.py",
      "shape = (t + dt)[:, None]", "shape = t[:, None]", _DIST),
    M("disturbance: an impulse held to the end", "mjfuzzy/scenario/disturbances.py",
      "1 if self.shape == \"impulse\" else total - self.start",
      "total - self.start", _DIST),
    M("disturbance: the compiled engine's measurement one step early", "mjfuzzy/loop/fused.py",
      "Yn = disturb.measured(Yn, k + 1, rows)", "Yn = disturb.measured(Yn, k, rows)", _DIST),
    M("disturbance: a sweep's scale not applied", "mjfuzzy/scenario/disturbances.py",
      "new = {field: tuple(v * x for x in _base_vector(d, field))}",
      "new = {field: tuple(_base_vector(d, field))}", _DIST),
    M("disturbance: check lets an unknown body through", "mjfuzzy/onboard/preflight.py",
      "        return [Finding(\"error\", \"disturbances\", str(exc), refuse=True)]",
      "        return []", _DIST),
    # ---- the metrics engineers report (issue 33)
    M("metrics: ITAE's time weight one step late", "mjfuzzy/loop/performance.py",
      "ax, t = np.abs(xf), (k * dt)[:, None]", "ax, t = np.abs(xf), ((k + 1) * dt)[:, None]",
      _PERF),
    M("metrics: overshoot measured on the start's side", "mjfuzzy/loop/performance.py",
      "past = np.max(-np.sign(s) * xf[:, i])", "past = np.max(np.sign(s) * xf[:, i])", _PERF),
    M("metrics: a run that never failed given no time", "mjfuzzy/loop/performance.py",
      "(diverged_step if failed else steps)", "(diverged_step if failed else 0)", _PERF),
    M("metrics: the total variation taken across inputs", "mjfuzzy/loop/performance.py",
      "np.diff(uf, axis=0)", "np.diff(uf, axis=1)", _PERF),
    # ---- replay (issue 33)
    M("replay: the episode one place off", "mjfuzzy/studies/sweep/replay.py",
      "one = [episodes[seed]]", "one = [episodes[(seed + 1) % len(episodes)]]",
      ("tests/test_replay.py",)),
    M("replay: only the first number held against the store", "mjfuzzy/studies/sweep/replay.py",
      "    for var, s in stored.items():", "    for var, s in list(stored.items())[:1]:",
      ("tests/test_replay.py",)),
    M("report: a worst cell's replay names a settled episode", "mjfuzzy/studies/sweep/report.py",
      "np.nonzero((status != 0) & (status >= 0))", "np.nonzero(status >= 0)",
      ("tests/test_replay.py",)),
    # ---- survival of time to failure (issue 33)
    M("survival: censored episodes counted as failures", "mjfuzzy/studies/sweep/survival.py",
      "stats.CensoredData(uncensored=steps[failed], right=steps[~failed])",
      "stats.CensoredData(uncensored=steps)", ("tests/test_survival.py",)),
    M("survival: a failure's time read from the steps taken", "mjfuzzy/studies/sweep/survival.py",
      "np.where(failed, ds[\"diverged_step\"].values[index], ds[\"steps_taken\"].values[index])",
      "ds[\"steps_taken\"].values[index]", ("tests/test_survival.py",)),
    # ---- the store's run metrics (issue 33)
    M("store: itae stored as the iae", "mjfuzzy/studies/sweep/cell.py",
      '"ise": m["ise"], "itae": m["itae"],', '"ise": m["ise"], "itae": m["iae"],',
      ("tests/test_replay.py",)),
    M("store: a store made before 0.7.0 keeps its cells without the metrics",
      "mjfuzzy/studies/sweep/store.py",
      "    keys[...] = np.zeros(keys.shape, keys.dtype)  # first: no cell is kept without them\n",
      "", ("tests/test_sweep.py",)),
    M("report: settle time over every episode, not the settled",
      "mjfuzzy/studies/sweep/tables.py", '("settle_time", "settle time (s)", "settled", ".3g")',
      '("settle_time", "settle time (s)", "all", ".3g")', ("tests/test_sweep.py",)),
    # ---- margin (issue 33)
    M("margin: the bisection keeps the wrong half", "mjfuzzy/studies/margin/search.py",
      "        if passes(m):\n            last = m\n        else:\n            fail = m",
      "        if passes(m):\n            fail = m\n        else:\n            last = m", _MARGIN),
    M("margin: the bisection stops ten times wider", "mjfuzzy/studies/margin/search.py",
      "return abs(a - b) <= max(self.tol * max(abs(a), abs(b)),",
      "return abs(a - b) <= max(10 * self.tol * max(abs(a), abs(b)),", _MARGIN),
    M("margin: the bracketing skips the nearest probe", "mjfuzzy/studies/margin/search.py",
      "2.0 ** (j - PROBES + 1)", "2.0 ** (j - PROBES + 2)", _MARGIN),
    M("margin: a value passes on the Wilson upper bound", "mjfuzzy/studies/margin/run.py",
      '"passes": bool(low >= ms.target)', '"passes": bool(high >= ms.target)', _MARGIN),
    M("margin: a controller that fails at nominal is searched anyway",
      "mjfuzzy/studies/margin/run.py", '    if nominal_row["passes"]:', "    if True:", _MARGIN),
    M("margin: the fixed gain's sign", "mjfuzzy/studies/margin/linear.py",
      "    return -np.stack([pdc_control(alpha, K, e) for e in np.eye(n)], axis=-1)",
      "    return np.stack([pdc_control(alpha, K, e) for e in np.eye(n)], axis=-1)", _MARGIN),
    M("margin: the scheduled change left out of the prediction",
      "mjfuzzy/studies/margin/linear.py",
      "        params = dataclasses.replace(params, **scenario.schedule[k])", "        pass",
      _MARGIN),
    M("margin: the settle prediction counts the start's transient",
      "mjfuzzy/studies/margin/linear.py",
      "            if k >= span:\n                worst = max(worst, size)",
      "            if k >= 0:\n                worst = max(worst, size)", _MARGIN),
    M("margin: a line from 0 halves for ever", "mjfuzzy/studies/margin/search.py",
      "                                 1e-6 * abs(self.end - self.nominal))",
      "                                 0.0)", _MARGIN),
    M("margin: a scale of a zero field searched", "mjfuzzy/studies/margin/setup.py",
      "    if value == 0:\n", "    if False:\n", _MARGIN),
    M("margin: too few episodes to pass accepted", "mjfuzzy/studies/margin/setup.py",
      "    if best < target:", "    if False:", _MARGIN),
    M("margin: replay held against the row before", "mjfuzzy/studies/margin/replay.py",
      "    row = int(rows[0])", "    row = max(int(rows[0]) - 1, 0)", _MARGIN),
    # ---- robots init could not take (issue 34)
    M("equality: a reset leaves the chain open", "mjfuzzy/plants/mujoco_plant.py",
      "        if self._movable.size:  # closed on the branch", "        if False:  # closed",
      _EQ),
    M("equality: the velocities left off the constraint", "mjfuzzy/plants/constraints.py",
      "        data.qvel[movable[:, 1]] += np.linalg.lstsq(Jm, -rate, rcond=None)[0]\n", "",
      _EQ),
    M("equality: no continuation from the reference pose", "mjfuzzy/plants/constraints.py",
      "        legs = int(np.ceil(np.max(np.abs(target - start), initial=0.0) / 0.2))",
      "        legs = 1", _EQ),
    M("equality: the joint equality's driver taken as the slaved joint",
      "mjfuzzy/plants/constraints.py", "            out.setdefault(a, f\"slaved",
      "            out.setdefault(b, f\"slaved", _EQ),
    M("equality: a batch's episodes start off the constraint", "mjfuzzy/plants/batch.py",
      "        if self.proto._movable.size:  # each start", "        if False:  # each start",
      _EQ),
    M("equality: check's residual threshold a million times too loose",
      "mjfuzzy/onboard/operating_checks.py", "np.max(np.abs(r)) > 1e3 * RESIDUAL_TOL",
      "np.max(np.abs(r)) > 1e9 * RESIDUAL_TOL", _EQ),
    M("names: #K one off", "mjfuzzy/plants/mjcf.py", "            return int(name[1:])\n",
      "            return max(int(name[1:]) - 1, 0)\n", ("tests/test_unnamed.py",)),
    M("keyframe: read but not applied", "mjfuzzy/plants/mujoco_plant.py",
      "            d.qpos[:] = self._key_qpos\n", "            pass\n",
      ("tests/test_keyframes.py",)),
    M("keyframe: written into the model's qpos0", "mjfuzzy/plants/mujoco_plant.py",
      "        self._key_qpos = keyframe_qpos(model, spec.keyframe)",
      "        self._key_qpos = keyframe_qpos(model, spec.keyframe)\n"
      "        if self._key_qpos is not None:\n            model.qpos0[:] = self._key_qpos",
      ("tests/test_keyframes.py",)),
    M("equality: a site-closed loop not traced", "mjfuzzy/plants/constraints.py",
      "                a, b = int(model.site_bodyid[a]), int(model.site_bodyid[b])",
      "                continue", _EQ),
    M("equality: every joint of a loop pinned", "mjfuzzy/plants/constraints.py",
      "    return [joints[c] for c in chosen]", "    return [j for j in joints if j not in keep]",
      _EQ),
    M("keyframe: init's offsets not taken from it", "mjfuzzy/onboard/init_state.py",
      "        return float(keyed.qpos0[keyed.jnt_qposadr[j.index]])", "        return 0.0",
      ("tests/test_keyframes.py",)),
    M("init: only unstable passive joints kept (the old rule)", "mjfuzzy/onboard/init_state.py",
      "    kept = unstable | (good - poor)", "    kept = unstable", _CHAIN),
    M("init: a separate body called a floating base", "mjfuzzy/plants/inventory.py",
      "    return int(model.body_rootid[body]) == body and count >= 2",
      "    return int(model.body_rootid[body]) == body", _CHAIN),
    M("init: a slider-crank's setpoint called the joint's", "mjfuzzy/plants/inventory.py",
      '"slidercrank": "the slider-crank\'s length, crank pin to slider (m)",',
      '"slidercrank": "the joint\'s position (rad or m)",', _CHAIN),
    M("check: a sweep file read as a scenario file", "mjfuzzy/scenario/fileformat.py",
      '    if isinstance(raw.get("axes"), dict) and "scenario" in raw:', "    if False:",
      ("tests/test_cli.py",)),
    # ---- tests the hardest code lacked (issue 37)
    M("compiled: ill-conditioned gains not verified", "mjfuzzy/ts/kernels.py",
      "        pl.verify(A, B, K, ok, cond)  # the same check as the numpy engine\n", "",
      ("tests/test_numerics_edges.py",)),
    M("placement: a repeated pole's error without its multiplicity",
      "mjfuzzy/ts/placement.py", "    return (dist ** mult).max(axis=-1)",
      "    return dist.max(axis=-1)", ("tests/test_numerics_edges.py",)),
    M("estimator: the dead zone updates at exactly its width", "mjfuzzy/ts/estimator.py",
      "(np.max(np.abs(np.asarray(e)), axis=-1) <= width)",
      "(np.max(np.abs(np.asarray(e)), axis=-1) < width)", ("tests/test_numerics_edges.py",)),
    M("settle: the 2-norm as a plain sum", "mjfuzzy/scenario/settling.py",
      'else np.sqrt(np.sum(x * x, axis=-1))', 'else np.sum(x, axis=-1)',
      ("tests/test_settle_rules.py",)),
    M("report: a cell's saturated fraction as a mean", "mjfuzzy/studies/sweep/cell.py",
      '"median_saturated_fraction": float(np.median(saturated)),',
      '"median_saturated_fraction": float(np.mean(saturated)),',
      ("tests/test_report_rederived.py",)),
    M("report: the paired reference the axis' first value", "mjfuzzy/studies/sweep/report.py",
      '    ref = names.index("adaptive") if "adaptive" in names else 0', "    ref = 0",
      ("tests/test_report_rederived.py",)),
    M("batch: observe fed the unclipped command", "mjfuzzy/loop/numpy_steps.py",
      "self.ctl.observe, k, rows, st.Ya,\n                      st.U, Yn)",
      "self.ctl.observe, k, rows, st.Ya,\n                      st.Ucmd, Yn)",
      ("tests/test_batch_differing.py",)),
    M("batch: x0_spread drawn one-sided", "mjfuzzy/loop/batch.py",
      "    d = rng.uniform(-spread, spread, (n, idx.size))",
      "    d = rng.uniform(0.0, spread, (n, idx.size))", ("tests/test_batch_differing.py",)),
    M("init: Te's substeps floored", "mjfuzzy/onboard/init_file.py",
      "    k = max(1, round(target / timestep))", "    k = max(1, int(target / timestep))",
      ("tests/test_onboarding_figures.py",)),
    M("sweep: a cell that kills its workers not named", "mjfuzzy/studies/sweep/run.py",
      "        if culprit:  # one cell's process died", "        if False:  # one cell's process",
      ("tests/test_sweep_faults.py",)),
    M("mujoco: another library's warning handler left in place",
      "mjfuzzy/plants/mujoco_plant.py", "        install_warning_handler()\n", "",
      ("tests/test_mujoco_plant.py",)),
]
def copy_tree(dst: Path) -> None:
    """The package, models and tests (not .git, the venv or outputs)."""
    for name in ("mjfuzzy", "models", "scenarios", "tests", "docs", "README.md",
                 "pyproject.toml", "sweeps"):
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dst / name, ignore=shutil.ignore_patterns("__pycache__"))
        elif src.is_file():
            shutil.copy2(src, dst / name)


def run_tests(where: Path, tests, timeout: int = 900) -> tuple[bool, float]:
    env = dict(os.environ, PYTHONPATH=str(where), PYTHONDONTWRITEBYTECODE="1")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                        "-rfE", *tests], cwd=where, env=env, capture_output=True, text=True,
                       timeout=timeout)
    why = [line for line in r.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
    if r.returncode not in (0, 1):  # 2-5: interrupted, internal error, usage, no tests
        raise RuntimeError(f"pytest could not run {tests} (exit {r.returncode}): "
                           f"{r.stdout[-300:]}{r.stderr[-300:]}")
    if r.returncode == 1 and not any(line.startswith("FAILED") for line in why):
        raise RuntimeError(f"the tests errored instead of failing: {why[:1]}")
    return r.returncode == 0, time.perf_counter() - t0, (why[0][:150] if why else "")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="run the mutations whose name contains these")
    ap.add_argument("--list", action="store_true")
    args = ap.parse_args()
    todo = [m for m in MUTATIONS if not args.only or any(s in m.name for s in args.only)]
    if args.list:
        for m in todo:
            print(f"{m.name}  ({m.path})")
        return 0
    with tempfile.TemporaryDirectory(prefix="mjfuzzy-mutation-") as d:
        where = Path(d)
        copy_tree(where)
        check = subprocess.run([sys.executable, "-c", "import mjfuzzy; print(mjfuzzy.__file__)"],
                               env=dict(os.environ, PYTHONPATH=str(where)), capture_output=True,
                               text=True, cwd=where)
        if not check.stdout.strip().startswith(str(where)):
            print(f"the copy is not what Python imports: {check.stdout.strip()}")
            return 1
        tests = sorted({t for m in todo for t in m.tests})
        ok, t, why = run_tests(where, tests)
        print(f"baseline (no mutation): {'passes' if ok else 'FAILS'} in {t:.0f} s")
        if not ok:
            print(f"  {why}")
            return 1
        survivors = []
        for m in todo:
            path = where / m.path
            original = path.read_text()
            count = original.count(m.old)
            if count != 1:
                print(f"  ?? {m.name}: the text to mutate occurs {count} times in {m.path}")
                survivors.append(m)
                continue
            path.write_text(original.replace(m.old, m.new))
            try:
                passed, t, why = run_tests(where, m.tests)
            finally:
                path.write_text(original)
            print(f"  {'SURVIVED' if passed else 'killed  '} {m.name}  ({t:.0f} s)"
                  + (f"\n             by {why}" if why else ""), flush=True)
            if passed:
                survivors.append(m)
        print(f"{len(todo) - len(survivors)} of {len(todo)} mutations killed; "
              f"{len(survivors)} survived" + (": " + "; ".join(m.name for m in survivors)
                                              if survivors else ""))
        return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
