"""Benchmark: one arm episode (1000 steps, 2 rules), mjfuzzy's placement vs control.place.

Both loops are the same ``mjfuzzy.loop.simulate`` call on the numpy engine (whose parts
can be timed one by one); only the pole placement differs: mjfuzzy's closed-form
:class:`~mjfuzzy.ts.placement.PolePlacer` against python-control's ``place`` called for
every rule at every step. Prints medians over repeats, the ratio, a per-step breakdown
(placement, estimator, plant, monitor, the rest), and the default (compiled) engine's
episode, all measured in this run.

    python benchmarks/closed_loop.py [--steps 1000] [--repeats 7] [--baseline-repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import control
import numpy as np

import mjfuzzy.loop.lockstep as ls
import mjfuzzy.loop.simulate as sim
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.ts.placement import PolePlacer


class ControlPlacer:
    """The naive per-step law: python-control's ``place`` for each rule."""

    def __init__(self, poles):
        self.poles = [np.asarray(p) for p in poles]

    def gains(self, A, B):  # A: (..., r, n, n), any leading (episode) dimensions
        *lead, r, n, m = B.shape
        K = np.zeros((*lead, r, m, n))
        ok = np.ones((*lead, r), bool)
        for idx in np.ndindex(*lead, r):
            try:
                K[idx] = control.place(A[idx], B[idx], self.poles[idx[-1]])
            except Exception:  # noqa: BLE001 - any failure keeps the previous gain
                ok[idx] = False
        return K, ok


class Clock:
    def __init__(self):
        self.t = {}

    def wrap(self, name, fn):
        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.t[name] = self.t.get(name, 0.0) + time.perf_counter() - t0
        return timed


#: Functions of the loop timed as one part each: (module, name) -> part.
PARTS = {(ls, "predict_next_state"): "estimator", (ls, "prediction_error"): "estimator",
         (ls, "adaptation_gain"): "estimator", (ls, "update_consequents"): "estimator",
         (ls, "pdc_control"): "pdc", (ls, "_monitor"): "monitor"}


def episode(sc, placer, steps, kind="analytic", engine="numpy"):
    """One timed episode; returns (total seconds, {part: seconds}, trajectory)."""
    clock = Clock()
    plant = make_plant(sc, kind)
    plant.step = clock.wrap("plant", plant.step)
    placer.gains = clock.wrap("placement", placer.gains)
    saved = {key: getattr(*key) for key in PARTS}
    for (mod, name), part in PARTS.items():
        setattr(mod, name, clock.wrap(part, saved[(mod, name)]))
    try:
        t0 = time.perf_counter()
        tr = sim.simulate(sc, plant, steps=steps, placer=placer, engine=engine)
        total = time.perf_counter() - t0
    finally:
        for (mod, name), fn in saved.items():
            setattr(mod, name, fn)
    parts = dict(clock.t)
    parts["rest"] = total - sum(parts.values())
    return total, parts, tr


def run(label, sc, make_placer, steps, repeats):
    results = [episode(sc, make_placer(), steps) for _ in range(repeats)]
    totals = [r[0] for r in results]
    med = statistics.median(totals)
    parts = {k: statistics.median(r[1][k] for r in results) for k in results[0][1]}
    n = results[0][2].n_steps
    print(f"{label:28s} median {med * 1e3:9.1f} ms / episode  ({med / n * 1e6:8.1f} us/step, "
          f"{repeats} runs, {n} steps, status {results[0][2].status})")
    print("    per step: " + ", ".join(f"{k} {v / n * 1e6:.1f} us" for k, v in parts.items()))
    return med, parts, results[0][2]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--baseline-repeats", type=int, default=3)
    args = ap.parse_args()
    sc = get_scenario("arm", "pairs")
    ours, ours_parts, tr = run("mjfuzzy PolePlacer", sc, lambda: PolePlacer(sc.poles, 2),
                               args.steps, args.repeats)
    base, base_parts, tr_b = run("control.place per step", sc, lambda: ControlPlacer(sc.poles),
                                 args.steps, args.baseline_repeats)
    n_ours, n_base = tr.n_steps, tr_b.n_steps
    per_ours, per_base = ours / n_ours, base / n_base
    fast = []
    for _ in range(args.repeats):
        plant = make_plant(sc)
        t0 = time.perf_counter()
        sim.simulate(sc, plant, steps=args.steps)
        fast.append(time.perf_counter() - t0)
    per_fast = statistics.median(fast) / n_ours
    print(f"default engine (compiled), the same episode: {per_fast * 1e6:.1f} us/step "
          f"({per_ours / per_fast:.1f}x faster than the numpy engine's)")
    print(f"ratio per step, whole loop (control.place / mjfuzzy): {per_base / per_ours:.1f}x")
    print(f"ratio per step, placement only: "
          f"{(base_parts['placement'] / n_base) / (ours_parts['placement'] / n_ours):.1f}x")
    if tr_b.status != tr.status or n_base != n_ours:
        print(f"note: with python-control's gains the episode ended '{tr_b.status}' at step "
              f"{tr_b.diverged_step} (mjfuzzy's: '{tr.status}'); both place the same poles, "
              "but a multi-input gain is not unique and the adaptive loop depends on which one")
    # Batched placement: the path for many episodes at once.
    rng = np.random.default_rng(0)
    for batch in (1, 64, 1024):
        A = tr.A_hat[:1] + 1e-3 * rng.standard_normal((batch,) + tr.A_hat.shape[1:])
        B = tr.B_hat[:1] + 1e-5 * rng.standard_normal((batch,) + tr.B_hat.shape[1:])
        placer = PolePlacer(sc.poles, 2)
        reps = max(3, 2000 // batch)
        ts = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(reps):
                placer.gains(A, B)
            ts.append((time.perf_counter() - t0) / reps)
        med = statistics.median(ts)
        print(f"batched placement, {batch:5d} episodes x 2 rules: {med * 1e6:9.1f} us per call, "
              f"{med / (2 * batch) * 1e6:6.2f} us per 4x2 system")

if __name__ == "__main__":
    main()
