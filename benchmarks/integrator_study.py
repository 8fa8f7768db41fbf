"""Evidence for the bundled models' default integrator and timestep.

For both models, random states and inputs: the error of one Te = 0.01 s step and of a
1 s open-loop run against a DOP853 reference (rtol 1e-12) of the same continuous
dynamics, for each integrator and physics timestep, with the cost of one Te step.

    python benchmarks/integrator_study.py
"""

from __future__ import annotations

import copy
import statistics
import time

import mujoco
import numpy as np

from mjfuzzy.plants.assets import model_path
from mjfuzzy.plants.fidelity import mujoco_trajectory, observed_order, reference_trajectory
from mjfuzzy.plants.mjcf import INTEGRATORS, load_model

STEPS = (0.01, 0.005, 0.002, 0.001, 0.0005)


def study(system, name, rng, n_states=5, T=1.0):
    model = load_model(model_path(name))
    cases = []
    for _ in range(n_states):
        q0 = rng.uniform(-0.5, 0.5, model.nq)
        qd0 = rng.uniform(-0.5, 0.5, model.nv)
        ctrl = rng.uniform(-5, 5, model.nu)
        tau = np.zeros(model.nv)
        tau[model.actuator_trnid[:, 0]] = ctrl  # gear 1 motors on their joints
        ref_te = reference_trajectory(system, None, q0, qd0, tau, 0.01)[-1]
        ref_T = reference_trajectory(system, None, q0, qd0, tau, T)[-1]
        cases.append((q0, qd0, ctrl, ref_te, ref_T))
    print(f"\n{name}: max error over {n_states} random states (paper state, inf-norm)")
    print(f"{'integrator':13s} {'timestep':>9s} {'1 Te step':>11s} {'1 s run':>11s} "
          f"{'us per Te':>10s}")
    for integ in ("Euler", "implicitfast", "RK4"):
        errs = []
        for h in STEPS:
            e_te = max(np.max(np.abs(mujoco_trajectory(model, q, qd, c, 0.01, h, integ) - r))
                       for q, qd, c, r, _ in cases)
            e_T = max(np.max(np.abs(mujoco_trajectory(model, q, qd, c, T, h, integ) - r))
                      for q, qd, c, _, r in cases)
            m = copy.copy(model)
            m.opt.timestep, m.opt.integrator = h, INTEGRATORS[integ.lower()]
            d = mujoco.MjData(m)
            d.qpos[:], d.qvel[:] = cases[0][0], cases[0][1]
            n = int(round(0.01 / h))
            ts = []
            for _ in range(5):
                t0 = time.perf_counter()
                for _ in range(200):
                    mujoco.mj_step(m, d, n)
                ts.append((time.perf_counter() - t0) / 200)
            errs.append(e_T)
            print(f"{integ:13s} {h:9.4f} {e_te:11.2e} {e_T:11.2e} "
                  f"{statistics.median(ts) * 1e6:10.1f}")
        keep = [i for i, e in enumerate(errs) if e > 1e-11]  # above round-off
        order = observed_order([STEPS[i] for i in keep], [errs[i] for i in keep])
        print(f"{'':13s} observed order over 1 s (errors above 1e-11): {order:.2f}")


if __name__ == "__main__":
    rng = np.random.default_rng(0)
    study("arm", "arm", rng)
    study("pendulum", "cartpole", rng)
