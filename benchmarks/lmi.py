"""Benchmark: LMI certificates and their cost, in one run.

* time per certificate (:func:`mjfuzzy.ts.lmi.certify`, the bisection included) and per
  single feasibility problem (balanced, as ``certify`` solves it), with Clarabel and with
  SCS, for 2 and 4 rules, n = 4, m = 2 (the arm's estimates and gains at k = 40: the
  paper's 2 rules, and the 4-rule grid);
* the cost of ``--certify`` on a closed loop: the arm (1000 steps, analytic) with
  certificates every 100 steps against the same run without them.

Medians over repeats; the last line is machine-readable.

    python benchmarks/lmi.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from mjfuzzy.loop.certificates import certify_run
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.registry import get_scenario
from mjfuzzy.ts import lmi
from mjfuzzy.ts.lmi import certify, closed_loop_pairs


def median_time(fn, repeats):
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    R = args.repeats
    results = {}
    print(f"medians of {R}")
    for layout, r in (("pairs", 2), ("grid", 4)):
        tr = simulate(get_scenario("arm", layout), steps=40)
        A, B, K = tr.A_hat[40], tr.B_hat[40], tr.K[39]
        Gs = closed_loop_pairs(A, B, K)
        T = lmi._balance(Gs)  # as certify solves them
        Gs = [G * T[None, :] / T[:, None] for G in Gs]
        for solver in lmi.SOLVERS:
            certify(A, B, K, solvers=(solver,))  # warm up cvxpy's compiler
            t_one, _ = median_time(lambda s=solver, G=Gs: lmi._feasible_at(G, 1.0, (s,)), R)
            t_cert, c = median_time(lambda s=solver, a=A, b=B, k=K: certify(a, b, k, solvers=(s,)),
                                    R)
            verdict = f"certified, rate {c.rate:.3f}" if c.feasible else str(c.status)
            print(f"  {r} rules (n = 4, m = 2), {solver:8s}: one feasibility problem "
                  f"{1e3 * t_one:7.1f} ms, certificate {1e3 * t_cert:7.1f} ms ({verdict}, "
                  f"margin {c.margin:.2g})")
            results[f"{r}_rules_{solver}"] = {"feasibility_ms": 1e3 * t_one,
                                              "certificate_ms": 1e3 * t_cert,
                                              "feasible": c.feasible, "rate": c.rate}
    sc = get_scenario("arm")
    t_run, tr = median_time(lambda: simulate(sc), max(1, R // 2))
    t_cert, a = median_time(lambda: certify_run(tr, 100), max(1, R // 2))
    n = int(a["lmi_k"].size)
    print(f"  arm, 1000 steps analytic: the run {t_run:.2f} s; --certify 100 adds {t_cert:.2f} s "
          f"for {n} steps x 2 certificates ({t_cert / t_run:.1f}x the run; per certificate "
          f"median {1e3 * np.median(a['lmi_seconds']):.0f} ms, max "
          f"{1e3 * np.max(a['lmi_seconds']):.0f} ms)")
    results["certify_run"] = {"run_s": t_run, "certify_s": t_cert, "steps": n,
                              "ratio": t_cert / t_run}
    print(json.dumps(results))


if __name__ == "__main__":
    main()
