"""One ``up``: the swarm run that starts a run's processes, conducts the run and closes it leaving nothing behind."""

from __future__ import annotations

import contextlib
import os
import secrets
import signal
import time
from collections.abc import Sequence
from pathlib import Path

import zenoh

from agents import session as session_mod
from agents.clocks import priority
from orchestrator.conduct import clocks
from orchestrator.conduct.conductor import Conductor, RunFault
from orchestrator.conduct.options import RunOptions
from orchestrator.conduct.progress import RunProgress
from orchestrator.launch import child_commands as children
from orchestrator.launch import scenario_choice, security
from orchestrator.launch.child_commands import zenoh_flags
from orchestrator.launch.impostors import IMPOSTOR, agents_named
from orchestrator.launch.processes import LAUNCH_WINDOW_PER_CORE, Child, Processes
from orchestrator.launch.router import RECORDING_FAILED, distinct_free_ports, free_port
from swarm import host
from swarm.scenario.model import Clock, Scenario
from swarm.security import acl
from swarm.wire import keys


def launch_window(requested: int | None, agents: int, mesh: bool) -> int:
    """How many agents may be starting (launched, not ready) at once: a mesh needs every peer up
    before any is ready, so it launches all; else ``requested`` (0 = all), default per core."""
    if mesh or requested == 0:
        return agents
    if requested is None:
        return LAUNCH_WINDOW_PER_CORE * host.cores()
    return requested


LEASE_MS_PER_PROCESS_PER_CORE = 100
"""The lease every process of a run announces grows with the processes sharing a core: a process
starved of CPU for a lease is dropped by the router (and its liveliness token with it). Measured on
2 loaded cores, `up --topology ring --agents 100`: with 1 s the router dropped agents' and the
orchestrator's links (start-up and run), with 5 s the run finished; 30 agents held 1 s."""


def lease_ms(processes: int) -> int:
    """The run's lease (ms): ``$SWARM_LEASE_MS`` if the user set it, else 1 s, or 0.1 s per process
    sharing a core of this machine when that is more (101 agents on 2 cores: ~5 s)."""
    if os.environ.get(session_mod.LEASE_ENV, "").strip():
        return session_mod.lease_from_env()
    per_core = processes / host.cores()
    return max(session_mod.DEFAULT_LEASE_MS, round(LEASE_MS_PER_PROCESS_PER_CORE * per_core))


# Zenoh runtime of the agent processes (environment; see shared notes): overridable for experiments.
AGENT_ENV = (
    {"ZENOH_RUNTIME": os.environ.get("SWARM_AGENT_ZENOH_RUNTIME", "")}
    if os.environ.get("SWARM_AGENT_ZENOH_RUNTIME")
    else {}
)


