"""Closed-loop results: the :class:`Trajectory` object and its files.

A trajectory saves as ``trajectory.npz`` (every array) and ``summary.json`` (the full
configuration, package versions, status and headline metrics), so a run can be
reloaded, re-plotted or compared without re-simulating.
"""

from __future__ import annotations

import json
import os
import platform
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from .._version import __version__  # the package's own (an editable install's metadata can lag)
from ..errors import ConfigError
from ..scenario.settling import Settle, settle_from
from .certificates import lmi_summary
from .performance import PERFORMANCE_KEYS, performance

__all__ = ["Trajectory", "BatchTrajectory", "settle_step", "package_versions", "outcome",
           "run_status", "STATUSES", "saturation",
           "describe_outcome", "when", "monitor_summary", "aggregate", "status_counts",
           "partition_text"]

#: Metrics that come from the stability monitor (None when it was off).
MONITOR_METRICS = ("cond22_rho_fraction", "cond22_norm_fraction", "max_sum_rho",
                   "max_sum_norm", "V_first", "V_last", "V23_increase_steps")


def package_versions() -> dict:
    """Versions of mjfuzzy and the libraries that shape its numbers."""
    out = {"python": platform.python_version(), "mjfuzzy": __version__}
    for pkg in ("numpy", "scipy", "numba", "mujoco", "dm-control", "control",
                "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def settle_step(x, tol) -> int | None:
    """First step after which ``max_i |x_i| <= tol`` for the rest of the run, or None
    (:meth:`Settle.entered` in the max-norm)."""
    return Settle().entered(x, tol)


#: How a run saved without a ``settle`` entry was judged: entering the band at the last
#: sample counted (hold = 1). Its reloaded metrics keep that rule.
LEGACY_SETTLE = Settle(hold=1)


def run_settle(config: dict) -> Settle:
    """The settle definition a run's ``config`` records (:data:`LEGACY_SETTLE` where it
    records none)."""
    if "settle" not in config:
        return LEGACY_SETTLE
    return settle_from(config["settle"], "the run's config settle")


def saturation(a: dict) -> dict:
    """``max_abs_u_cmd`` (the largest command before clipping) and ``saturated_fraction``
    (the share of steps at which some input was clipped: ``u_cmd != u``) of one run's
    arrays; None where the run saved no ``u_cmd`` (a run saved before it existed)."""
    if "u_cmd" not in a:
        return {"max_abs_u_cmd": None, "saturated_fraction": None}
    cmd, u = a["u_cmd"], a["u"]
    if not cmd.size:
        return {"max_abs_u_cmd": 0.0, "saturated_fraction": 0.0}
    return {"max_abs_u_cmd": float(np.max(np.abs(cmd))),
            "saturated_fraction": float(np.mean(np.any(cmd != u, axis=-1)))}


def monitor_summary(a: dict) -> dict:
    """The monitor's numbers in the metrics, from its per-step arrays ``sum_rho``,
    ``sum_norm`` (N,) and ``V``, ``V2``, ``V3`` (N+1,) of one episode."""
    return {**cond22_summary(a["sum_rho"], a["sum_norm"]),
            **lyapunov_summary(a["V"], a["V2"], a["V3"])}


def cond22_summary(sum_rho, sum_norm) -> dict:
    """Eq. 22 in the metrics: the share of steps at which ``sum_i alpha_i lambda_i,max``
    is < 1 and its largest value, for the spectral radius and the 2-norm (None for a run
    of no steps)."""
    some = sum_rho.size > 0
    return {
        "cond22_rho_fraction": float(np.mean(sum_rho < 1.0)) if some else None,
        "cond22_norm_fraction": float(np.mean(sum_norm < 1.0)) if some else None,
        "max_sum_rho": float(np.nanmax(sum_rho)) if some else None,
        "max_sum_norm": float(np.nanmax(sum_norm)) if some else None,
    }


def lyapunov_summary(V, V2, V3) -> dict:
    """The Lyapunov function of eqs. 16-21 in the metrics: first and last value, and the
    steps at which V2 + V3 increased."""
    V23 = V2 + V3
    dv = np.diff(V23)
    return {
        "V_first": float(V[0]) if V.size else None,
        "V_last": float(V[-1]) if V.size else None,
        "V23_increase_steps": int(np.sum(dv > 1e-12 * (1 + np.abs(V23[:-1])))),
    }


@dataclass
class PrunedLambda:
    """What the summary monitor computed (:func:`mjfuzzy.ts.summary.summary_steps`):
    ``lambda_i,max`` (rho, norm (E, T, r)) only at the ``exact`` steps (E, T), and the
    other steps that its bounds put below 1, ``below`` (E, T, 2) (radius, norm)."""

    rho: np.ndarray
    norm: np.ndarray
    exact: np.ndarray
    below: np.ndarray

    def cond22(self, e: int, alpha, steps: int) -> dict:
        """:func:`cond22_summary` of episode ``e`` (its ``alpha`` (T, r)) over its first
        ``steps`` steps: equal to the full monitor's, since every step that could
        change the share or the maximum was computed exactly."""
        if steps == 0:
            return cond22_summary(np.zeros(0), np.zeros(0))
        te = np.nonzero(self.exact[e, :steps])[0]  # never empty: step 0 is exact
        with np.errstate(all="ignore"):
            s_rho = np.sum(alpha[te] * self.rho[e, te], axis=-1)
            s_norm = np.sum(alpha[te] * self.norm[e, te], axis=-1)
        out = {}
        for key, sums, w in (("rho", s_rho, 0), ("norm", s_norm, 1)):
            out[f"cond22_{key}_fraction"] = float(
                (int(np.sum(self.below[e, :steps, w])) + int(np.sum(sums < 1.0))) / steps)
            out[f"max_sum_{key}"] = float(np.nanmax(sums))
        return {k: out[k] for k in ("cond22_rho_fraction", "cond22_norm_fraction",
                                    "max_sum_rho", "max_sum_norm")}


#: What ``metrics()["status"]`` says of a run: one of these, so they partition a batch's
#: episodes (in the order summaries list them).
STATUSES = ("settled", "bounded", "diverged", "limit")


def run_status(status: str, settle: int | None) -> str:
    """The reported status: ``settled`` (within the settle tolerance for good),
    ``bounded`` (finished without settling), ``diverged``, or ``limit`` (a joint of the
    MuJoCo model reached its range: the physics, not the controller, held it). ``status``
    is the loop's own (``ok``, ``diverged`` or ``limit``)."""
    if status in ("diverged", "limit"):
        return status
    return "settled" if settle is not None else "bounded"


def outcome(status: str, settle: int | None) -> str:
    """``"diverged"``, ``"settled"`` or ``"not settled"`` (bounded, but never within the
    settle tolerance for good): what a reader needs, where ``status`` only says whether the
    run finished."""
    if status == "diverged":
        return status
    return "settled" if settle is not None else "not settled"


def when(m: dict) -> str:
    """``"settles at k = 28"`` / ``"never settles in 1000 steps"`` / ``"diverges at k = 5"``."""
    if m["outcome"] == "settled":
        return f"settles at k = {m['settle_step']}"
    if m["outcome"] == "diverged":
        return f"diverges at k = {m['diverged_step']}"
    return f"never settles in {m['steps']} steps"


def describe_outcome(m: dict) -> str:
    """One line for a run's metrics: outcome, when, final |x| and peak input."""
    what = m["outcome"]
    if what == "diverged":
        what += f" at k={m['diverged_step']}"
        if m.get("outside_state"):  # a joint outside the state failed it: which, and how
            what += f", {m['outside_state']}"
    elif what == "settled":
        what += f" at k={m['settle_step']}"
    elif m.get("settle_entered") is not None:
        what += (f" in {m['steps']} steps (entered the band at k={m['settle_entered']} and "
                 f"held {m['settle_held']} of the {m['settle_hold']} samples settling needs)")
    else:
        what += f" in {m['steps']} steps"
    if m.get("status") == "limit":  # the physics held it: a joint reached its range
        what = "joint limit reached, " + what
    return (f"{what} (final |x| = {m['final_norm_x']:.3g}, max |u| = {m['max_abs_u']:.4g}, "
            f"settle band |x| <= {m['settle_tolerance']:.3g})")


@dataclass
class Trajectory:
    """One closed-loop run.

    Arrays over the N steps taken (k = 0..N-1) or the N+1 time points (k = 0..N):

    ========  ===============  ====================================================
    name      shape            meaning
    ========  ===============  ====================================================
    t         (N+1,)           time k Te (s)
    x         (N+1, n)         true plant state
    y         (N+1, n)         measured state (x plus noise) seen by the controller
    x_hat     (N+1, n)         prediction of x(k) made at k-1 (eq. 12); NaN at k=0
    e         (N, n)           prediction error e(k) = x_hat(k+1) - y(k+1) (eq. 12)
    u_cmd     (N, m)           the controller's command before any clipping (eq. 8)
    u         (N, m)           the command clipped to the input limits (the scenario's
                               and the plant's own ctrlrange): what the estimator uses
    u_applied (N, m)           what the plant received (after any input delay)
    alpha     (N, r)           normalized rule weights (eq. 5)
    A_hat     (N+1, r, n, n)   estimates (eq. 13); A_hat[k] is used at step k
    B_hat     (N+1, r, n, m)   estimates (eq. 14)
    K         (N, r, m, n)     gains used at step k (placed from A_hat[k], B_hat[k])
    eps       (N,)             normalized step (eq. 15), 0 without excitation
    delta     (N,)             adaptation gain delta(k)
    placed    (N, r)           True where K was placed at k (False: previous gain kept)
    excited   (N,)             False where x'x + u'u = 0 (no update)
    d_hat     (N+1, r, n)      --model affine only: the offsets' estimates
    lmi_*     (certified,)     --certify only: see :mod:`mjfuzzy.loop.certificates`
    lam_rho   (N, r)           max_j spectral radius of G_ij (eqs. 10, 22)
    lam_norm  (N, r)           max_j 2-norm of G_ij (the proof's bound)
    sum_rho   (N,)             sum_i alpha_i lam_rho_i (eq. 22: < 1)
    sum_norm  (N,)             sum_i alpha_i lam_norm_i
    V1,V2,V3  (N+1,)           Lyapunov terms (eqs. 19-21), V = V1 + V2 + V3 (eq. 18)
    qpos      (N+1, nq)        MuJoCo plants only: all generalized positions (rendering)
    A_true    (N+1, r, n, n)   the plant's own local models the estimates are measured
    B_true    (N+1, r, n, m)   against (current parameters)
    ========  ===============  ====================================================

    Controllers outside the PDC family (``lqr``, a user's class) have no T-S model:
    their ``alpha``, ``A_hat``, ``B_hat``, ``K``, ``x_hat`` and ``e`` are NaN, ``eps``
    and ``delta`` 0, and no monitor runs. ``fixed`` and ``oracle`` keep A_hat and B_hat
    constant between the plant's parameter changes (the oracle follows them); their
    ``eps`` and ``delta`` are 0.
    """

    arrays: dict
    config: dict
    status: str = "ok"
    diverged_step: int | None = None
    events: list = field(default_factory=list)
    monitor_values: dict | None = None

    def __getattr__(self, name):
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)

    @property
    def n_steps(self) -> int:
        """Number of steps taken."""
        return int(self.arrays["u"].shape[0])

    def metrics(self) -> dict:
        """Headline numbers of the run."""
        x, u = self.arrays["x"], self.arrays["u"]
        rule = run_settle(self.config)
        finite = np.all(np.isfinite(x), axis=-1)
        last = x[finite][-1] if np.any(finite) else np.full(x.shape[-1], np.nan)
        kinds = {}
        for ev in self.events:
            kinds[ev["kind"]] = kinds.get(ev["kind"], 0) + ev.get("count", 1)
        judged = rule.judge(x[finite]) if np.any(finite) else \
            {"band": rule.band(x[0]) if x.size else rule.tol, "entered": None, "held": 0}
        tol = judged["band"]
        settle = judged.get("settle_step")
        with np.errstate(over="ignore"):  # a diverged run's last state may be ~1e308
            final_norm = float(np.linalg.norm(last))
        sat = saturation(self.arrays)
        return {
            "status": run_status(self.status, settle),
            "outcome": outcome(self.status, settle),
            "diverged_step": self.diverged_step,
            "steps": self.n_steps,
            "final_norm_x": final_norm,
            "final_x": [float(v) for v in last],
            "settle_tolerance": float(tol),
            "settle_step": settle,
            "settle_entered": judged["entered"],
            "settle_held": judged["held"],
            "settle_hold": rule.hold,
            "settle_norm": rule.norm,
            "max_abs_u": float(np.max(np.abs(u))) if u.size else 0.0,
            "max_abs_u_applied": (float(np.max(np.abs(self.arrays["u_applied"])))
                                  if u.size and "u_applied" in self.arrays else None),
            **sat,
            **(performance(self.arrays, float(self.config["dt"]), settle, self.diverged_step,
                           self.n_steps, sat["saturated_fraction"]) if "dt" in self.config
               else dict.fromkeys(PERFORMANCE_KEYS)),  # (a record without its Te)
            "rms_e": float(np.sqrt(np.mean(self.arrays["e"] ** 2))) if u.size else 0.0,
            **self._monitor_metrics(),
            "lmi": lmi_summary(self.arrays),
            "unmapped_excursion": self.config.get("unmapped_excursion"),
            "outside_state": next((ev["detail"] for ev in self.events
                                   if ev["kind"] == "outside_state"), None),
            "event_counts": kinds,
        }

    def _monitor_metrics(self) -> dict:
        if "sum_rho" in self.arrays:
            return monitor_summary(self.arrays)
        if self.monitor_values is not None:
            return dict(self.monitor_values)
        return dict.fromkeys(MONITOR_METRICS)

    def save(self, out_dir) -> Path:
        """Write ``trajectory.npz`` and ``summary.json`` into ``out_dir``."""
        summary = {"config": self.config, "metrics": self.metrics(), "events": self.events,
                   "versions": package_versions()}
        if self.monitor_values is not None:
            summary["monitor_values"] = self.monitor_values
        return _write_run(out_dir, self.arrays, summary)

    @classmethod
    def load(cls, out_dir) -> Trajectory:
        """Read a trajectory written by :meth:`save`."""
        out = Path(out_dir)
        if not (out / "trajectory.npz").is_file() or not (out / "summary.json").is_file():
            raise ConfigError(f"{out} holds no saved run (expected trajectory.npz and "
                              "summary.json)")
        with np.load(out / "trajectory.npz") as z:
            arrays = {k: z[k] for k in z.files}
        s = json.loads((out / "summary.json").read_text())
        m = s["metrics"]
        raw = m["status"] if m["status"] in ("diverged", "limit") else "ok"
        return cls(arrays, s["config"], raw, m["diverged_step"], s["events"],
                   s.get("monitor_values"))


