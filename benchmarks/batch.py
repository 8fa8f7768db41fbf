"""Benchmark: batched closed loops against the physics alone and against sequential runs.

All in one run, on this machine, with the threads printed:

* R1 ``batch_vs_physics``: E MuJoCo arm episodes (1000 steps), closed loop with
  ``monitor="summary"``, divided by the physics alone on the same batch (the same
  ``mujoco.batch.Batch``, the same threads, the loop's inputs replayed);
* R2 ``single_vs_physics``: one MuJoCo arm episode, closed loop (``simulate``), divided by
  raw ``mj_step`` for the same substeps with the same inputs;
* R3 ``speedup_vs_sequential``: batched episodes/s over sequential ``simulate`` episodes/s;
* E ``episodes_per_s``: batched episodes per second;
* the choice of engine: the physics alone through ``mujoco.batch`` and through one
  ``mujoco.rollout`` call per Te, same episodes and threads;
* memory per episode of a batch result, per monitor mode;
* the same with ``engine="numba"`` (the compiled controller step), and its first-call
  compile time in a fresh process with an empty cache.

Medians over repeats. The last line is machine-readable.

    python benchmarks/batch.py [--episodes 1024] [--steps 1000] [--threads 0] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import mujoco
import numpy as np
from mujoco import rollout

from mjfuzzy.loop.batch import make_batch_plant, perturbed, simulate_batch
from mjfuzzy.loop.scenarios import get_scenario, make_plant
from mjfuzzy.loop.simulate import simulate


def median_time(fn, repeats):
    ts = []
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def replay_batch(starts, U, threads):
    """The physics alone: the same batch plant stepping the recorded inputs."""
    bp = make_batch_plant(starts, "mujoco", nthread=threads)
    bp.reset(np.stack([s.x0 for s in starts]))
    rows = np.arange(len(starts))
    changes = {k: v for k, v in starts[0].schedule.items()}
    U = np.nan_to_num(U)
    b, act, sub = bp.batch, bp._act, bp.substeps
    ctrl = b.bind("ctrl")
    t0 = time.perf_counter()
    for k in range(U.shape[1]):
        if k in changes:
            for i in rows:
                bp.set_params(i, dataclasses.replace(bp.params[i], **changes[k]))
        c = ctrl.copy()
        c[:, act] = U[:, k]
        ctrl[:] = c
        b.step(nstep=sub)
    return time.perf_counter() - t0


def replay_rollout(starts, U, threads):
    """The physics alone through one mujoco.rollout call per Te (the other engine)."""
    proto = make_plant(starts[0], "mujoco")
    model = proto.model
    n = len(starts)
    nthread = threads or os.cpu_count()
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros((n, mujoco.mj_stateSize(model, spec)))
    d = mujoco.MjData(model)
    for i, s in enumerate(starts):
        mujoco.mj_resetData(model, d)
        d.qpos[proto._qadr] = s.x0[:2]
        mujoco.mj_getState(model, d, state[i], spec)
    U = np.nan_to_num(U)
    sub = proto.substeps
    t0 = time.perf_counter()
    with rollout.Rollout(nthread=nthread) as r:
        for k in range(U.shape[1]):
            ctrl = np.repeat(U[:, k][:, None, :], sub, axis=1)
            st, _ = r.rollout(model, datas, state, ctrl, nstep=sub)
            state = st[:, -1]
    return time.perf_counter() - t0


def raw_mj_step(sc, U):
    plant = make_plant(sc, "mujoco")
    m, d = plant.model, mujoco.MjData(plant.model)
    d.qpos[plant._qadr] = sc.x0[:2]
    act, sub = plant._act, plant.substeps
    t0 = time.perf_counter()
    for k in range(U.shape[0]):
        d.ctrl[act] = U[k]
        mujoco.mj_step(m, d, sub)
    return time.perf_counter() - t0


def compile_time() -> float:
    """Seconds for the first numba-engine runs (pendulum and arm) in a fresh process with an
    empty cache, minus the same process's runs once compiled."""
    code = ("import time\nfrom mjfuzzy.loop.scenarios import get_scenario\n"
            "from mjfuzzy.loop.simulate import simulate\n"
            "def go():\n    t0 = time.perf_counter()\n"
            "    for n in ('pendulum', 'arm'):\n"
            "        simulate(get_scenario(n), steps=20, engine='numba', monitor='off')\n"
            "    return time.perf_counter() - t0\n"
            "first = go(); again = go(); print(first - again)")
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0: all CPUs)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sequential", type=int, default=8, help="sequential episodes timed")
    ap.add_argument("--quick", action="store_true", help="128 episodes, 300 steps, 1 repeat")
    args = ap.parse_args()
    if args.quick:
        args.episodes, args.steps, args.repeats, args.sequential = 128, 300, 1, 4
    threads = args.threads or os.cpu_count()
    cpu = platform.processor() or platform.machine()
    print(f"machine: {platform.node()} {cpu}, {os.cpu_count()} CPUs; MuJoCo {mujoco.__version__}"
          f"; threads {threads}; {args.episodes} arm episodes x {args.steps} steps")
    sc = get_scenario("arm")
    starts = perturbed(sc, args.episodes, 1e-4, seed=0, states=[0, 1])

    t_loop, batch = median_time(lambda: simulate_batch(starts, "mujoco", steps=args.steps,
                                                       monitor="summary", nthread=threads),
                                args.repeats)
    U = batch.arrays["u_applied"]
    t_phys = statistics.median(replay_batch(starts, U, threads) for _ in range(args.repeats))
    t_roll = statistics.median(replay_rollout(starts, U, threads) for _ in range(args.repeats))
    t_off, _ = median_time(lambda: simulate_batch(starts, "mujoco", steps=args.steps,
                                                  monitor="off", nthread=threads),
                           args.repeats)
    es = args.episodes * args.steps
    print(f"batch closed loop, monitor=summary: {t_loop:7.2f} s ({t_loop / es * 1e6:6.2f} us "
          "per episode-step)")
    print(f"batch closed loop, monitor=off    : {t_off:7.2f} s ({t_off / es * 1e6:6.2f} us "
          "per episode-step)")
    print(f"physics alone, mujoco.batch       : {t_phys:7.2f} s ({t_phys / es * 1e6:6.2f} us "
          "per episode-step)")
    print(f"physics alone, rollout per Te     : {t_roll:7.2f} s ({t_roll / es * 1e6:6.2f} us "
          f"per episode-step; {t_roll / t_phys:.2f}x mujoco.batch)")
    R1 = t_loop / t_phys
    print(f"R1 closed loop (summary) / physics: {R1:.2f}x (target <= 1.3); with the monitor "
          f"off: {t_off / t_phys:.2f}x")

    t_single, tr = median_time(lambda: simulate(sc, make_plant(sc, "mujoco"), steps=args.steps,
                                                monitor="summary"), args.repeats)
    t_raw = statistics.median(raw_mj_step(sc, tr.u_applied) for _ in range(args.repeats))
    R2 = t_single / t_raw
    print(f"one episode: closed loop {t_single / args.steps * 1e6:.1f} us/step, raw mj_step "
          f"{t_raw / args.steps * 1e6:.1f} us/step; R2 = {R2:.2f}x (target <= 2)")

    seq = starts[:args.sequential]
    t_seq, _ = median_time(lambda: [simulate(s, make_plant(s, "mujoco"), steps=args.steps,
                                             monitor="summary") for s in seq], 1)
    seq_eps = len(seq) / t_seq
    E = args.episodes / t_loop
    R3 = E / seq_eps
    print(f"sequential simulate: {seq_eps:.2f} episodes/s; batched: {E:.2f} episodes/s; "
          f"R3 = {R3:.1f}x")
    for mon in ("full", "summary", "off"):
        b = simulate_batch(starts[:16], "mujoco", steps=args.steps, monitor=mon,
                           nthread=threads)
        print(f"memory per episode, monitor={mon:7s}: {b.nbytes() / 16 / 1e6:.2f} MB "
              f"({args.steps} steps)")

    print(f"numba engine: first-call compile {compile_time():.1f} s (fresh cache)")
    for warm in (starts[:1], starts[:2]):  # compiled in this process, both signatures
        simulate_batch(warm, "mujoco", steps=5, engine="numba")
    simulate(sc, make_plant(sc, "mujoco"), steps=5, engine="numba")
    tn_loop, _ = median_time(lambda: simulate_batch(starts, "mujoco", steps=args.steps,
                                                    monitor="summary", nthread=threads,
                                                    engine="numba"), args.repeats)
    tn_off, _ = median_time(lambda: simulate_batch(starts, "mujoco", steps=args.steps,
                                                   monitor="off", nthread=threads,
                                                   engine="numba"), args.repeats)
    tn_single, _ = median_time(lambda: simulate(sc, make_plant(sc, "mujoco"), steps=args.steps,
                                                monitor="summary", engine="numba"),
                               args.repeats)
    tn_single_off, _ = median_time(lambda: simulate(sc, make_plant(sc, "mujoco"),
                                                    steps=args.steps, monitor="off",
                                                    engine="numba"), args.repeats)
    R1n, R2n = tn_loop / t_phys, tn_single / t_raw
    print(f"numba: batch summary {tn_loop / es * 1e6:.2f}, off {tn_off / es * 1e6:.2f} us per "
          f"episode-step; R1 = {R1n:.2f}x (off: {tn_off / t_phys:.2f}x); one episode "
          f"{tn_single / args.steps * 1e6:.1f} us/step (off: "
          f"{tn_single_off / args.steps * 1e6:.1f}); R2 = {R2n:.2f}x (off: "
          f"{tn_single_off / t_raw:.2f}x)")
    print(f"batch_vs_physics={R1:.2f} single_vs_physics={R2:.2f} "
          f"speedup_vs_sequential={R3:.1f} episodes_per_s={E:.1f} "
          f"numba_batch_vs_physics={R1n:.2f} numba_single_vs_physics={R2n:.2f}")


if __name__ == "__main__":
    main()
