"""Benchmark: closed loops against the physics alone, on the default engine and on the
numpy reference, all in one run on this machine (threads printed).

* R1 ``batch_vs_physics``: E MuJoCo arm episodes, closed loop with ``monitor="summary"``
  (``simulate_batch``), divided by the physics alone on the same batch (the same
  ``mujoco.batch.Batch``, the same threads, the loop's inputs replayed);
* R2 ``single_vs_physics``: one MuJoCo arm episode, closed loop (``simulate`` on a plant
  built beforehand, so its setup -- initial models, configuration, monitor -- counts and
  the MJCF load does not), divided by raw ``mj_step`` for the same substeps with the same
  inputs;
* the same two with the monitor off, and on ``engine="numpy"`` (the reference);
* R3 ``speedup_vs_sequential``: batched episodes/s over sequential ``simulate`` episodes/s;
* the physics alone through ``mujoco.batch`` and through one ``mujoco.rollout`` per Te;
* memory per episode of a batch result, per monitor mode;
* the compiled engine's first-call compile time in a fresh process with an empty cache,
  and the time to load its cache in a new process.

Every timing is the median of ``--repeats`` runs, the variants interleaved (this machine
is shared: a ratio is taken between medians of the same run). Each batch run starts right
after memory as large as its results has been touched and freed (:func:`settle`): on this
VM the first touch of memory the guest has not used lately costs up to ~6 s per GB, so a
run's time otherwise depends on what ran before it; the run's first batch, on untouched
memory, is printed too. The last line is machine-readable.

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
from mjfuzzy.loop.layout import array_bytes
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.registry import get_scenario, make_plant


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
    """Raw ``mj_step`` for the same substeps with the recorded inputs, the scenario's
    parameter changes made where the loop made them (untimed), so that the physics follows
    the loop's trajectory."""
    plant = make_plant(sc, "mujoco")
    plant.reset(np.asarray(sc.x0, float))
    m, d = plant.model, plant.data
    act, sub = plant._act, plant.substeps
    changes = dict(sc.schedule)
    total = 0.0
    for k in range(U.shape[0]):
        if k in changes:
            plant.set_params(**changes[k])
        t0 = time.perf_counter()
        d.ctrl[act] = U[k]
        mujoco.mj_step(m, d, sub)
        total += time.perf_counter() - t0
    return total


