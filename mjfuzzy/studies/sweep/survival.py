"""Time to failure in a sweep: each episode's failure step (it diverged) or the steps it
ran (it did not: a right-censored time), and the Kaplan-Meier curve of a cell's episodes
per controller (``scipy.stats.ecdf`` on ``scipy.stats.CensoredData``, with its 95%
interval), for the report's cells (the nominal cell and the worst one).
"""

from __future__ import annotations

import warnings

import numpy as np

from .cell import STATUS_CODES
from .responses import response_cells

__all__ = ["failure_times", "kaplan_meier", "survival_panels"]


def failure_times(ds, index: tuple) -> tuple[np.ndarray, np.ndarray]:
    """``(steps, failed)`` of the episodes of the cell at ``index`` that ran: the step an
    episode diverged at, or the steps it ran when it did not (censored there)."""
    status = ds["status"].values[index]
    failed = status == STATUS_CODES["diverged"]
    steps = np.where(failed, ds["diverged_step"].values[index], ds["steps_taken"].values[index])
    ran = status >= 0
    return steps[ran].astype(float), failed[ran]


def kaplan_meier(steps, failed) -> dict:
    """The share of episodes not failed by step k: ``{"k", "S", "low", "high"}`` as step
    functions from k = 0 (S = 1), the interval scipy's (95%, log-log)."""
    # deferred: scipy's submodules: ~0.1-0.3 s each to import, only on this path
    from scipy import stats

    steps, failed = np.asarray(steps, float), np.asarray(failed, bool)
    if not steps.size:
        return {"k": [0.0], "S": [1.0], "low": [1.0], "high": [1.0]}
    sf = stats.ecdf(stats.CensoredData(uncensored=steps[failed], right=steps[~failed])).sf
    if failed.any():
        # where it is undefined (every episode left has failed, say) scipy warns and
        # gives NaN: the band then spans [0, 1] there, which is all that can be said
        with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            ci = sf.confidence_interval(0.95)
        low, high = np.nan_to_num(ci.low.probabilities, nan=0.0), \
            np.nan_to_num(ci.high.probabilities, nan=1.0)
    else:
        low = high = sf.probabilities
    return {"k": [0.0, *sf.quantiles.tolist()], "S": [1.0, *sf.probabilities.tolist()],
            "low": [1.0, *np.asarray(low).tolist()], "high": [1.0, *np.asarray(high).tolist()]}


def survival_panels(ds) -> list[dict]:
    """Per cell of :func:`~.responses.response_cells` (grid sweeps): ``{"title", "curves":
    {controller: kaplan_meier(...)}, "failed": {controller: n}, "episodes": {...}}``."""
    dims = list(ds["status"].dims[:-1])
    if "sample" in dims:
        return []
    out = []
    for title, values in response_cells(ds):
        controllers = [str(c) for c in ds["controller"].values] if "controller" in dims \
            else [None]
        curves, failed, episodes = {}, {}, {}
        for c in controllers:
            where = {**values, **({"controller": c} if c is not None else {})}
            index = tuple(list(ds[d].values).index(where[d]) for d in dims)
            steps, fail = failure_times(ds, index)
            name = c if c is not None else "the sweep's controller"
            curves[name], failed[name], episodes[name] = kaplan_meier(steps, fail), \
                int(fail.sum()), int(steps.size)
        label = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                          for k, v in values.items())
        out.append({"title": f"{title} ({label})" if label else title, "curves": curves,
                    "failed": failed, "episodes": episodes})
    return out
