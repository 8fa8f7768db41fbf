"""The reproduction report: which of the paper's claims held on which plant, in numbers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..loop.results import when
from ..plants import PendulumParams
from ..plants.linearize import jacobians
from ..plants.pendulum import pendulum_transition
from ..scenario.registry import paper_pendulum_matrices

__all__ = ["claims", "errata_checks", "write_report"]


def _verdict(ok: bool) -> str:
    return "held" if ok else "did NOT hold"


def _tail_rms(x, frac=0.2):
    n = max(1, int(len(x) * frac))
    return float(np.sqrt(np.mean(x[-n:] ** 2)))


def claims(runs: dict, label=None) -> list[dict]:
    """Evaluate the paper's claims on the runs ``{(scenario, layout, plant): Trajectory}``.

    The special key ``("pendulum", "paper", plant, "no-change")`` (a run without the mass
    change) is used for the insensitivity claim when present.
    """
    out = []
    for key, tr in runs.items():
        if len(key) != 3:
            continue
        scen, layout, plant = key
        m = tr.metrics()
        tag = label(key) if label else f"{scen}/{layout} on {plant}"
        x0 = float(np.max(np.abs(tr.x[0])))
        if scen == "pendulum":
            ok = m["status"] == "settled"
            out.append({"claim": "§4.1: the PDC controller stabilizes the pendulum to zero",
                        "run": tag, "verdict": _verdict(ok),
                        "evidence": f"{when(m)} (|x| <= 2% of |x0| from then on), final "
                                    f"|x| = {m['final_norm_x']:.3g}, max |u| = "
                                    f"{m['max_abs_u']:.4g} N"})
            ref = runs.get((scen, layout, plant, "no-change"))
            if ref is not None:
                n = min(len(ref.x), len(tr.x))
                dev = float(np.max(np.abs(tr.x[:n, 0] - ref.x[:n, 0])))
                rm = ref.metrics()
                ok2 = ok and rm["settle_step"] is not None and dev <= 0.1 * x0
                out.append({"claim": "§4.1: the law is insensitive to the mass change at k=20",
                            "run": tag, "verdict": _verdict(ok2),
                            "evidence": f"max |x1 - x1(no change)| = {dev:.3g} rad; "
                                        f"{when(m)}, and without the change {when(rm)}"})
        else:
            vel = tr.x[:, 2:]
            ok = m["status"] == "settled"
            out.append({"claim": "§4.2: the controller stabilizes the arm at the origin despite "
                                 "the mass change at k=30",
                        "run": tag, "verdict": _verdict(ok),
                        "evidence": f"{when(m)}, final "
                                    f"|x| = {m['final_norm_x']:.3g}, RMS joint rate over the "
                                    f"last 20% = {_tail_rms(vel):.3g} rad/s, RMS prediction "
                                    f"error = {m['rms_e']:.3g}, max |u| = "
                                    f"{m['max_abs_u']:.4g} N m"})
            ref = runs.get((scen, layout, plant, "no-gravity"))
            if ref is not None:
                rm = ref.metrics()
                out.append({"claim": "Diagnosis: the residual motion comes from gravity (q = 0 "
                                     "is not an equilibrium; u = -Kx has no offset term)",
                            "run": label(key + ("no-gravity",)) if label else tag + ", g = 0",
                            "verdict": _verdict(rm["settle_step"] is not None and not ok),
                            "evidence": f"with g = 0 the same law {when(rm)}, final "
                                        f"|x| = {rm['final_norm_x']:.3g}"})
        out.append({"claim": "Theorem, eq. (22): sum_i alpha_i lambda_i,max < 1 along the run",
                    "run": tag,
                    "verdict": _verdict(m["cond22_rho_fraction"] == 1.0),
                    "evidence": f"holds at {100 * m['cond22_rho_fraction']:.1f}% of steps with "
                                f"the spectral radius (max {m['max_sum_rho']:.3g}), "
                                f"{100 * m['cond22_norm_fraction']:.1f}% with the 2-norm the "
                                f"proof uses (max {m['max_sum_norm']:.3g})"})
        inc = m["V23_increase_steps"]
        out.append({"claim": "Proof: Delta V2 + Delta V3 < 0 for 0 < delta < 2",
                    "run": tag, "verdict": _verdict(inc == 0),
                    "evidence": f"V2 + V3 (against the plant's own linearization) rose at "
                                f"{inc} of {m['steps']} steps (the proof assumes the plant "
                                "is itself the T-S model with constant parameters)"})
    return out


def errata_checks() -> list[dict]:
    """The paper's printed pendulum matrices against the Jacobians of eq. (28)."""
    p = PendulumParams()
    rows = []
    for label, x1 in (("x1 = 0", 0.0), ("x1 = 88°", np.deg2rad(88.0))):
        A, B = jacobians(lambda x, u: pendulum_transition(x, u, p, 0.01), np.array([x1, 0.0]),
                         np.zeros(1))
        rows.append({"point": label, "A21": float(A[1, 0]), "B2": float(B[1, 0])})
    A_paper, B_paper = paper_pendulum_matrices()
    printed = [{"rule": i + 1, "A21": float(A_paper[i, 1, 0]),
                "B2": float(B_paper[i, 1, 0])} for i in range(2)]
    return [{"jacobians": rows, "printed": printed}]


