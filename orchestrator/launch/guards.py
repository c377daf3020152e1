"""Resource guards: refuse a launch this machine cannot hold, before a single process starts.

``up`` estimates what it is about to start — memory, file descriptors, threads and ports — and
compares it with what the machine offers (``MemAvailable`` in ``/proc/meminfo``, ``RLIMIT_NOFILE``,
``RLIMIT_NPROC``, the kernel's ephemeral port range). The work asked for (:class:`Work`) is bounded
too, in every command that runs a scenario (``up``, ``reference``, ``sweep``, ``compose``): the steps,
the agents × steps, and the bytes the outputs will take against the free disk of their folders. The
first shortfall is a one-line error naming the flag or limit (exit 2); ``--force`` launches anyway. A
soft descriptor limit below the need but within the hard one is raised instead (the children inherit it).

The per-process figures are measured, not guessed: ``python -m orchestrator bench --only paper --only
ring-100 --duration 1`` on the 2-core machine (2026-12-19; memory sampled from ``/proc`` during the
runs, Zenoh's shared memory off). The memory a launch takes is what its processes add up to with
every shared page counted once: each agent's PSS (32 MB at 4 and at 101 agents; RSS 81-82 MB, ~50 MB
of which are the libraries every agent maps, Zenoh's, numpy's, Python's) plus those libraries once;
the router with the recorder inside 73 MB at 4 agents and 112 MB at 101; a recorder process of its
own 71 MB at 4; the orchestrator (``up`` itself) 121 MB at 4 and 164 MB at 101. Threads and
descriptors: ``/proc`` during ``up --agents 3 --topology paper``, ~11 threads and ~21 descriptors
an agent; the router holds one socket per client, a peer of a full mesh one per other peer.
Re-measure and update them when the processes shrink or grow.
"""

from __future__ import annotations

import contextlib
import os
import resource
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from swarm.files import size_text

MIB = 1024 * 1024
AGENT_PSS = 40 * MIB
"""Memory of one agent process of its own (PSS, measured 32 MB at 4 and at 101 agents), with a margin."""
SHARED_LIBRARIES = 50 * MIB
"""The libraries every agent maps, counted once (agent RSS 81-82 MB minus its PSS)."""
ROUTER_RSS, ROUTER_RSS_PER_AGENT = 80 * MIB, MIB // 2
"""The router with the recorder inside (measured 73 MB at 4 agents, 112 MB at 101)."""
RECORDER_RSS, RECORDER_RSS_PER_AGENT = 80 * MIB, MIB // 2
"""A recorder process of its own (measured 71 MB at 4 agents)."""
ORCHESTRATOR_RSS, ORCHESTRATOR_RSS_PER_AGENT = 130 * MIB, MIB // 2
"""``up`` itself (measured 121 MB at 4 agents, 164 MB at 101)."""
VIEW_RSS = 300 * MIB
"""The live Rerun view (``--view``)."""
THREADS_PER_PROCESS = 16
"""OS threads of one process with a Zenoh session (measured 13-22)."""
BASE_FDS = 64
"""Descriptors of one process before its connections (measured ~21-30)."""
FDS_PER_CONNECTION = 2
LISTEN_PORT_WINDOW = 10000
"""Listen ports of a mesh are drawn from this many ports below the ephemeral range (orchestrator.launch.router)."""


