"""Benchmark: one sweep three ways, in one run, and what its store costs.

* sequential ``simulate`` calls: every episode of every cell, one after another (the way
  a mismatch study was run before sweeps existed);
* in-process ``run_sweep``: the cells one after another, each a lock-step batch of its
  seeds;
* ``run_sweep(workers=2)``: a 2-process ``dask.distributed.LocalCluster`` (its start,
  ~2-4 s, timed apart and included in the total);
* the store's share of the in-process sweep time: creating the Zarr store, writing each
  cell, reading the Dataset back (timed around those calls).

Episode-steps per second, medians over repeats, ratios against the sequential baseline
measured in the same run. The last line is machine-readable.

    python benchmarks/sweep.py [--plant mujoco] [--cells 49] [--seeds 8] [--steps 300]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from mjfuzzy.loop.simulate import simulate
from mjfuzzy.studies.sweep import resolve, run_sweep
from mjfuzzy.studies.sweep import store as store_mod
from mjfuzzy.studies.sweep.build import proto_plant
from mjfuzzy.studies.sweep.cell import build_cell
from mjfuzzy.studies.sweep.run import axes_meta


def spec_for(plant, side, seeds, steps, scenario):
    scales = [0.5 + 1.5 * i / max(side - 1, 1) for i in range(side)]
    first, second = ("m", "M") if scenario == "pendulum" else ("m1", "m2")
    return {"name": "bench", "scenario": scenario, "plant": plant, "steps": steps,
            "seeds": seeds, "x0_spread": 0.05,
            "axes": {first: {"scale": scales}, second: {"scale": scales}}}


def sequential(spec):
    """Every episode as its own ``simulate`` call on its own plant."""
    meta = axes_meta(spec)
    for _, values in spec.cells():
        episodes, _ = build_cell(spec.base, meta, values)
        for ep in episodes:
            simulate(ep, proto_plant(spec.base, ep), steps=spec.base["steps"],
                     monitor="summary")


class StoreClock:
    """Seconds spent inside the store's calls (create/open, write_cell, dataset)."""

    def __init__(self):
        self.t = 0.0
        self._orig = {}

    def __enter__(self):
        cls = store_mod.SweepStore
        for name in ("open", "write_cell", "dataset"):
            self._orig[name] = cls.__dict__[name]
            call = getattr(cls, name)  # ``open`` bound to the class, the others plain

            def timed(*a, _call=call, **k):
                t0 = time.perf_counter()
                try:
                    return _call(*a, **k)
                finally:
                    self.t += time.perf_counter() - t0
            setattr(cls, name, staticmethod(timed) if name == "open" else timed)
        return self

    def __exit__(self, *exc):
        for name, raw in self._orig.items():
            setattr(store_mod.SweepStore, name, raw)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", default="mujoco", choices=("analytic", "mujoco"))
    ap.add_argument("--scenario", default="pendulum", choices=("pendulum", "arm"))
    ap.add_argument("--cells", type=int, default=49, help="cells (a square grid; 49 as in "
                    "sweeps/pendulum_mass.toml)")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    side = max(1, round(args.cells ** 0.5))
    spec = resolve(spec_for(args.plant, side, args.seeds, args.steps, args.scenario))
    work = spec.n_cells * spec.seeds * spec.base["steps"]
    print(f"{platform.machine()}, {os.cpu_count()} CPUs; {args.scenario} on {args.plant}: "
          f"{spec.n_cells} cells x {spec.seeds} seeds x {spec.base['steps']} steps = "
          f"{work} episode-steps; medians of {args.repeats}")

    def timed(fn):
        ts = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        return statistics.median(ts)

    t_seq = timed(lambda: sequential(spec))
    store_share = []

    def in_process():
        with tempfile.TemporaryDirectory() as d, StoreClock() as clock:
            t0 = time.perf_counter()
            run_sweep(spec, Path(d) / "s", progress=False, report=False)
            store_share.append(clock.t / (time.perf_counter() - t0))
    t_in = timed(in_process)

    def dask():
        with tempfile.TemporaryDirectory() as d:
            run_sweep(spec, Path(d) / "s", workers=2, progress=False, report=False)
    t_dask = timed(dask)
    from dask.distributed import LocalCluster

    def start():
        with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None):
            pass
    t_start = timed(start)

    rows = [("sequential simulate", t_seq), ("in-process sweep", t_in),
            ("LocalCluster(2) sweep, start included", t_dask)]
    for name, t in rows:
        print(f"  {name:40s} {t:7.2f} s  {work / t:9.0f} episode-steps/s  "
              f"{t_seq / t:5.2f}x sequential")
    print(f"  LocalCluster(2) start and close alone   {t_start:7.2f} s")
    share = statistics.median(store_share)
    print(f"  store share of the in-process sweep: {share:.1%} (target <= 5%)")
    print(json.dumps({"episode_steps": work, "sequential_s": t_seq, "in_process_s": t_in,
                      "dask2_s": t_dask, "dask2_start_s": t_start,
                      "in_process_vs_sequential": t_seq / t_in,
                      "dask2_vs_sequential": t_seq / t_dask, "store_share": share}))


if __name__ == "__main__":
    main()
