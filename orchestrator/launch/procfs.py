"""What ``/proc`` says about the processes of a run: which they are, their memory and CPU time."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

_TICKS = os.sysconf("SC_CLK_TCK")


def memory_mb(pid: int, key: str = "VmRSS:", path: str = "status") -> float:
    """A memory figure of process ``pid`` in MB (``VmRSS:`` from ``status``; ``Pss:`` from
    ``smaps_rollup``), 0 when the process is gone."""
    try:
        for line in Path(f"/proc/{pid}/{path}").read_text().splitlines():
            if line.startswith(key):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return 0.0


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` (all its threads), None if it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (comm) "; utime, stime are fields 14, 15
    return (int(fields[11]) + int(fields[12])) / _TICKS


def run_processes(run: str) -> dict[int, str]:
    """PID -> role (``agent<i>``, ``recorder``, ``router``) of every process whose command line
    names ``--run RUN``."""
    out = subprocess.run(["pgrep", "-af", "--", f"--run {run}"], text=True, capture_output=True).stdout
    roles = {}
    for line in out.splitlines():
        pid, _, cmd = line.partition(" ")
        words = cmd.split()
        if "agents" in words and "--id" in words:
            roles[int(pid)] = f"agent{words[words.index('--id') + 1]}"
        elif " record " in cmd:
            roles[int(pid)] = "recorder"
        elif " router " in cmd:
            roles[int(pid)] = "router"
    return roles
