"""The orchestrator's side of the control plane: what it hears, waits for and tells.

The conductor listens to the agents (statuses, telemetry, liveliness), waits for what the run
needs, and tells them the topology, grants, impairments and the stop; how time is granted, step
by step, is the clocks' (:mod:`orchestrator.conduct.clocks`: lockstep and realtime).

Faults: an agent whose liveliness token disappears before it is done, an ERROR status, a child
process that exits, or no progress for ``hang_timeout`` seconds all raise :class:`RunFault`
naming the agent(s); the caller stops the run. Robots that fail and join by plan (``[[faults]]``,
``python -m orchestrator fault``), and a lost one with ``run.on_agent_loss = "continue"``, are no
run faults: :mod:`orchestrator.conduct.fault_desk` takes them out and back (in both clocks), and the
conductor waits only for the agents that compute.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import zenoh

from orchestrator.conduct.fault_desk import FaultDesk
from swarm.network import rewiring
from swarm.network.impairments import NetworkChange, NetworkSpec
from swarm.proto import swarm_pb2 as pb
from swarm.scenario.faults import LossPolicy
from swarm.scenario.model import Clock, Scenario
from swarm.wire import codec as wire
from swarm.wire import keys

ORCH = keys.ORCHESTRATOR_ID


class RunFault(RuntimeError):
    """The run cannot go on; the message names the agent(s) at fault (also in ``agents``)."""

    def __init__(self, message: str, agents: Sequence[int] = ()) -> None:
        super().__init__(message)
        self.agents = tuple(agents)


def _named(agent: int, text: str) -> str:
    """``text`` prefixed with ``agent <id>: `` unless it names the agent already."""
    return text if text.startswith((f"agent {agent}:", f"agent {agent} (")) else f"agent {agent}: {text}"


@dataclass
class AgentState:
    ready: bool = False
    alive: bool = False
    was_alive: bool = False  # its liveliness token has been seen (a READY can arrive before it)
    computed: int = 0  # steps computed, from its telemetry
    wired_epoch: int = 0
    reached: int = 0
    done: bool = False
    error: str = ""
    scenario: str = ""  # the fingerprint the agent reported
    x: tuple[float, ...] = ()  # its plant outputs at its last REACHED step
    subscriptions: list[int] = field(default_factory=list)
    z: tuple[float, ...] = ()  # its consensus coordinates at `reached` (lockstep) or lately (realtime)


class Conductor:
    """Drives one run's agents over Zenoh."""

    def __init__(
        self,
        session: zenoh.Session,
        scenario: Scenario,
        run: str,
        check: Callable[[], None] | None = None,
        hang_timeout: float = 5.0,
    ) -> None:
        self.session = session
        self.scenario = scenario
        self.run = run
        self.n_agents = len(scenario.agents)
        # Until an agent reports its z, the planner uses its initial one (realtime radio links).
        self.agents = {i: AgentState(z=z) for i, z in rewiring.initial_z(scenario).items()}
        self.check = check or (lambda: None)
        self.hang_timeout = hang_timeout
        self.progress_step = 0
        self.start_wall = 0.0  # realtime: the wall time of step 0
        self.malformed_status = 0
        # Impairments in force, with the changes requested live (ctl/impair) appended as they are applied.
        self.network: NetworkSpec = scenario.network
        self.lead = scenario.max_delay_steps()
        # Lockstep lookahead: the smallest delay any sample can have, over every impairment ever in
        # force (it never grows, so a receiver never skips a sample that a smaller one let arrive).
        self.lookahead = scenario.min_delay_steps()
        self.planner = rewiring.Planner(scenario, self.lead)
        self.live_changes: list[NetworkChange] = []
        self._requests: queue.SimpleQueue[pb.NetworkUpdate] = queue.SimpleQueue()
        self._changed = threading.Condition()
        block = zenoh.CongestionControl.BLOCK
        self._pubs = {
            what: session.declare_publisher(keys.ctl(run, what), congestion_control=block)
            for what in ("grant", "topology", "network", "stop", "fault")
        }
        self._pub_event = session.declare_publisher(keys.event(run, "orchestrator"), congestion_control=block)
        self._sent = 0
        self._unreached: list[int] = []  # followers the graph in force leaves unreached (Assumption 6)
        self._subs = [
            session.declare_subscriber(keys.status(run), self._on_status),
            session.declare_subscriber(keys.telemetry(run, "*"), self._on_telemetry),
            session.liveliness().declare_subscriber(keys.alive(run), self._on_alive, history=True),
            session.declare_subscriber(keys.ctl(run, "impair"), self._on_impair),
        ]
        self.faults = FaultDesk(self)

    # --- listening ------------------------------------------------------------------------------

    def _on_status(self, sample: zenoh.Sample) -> None:
        msg = wire.decode(pb.AgentStatus, sample.payload.to_bytes())
        agent = keys.agent_of(str(sample.key_expr))
        if msg is None or agent is None or agent not in self.agents or msg.sender != agent:
            self.malformed_status += 1
            return
        with self._changed:
            st = self.agents[agent]
            st.subscriptions = list(msg.subscriptions)
            if msg.kind == pb.AgentStatus.READY:
                st.ready = True
                st.scenario = msg.message.removeprefix("scenario ")
            elif msg.kind == pb.AgentStatus.WIRED:
                st.wired_epoch = max(st.wired_epoch, int(msg.epoch))
            elif msg.kind == pb.AgentStatus.REACHED:
                st.reached = max(st.reached, int(msg.step))
                st.z = tuple(msg.z)
                st.x = tuple(msg.x)
            elif msg.kind == pb.AgentStatus.DONE:
                st.done = True
                st.reached = max(st.reached, int(msg.step))
                st.z = tuple(msg.z)
            elif msg.kind == pb.AgentStatus.ERROR:
                st.error = msg.message or "unknown error"
            self._changed.notify_all()

    def _on_telemetry(self, sample: zenoh.Sample) -> None:
        """Every agent's telemetry batches tell how far it got (every 100 steps, or 0.5 s)."""
        msg = wire.decode(pb.Telemetry, sample.payload.to_bytes())
        agent = keys.agent_of(str(sample.key_expr))
        if msg is None or agent not in self.agents:
            return
        with self._changed:
            st = self.agents[agent]
            st.computed = max(st.computed, int(msg.first_step + msg.count))
            if self.scenario.clock == Clock.REALTIME and msg.z:
                st.z = tuple(msg.z)
            self.progress_step = min(
                (s.computed for i, s in self.agents.items() if i not in self.faults.absent), default=self.progress_step
            )
            self._changed.notify_all()

    def _on_impair(self, sample: zenoh.Sample) -> None:
        msg = wire.decode(pb.NetworkUpdate, sample.payload.to_bytes())
        if msg is not None:
            self._requests.put(msg)

    def apply_requests(self, step: int) -> bool:
        """Apply the impairment changes requested live so far, from ``step`` on; True if any."""
        applied = False
        while True:
            try:
                req = self._requests.get_nowait()
            except queue.Empty:
                return applied
            default = next((wire.link_params(lk) for lk in req.links if lk.is_default), None)
            links = {(int(lk.src), int(lk.dst)): wire.link_params(lk) for lk in req.links if not lk.is_default}
            change = NetworkChange(step, default, links)
            self.network = self.network.with_change(change)
            self.live_changes.append(change)
            self.lookahead = min(self.lookahead, self.network.min_delay_steps(self.scenario.h))
            self.announce_network(step, live=True)
            applied = True

    def _on_alive(self, sample: zenoh.Sample) -> None:
        agent = keys.agent_of(str(sample.key_expr))
        if agent is None or agent not in self.agents:
            return
        with self._changed:
            st = self.agents[agent]
            st.alive = sample.kind == zenoh.SampleKind.PUT
            st.was_alive = st.was_alive or st.alive
            self._changed.notify_all()

    # --- waiting --------------------------------------------------------------------------------

    def reset_agent(self, agent: int) -> None:
        """Forget what ``agent`` reported: a new process of it is starting."""
        with self._changed:
            self.agents[agent] = AgentState()

    def tolerates_loss(self, agent: int) -> bool:
        """Whether the end of ``agent``'s process is no fault of the run (see :class:`FaultDesk`)."""
        return self.faults.tolerates_loss(agent)

    def _gone(self) -> list[int]:
        return [
            i
            for i, st in self.agents.items()
            if st.was_alive and not st.alive and not st.done and i not in self.faults.absent
        ]

    def _faults(self) -> RunFault | None:
        errors = {i: _named(i, st.error) for i, st in self.agents.items() if st.error}
        if errors:
            return RunFault("; ".join(errors.values()), list(errors))
        gone = self._gone()
        if gone and self.scenario.on_agent_loss != LossPolicy.CONTINUE:
            return RunFault(
                ", ".join(f"agent {i} ({'leader' if i == 0 else 'follower'})" for i in gone)
                + " stopped responding (its liveliness token is gone)",
                gone,
            )
        return None

    def _progress(self) -> tuple[int, ...]:
        """What changes while anybody makes progress (a stall is no change for hang_timeout); an
        agent becoming ready is progress too (a paced start-up waits on it)."""
        return tuple(
            x for st in self.agents.values() for x in (st.ready, st.reached, st.computed, st.wired_epoch, st.done)
        )

    def raise_on_fault(self) -> None:
        self.check()
        with self._changed:
            fault = self._faults()
            gone = self._gone()
        if fault:
            raise fault
        for agent in gone:  # on_agent_loss = "continue"
            self.faults.lose(agent)

    def wait_for(self, what: str, done: Callable[[], bool], timeout: float | None = None) -> None:
        """Wait until ``done()``; raise RunFault on a fault, a dead child, or a stall."""
        limit = timeout if timeout is not None else self.hang_timeout
        last_progress = self._progress()
        stalled_since = time.monotonic()
        while True:
            self.raise_on_fault()
            with self._changed:
                if done():
                    return
                self._changed.wait(0.1)
            progress = self._progress()
            if progress != last_progress:
                last_progress, stalled_since = progress, time.monotonic()
            elif time.monotonic() - stalled_since > limit:
                raise RunFault(f"no progress for {limit:g} s while waiting for {what}: {self._laggards(what)}")

    def _laggards(self, what: str) -> str:
        states = ", ".join(
            f"agent {i}: {'ready' if st.ready else 'not ready'}, reached {st.reached}, "
            f"wired epoch {st.wired_epoch}{', alive' if st.alive else ', no liveliness'}"
            for i, st in self.agents.items()
        )
        return states

    def starting(self, launched: Iterable[int]) -> int:
        """How many of the ``launched`` agents have not announced READY (with their token) yet."""
        return sum(1 for i in launched if not (self.agents[i].ready and self.agents[i].alive))

    def wait_ready(self, timeout: float) -> None:
        self.wait_for(
            "every agent to be ready", lambda: all(st.ready and st.alive for st in self.agents.values()), timeout
        )
        mine = self.scenario.fingerprint()
        other = {i: st.scenario for i, st in self.agents.items() if st.scenario != mine}
        if other:
            raise RunFault(
                f"agents {sorted(other)} run a different scenario than this orchestrator "
                f"(fingerprints {other}, mine {mine}): start them with the same scenario file"
            )

    # --- telling --------------------------------------------------------------------------------

    def put(self, what: str, msg: object) -> None:
        """Publish a control message on ``ctl/<what>`` (see :meth:`_put`)."""
        self._put(what, msg)

    def _put(self, what: str, msg: object) -> None:
        """Publish a control message; its source info names this session (agents check it)."""
        pub = self._pubs[what]
        self._sent += 1
        pub.put(msg.SerializeToString(), source_info=zenoh.SourceInfo(pub.id, self._sent))  # type: ignore[attr-defined]

    def event(self, kind: str, step: int, text: str, agents: Sequence[int] = ()) -> None:
        msg = pb.Event(sender=ORCH, step=step, time=step * self.scenario.h, kind=kind, text=text, agents=list(agents))
        self._pub_event.put(msg.SerializeToString())

    def announce_topology(self, rewire: rewiring.Rewire, hold: int) -> None:
        graph = rewire.graph
        edges = [pb.Edge(dst=i, src=j, weight=w) for i, j, w in graph.edges()]
        self._put(
            "topology",
            pb.Topology(
                sender=ORCH,
                step=rewire.step,
                time=rewire.step * self.scenario.h,
                epoch=rewire.epoch,
                graph_index=rewire.sigma,
                graph_name=graph.name,
                hold_step=hold,
                edges=edges,
            ),
        )
        self.event(
            "switch",
            rewire.step,
            f"epoch {rewire.epoch}: graph {graph.name} (sigma={rewire.sigma}) "
            f"from step {rewire.step}, announced at step {hold}",
        )
        unreached, before = rewire.unreached(), self._unreached
        if unreached != before:
            text = (
                f"no spanning tree rooted at the leader from step {rewire.step} (Assumption 6): "
                f"followers {unreached} unreachable"
                if unreached
                else f"spanning tree rooted at the leader again from step {rewire.step} (Assumption 6)"
            )
            self.event("assumption-6", rewire.step, text, unreached)  # agents: the followers cut off (none: regained)
        self._unreached = unreached

    def announce_held(self, held: rewiring.Held, hold: int, wait: bool) -> None:
        """Announce what the planner decided at ``held.step``: its impairments, then its rewires
        (announced as held at ``hold``); ``wait`` (lockstep) for every agent to be wired."""
        self._impairments(held)
        if not wait:  # realtime: nobody is held; the agents wire at once and switch at the step
            for rewire in held.rewires:
                self.announce_topology(rewire, hold)
            return
        self.apply_requests(hold)
        for rewire in held.rewires:
            self._wire(rewire, hold)

    def _impairments(self, held: rewiring.Held) -> None:
        """Put the impairment changes decided at a hold in force and announce them (every link's)."""
        for change in held.changes:
            self.network = self.network.with_change(change)
        if held.network_update:
            self.announce_network(held.step)

    def present_z(self) -> dict[int, tuple[float, ...]]:
        """The consensus coordinates last reported by every agent that reported any."""
        with self._changed:
            return {i: st.z for i, st in self.agents.items() if st.z}

    def announce_network(self, step: int, live: bool = False) -> None:
        """Publish the impairment of every directed link in force from ``step``."""
        net = self.network
        for part in wire.network_updates(net, self.n_agents, step, self.scenario.h, ORCH):
            self._put("network", part)
        what = "live change" if live else "impairments"
        self.event("network", step, f"{what} from step {step}: default {net.params_at(0, 1, step).describe()}")

    def grant(self, until: int, start_wall: float = 0.0, lookahead: int = 0) -> None:
        self._put(
            "grant",
            pb.Grant(
                sender=ORCH, until_step=until, time=until * self.scenario.h, start_wall=start_wall, lookahead=lookahead
            ),
        )

    def stop(self, reason: str, error: bool) -> None:
        self._put(
            "stop",
            pb.Stop(
                sender=ORCH,
                step=self.progress_step,
                time=self.progress_step * self.scenario.h,
                reason=reason,
                error=error,
            ),
        )

    # --- wiring and the realtime grant (the clocks: orchestrator.conduct.clocks) ----------------------

    def _wire(self, rewire: rewiring.Rewire, hold: int) -> None:
        self.announce_topology(rewire, hold)
        self.wait_for(
            f"every agent to wire epoch {rewire.epoch}",
            lambda: all(self.agents[i].wired_epoch >= rewire.epoch for i in self.faults.present()),
        )

    def start(self) -> None:
        """Announce the impairments and the first graph (epoch 1) and wait until it is wired."""
        held = self.planner.start()
        self._impairments(held)
        self._wire(held.rewires[0], 0)

    def regrant(self) -> None:
        """Realtime: the grant of the whole run with its wall-clock start (again, for a new process)."""
        self.grant(self.planner.n_steps, start_wall=self.start_wall)

    def close(self) -> None:
        self.faults.close()
        for sub in self._subs:
            sub.undeclare()
        for pub in self._pubs.values():
            pub.undeclare()
        self._pub_event.undeclare()
