"""Study: how sensitive is the arm's adaptive loop to its initial state and to the gain?

The paper's arm law, run from x0 = (0.3, 0.3, 0, 0) plus tiny random perturbations of q,
with mjfuzzy's closed-form multi-input gains and with python-control's ``place`` gains
(the same poles, other eigenvectors). Prints, per gain, how many runs diverged and the
spread of the final |x|, the tail RMS joint rate and max |u|.

    python benchmarks/arm_sensitivity.py [--runs 10] [--scale 1e-4] [--pinned]

``--pinned`` reruns it on the floating-point path the README's findings use
(``mjfuzzy.studies.numerics``): the arm's loop amplifies rounding, so the counts differ
between numpy's AVX-512 and AVX2 kernels.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
from closed_loop import ControlPlacer  # same folder

from mjfuzzy.loop.batch import perturbed, simulate_batch
from mjfuzzy.scenario.registry import get_scenario
from mjfuzzy.studies.numerics import describe_pinning, is_pinned, pinned_env
from mjfuzzy.ts.placement import PolePlacer


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--scale", type=float, default=1e-4, help="perturbation size (rad)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--pinned", action="store_true", help="numpy without AVX-512 dispatch, "
                    "OpenBLAS Haswell kernels (a fresh process)")
    args = ap.parse_args()
    if args.pinned and not is_pinned():
        os.execve(sys.executable, [sys.executable, *sys.argv], pinned_env())
    print(f"floating-point path: {describe_pinning()}")
    sc0 = get_scenario("arm")
    starts = perturbed(sc0, args.runs, args.scale, args.seed, states=[0, 1])
    for label, placer in (("mjfuzzy", PolePlacer(sc0.poles, 2)),
                          ("control.place", ControlPlacer(sc0.poles))):
        rows = []
        for tr in simulate_batch(starts, placer=placer).episodes():
            m = tr.metrics()
            tail = float(np.sqrt(np.mean(tr.x[-200:, 2:] ** 2)))
            rows.append((m["status"], m["diverged_step"], m["final_norm_x"], tail,
                         m["max_abs_u"]))
        div = [r for r in rows if r[0] == "diverged"]
        ok = [r for r in rows if r[0] == "ok"]
        print(f"{label:14s}: {len(div)}/{len(rows)} diverged"
              + (f" (at k = {sorted(r[1] for r in div)})" if div else ""))
        if ok:
            fx = np.array([r[2] for r in ok])
            tr_ = np.array([r[3] for r in ok])
            mu = np.array([r[4] for r in ok])
            print(f"{'':14s}  bounded runs: final |x| {fx.min():.3g}..{fx.max():.3g}, tail RMS "
                  f"rate {tr_.min():.3g}..{tr_.max():.3g} rad/s, max |u| "
                  f"{mu.min():.3g}..{mu.max():.3g}")


if __name__ == "__main__":
    main()
