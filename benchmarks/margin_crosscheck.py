"""The margin search against the linear loop's eigenvalues, on the paper's pendulum and on
dm_control's cart-pole (a model this project did not write), both on MuJoCo.

Each scenario is started near the origin (x0 small, no scheduled mass change: one linear
time-invariant loop); a gear scale s of the cart's motor multiplies B. For ``fixed`` and
``lqr``, ``mjfuzzy margin``'s breaking points (settled criterion, 1500 steps) are printed
beside the linear loop's two predictions: ``settle`` (the slowest mode no longer decays
into the settle band by the run's end) and ``rho = 1`` (the stability boundary, which a
finite run only approaches). ``in``: the search's interval, widened by its 2% tolerance,
holds the prediction. tests/test_margin.py asserts the ``settle`` column's ``in``.

    python benchmarks/margin_crosscheck.py [--episodes 16] [--steps 1500]
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

from mjfuzzy.studies.margin.report import brackets
from mjfuzzy.studies.margin.run import run_margin
from mjfuzzy.studies.margin.setup import resolve_margin

ROOT = Path(__file__).resolve().parents[1]
CASES = [("pendulum", "[0.05, 0.0]", "actuator_gear:cart_force", (0.01, 10.0), "mujoco"),
         ("dmc_cartpole", "[0.0, 0.02, 0.0, 0.0]", "actuator_gear:slide", (0.01, 30.0), None)]


def small_starts(name: str, x0: str, folder: Path) -> Path:
    """``scenarios/NAME.toml`` started at ``x0``, its scheduled change left out."""
    text = (ROOT / "scenarios" / f"{name}.toml").read_text()
    text = re.sub(r"(?m)^x0 = .*$", f"x0 = {x0}", text, count=1)
    text = re.sub(r"\[schedule\]\nmode = [^\n]*\nchange = [^\n]*\n", "", text)
    text = re.sub(r'(?m)^schedule = ".*"\n', "", text).replace('xml = "../', f'xml = "{ROOT}/')
    path = folder / f"{name}_small.toml"
    path.write_text(text)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--steps", type=int, default=1500)
    args = ap.parse_args()
    target = 0.8 if args.episodes >= 16 else 0.5
    print(f"{args.episodes} episodes per value, target {target}, {args.steps} steps, "
          "x0_spread 0.002")
    print("| model | controller | direction | breaks in [last pass, first fail] | settle | in "
          "| rho = 1 | in | rho at nominal |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, x0, axis, span, plant in CASES:
            t0 = time.perf_counter()
            ms = resolve_margin(str(small_starts(name, x0, Path(tmp))), axis, ["fixed", "lqr"],
                                plant=plant, steps=args.steps, episodes=args.episodes,
                                target=target, x0_spread=0.002, value_range=span)
            record, _ = run_margin(ms, progress=False)
            for c in ("fixed", "lqr"):
                pred = record["linear"][c]
                for d in ("down", "up"):
                    br = record["controllers"][c][d]
                    p = pred[d]
                    ins = [brackets(br, p[k], ms.tol) for k in ("settle", "rho_one")]
                    print(f"| {name} | {c} | {d} | [{br['last_pass']:.4g}, "
                          f"{br['first_fail']:.4g}] | {p['settle']:.4g} | "
                          f"{'yes' if ins[0] else 'no'} | {p['rho_one']:.4g} | "
                          f"{'yes' if ins[1] else 'no'} | {pred['rho_nominal']:.4f} |")
            print(f"<!-- {name}: {time.perf_counter() - t0:.1f} s -->")


if __name__ == "__main__":
    main()