def write_report(out_dir, runs: dict, figures: dict, comparison: str | None = None,
                 ensembles: dict | None = None, label=None) -> Path:
    """Write ``report.md``: claims table, errata, metrics and figure links.

    ``label(key)`` names a run in the tables (default: the key joined with '/').
    """
    out = Path(out_dir)
    label = label or (lambda key: "/".join(key))
    lines = ["# mjfuzzy reproduction report", "",
             "Paper: *Indirect Adaptive Control for Discrete-Time Nonlinear Systems based on "
             "T-S Fuzzy Model*. Every number below was measured by this run "
             "(`mjfuzzy reproduce`).", "", "## Claims", "",
             "Each claim of the paper is checked on each run: **held** or **did NOT hold** is "
             "the verdict on the claim; the evidence gives the numbers. A run *settles* when "
             "max_i |x_i| stays within 2% of max_i |x_i(0)| from some step on.", "",
             "| claim | run | verdict | evidence |", "|---|---|---|---|"]
    for c in claims(runs, label):
        ev = c["evidence"].replace("|", "\\|")
        lines.append(f"| {c['claim']} | {c['run']} | **{c['verdict']}** | {ev} |")
    for (scen, layout, plant), ens in (ensembles or {}).items():
        lines.append(f"| Sensitivity: {scen} from {ens['runs']} starts within "
                     f"{ens['scale']:g} rad of x0 | {label((scen, layout, plant))} | "
                     f"**{'settled' if ens['settled'] == ens['runs'] else 'did NOT settle'}** | "
                     f"{ens['settled']} settled, {ens['bounded']} kept moving near the origin, "
                     f"{len(ens['diverged'])} diverged"
                     + (f" (at k = {sorted(ens['diverged'])})" if ens["diverged"] else "")
                     + _reference_counts(ens) + " |")
    lines += ["", "## Errata (eq. 28, m=2, M=8, l=0.5, g=9.8, Te=0.01)", "",
              "| where | A21 | B2 |", "|---|---|---|"]
    e = errata_checks()[0]
    for r in e["jacobians"]:
        lines.append(f"| Jacobian at {r['point']} (corrected sign) | {r['A21']:.5f} | "
                     f"{r['B2']:.7f} |")
    for r in e["printed"]:
        lines.append(f"| printed A_{r['rule']}, B_{r['rule']} | {r['A21']:.4f} | {r['B2']:.5f} |")
    lines += ["", "The printed A_2 (A21 = 0.7685) matches no operating point of eq. (28): A21 "
              "falls from 0.173 at 0 rad to 0.0036 at 88°. It is used as an initial estimate "
              "only. The printed '+ a cos(x1) u' contradicts the printed negative B_i; the "
              "harness uses '- a cos(x1) u' (option `input_sign=+1` restores the print).", ""]
    if comparison:
        lines += ["## Plants compared", "", comparison, ""]
    lines += ["## Runs", "",
              "Columns: *outcome* (settled, not settled = bounded but never within the 2% "
              "band for good, diverged = left the bounds or became non-finite); *settle k* "
              "(first step of the 2% band for good, '-' if never); *final |x|* (2-norm of the "
              "last state); *max |u|* (largest commanded input); *RMS e* (prediction error "
              "of eq. 12); *eq. (22) holds* (share of steps with sum_i alpha_i max_j "
              "rho(G_ij) < 1); *events* (placement failures, parameter changes, ...).", "",
              "| run | outcome | settle k | final \\|x\\| | max \\|u\\| | RMS e | "
              "eq. (22) holds | events |", "|---|---|---|---|---|---|---|---|"]
    for key, tr in runs.items():
        m = tr.metrics()
        what = m["outcome"] + (f" at k = {m['diverged_step']}" if m["diverged_step"] else "")
        settle = "-" if m["settle_step"] is None else m["settle_step"]
        events = ", ".join(f"{k} x{n}" for k, n in m["event_counts"].items()) or "none"
        lines.append(f"| {label(key)} | {what} | {settle} | "
                     f"{m['final_norm_x']:.3g} | {m['max_abs_u']:.4g} | {m['rms_e']:.3g} | "
                     f"{100 * m['cond22_rho_fraction']:.1f}% of steps | {events} |")
    lines += ["", "## Figures", ""]
    for label, paths in figures.items():
        lines.append(f"### {label}")
        lines.append("")
        for p in paths:
            rel = Path(p).relative_to(out) if Path(p).is_relative_to(out) else p
            lines.append(f"![{Path(p).stem}]({rel})")
        lines.append("")
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _reference_counts(ens) -> str:
    """The numpy engine's counts of a sensitivity run where they differ from the default
    engine's (the outcome then turns on round-off)."""
    ref = ens.get("reference")
    if ref is None or all(ref[k] == ens[k] for k in ("settled", "bounded", "diverged")):
        return ""
    return (f"; on the {ref['engine']} engine (equal to round-off): {ref['settled']} settled, "
            f"{ref['bounded']} kept moving, {len(ref['diverged'])} diverged"
            + (f" (at k = {sorted(ref['diverged'])})" if ref["diverged"] else ""))
