"""Benchmark: the closed loop on the MuJoCo arm against the physics alone, same run.

* physics only: the 1000 Te steps of the MuJoCo arm (5 RK4 substeps each) replaying the
  inputs the closed loop applied, through the same plant object;
* closed loop: the whole adaptive T-S loop on that plant (``mjfuzzy.loop.simulate``) on the
  numpy engine, with a per-step breakdown (physics, placement, estimator, monitor, the
  rest), and on the default (compiled) engine as a whole;
* MJCF local models: the Te-step Jacobians at the rule operating points (eq. 6), per rule.

Medians over repeats; ratios are computed within this run.

    python benchmarks/mujoco_loop.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from closed_loop import episode  # same folder (run from benchmarks/ or with it on sys.path)

from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.ts.placement import PolePlacer


def physics_only(sc, u):
    plant = make_plant(sc, "mujoco")
    plant.reset(sc.x0)
    t0 = time.perf_counter()
    for k in range(u.shape[0]):
        change = sc.schedule.get(k)
        if change:
            plant.set_params(**change)
        plant.step(u[k])
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    sc = get_scenario("arm", "pairs")
    loops = [episode(sc, PolePlacer(sc.poles, 2), None, kind="mujoco")
             for _ in range(args.repeats)]
    tr = loops[0][2]
    n = tr.n_steps
    phys = [physics_only(sc, tr.u) for _ in range(args.repeats)]
    loop = statistics.median(r[0] for r in loops)
    ph = statistics.median(phys)
    parts = {k: statistics.median(r[1][k] for r in loops) for k in loops[0][1]}
    print(f"MuJoCo arm, {n} steps of Te = {sc.dt} s, {make_plant(sc, 'mujoco').substeps} RK4 "
          "substeps each")
    print(f"physics only : median {ph * 1e3:8.1f} ms ({ph / n * 1e6:6.1f} us/step)")
    print(f"closed loop  : median {loop * 1e3:8.1f} ms ({loop / n * 1e6:6.1f} us/step); "
          + ", ".join(f"{k} {v / n * 1e6:.1f}" for k, v in parts.items()) + " us/step")
    print(f"ratio closed loop / physics only: {loop / ph:.2f}x (target <= 3x)")
    fast = []
    for _ in range(args.repeats):
        plant = make_plant(sc, "mujoco")
        t0 = time.perf_counter()
        simulate(sc, plant)
        fast.append(time.perf_counter() - t0)
    fl = statistics.median(fast)
    engine = simulate(sc, make_plant(sc, "mujoco"), steps=2).config["engine"]
    print(f"closed loop, default engine ({engine}): median {fl * 1e3:8.1f} ms "
          f"({fl / n * 1e6:6.1f} us/step); {fl / ph:.2f}x the physics only (through the "
          "plant object)")
    plant = make_plant(sc, "mujoco")
    x_ops, u_ops = sc.rules.operating_points(), sc.u_ops
    ts = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        for _ in range(10):
            plant.linearize(x_ops, u_ops)
        ts.append((time.perf_counter() - t0) / 10)
    per_rule = statistics.median(ts) / sc.rules.n_rules
    print(f"MJCF Te-step local models: {per_rule * 1e3:.3f} ms per rule (target <= 1 ms; "
          f"{2 * (plant.n_states + plant.n_inputs)} perturbed Te steps each)")
    A_mj, B_mj = plant.linearize(x_ops, u_ops)
    A_an, B_an = make_plant(sc).linearize(x_ops, u_ops)
    print(f"max |A_mjcf - A_euler| = {np.abs(A_mj - A_an).max():.3g}, "
          f"max |B_mjcf - B_euler| = {np.abs(B_mj - B_an).max():.3g}")


if __name__ == "__main__":
    main()
