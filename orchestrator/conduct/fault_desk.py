"""The conductor's side of robots that fail and join (:mod:`swarm.scenario.faults`), in both clocks.

Lockstep (:meth:`FaultDesk.apply`), while held at a step where a fault begins or ends
(:attr:`swarm.network.rewiring.Held.faults`), before the graph without (or with) the agent is announced:

- ``crash``: SIGKILL of the agent's process (its state at that step came with its REACHED status);
  with an end, a new process is started at once for that end (``--start-step``, ``--initial``), so
  that it is READY long before it is needed; its liveliness loss and exit are not faults;
- ``freeze``: ``FaultCommand(freeze)`` on ``ctl/fault``; at the end ``FaultCommand(recover)``;
- ``isolate``: nothing but the graph (it keeps computing alone);
- the end of a crash or a join: wait until the agent's (new) process is READY.

Realtime (nobody waits): the commands go out 250 ms of wall time ahead of their step
(:meth:`FaultDesk.announce`, before the conductor decides the hold there), each naming its step, and
the agent applies it at that step: ``freeze`` (with its end, if known), ``recover`` at the end of a
freeze, and ``recover`` to the new process of a crash or a join, which holds still until then. The
SIGKILL, the restart and the records happen when the wall clock reaches the step
(:meth:`FaultDesk.act`). A crashed robot restarts from the last plant outputs it reported (a
REACHED after each telemetry batch, so up to 100 steps before the crash: the event names the
step). A new process learns the run's wall epoch from the grant, published again once it is READY.
If it is not READY when its commands go out, it stays out (:meth:`swarm.network.rewiring.Planner.keep_out`) and comes
back from the first step that can still be announced once it is (:meth:`FaultDesk.returns`); the
``back`` event and ``metrics.json`` give that step, a ``late`` event the planned one.

Each is recorded as an ``out`` or ``back`` Event of the orchestrator naming the agent. An agent whose process dies
without a plan is taken out when the scenario says ``run.on_agent_loss = "continue"``:
``FaultCommand(lost)`` at once (a neighbour blocked on its samples wakes and leaves it out from the
first step it sent nothing for), and out of the graph from the next hold (lockstep) or from a step
about 250 ms of wall time ahead (realtime, :meth:`FaultDesk.before_hold` called as for a request).
A new process of a crash is told the impairments in force when it comes back (changes made live).
Live requests (``python -m orchestrator fault``,
``ctl/fault-request``) are applied as a fault that begins at the next window boundary (lockstep),
or at a step about 250 ms of wall time ahead (realtime: their commands must be in time).
"""

from __future__ import annotations

import queue
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import zenoh

from swarm.network import rewiring
from swarm.network.impairments import NetworkChange
from swarm.proto import swarm_pb2 as pb
from swarm.scenario import faults
from swarm.scenario.faults import LOST, Fault, FaultError, FaultEvent, LossPolicy
from swarm.scenario.model import Scenario
from swarm.wire import codec as wire
from swarm.wire import keys


class AgentProcesses(Protocol):
    """What starts and kills the agents' processes (``up``'s :class:`SwarmRun`)."""

    def launch_agent(self, agent_id: int, start_step: int = 0, initial: Sequence[float] | None = None) -> None: ...

    def kill_agent(self, agent_id: int) -> None: ...


class AgentView(Protocol):
    """What the conductor knows of one agent (``conductor.AgentState``)."""

    ready: bool
    alive: bool
    reached: int
    x: tuple[float, ...]


class ConductorView(Protocol):
    """What the desk uses of the :class:`orchestrator.conduct.conductor.Conductor` it works for."""

    session: zenoh.Session
    run: str
    scenario: Scenario
    n_agents: int
    progress_step: int
    live_changes: list[NetworkChange]

    @property
    def planner(self) -> rewiring.Planner: ...

    @property
    def agents(self) -> Mapping[int, AgentView]: ...

    def put(self, what: str, msg: object) -> None: ...

    def regrant(self) -> None: ...

    def announce_network(self, step: int, live: bool = False) -> None: ...

    def event(self, kind: str, step: int, text: str, agents: Sequence[int] = ()) -> None: ...

    def reset_agent(self, agent: int) -> None: ...

    def wait_for(self, what: str, done: Callable[[], bool], timeout: float | None = None) -> None: ...