def status_counts(statuses) -> dict[str, int]:
    """How many episodes have each of :data:`STATUSES` (every episode has exactly one, so
    the counts add up to the number of episodes; ConfigError-free: an unknown status is a
    bug and raises ValueError)."""
    counts = dict.fromkeys(STATUSES, 0)
    for s in statuses:
        if s not in counts:
            raise ValueError(f"unknown run status {s!r}; known: {list(STATUSES)}")
        counts[s] += 1
    return counts


def partition_text(counts: dict[str, int]) -> str:
    """``"25% settled, 25% bounded but not settled, 50% diverged (100% of 4 episodes)"``:
    the statuses of :func:`status_counts` (a joint's range only where some reached it),
    and their total, which is every episode."""
    n = sum(counts.values())
    words = {"settled": "settled", "bounded": "bounded but not settled",
             "diverged": "diverged", "limit": "at a joint's range"}
    parts = [f"{100 * counts[s] / n:.0f}% {words[s]}" for s in STATUSES
             if s != "limit" or counts[s]]
    return ", ".join(parts) + f" (100% of {n} episode{'s' if n != 1 else ''})"


def aggregate(metrics: list[dict]) -> dict:
    """Numbers over the episodes of a batch: how many have each status (``settled``,
    ``bounded``, ``diverged``, ``limit``: fractions that add up to 1), settle steps.
    ``not_settled_fraction`` counts the episodes that did not diverge and never settled
    (bounded ones and those at a joint's range that did not settle)."""
    n = len(metrics)
    settle = [m["settle_step"] for m in metrics if m["status"] == "settled"]
    finals = [m["final_norm_x"] for m in metrics]
    counts = status_counts(m["status"] for m in metrics)
    return {
        "n": n,
        "status_counts": counts,
        "settled_fraction": counts["settled"] / n,
        "bounded_fraction": counts["bounded"] / n,
        "diverged_fraction": counts["diverged"] / n,
        "not_settled_fraction": sum(m["outcome"] == "not settled" for m in metrics) / n,
        "limit_fraction": counts["limit"] / n,
        "median_settle_step": float(np.median(settle)) if settle else None,
        "p90_settle_step": float(np.percentile(settle, 90)) if settle else None,
        "worst_final_norm_x": float(np.max(finals)) if finals else None,
        "max_abs_u": float(max(m["max_abs_u"] for m in metrics)),
        "max_abs_u_cmd": _max_or_none(m.get("max_abs_u_cmd") for m in metrics),
        "median_saturated_fraction": _median_or_none(m.get("saturated_fraction")
                                                     for m in metrics),
    }