MAX_STEPS = 10_000_000
"""Steps of one run: 1.7 h of wall time at the paper's measured 1,648 steps/s (``bench``), 2.8 h of
simulated time at h = 1 ms."""
MAX_AGENT_STEPS = 100_000_000
"""Agents × steps of one run (e.g. 100 agents for 10^6 steps)."""
RECORDING_BYTES_PER_AGENT_STEP = 200
"""Bytes of the MCAP recording per agent and step (measured 114: the paper, 4 agents x 2000 steps,
run.mcap 913,656 B), with a margin."""
CSV_BYTES_PER_AGENT_STEP = 400
"""Bytes of ``trajectories.csv`` per agent and step (measured 341 in the same run: 2,728,395 B)."""
FORCE_HELP = (
    "run even when the guards refuse (memory, file descriptors, threads, ports; more than "
    f"{MAX_STEPS:,} steps or {MAX_AGENT_STEPS:,} agents x steps; outputs larger than the free disk)"
)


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
        need = self.agents * AGENT_PSS + (SHARED_LIBRARIES if self.agents else 0) + (VIEW_RSS if self.view else 0)
        need += ORCHESTRATOR_RSS + self.run_agents * ORCHESTRATOR_RSS_PER_AGENT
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
            f"{launch.agents} agent processes need about {_gib(mem)} of memory ({AGENT_PSS // MIB} MiB "
            f"each, plus their shared libraries, the router, the recorder and this process) but "
            f"{_gib(machine.mem_available)} is available "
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


@dataclass(frozen=True)
class Work:
    """The work a run is asked for: ``agents`` (leader included) for ``steps`` steps of ``h`` seconds,
    and the outputs it writes (the recording, ``trajectories.csv``) with their folders."""

    agents: int
    h: float
    duration: float
    recording: Path | None = None
    table: Path | None = None  # the folder of trajectories.csv

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.h))

    @property
    def agent_steps(self) -> int:
        return self.agents * self.steps

    def outputs(self) -> dict[Path, int]:
        """The bytes expected in each output folder."""
        out: dict[Path, int] = {}
        for folder, per in (
            (self.recording.parent if self.recording else None, RECORDING_BYTES_PER_AGENT_STEP),
            (self.table, CSV_BYTES_PER_AGENT_STEP),
        ):
            if folder is not None:
                out[folder] = out.get(folder, 0) + self.agent_steps * per
        return out


def free_disk(folder: Path) -> tuple[int, int] | None:
    """(device, free bytes) of the file system ``folder`` is (or will be made) on; None if unknown."""
    path = folder.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    try:
        usage = shutil.disk_usage(path)
        # a pseudo file system (/proc) has no size: not a disk (the output checks judge such a folder)
        return (os.stat(path).st_dev, usage.free) if usage.total > 0 else None
    except OSError:
        return None


def work_problems(work: Work, disk: dict[int, int] | None = None) -> list[str]:
    """Every bound the work would exceed, one sentence each naming the flags and the limit.

    ``disk`` is the free bytes per device of the output folders (default: measured now)."""
    run = f"--h {work.h:g} --duration {work.duration:g}"
    out = []
    if work.steps > MAX_STEPS:
        out.append(f"{run}: {work.steps:,} steps, more than the {MAX_STEPS:,} a run may have")
    elif work.agent_steps > MAX_AGENT_STEPS:
        out.append(
            f"{run} with {work.agents} agents: {work.agent_steps:,} agents x steps, more than the "
            f"{MAX_AGENT_STEPS:,} a run may have"
        )
    need: dict[int, int] = {}
    where: dict[int, list[Path]] = {}
    free = dict(disk) if disk is not None else {}
    for folder, size in work.outputs().items():
        found = free_disk(folder)
        if found is None:
            continue
        dev, avail = found
        free.setdefault(dev, avail)
        need[dev] = need.get(dev, 0) + size
        where.setdefault(dev, []).append(folder)
    for dev, size in need.items():
        if size > free[dev]:
            folders = ", ".join(str(f) for f in where[dev])
            out.append(
                f"{run} with {work.agents} agents: the outputs need about {size_text(size)} but {folders} has "
                f"{size_text(free[dev])} free"
            )
    return out


def check_work(work: Work, force: bool = False, disk: dict[int, int] | None = None) -> list[str]:
    """Raise :class:`GuardError` on the first bound the work exceeds unless ``force``; return what
    ``--force`` overrode."""
    found = work_problems(work, disk)
    if found and not force:
        raise GuardError(f"{found[0]}; ask for less work, or --force to run anyway")
    return found


def warn_forced(found: list[str]) -> None:
    """Say on stderr what ``--force`` overrode."""
    for problem in found:
        print(f"warning: --force: {problem}", file=sys.stderr)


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
