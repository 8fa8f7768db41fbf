"""Model-mismatch sweeps: a TOML file of axes, cells of lock-step batches, a resumable
xarray/Zarr store, in-process or on Dask, with heatmaps and a markdown summary.

>>> ds = run_sweep("sweeps/pendulum_mass.toml", "out/sweep-pendulum")   # doctest: +SKIP
>>> ds.settled_fraction.sel(m=2.0)                                       # doctest: +SKIP
"""

from .report import cell_stats, open_sweep, sweep_report, write_report
from .run import run_sweep
from .spec import SweepSpec, resolve

__all__ = ["run_sweep", "resolve", "SweepSpec", "open_sweep", "sweep_report", "cell_stats",
           "write_report"]