def _max_or_none(values):
    values = [v for v in values if v is not None]
    return float(max(values)) if values else None


def _median_or_none(values):
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


class BatchTrajectory:
    """E closed-loop episodes run in lock-step.

    ``arrays`` hold every :class:`Trajectory` array with a leading episode dimension,
    over the batch's full length; an episode that diverged stops at its own step and its
    entries after it are NaN (the boolean ``placed`` and ``excited``: True; ``taken``
    says how many steps each episode ran). :meth:`episode` gives episode i as a :class:`Trajectory`
    (its arrays cut at its own length), equal to a separate ``simulate`` of it.
    """

    def __init__(self, arrays, configs, status, diverged, events, taken, monitor="full",
                 monitor_summaries=None):
        self.arrays = arrays
        self.configs, self.status, self.diverged = configs, status, diverged
        self.events, self.taken = events, taken
        self.monitor = monitor
        self.monitor_summaries = monitor_summaries

    @property
    def n_episodes(self) -> int:
        return len(self.configs)

    def __len__(self) -> int:
        return self.n_episodes

    def episode(self, i: int) -> Trajectory:
        """Episode ``i`` as a Trajectory."""
        N = self.taken[i]
        T = self.arrays["u"].shape[1]
        arrays = {"t": np.arange(N + 1) * self.configs[i]["dt"]}
        for key, v in self.arrays.items():
            arrays[key] = v[i, :N + 1] if v.shape[1] == T + 1 else v[i, :N]
        summ = None if self.monitor_summaries is None else self.monitor_summaries[i]
        return Trajectory(arrays, self.configs[i], self.status[i], self.diverged[i],
                          self.events[i], summ)

    def episodes(self):
        """Every episode as a Trajectory."""
        return [self.episode(i) for i in range(self.n_episodes)]

    def metrics(self) -> list[dict]:
        """Each episode's metrics."""
        return [self.episode(i).metrics() for i in range(self.n_episodes)]

    def aggregate(self) -> dict:
        """Numbers over the episodes (see :func:`aggregate`)."""
        return aggregate(self.metrics())

    def nbytes(self) -> int:
        """Memory held by the arrays."""
        return int(sum(v.nbytes for v in self.arrays.values()))

    def save(self, out_dir) -> Path:
        """``trajectory.npz`` (arrays with the episode dimension, plus ``taken``) and
        ``summary.json`` (``episodes``: each one's metrics and status; ``aggregate``;
        the configuration of episode 0 and what differs per episode)."""
        metrics = self.metrics()
        varying = sorted({k for c in self.configs for k, v in c.items()
                          if v != self.configs[0].get(k)})
        summary = {"config": self.configs[0], "varying": {k: [c.get(k) for c in self.configs]
                                                          for k in varying},
                   "episodes": [{"episode": i, **m, "events": self.events[i]}
                                for i, m in enumerate(metrics)],
                   "aggregate": aggregate(metrics), "monitor": self.monitor,
                   "versions": package_versions()}
        T = self.arrays["u"].shape[1]
        arrays = {"t": np.arange(T + 1) * self.configs[0]["dt"], **self.arrays,
                  "taken": np.asarray(self.taken)}
        return _write_run(out_dir, arrays, summary)


def _write_run(out_dir, arrays: dict, summary: dict) -> Path:
    """``trajectory.npz`` and ``summary.json`` into ``out_dir``, each under a temporary
    name and renamed (never a partial file); the JSON is made before anything is written."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create output directory {out}: {exc.strerror}") from None
    text = json.dumps(summary, indent=2, default=_json)
    _atomic(out / "trajectory.npz", lambda f: np.savez_compressed(f, **arrays))
    _atomic(out / "summary.json", lambda f: f.write(text.encode()))
    return out


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.partial")
    try:
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _json(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, (complex, np.complexfloating)):
        return [obj.real, obj.imag]
    return str(obj)