def compile_time() -> float:
    """Seconds for the first numba-engine runs (pendulum and arm) in a fresh process with an
    empty cache, minus the same process's runs once compiled."""
    code = ("import time\nfrom mjfuzzy.scenario.registry import get_scenario\n"
            "from mjfuzzy.loop.simulate import simulate\n"
            "def go():\n    t0 = time.perf_counter()\n"
            "    for n in ('pendulum', 'arm'):\n"
            "        simulate(get_scenario(n), steps=20, engine='numba', monitor='summary')\n"
            "    return time.perf_counter() - t0\n"
            "first = go(); again = go(); print(first - again)")
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def cache_load_time() -> float:
    """Seconds a new process spends on its first compiled-engine episode beyond its
    second one (numba's import and its cache load), with the cache already filled."""
    code = ("import time\nfrom mjfuzzy.scenario.registry import get_scenario, make_plant\n"
            "from mjfuzzy.loop.simulate import simulate\nsc = get_scenario('arm')\n"
            "def go():\n    p = make_plant(sc, 'mujoco'); t0 = time.perf_counter()\n"
            "    simulate(sc, p, steps=5, monitor='summary')\n"
            "    return time.perf_counter() - t0\n"
            "first = go(); print(first - go())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return float(out.stdout.strip().splitlines()[-1])


def settle(nbytes: int) -> None:
    """Touch and free ``nbytes`` of memory, so that a run allocating as much next finds
    pages the machine has mapped. On this VM, memory the guest has not touched lately
    costs up to ~6 s per GB to touch first (the host maps it) and ~0.2 s per GB once
    mapped: without this, a batch's 0.76 GB of results cost 0.2 to 5 s depending only on
    what ran before it."""
    a = np.ones(max(int(nbytes), 8) // 8)
    del a


def interleaved(fns: dict, repeats: int) -> dict:
    """Median seconds of each ``fns[name]()`` (which returns its own timing), the names
    taken in turn ``repeats`` times."""
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            times[name].append(fn())
    return {name: statistics.median(ts) for name, ts in times.items()}


def timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def breakdown(starts, U, steps, threads, repeats) -> None:
    """What bounds R1, each part timed alone on the same batch (medians): the physics on
    one thread against all; the compiled controller step per episode-step; the compiled
    monitor and LAPACK (numpy) per closed-loop matrix G_ij."""
    from mjfuzzy.loop.compiled import FusedController, control_step
    from mjfuzzy.loop.layout import _allocate
    from mjfuzzy.ts.eigen import lambda_max_compiled
    from mjfuzzy.ts.placement import PolePlacer
    from mjfuzzy.ts.summary import summary_steps

    one = statistics.median(replay_batch(starts, U, 1) for _ in range(repeats))
    allt = statistics.median(replay_batch(starts, U, threads) for _ in range(repeats))
    batch = simulate_batch(starts, "mujoco", steps=steps, monitor="off")
    A, B, K = batch.arrays["A_hat"], batch.arrays["B_hat"], batch.arrays["K"]
    E, T, r = K.shape[0], K.shape[1], K.shape[2]
    sc = starts[0]
    n, m = A.shape[-1], B.shape[-1]
    fc = FusedController(sc.rules, PolePlacer(sc.poles, m), E)
    S = _allocate(2, E, n, m, r)
    rows = np.arange(E)
    lo, hi = np.full((E, m), -np.inf), np.full((E, m), np.inf)
    Y = np.ascontiguousarray(batch.arrays["y"][:, T // 2])
    At, Bt = np.ascontiguousarray(A[:, T // 2]), np.ascontiguousarray(B[:, T // 2])
    Kp = np.ascontiguousarray(K[:, T // 2])
    args = (Y, At, Bt, Kp, lo, hi, False, *fc.rule_args, *fc.placer_args, S["alpha"],
            S["K"], S["u"], S["u_cmd"], S["placed"], fc.vanished, fc.Kraw, fc.ok, fc.cond,
            fc.fallback, fc.flags)
    ctl = statistics.median(timed(lambda: control_step(0, rows, *args)) for _ in range(20))
    nG = E * T * r * r
    mon = statistics.median(timed(lambda: lambda_max_compiled(A[:, :T], B[:, :T], K,
                                                              threads=1))
                            for _ in range(repeats))
    # the summary monitor's kernel on the loop's time-first buffers (what each lane runs)
    tf = [np.moveaxis(batch.arrays[k], 0, 1) for k in ("A_hat", "B_hat", "K", "alpha")]
    exact = np.zeros((T, E), bool)

    def summary():
        exact[:] = False
        summary_steps(*tf, 0, T, np.arange(E), np.full((T, E, r), np.nan),
                      np.full((T, E, r), np.nan), exact, np.full((E, 2), -np.inf),
                      np.zeros((T, E, 2), bool))
    summ = statistics.median(timed(summary) for _ in range(repeats))
    G = A[:8, :T, :, None] - np.matmul(B[:8, :T, :, None], K[:8, :T, None])
    G = G.reshape(-1, n, n)
    lap = statistics.median(timed(lambda: (np.linalg.eigvals(G), np.linalg.eigvalsh(
        np.swapaxes(G, -1, -2) @ G))) for _ in range(repeats)) / len(G)
    print(f"what bounds R1: physics on 1 thread {one / allt:.2f}x its {threads}-thread time "
          f"({one / (E * steps) * 1e6:.1f} CPU-us per episode-step); the compiled "
          f"controller step {ctl / E * 1e6:.2f} CPU-us per episode-step (2 placements); the "
          f"compiled monitor {mon / nG * 1e6:.2f} CPU-us per G_ij (radius + 2-norm; "
          f"{r * r} G_ij per episode-step), numpy/LAPACK {lap * 1e6:.2f}; the summary "
          f"monitor's kernel {summ / (E * T) * 1e6:.2f} CPU-us per episode-step (exact at "
          f"{exact.mean():.1%} of the steps)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0: all CPUs)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sequential", type=int, default=8, help="sequential episodes timed")
    ap.add_argument("--quick", action="store_true",
                    help="128 episodes, 300 steps (one episode: 1000), 3 repeats")
    args = ap.parse_args()
    single_steps = args.steps
    if args.quick:
        args.episodes, args.steps, args.repeats, args.sequential = 128, 300, 3, 4
        single_steps = 1000
    threads = args.threads or os.cpu_count()
    cpu = platform.processor() or platform.machine()
    print(f"machine: {platform.node()} {cpu}, {os.cpu_count()} CPUs; MuJoCo {mujoco.__version__}"
          f"; threads {threads}; {args.episodes} arm episodes x {args.steps} steps; one "
          f"episode {single_steps} steps; medians of {args.repeats}")
    sc = get_scenario("arm")
    starts = perturbed(sc, args.episodes, 1e-4, seed=0, states=[0, 1])
    engine = simulate_batch(starts[:2], "mujoco", steps=5).configs[0]["engine"]
    simulate_batch(starts[:64], "mujoco", steps=5)  # warm: the threaded batch path
    print(f"default engine: auto -> {engine}")
    print(f"compiled engine: first-call compile {compile_time():.1f} s in a fresh process "
          f"(empty cache); a new process loads the cache in {cache_load_time():.2f} s")
    t0 = time.perf_counter()
    batch = simulate_batch(starts, "mujoco", steps=args.steps, monitor="summary",
                           nthread=threads)
    cold = time.perf_counter() - t0
    U = batch.arrays["u_applied"]
    nbytes = array_bytes(args.steps, args.episodes, 4, 2, 2, "summary")
    del batch
    tr = simulate(sc, make_plant(sc, "mujoco"), steps=single_steps, monitor="summary")
    U1 = tr.u_applied

    def batch_run(monitor, eng):
        def run():
            settle(nbytes)  # (untimed) the results' memory mapped, as for any later run
            return timed(lambda: simulate_batch(starts, "mujoco", steps=args.steps,
                                                monitor=monitor, nthread=threads, engine=eng))
        return run

    def single_run(monitor, eng):
        def run():
            plant = make_plant(sc, "mujoco")  # the MJCF load is not timed
            return timed(lambda: simulate(sc, plant, steps=single_steps, monitor=monitor,
                                          engine=eng))
        return run

    t = interleaved({
        "phys": lambda: replay_batch(starts, U, threads),
        "roll": lambda: replay_rollout(starts, U, threads),
        "raw": lambda: raw_mj_step(sc, U1),
        "batch": batch_run("summary", "auto"), "batch_off": batch_run("off", "auto"),
        "one": single_run("summary", "auto"), "one_off": single_run("off", "auto"),
        "np_batch": batch_run("summary", "numpy"), "np_batch_off": batch_run("off", "numpy"),
        "np_one": single_run("summary", "numpy"), "np_one_off": single_run("off", "numpy"),
    }, args.repeats)
    es = args.episodes * args.steps

    def per(key):
        return f"{t[key]:7.2f} s ({t[key] / es * 1e6:6.2f} us per episode-step)"
    print(f"physics alone, mujoco.batch       : {per('phys')}")
    print(f"physics alone, rollout per Te     : {per('roll')}; {t['roll'] / t['phys']:.2f}x "
          "mujoco.batch")
    for label, pre in ((f"default ({engine})", ""), ("numpy (reference)", "np_")):
        print(f"{label}:")
        print(f"  batch closed loop, monitor=summary: {per(pre + 'batch')}")
        print(f"  batch closed loop, monitor=off    : {per(pre + 'batch_off')}")
        print(f"  R1 closed loop (summary) / physics: {t[pre + 'batch'] / t['phys']:.2f}x "
              f"(target <= 1.3); monitor off: {t[pre + 'batch_off'] / t['phys']:.2f}x")
        one, off = t[pre + "one"] / single_steps * 1e6, t[pre + "one_off"] / single_steps * 1e6
        raw = t["raw"] / single_steps * 1e6
        print(f"  one episode: {one:.1f} us/step (monitor off {off:.1f}), raw mj_step "
              f"{raw:.1f} us/step; R2 = {t[pre + 'one'] / t['raw']:.2f}x (target <= 2); "
              f"monitor off: {t[pre + 'one_off'] / t['raw']:.2f}x")
    print(f"  (each batch run starts on mapped memory; the run's first batch, on memory "
          f"not touched before ({nbytes / 1e9:.2f} GB of results): {cold:.2f} s, "
          f"{cold / t['phys']:.2f}x the physics)")
    R1, R2 = t["batch"] / t["phys"], t["one"] / t["raw"]
    R1n, R2n = t["np_batch"] / t["phys"], t["np_one"] / t["raw"]

    seq = starts[:args.sequential]
    t_seq = timed(lambda: [simulate(s, make_plant(s, "mujoco"), steps=args.steps,
                                    monitor="summary") for s in seq])
    seq_eps = len(seq) / t_seq
    E = args.episodes / t["batch"]
    R3 = E / seq_eps
    print(f"sequential simulate: {seq_eps:.2f} episodes/s; batched: {E:.2f} episodes/s; "
          f"R3 = {R3:.1f}x")
    breakdown(starts, U, args.steps, threads, args.repeats)
    for mon in ("full", "summary", "off"):
        b = simulate_batch(starts[:16], "mujoco", steps=args.steps, monitor=mon,
                           nthread=threads)
        print(f"memory per episode, monitor={mon:7s}: {b.nbytes() / 16 / 1e6:.2f} MB "
              f"({args.steps} steps)")
    print(f"batch_vs_physics={R1:.2f} single_vs_physics={R2:.2f} "
          f"speedup_vs_sequential={R3:.1f} episodes_per_s={E:.1f} "
          f"numpy_batch_vs_physics={R1n:.2f} numpy_single_vs_physics={R2n:.2f}")


if __name__ == "__main__":
    main()