class FaultDesk:
    """The faults of one conducted run."""

    def __init__(self, conductor: ConductorView) -> None:
        self.c = conductor
        self.processes: AgentProcesses | None = None  # None: the agents are not ours (up --join)
        self.absent: set[int] = set()  # agents without a process now (crashed, lost)
        self.lost: dict[int, int | None] = {}  # agent lost without a plan -> the hold it was taken out at
        self._held_x: dict[int, tuple[float, ...]] = {}  # a crashed agent's state (its restart's initial)
        self._held_at: dict[int, int] = {}  # ... and the step it is from
        self._starting: set[int] = set()  # agents with a new process not READY yet (realtime: no grant yet)
        self._late: dict[int, int] = {}  # realtime: agent kept out past its return -> the planned step
        self._requests: queue.SimpleQueue[pb.FaultCommand] = queue.SimpleQueue()
        self.events: list[dict[str, Any]] = []  # what was applied, for metrics.json
        self._sub = conductor.session.declare_subscriber(keys.ctl(conductor.run, "fault-request"), self._on_request)

    def _on_request(self, sample: zenoh.Sample) -> None:
        msg = wire.decode(pb.FaultCommand, sample.payload.to_bytes())
        if msg is not None:
            self._requests.put(msg)

    # --- who is there ---------------------------------------------------------------------------

    def computing(self, k: int) -> set[int]:
        """The agents that compute step ``k`` (not out, or isolated)."""
        planned = self.c.planner.faults
        out = {i: f for i in range(self.c.n_agents) if (f := faults.fault_of(planned, i, k)) is not None}
        return {i for i in range(self.c.n_agents) if i not in self.absent and (i not in out or out[i].stepping)}

    def present(self) -> set[int]:
        """The agents whose process runs (they answer topology announcements)."""
        return set(range(self.c.n_agents)) - self.absent

    def tolerates_loss(self, agent: int) -> bool:
        """Whether the loss of ``agent``'s process is no fault: planned (it is out, and no new process
        of it is on its way back), or the run goes on without it."""
        planned = agent in self.absent and agent not in self._starting
        return planned or self.c.scenario.on_agent_loss == LossPolicy.CONTINUE

    # --- unplanned loss ---------------------------------------------------------------------------

    def lose(self, agent: int) -> None:
        """``agent``'s process is gone without a plan (on_agent_loss = "continue")."""
        if agent in self.absent and agent not in self._starting:
            return  # out by plan
        self._starting.discard(agent)  # a new process that died on its way back: it does not come back
        self.absent.add(agent)
        self.lost[agent] = None
        step = self.c.progress_step
        self._tell(LOST, agent, step)
        self._record(
            "out",
            step,
            agent,
            LOST,
            f"agent {agent} lost (its liveliness token is gone): the run goes on "
            'without it (run.on_agent_loss = "continue"); out of the graph from the next hold',
        )

    # --- at a hold --------------------------------------------------------------------------------

    def before_hold(self, k: int) -> None:
        """Before the planner decides the hold at ``k`` (lockstep: held there; realtime: ``k`` is as
        far ahead as a fault's commands): the agents lost since and the live requests become
        faults from ``k``."""
        for agent, taken in self.lost.items():
            if taken is None:
                self.lost[agent] = k
                try:
                    self.c.planner.add_fault(Fault(agent, LOST, k), k)
                except FaultError:  # out already (e.g. frozen): it stays out, now for good
                    self.c.planner.end_fault(agent, k)
                    self.c.planner.add_fault(Fault(agent, LOST, k), k)
        self.requests(k)

    def requests(self, k: int) -> None:
        """The live requests so far become faults from ``k`` (which no hold decided yet precedes)."""
        while True:
            try:
                req = self._requests.get_nowait()
            except queue.Empty:
                return
            self._request(req, k)

    def _request(self, req: pb.FaultCommand, k: int) -> None:
        agent, kind, h = int(req.agent), req.kind, self.c.scenario.h
        try:
            if not 0 <= agent < self.c.n_agents:
                raise FaultError(f"agent {agent}: no such agent (0..{self.c.n_agents - 1})")
            if k >= self.c.planner.n_steps:
                raise FaultError(f"agent {agent}: the run ends before step {k}, the first it could be applied at")
            if kind == "recover":
                ended = self.c.planner.end_fault(agent, k)
                if ended is None or ended.kind == LOST:
                    raise FaultError(f"agent {agent}: not out (by a fault that can end) at step {k}")
                if ended.kind == "crash":
                    self._restart(agent, k)
                return
            if kind not in faults.KINDS:
                raise FaultError(f"kind {kind!r}: must be one of {', '.join(faults.KINDS)}")
            end = round(req.until / h) if req.until > 0 else None
            if end is not None and end <= k:
                raise FaultError(f"--until {req.until:g}: t = {req.until:g} s has passed (applied at t = {k * h:g} s)")
            if kind == "crash" and self.processes is None:
                raise FaultError(f"agent {agent}: cannot crash an agent this orchestrator did not start (up --join)")
            if end is not None and end >= self.c.planner.n_steps:
                end = None  # back after the end: out to the end
            self.c.planner.add_fault(Fault(agent, kind, k, end), k)
        except (FaultError, ValueError) as exc:
            self.c.event("rejected", k, f"fault request refused: {exc}")

    def apply(self, events: Sequence[FaultEvent], k: int) -> None:
        """Lockstep: act on the faults that begin or end at ``k`` (every computing agent has REACHED ``k``)."""
        for ev in self._standing(events):
            if _restarts(ev):
                self._wait_back(ev.fault.agent)
                self._update_newcomer(ev, k)
            self._command(ev, k)
            self._act(ev, k)

    def next_change(self, after: int) -> int | None:
        """The first step after ``after`` at which a fault begins or ends, if any."""
        return min(
            (s for s in faults.breakpoints(self.c.planner.faults, self.c.planner.n_steps) if s > after), default=None
        )

    def announce(self, k: int) -> None:
        """Realtime, ahead of ``k`` (before its hold is decided): tell the agents what they do at
        ``k`` (a new process of a crash or a join holds still until told its step); a new process
        that is not READY by now stays out past ``k``."""
        self._keep_unready_out(k)
        for ev in self._standing(faults.events_at(self.c.planner.faults, k)):
            self._command(ev, k)
            if _restarts(ev):
                self._tell("recover", ev.fault.agent, k)
                self._update_newcomer(ev, k)

    def act(self, events: Sequence[FaultEvent], k: int) -> None:
        """Realtime, the wall clock at ``k``: kill, restart and record what :meth:`announce` decided."""
        for ev in self._standing(events):
            self._act(ev, k)

    def _standing(self, events: Sequence[FaultEvent]) -> list[FaultEvent]:
        """The events but the ends of faults cut short by the loss of the agent (it does not come back)."""
        return [ev for ev in events if ev.begin or ev.fault.agent not in self.lost]

    def _command(self, ev: FaultEvent, k: int) -> None:
        f = ev.fault
        if f.kind == "freeze":
            self._tell("freeze" if ev.begin else "recover", f.agent, k, (f.end or 0) if ev.begin else 0)

    def _act(self, ev: FaultEvent, k: int) -> None:
        f, i = ev.fault, ev.fault.agent
        note = ""
        if ev.begin and f.kind == "crash":
            note = self._crash(f)
        elif _restarts(ev):
            self.absent.discard(i)
            self._starting.discard(i)
            planned = self._late.pop(i, None)
            note = f" (planned for step {planned}: its process was not ready then)" if planned is not None else ""
        if f.kind != LOST:
            text = f"agent {i} out ({f.kind}) from step {k}" if ev.begin else f"agent {i} in again from step {k}"
            self._record(ev.kind, k, i, f.kind, f"{text}: {f.describe(self.c.scenario.h)}{note}")

    def _crash(self, f: Fault) -> str:
        """SIGKILL of ``f.agent``, restarted at once if ``f`` ends; what the event says of its state."""
        assert self.processes is not None, "up refuses crashes of agents it did not start"
        i, st = f.agent, self.c.agents[f.agent]
        if st.x:  # the plant outputs it reported last (lockstep: at this very step)
            self._held_x[i], self._held_at[i] = st.x, st.reached
        self.absent.add(i)
        self.processes.kill_agent(i)
        back = f.end if f.end is not None else self._late.get(i)  # kept out already: it restarts all the same
        if back is None:
            return ""
        self._restart(i, back)
        since = self._held_at.get(i)
        return f" (restarts from its state at step {since})" if since is not None else " (restarts from the start)"

    def _restart(self, agent: int, step: int) -> None:
        """A new process for crashed ``agent``, starting at ``step`` from its held state."""
        assert self.processes is not None
        self.c.reset_agent(agent)
        self._starting.add(agent)
        self.processes.launch_agent(agent, step, self._held_x.get(agent))

    def _update_newcomer(self, ev: FaultEvent, k: int) -> None:
        """A new process after a crash knows the scenario's impairments only: announce every link's
        as in force now (the changes made live), from ``k``; for the others nothing changes."""
        if ev.fault.kind == "crash" and self.c.live_changes:
            self.c.announce_network(k)

    def _ready(self, agent: int) -> bool:
        return self.c.agents[agent].ready and self.c.agents[agent].alive

    def _wait_back(self, agent: int) -> None:
        """Wait until the (new) process of ``agent`` is READY."""
        self.c.wait_for(f"agent {agent} to be ready to join", lambda: self._ready(agent), timeout=60.0)

    # --- realtime: new processes that come in when they can ------------------------------------------

    def _keep_unready_out(self, k: int) -> None:
        """A crashed or joining agent whose process is not READY stays out past ``k`` (it comes
        back once it is, :meth:`returns`)."""
        for ev in faults.events_at(self.c.planner.faults, k):
            i = ev.fault.agent
            if _restarts(ev) and i not in self.lost and not self._can_come_back(ev.fault):
                self.c.planner.keep_out(i, k)
                self._late.setdefault(i, k)
                self.c.event(
                    "late",
                    k,
                    f"agent {i}: its process is not ready to come back at step {k}; it stays out until it is",
                    [i],
                )

    def returns(self, k: int) -> None:
        """Every new process READY now gets the run's grant; a kept-out one comes back at ``k``."""
        for i in sorted(self._starting):
            if self._ready(i):
                self._starting.discard(i)
                self.c.regrant()
        for i in self._late:
            out = faults.fault_of(self.c.planner.faults, i, k)
            if out is not None and out.end is None and self._can_come_back(out) and k < self.c.planner.n_steps:
                self.c.planner.end_fault(i, k)

    def _can_come_back(self, f: Fault) -> bool:
        """Whether the process that ends ``f`` (a join's, or the restart after the crash: not before
        the kill) is READY and has the grant."""
        i = f.agent
        return (f.kind == faults.JOIN or i in self.absent) and i not in self._starting and self._ready(i)

    # --- telling and recording ------------------------------------------------------------------------

    def _tell(self, kind: str, agent: int, step: int, until: int = 0) -> None:
        self.c.put(
            "fault",
            pb.FaultCommand(
                sender=keys.ORCHESTRATOR_ID,
                step=step,
                time=step * self.c.scenario.h,
                agent=agent,
                kind=kind,
                until_step=until,
            ),
        )

    def _record(self, event: str, step: int, agent: int, kind: str, text: str) -> None:
        self.c.event(event, step, text, [agent])
        self.events.append({"event": event, "agent": agent, "kind": kind, "step": step, "t": step * self.c.scenario.h})

    def close(self) -> None:
        self._sub.undeclare()


def _restarts(ev: FaultEvent) -> bool:
    """Whether ``ev`` brings a new process in (the end of a crash or a join)."""
    return not ev.begin and ev.fault.kind in ("crash", faults.JOIN)
