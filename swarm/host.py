"""Facts about the machine a process runs on, read one way everywhere."""

from __future__ import annotations

import os


def cores() -> int:
    """The cores this process may run on: its CPU affinity (which a container's cpuset or ``taskset``
    narrows), or the machine's CPU count where affinity is not available; at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)
