"""What this process may run on, for the analyses' thread pools and the cluster's workers.

Contract::

    cores() -> int   # cores in this process's CPU affinity (taskset, a pinned worker), >= 1
"""

from __future__ import annotations

import os


def cores() -> int:
    """Cores this process may run on (its CPU affinity, e.g. under taskset or a pinned worker)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1
