"""The worker plugin of a sweep's local Dask cluster (imported only with ``--workers``:
it imports ``distributed``)."""

from __future__ import annotations

import signal
import threading

from distributed import WorkerPlugin

__all__ = ["IgnoreInterrupt"]


class IgnoreInterrupt(WorkerPlugin):
    """Make a worker ignore SIGINT: a terminal's Ctrl-C reaches the whole process group,
    and only the sweep's own process answers it (one line, the cluster closed from
    there). The workers the cluster starts inherit the ignored signal; this reaches the
    ones its nannies start later (a restart after a crash), which would otherwise print
    a traceback each."""

    name = "mjfuzzy-ignore-sigint"

    def setup(self, worker):
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