def _wait_for_line(child: Child, prefix: str, timeout: float) -> None:
    """Wait until ``child`` logs a line beginning with ``prefix``; a RunFault says why it did not
    (its exit status, or the time waited, and its last log lines, or that its log is empty)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if child.log.exists() and any(
            line.startswith(prefix) for line in child.log.read_text(errors="replace").splitlines()
        ):
            return
        if child.proc.poll() is not None:
            break
        time.sleep(0.02)
    raise RunFault(f"{child.name} did not start: {_why_not(child, timeout)}")


def _why_not(child: Child, timeout: float) -> str:
    code = child.proc.poll()
    if code is None:
        what = f"no ready line within {timeout:g} s"
    elif code < 0:
        what = f"it was killed by {signal.Signals(-code).name}"
    else:
        what = f"it exited with code {code}"
    tail = child.tail(3)[-500:]
    return f"{what}; its log: {tail}" if tail else f"{what}, before writing to its log"


class SwarmRun:
    """Everything one ``up`` owns; :meth:`close` leaves nothing behind."""

    def __init__(self, scenario: Scenario, options: RunOptions) -> None:
        self.scenario = scenario
        self.options = args = options
        self.quiet = False  # no lines for the person who started the run (the API's quiet=True)
        self.run_id = args.run or f"{scenario.name}-{secrets.token_hex(3)}"
        keys.check_run_id(self.run_id)
        self.out = Path(args.out or Path("runs") / self.run_id)
        # With --no-record an external recorder (e.g. a container) writes --record PATH.
        self.own_recorder = not args.no_record
        self.record: Path | None = (
            Path(args.record) if args.record else (self.out / "run.mcap" if self.own_recorder else None)
        )
        # Every process started here (agents, router, recorder, view) and this one announce one lease.
        self.lease_ms = lease_ms(len(scenario.agents) * (not args.join) + 3)
        self.procs = Processes(self.out / "logs", env={session_mod.LEASE_ENV: str(self.lease_ms)})
        self.session: zenoh.Session | None = None
        self.conductor: Conductor | None = None
        self.token: zenoh.LivelinessToken | None = None
        self.expected_exit: set[str] = set()
        self.clock = scenario.clock
        # The realtime loops' priority: the user's, else SCHED_FIFO only if the loops leave a core to spare.
        self.rt_priority = (
            args.rt_priority
            if args.rt_priority is not None
            else priority.auto_priority(len(scenario.agents), scenario.h / scenario.rtf)
        )
        self.recorder_in_router = False  # the run's own router records (see start)
        self._first_launch: float | None = None  # when the first agents were launched beside the router
        self._router_log_seen = 0  # bytes of the router's log already read
        self.cpu: dict[str, float] = {}  # CPU seconds per process during the run proper (conduct)
        # Made by secure(), once the guards and the output checks have passed (nothing is written before).
        self.security: security.RunSecurity

    def say(self, line: str) -> None:
        """A line for the person who started the run (none with ``quiet``)."""
        if not self.quiet:
            print(line, flush=True)

    def secure(self) -> None:
        """The run's credentials (fresh ones in OUT/secrets unless told otherwise) or --insecure."""
        o = self.options
        self.security = security.prepare(
            o.security, self.run_id, self.out, len(self.scenario.agents), mesh=o.mesh, external=o.external
        )

    # --- start-up -------------------------------------------------------------------------------

    def _check_children(self) -> None:
        if "router" in self.procs.children:
            self._check_router_log()
        for child in self.procs.exited():
            if child.name not in self.expected_exit:
                self.expected_exit.add(child.name)
                # The recorder's (or its host router's) last line says which file it cannot write and why.
                tail = child.tail(1 if child.name in ("recorder", "router") else 3)
                agent = child.name.removeprefix("agent").split(".")[0]
                if agent.isdigit() and self.conductor is not None and self.conductor.tolerates_loss(int(agent)):
                    self.conductor.faults.lose(int(agent))  # on_agent_loss = "continue": taken out (no-op if planned)
                    continue
                raise RunFault(
                    f"{child.name} exited with code {child.proc.returncode}: {tail}",
                    [int(agent)] if agent.isdigit() else [],
                )

    def _check_router_log(self) -> None:
        """Our router's log names a fault: its recorder cannot write, or a session impersonates a role."""
        log = self.procs.children["router"].log
        try:
            with log.open("rb") as f:
                f.seek(self._router_log_seen)
                new = f.read()
        except OSError:
            return
        self._router_log_seen += len(new)
        for line in new.decode(errors="replace").splitlines():
            if line.startswith(RECORDING_FAILED):
                raise RunFault(line.removeprefix(RECORDING_FAILED).strip())
            if line.startswith(IMPOSTOR):
                raise RunFault(line.removeprefix(IMPOSTOR).strip(), agents_named(line))

    def start(self) -> None:
        sc = self.scenario
        resolved = scenario_choice.write_resolved(sc, self.out / "scenario.toml")
        endpoint = self.options.connect
        mesh = self.options.mesh
        router: Child | None = None
        early: list[int] = []
        window = launch_window(self.options.launch_window, len(sc.agents), mesh)
        if mesh:
            # A full mesh of peers, gossip off: agent i dials every agent j < i, the recorder and the
            # orchestrator (explicit ports below the ephemeral range; see the Zenoh notes).
            ports = distinct_free_ports(len(sc.agents) + 2)
            scheme = self.security.scheme
            own_ep, record_ep = f"{scheme}/127.0.0.1:{ports[0]}", f"{scheme}/127.0.0.1:{ports[1]}"
            endpoint = own_ep
            agent_eps = [f"{scheme}/127.0.0.1:{p}" for p in ports[2:]]
            self.session = zenoh.open(self._config("peer", listen=[own_ep], gossip=False))
            recorder_net = zenoh_flags([own_ep], [record_ep], "peer")

            def agent_net(i: int) -> list[str]:
                return zenoh_flags([own_ep, record_ep, *agent_eps[:i]], [agent_eps[i]], "peer")
        else:
            if endpoint is None:
                endpoint = f"{self.security.scheme}/127.0.0.1:{free_port()}"
                # The recorder lives in the router's process: it sees every routed sample by local
                # delivery (no socket hop, one process fewer; measured with `bench`).
                in_router = self.own_recorder and self.options.recorder == "router"
                record = (
                    children.router_recording(str(self.record), str(resolved), self.security.metadata())
                    if in_router
                    else []
                )
                if record:
                    assert self.record is not None
                    self.record.parent.mkdir(parents=True, exist_ok=True)
                    self.recorder_in_router = True
                router = self.procs.start(
                    "router",
                    children.router(endpoint, self.run_id, *record, *self.security.flags()),
                    env=children.router_env(),
                )
            router_ep = endpoint

            def agent_net(i: int) -> list[str]:
                return zenoh_flags([router_ep])

            if router is not None and self._starts_early():
                # The first agents import (~0.5 s of CPU each) while the router starts: they wait for
                # it (connect/timeout_ms) and announce READY until wired, so none is missed.
                self._agent_net, self._resolved = agent_net, resolved
                early = self._launch_first(window)
            if router is not None:
                _wait_for_line(router, "ready", 15.0)
            self.session = zenoh.open(self._config("client", connect=[endpoint]))
            recorder_net = zenoh_flags([endpoint])

        self.endpoint = endpoint
        self._agent_net, self._resolved = agent_net, resolved
        creds = " ".join(self.security.flags())
        self.say(
            f"security: {self.security.describe()}" + (f"; credentials in {self.security.folder}" if creds else "")
        )
        # The roles that are not our children (containers, other hosts) end when this token is gone.
        self.token = self.session.liveliness().declare_token(keys.orchestrator_alive(self.run_id))
        self.say(
            f"zenoh {endpoint}: change impairments live with `python -m orchestrator impair --run "
            f"{self.run_id} --connect {endpoint}{' ' + creds if creds else ''} --delay 20ms ...`"
        )
        self.conductor = Conductor(
            self.session, sc, self.run_id, check=self._check_children, hang_timeout=self.options.hang_timeout
        )
        if not self.options.join:
            self.conductor.faults.processes = self
        if self.recorder_in_router:
            self._wait_recorder(15.0)
        elif self.record is not None and self.own_recorder:
            self.record.parent.mkdir(parents=True, exist_ok=True)
            self.procs.start(
                "recorder",
                children.recorder(
                    self.run_id,
                    recorder_net,
                    str(self.record),
                    str(resolved),
                    self.security.metadata(),
                    *self.security.flags(),
                ),
                env=children.router_env(),
            )
            self._wait_recorder(15.0)
        if self.options.view:
            self._start_live_view(endpoint, resolved, mesh)
        started = self._first_launch or time.monotonic()
        if not self.options.join:
            self._launch_paced(window, early)
        self.conductor.wait_ready(self.options.ready_timeout)
        self.say(f"{len(sc.agents)} agents ready in {time.monotonic() - started:.1f} s")

    def _starts_early(self) -> bool:
        """Whether the first agents may start beside the router: our own agents, and no live view
        (which must see the run from its first sample)."""
        return not self.options.join and not self.options.view

    def _launch_first(self, window: int) -> list[int]:
        """Launch the first ``window`` agents at once, before there is a conductor to pace them."""
        joins = self._join_steps()
        self._first_launch = time.monotonic()
        launched = [agent.id for agent in self.scenario.agents[:window]]
        for agent_id in launched:
            self.launch_agent(agent_id, joins.get(agent_id) or 0)
        return launched

    def _join_steps(self) -> dict[int, int | None]:
        return {f.agent: f.end for f in self.scenario.faults if f.kind == "join"}

    def _launch_paced(self, window: int, launched: list[int]) -> None:
        """Launch every agent not ``launched`` yet, at most ``window`` of them starting at once (the
        next when one is ready)."""
        assert self.conductor is not None
        conductor, launched = self.conductor, list(launched)
        joins = self._join_steps()
        for agent in self.scenario.agents:
            if agent.id in launched:
                continue
            conductor.wait_for(
                f"one of the agents starting to be ready ({window} start at once)",
                lambda: conductor.starting(launched) < window,
                self.options.ready_timeout,
            )
            self.launch_agent(agent.id, joins.get(agent.id) or 0)
            launched.append(agent.id)

    def launch_agent(self, agent_id: int, start_step: int = 0, initial: Sequence[float] | None = None) -> None:
        """Start the process of one robot; one that starts late (it joins, or restarts after a crash)
        begins at ``start_step`` from ``initial`` (default the scenario's initial state)."""
        agent = self.scenario.agents[agent_id]
        name = f"agent{agent_id}"
        restarts = sum(1 for n in self.procs.children if n.split(".")[0] == name)
        self.procs.start(
            name if not restarts else f"{name}.{restarts}",
            children.agent(
                agent.role,
                agent_id,
                self.run_id,
                str(self._resolved),
                self._agent_net(agent_id),
                self.clock,
                "--rt-priority",
                str(self.rt_priority),
                *children.late_start(start_step, initial),
                *self.security.flags(),
            ),
            env=AGENT_ENV,
        )

    def kill_agent(self, agent_id: int) -> None:
        """A crash: SIGKILL the running process of one robot (its exit is expected, not a fault)."""
        for name, child in list(self.procs.children.items()):
            if name.split(".")[0] == f"agent{agent_id}" and child.proc.poll() is None:
                self.expected_exit.add(name)
                self.procs.kill(name)

    def _config(
        self, mode: str, connect: Sequence[str] = (), listen: Sequence[str] = (), gossip: bool | None = None
    ) -> zenoh.Config:
        """The orchestrator's own session: its role's credential (if any) and fixed session id."""
        folder = str(self.security.folder) if self.security.folder else None
        return session_mod.for_role(
            acl.ORCHESTRATOR, self.run_id, folder, mode, connect, listen, gossip, lease_ms=self.lease_ms
        )[0]

    def _start_live_view(self, endpoint: str, scenario_file: Path, mesh: bool) -> None:
        """The live Rerun view: a process of its own, niced, fed by ring channels (never slows the swarm)."""
        if mesh:
            raise RunFault("--view needs the router network (peers of a mesh do not relay to the viewer)")
        if os.environ.get("DISPLAY"):
            sink = ["--spawn"]
        else:
            sink = ["--save", str(self.out / "live.rrd")]
            print(
                f"no display: the live view streams into {self.out / 'live.rrd'}; open it with "
                f"`rerun {self.out / 'live.rrd'}`",
                flush=True,
            )
        view = self.procs.start(
            "live-view", children.live_view(self.run_id, endpoint, str(scenario_file), *sink, *self.security.flags())
        )
        _wait_for_line(view, "ready", 30.0)

    def _wait_recorder(self, timeout: float) -> None:
        """Wait until the recorder's subscription to swarm/<run>/** reaches the router."""
        assert self.session is not None
        probe = self.session.declare_publisher(keys.event(self.run_id, "orchestrator-probe"))
        try:
            deadline = time.monotonic() + timeout
            while not probe.matching_status.matching:  # type: ignore[attr-defined]  # zenoh stub: bool, is MatchingStatus
                self._check_children()
                if time.monotonic() > deadline:
                    raise RunFault(f"the recorder did not subscribe within {timeout:g} s")
                time.sleep(0.01)
        finally:
            probe.undeclare()

    # --- the run --------------------------------------------------------------------------------

    def conduct(self, progress: RunProgress) -> float:
        assert self.conductor is not None
        cpu_before, own_before = self.procs.cpu_seconds(), time.process_time()
        started = time.perf_counter()
        if self.clock == Clock.REALTIME:
            clocks.run_realtime(self.conductor, progress.update)
        else:
            clocks.run_lockstep(self.conductor, progress.update)
        wall = time.perf_counter() - started
        cpu_after = self.procs.cpu_seconds()
        self.cpu = {name: round(cpu_after[name] - cpu_before.get(name, 0.0), 3) for name in sorted(cpu_after)}
        self.cpu["orchestrator"] = round(time.process_time() - own_before, 3)
        return wall

    def close(self, reason: str, error: bool) -> None:
        """Stop the agents, let the recorder finalize, stop the router; nothing is left behind."""
        agents = [n for n in self.procs.children if n.startswith("agent")]
        if self.conductor is not None:
            with contextlib.suppress(zenoh.ZError):
                self.conductor.stop(reason, error)
        self.expected_exit.update(self.procs.children)
        # Healthy agents exit on the Stop at once; after a fault some may be blocked on a dead peer.
        if not self.procs.wait(agents, 0.7 if error else 3.0):
            self.procs.terminate(agents, grace=0.5)
        for name in ("recorder", "live-view"):  # both end on the Stop; SIGTERM makes them finish their file
            if name in self.procs.children and not self.procs.wait([name], 1.5 if error else 5.0):
                self.procs.terminate([name], grace=5.0)
        if self.recorder_in_router:
            # The router finishes the recording on the Stop (SIGTERM makes it finish at once).
            router = self.procs.children["router"]
            with contextlib.suppress(RunFault):
                _wait_for_line(router, "recording finished", 1.5 if error else 5.0)
        if self.conductor is not None:
            self.conductor.close()
        if self.session is not None:
            self.session.close()
            self.session = None
        self.procs.terminate_all(grace=2.0)
