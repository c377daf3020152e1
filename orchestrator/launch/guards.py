"""Resource guards: refuse a launch this machine cannot hold, before a single process starts.

``up`` estimates what it is about to start — memory, file descriptors, threads and ports — and
compares it with what the machine offers (``MemAvailable`` in ``/proc/meminfo``,
``RLIMIT_NOFILE``, ``RLIMIT_NPROC``, the kernel's ephemeral port range). The first shortfall is a
one-line error naming the limit (exit 2); ``--force`` launches anyway. A soft descriptor limit
below the need but within the hard one is raised instead (the children inherit it).

The per-process figures are measured, not guessed (``/proc`` during ``up --agents 3 --topology
paper`` on the 2-core machine, and the RSS columns of ``python -m orchestrator bench`` at 4 and 31
agents, with Zenoh's shared memory off): an agent process ~74-77 MB RSS, ~11 threads, ~21
descriptors; the router (with the recorder inside) ~58 MB at 4 agents and ~66 MB at 31; a
recorder process of its own about as much; the router holds one socket per client, a peer of a
full mesh one per other peer. Re-measure and update them when the processes shrink or grow.
"""

from __future__ import annotations

import contextlib
import resource
from dataclasses import dataclass
from pathlib import Path

MIB = 1024 * 1024
AGENT_RSS = 90 * MIB
"""Resident memory of one agent process (measured 74-77 MB), with a margin."""
ROUTER_RSS, ROUTER_RSS_PER_AGENT = 80 * MIB, 5 * MIB
RECORDER_RSS, RECORDER_RSS_PER_AGENT = 80 * MIB, 5 * MIB
VIEW_RSS = 300 * MIB
"""The live Rerun view (``--view``)."""
THREADS_PER_PROCESS = 16
"""OS threads of one process with a Zenoh session (measured 13-22)."""
BASE_FDS = 64
"""Descriptors of one process before its connections (measured ~21-30)."""
FDS_PER_CONNECTION = 2
LISTEN_PORT_WINDOW = 10000
"""Listen ports of a mesh are drawn from this many ports below the ephemeral range (orchestrator.launch.router)."""


class GuardError(ValueError):
    """The launch does not fit the machine (the message names the limit)."""


@dataclass(frozen=True)
class Launch:
    """What ``up`` is about to start on this machine."""

    agents: int  # agent processes started here (0 with --join)
    run_agents: int  # agents of the run, wherever they run (they all connect)
    router: bool
    recorder: bool
    view: bool
    mesh: bool

    @property
    def processes(self) -> int:
        return self.agents + self.router + self.recorder + self.view + 1  # + this orchestrator

    def memory(self) -> int:
        need = self.agents * AGENT_RSS + (VIEW_RSS if self.view else 0)
        if self.router:
            need += ROUTER_RSS + self.run_agents * ROUTER_RSS_PER_AGENT
        if self.recorder:
            need += RECORDER_RSS + self.run_agents * RECORDER_RSS_PER_AGENT
        return need

    def connections(self) -> int:
        """TCP connections on this machine: every process to the router, or every pair of a mesh."""
        peers = self.run_agents + 2  # + the recorder and the orchestrator
        return peers * (peers - 1) // 2 if self.mesh else peers + self.view

    def descriptors(self) -> int:
        """Descriptors of the busiest process: the router (one socket per client) or a mesh peer."""
        links = self.run_agents + 2 if self.mesh else self.run_agents + 2 + self.view
        return BASE_FDS + FDS_PER_CONNECTION * links


@dataclass(frozen=True)
class Machine:
    """What this machine offers now (None: no limit known)."""

    mem_available: int | None
    nofile_soft: int | None
    nofile_hard: int | None
    threads: int | None
    ephemeral_ports: int | None

    @classmethod
    def current(cls) -> Machine:
        return cls(
            _mem_available(), *_limit(resource.RLIMIT_NOFILE), _limit(resource.RLIMIT_NPROC)[0], _ephemeral_ports()
        )


def _limit(which: int) -> tuple[int | None, int | None]:
    soft, hard = resource.getrlimit(which)
    return (None if soft == resource.RLIM_INFINITY else soft, None if hard == resource.RLIM_INFINITY else hard)


def _mem_available() -> int | None:
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    return None


def _ephemeral_ports() -> int | None:
    with contextlib.suppress(OSError, ValueError, IndexError):
        low, high = map(int, Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[:2])
        return high - low + 1
    return None


def _gib(n: int) -> str:
    return f"{n / 1024**3:.1f} GiB"


def problems(launch: Launch, machine: Machine) -> list[str]:
    """Every limit the launch would exceed, one sentence each (empty: it fits)."""
    out = []
    mem = launch.memory()
    if machine.mem_available is not None and mem > machine.mem_available:
        out.append(
            f"{launch.agents} agent processes need about {_gib(mem)} of memory ({AGENT_RSS // MIB} MiB "
            f"each, plus the router and the recorder) but {_gib(machine.mem_available)} is available "
            "(MemAvailable in /proc/meminfo)"
        )
    fds = launch.descriptors()
    if machine.nofile_hard is not None and fds > machine.nofile_hard:
        out.append(
            f"{launch.run_agents} agents need about {fds} file descriptors in one process but the limit "
            f"is {machine.nofile_hard} (RLIMIT_NOFILE, `ulimit -n`)"
        )
    threads = launch.processes * THREADS_PER_PROCESS
    if machine.threads is not None and threads > machine.threads:
        out.append(
            f"{launch.processes} processes need about {threads} threads but the limit is {machine.threads} "
            "(RLIMIT_NPROC, `ulimit -u`)"
        )
    conns = launch.connections()
    if machine.ephemeral_ports is not None and conns > machine.ephemeral_ports:
        out.append(
            f"{launch.run_agents} agents need about {conns} TCP connections on loopback but the ephemeral "
            f"port range has {machine.ephemeral_ports} ports (/proc/sys/net/ipv4/ip_local_port_range)"
        )
    if launch.mesh and launch.run_agents + 2 > LISTEN_PORT_WINDOW // 2:
        out.append(
            f"a mesh of {launch.run_agents} agents needs {launch.run_agents + 2} listen ports but at most "
            f"{LISTEN_PORT_WINDOW // 2} are drawn below the ephemeral range (use the router network)"
        )
    return out


def check(launch: Launch, force: bool = False, machine: Machine | None = None) -> list[str]:
    """Raise :class:`GuardError` on the first shortfall unless ``force``; return the shortfalls
    (what ``--force`` overrode). Raises the soft descriptor limit when the hard one allows."""
    machine = machine or Machine.current()
    found = problems(launch, machine)
    if found and not force:
        raise GuardError(f"{found[0]}; use fewer agents, or --force to launch anyway")
    fds = launch.descriptors()
    if machine.nofile_soft is not None and fds > machine.nofile_soft:
        hard = resource.RLIM_INFINITY if machine.nofile_hard is None else machine.nofile_hard
        with contextlib.suppress(ValueError, OSError):
            resource.setrlimit(resource.RLIMIT_NOFILE, (min(fds, hard), hard))
    return found
