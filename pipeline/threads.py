"""The cores a process may use, and when a second thread pays: the one rule the RNEA and the number kernels share."""

from __future__ import annotations

import os
import threading


def available_cores() -> int:
    """The cores this process may use (its CPU affinity, e.g. under a cluster's cgroup)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def second_core_idle() -> bool:
    """True in the main thread of a process that is not a pool worker (``unloader id`` or ``run``
    on one long trial) when the process may use two CPUs and another one is idle (load average
    below CPUs − ½). A batch worker already has a core of its own, and another thread there would
    take its neighbour's; on a busy machine a second thread only waits for a core."""
    if threading.current_thread() is not threading.main_thread():
        return False
    import multiprocessing  # lazy: only long trials ask

    if multiprocessing.parent_process() is not None:  # a batch (or other pool) worker
        return False
    cpus = available_cores()
    return cpus >= 2 and os.getloadavg()[0] <= cpus - 0.5
