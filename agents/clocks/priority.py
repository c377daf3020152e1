"""Real-time scheduling for the realtime clock's control loop, where the machine allows it.

A robot's control loop runs at a real-time priority on its own computer; here several robots,
a router and a recorder share a few cores, and the loop that misses its deadline is the one the
kernel put behind the others. :func:`raise_priority` moves the calling thread (the agent's main
loop; Zenoh's threads keep theirs) to ``SCHED_FIFO`` at ``level`` when the process may (root, or
``CAP_SYS_NICE`` in a container), else lowers its nice value, else leaves it. The loop sleeps
every period, so it leaves the CPU to the others; the kernel's real-time throttling
(``/proc/sys/kernel/sched_rt_runtime_us``) bounds it if it ever does not. In a container
(no SCHED_FIFO under Docker's cgroups, no capabilities after the entrypoint drops them) the
entrypoint sets the agent's nice value instead (``SWARM_NICE``, what compose sets for realtime).
"""

from __future__ import annotations

import os

from swarm import host

DEFAULT_RT_PRIORITY = 10
"""SCHED_FIFO priority of an agent's realtime loop unless told otherwise (1-99; 0 = none)."""


LOOP_CPU_S = 300e-6
"""CPU seconds one realtime loop's step takes, an estimate for :func:`auto_priority`: the paper's
realtime bench case used 1,594 µs of CPU per step for 4 agents, their router and recorder
(``docs/speed.md``), so about 300 µs per agent with a share of the router's."""


def auto_priority(loops: int, period_s: float, n_cores: int | None = None) -> int:
    """The priority for ``loops`` realtime loops of period ``period_s`` when the user chose none.

    A SCHED_FIFO loop runs before every normal process on its core until it sleeps. If the loops'
    CPU (``loops * LOOP_CPU_S`` per period) fits in all cores but one, the router, the recorder and
    the orchestrator keep a core, and the loops keep their deadlines: :data:`DEFAULT_RT_PRIORITY`
    (5 loops at 2 ms on 2 cores; at normal priority beside a second test suite they were late on
    85-99 % of their steps). If not, FIFO loops fill every core and the kernel's real-time throttling
    leaves the router 5 % of the CPU, too little to renew its sessions' leases (8 FIFO loops at 2 ms
    on 2 cores dropped every token of a radio run): normal priority (0), the cores shared fairly.
    ``--rt-priority N`` decides instead."""
    n = host.cores() if n_cores is None else n_cores
    return DEFAULT_RT_PRIORITY if loops * LOOP_CPU_S < (n - 1) * period_s else 0


def _fifo(level: int) -> None:
    """Move the calling thread to SCHED_FIFO at ``level`` (capped at the highest there is)."""
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(min(level, os.sched_get_priority_max(os.SCHED_FIFO))))


def raise_priority(level: int) -> str:
    """Raise the calling thread's scheduling priority; what was done, for the agent's status."""
    if level <= 0:
        return "normal priority (none asked for: --rt-priority 0, or no core to spare beyond the loops)"
    try:
        _fifo(level)
        return f"SCHED_FIFO priority {level}"
    except (PermissionError, OSError, AttributeError):
        pass
    try:
        os.setpriority(os.PRIO_PROCESS, 0, -min(level, 19))
        return f"nice -{min(level, 19)}"
    except (PermissionError, OSError):
        nice = os.getpriority(os.PRIO_PROCESS, 0)
        return "normal priority (not permitted to raise it)" if nice == 0 else f"nice {nice} (set by the launcher)"


BEHIND_PERIODS = 1
"""How many periods behind its schedule a SCHED_FIFO loop may fall before it competes fairly (see
:class:`FairWhenBehind`)."""


class FairWhenBehind:
    """SCHED_FIFO only while the loop keeps its schedule.

    A FIFO loop that is on time sleeps every period and leaves the CPU to the others. One that has
    fallen behind never sleeps: it runs flat out to catch up, and a few of them hold every core at
    FIFO priority, so the router, the recorder and every normal process get only the kernel's
    real-time throttling share (5 %) — a command connecting to the run then timed out, beside a
    second test suite. So a loop more than :data:`BEHIND_PERIODS` periods behind drops to normal
    scheduling (at the nice value the process has) until it is on time again, then goes back to
    FIFO. Nothing changes for a loop that was not given FIFO."""

    def __init__(self, level: int) -> None:
        self.level = level
        self.said = raise_priority(level)
        self.fifo = self.said.startswith("SCHED_FIFO")  # the loop may run at FIFO
        self.at_fifo = self.fifo  # ... and does now
        self.dropped = 0  # times the loop fell behind and ran at normal priority

    def on_time(self) -> None:
        """The loop is about to sleep until its next deadline: FIFO again if it had dropped it."""
        if self.fifo and not self.at_fifo:
            _fifo(self.level)
            self.at_fifo = True

    def behind(self, periods: float) -> None:
        """The loop is ``periods`` behind its schedule: normal scheduling past :data:`BEHIND_PERIODS`."""
        if self.at_fifo and periods > BEHIND_PERIODS:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            self.at_fifo = False
            self.dropped += 1
