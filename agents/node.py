"""One robot as one process on Zenoh: the :class:`Robot` driven by the wire.

The node publishes its state ``swarm/<run>/state/<id>`` every step and subscribes **only** to
the state keys of its current neighbours (plus the control plane ``swarm/<run>/ctl/**``). The
orchestrator tells it the graph (``Topology``), the steps it may compute (``Grant``), impairment
changes (``NetworkUpdate``) and when to stop (``Stop``).

Lockstep step ``k``: publish ``x_k``; read every wired neighbour's samples up to ``k - L``
(blocking, in neighbour order; Zenoh keeps each publisher's order); let the link models pick what
arrives; compute and step. The data is the synchronisation: no barrier per step, only grants at
events. ``L`` is the grant's lookahead: every link delays every sample by at least ``L`` steps,
so no sample newer than ``k - L`` can have arrived by step ``k``, and a sender may put ``L + 1``
consecutive states into one message (see :class:`StateBatch`); the leader, which needs nobody,
batches up to ``LEADER_BATCH`` states. A batch is also closed at the first and the last step of
every granted window, so the first sample of a newly wired link (always delivered at once) is
never held back, and nothing is held at a hold.

Realtime step ``k``: drain what has arrived (never wait), publish, use the newest released
sample per link (zero-order hold), step, sleep to the next deadline; misses are counted.

The loops are :mod:`agents.clocks.lockstep` and :mod:`agents.clocks.realtime`; the process around them
(watchdog, SIGTERM, exit code) is :mod:`agents.serve`. This module is the I/O they share.

Faults (:mod:`swarm.scenario.faults`): a robot that starts late (``start_step``, ``initial``) skips the
wait for every peer; ``FaultCommand`` on ``ctl/fault`` freezes it from its step (the loop holds
still, :meth:`AgentNode.hold`, until told the step it goes on at, :meth:`AgentNode.go_on`), tells a
late realtime start the step it comes in at (``recover``), or tells it that a neighbour is lost
(:meth:`AgentNode._lost` wakes a receive blocked on it); out of the graph comes as a normal ``Topology``.

Robustness: every control message and state sample passes :mod:`agents.wire.admission` (decoded,
from the right sender and session, in sequence) before anything acts on it; a rejected one is
counted per key and reason, recorded as a ``rejected`` Event and dropped; a NaN state or an FMU
error ends the run with an ``ERROR`` status naming the agent;
a watchdog thread (:mod:`agents.serve`) ends the process if it cannot finish within a grace period
after a stop.
"""

from __future__ import annotations

import bisect
import contextlib
import queue
import threading
import time
from collections.abc import Callable, Sequence

import zenoh

from agents.profile import LoopProfile, TimedPlant
from agents.robot import AgentFault, Robot, open_plant
from agents.wire import admission
from agents.wire.admission import Admission
from agents.wire.inbox import Inbox
from agents.wire.state_batch import StateBatch
from agents.wire.state_intake import CLOSED, OVERFLOW, LinkIntake, StateIntake
from agents.wire.telemetry import TelemetryBuffer
from swarm.control import Neighbour
from swarm.proto import swarm_pb2 as pb
from swarm.scenario.model import Clock, Scenario
from swarm.security import acl
from swarm.security.credentials import zid_of
from swarm.wire import codec as wire
from swarm.wire import keys

LEADER_BATCH = 50  # lockstep: states per message of the leader (it waits for nobody)
CTL_POLL = 0.05  # s between control-plane checks while held
READY_REPEAT = 0.5  # s between READY announcements while waiting to be wired
SYNC_TIMEOUT = 5.0  # s for a new neighbour to answer its ping (_sync_with)


class Stopped(Exception):
    """The orchestrator ended the run."""

    def __init__(self, reason: str, error: bool) -> None:
        super().__init__(reason)
        self.error = error


class AgentNode:
    """The Zenoh I/O around one :class:`Robot`.

    The boundary with the loops (:mod:`agents.clocks`, :mod:`agents.serve`, held by
    ``tests/unit/test_agent_boundary.py``): a loop decides *when* (grants, deadlines, holds) and
    calls the node for everything else. It reads the node's configuration (``scenario``, ``id``,
    ``h``, ``start_step``, ``rt_priority``, ``profile``, ``stop_requested``) and what the control
    plane set (:attr:`grant`, :attr:`start_wall`, :meth:`frozen_at`, :meth:`told_back`), and acts
    through methods only: :meth:`begin` a step, :meth:`publish_state`, :meth:`receive` (lockstep) or
    :meth:`drain` and :meth:`released` (realtime), :meth:`compute`, :meth:`hold` / :meth:`go_on`,
    :meth:`missed_deadline`, :meth:`finish`. Every other attribute is the node's own.
    """

    def __init__(
        self,
        scenario: Scenario,
        agent_id: int,
        run: str,
        session: zenoh.Session,
        clock: Clock = Clock.LOCKSTEP,
        zid_of_role: Callable[[str], str] | None = None,
        start_step: int = 0,
        initial: Sequence[float] | None = None,
        mesh: bool = False,
        rt_priority: int = 0,
    ) -> None:
        self.scenario = scenario
        # A peer of a full mesh reaches others only over direct links (peers do not relay): it waits
        # to see every peer before READY. A client of the router needs nobody for that.
        self.mesh = mesh
        self.id = agent_id
        self.run = run
        self.session = session
        self.clock = clock
        self.h = scenario.h
        self.profile = LoopProfile()
        # A robot that starts late (it joins, or restarts after a crash) starts at start_step from initial.
        self.start_step = start_step
        self._robot = Robot(scenario, agent_id, self.open_plant(start_step, initial))
        self._out: tuple[int, int | None] | None = None  # frozen: (from step, back at step or None yet)
        self._lost_ids: set[int] = set()  # agents lost without a plan: nobody waits for their samples
        self._lookahead = 0  # L of the last grant (lockstep)
        self.rt_priority = rt_priority  # SCHED_FIFO priority of the realtime loop (agents.clocks.priority); 0 = none
        self._batch_size = 1  # states per StateSample
        self._batch = StateBatch()
        self._nz = len(self._robot.z)
        self._wired: list[int] = []  # sorted ids of the wired neighbours
        self._inbox = Inbox(scenario, agent_id)
        self._row: list[tuple[int, float]] = []
        self._sigma = 0
        self._pending: list[tuple[int, list[tuple[int, float]], int]] = []  # (step, row, sigma)
        self._grant = 0
        self._start_wall = 0.0
        self._k = 0  # the step being computed
        self._finished = False  # every step of the run computed
        self._subs: dict[int, zenoh.Subscriber] = {}
        self._handlers: dict[int, LinkIntake] = {}  # each current subscription's callback (see _lost)
        self._subs_lock = threading.Lock()  # undeclaring: the loop's thread and _lost's
        self._admission = Admission(run, zid_of_role or (lambda role: zid_of(role, run)), len(self._robot.z))
        self._intake = StateIntake(self._admission)  # every link's admitted samples, in arrival order
        self._misses = 0
        self._telemetry = TelemetryBuffer(agent_id, scenario.h)
        self._ctl: queue.SimpleQueue[object] = queue.SimpleQueue()
        self.stop_requested = threading.Event()
        block = zenoh.CongestionControl.BLOCK
        self._pub_state = session.declare_publisher(keys.state(run, agent_id), congestion_control=block, express=True)
        self._pub_tel = session.declare_publisher(keys.telemetry(run, agent_id), congestion_control=block)
        self._pub_status = session.declare_publisher(keys.status(run, agent_id), congestion_control=block)
        self._pub_event = session.declare_publisher(keys.event(run, agent_id), congestion_control=block)
        self._ctl_sub = session.declare_subscriber(keys.ctl(run, "**"), self._on_ctl)
        self._token = session.liveliness().declare_token(keys.alive(run, agent_id))
        self._ping = session.declare_queryable(keys.ping(run, agent_id), self._on_ping)
        self._source = self._pub_state.id  # carried in every state sample's source info

    @property
    def k(self) -> int:
        """The step being computed (set by :meth:`begin`)."""
        return self._k

    @property
    def grant(self) -> int:
        """The step the orchestrator's grants allow computing up to (excluded)."""
        return self._grant

    @property
    def start_wall(self) -> float:
        """The realtime clock's wall time of step 0, from the grant (0 before it)."""
        return self._start_wall

    @property
    def finished(self) -> bool:
        """Every step of the run computed (:meth:`finish`)."""
        return self._finished

    @property
    def misses(self) -> int:
        """Realtime deadlines missed so far (:meth:`missed_deadline`)."""
        return self._misses

    @property
    def malformed(self) -> int:
        """Messages rejected so far (every reason; per key and reason in the admission's ``rejected``)."""
        return self._admission.total

    # --- control plane --------------------------------------------------------------------------

    def open_plant(self, step: int, initial: Sequence[float] | None = None) -> TimedPlant:
        """A plant instance that starts at ``step`` from ``initial`` (default the scenario's)."""
        return TimedPlant(
            open_plant(self.scenario.agents[self.id], start_time=step * self.h, initial=initial), self.profile
        )

    def _on_ctl(self, sample: zenoh.Sample) -> None:
        if str(sample.key_expr) in (keys.ctl(self.run, kind) for kind in acl.REQUEST_KINDS):
            return  # a request for the orchestrator, which answers with ctl/network or ctl/fault
        msg = self._admission.control(sample)
        if msg is None:
            return
        if isinstance(msg, pb.Stop):
            self.stop_requested.set()
        if isinstance(msg, pb.FaultCommand) and msg.kind == "lost":
            self._lost(int(msg.agent))
        self._ctl.put(msg)

    def _lost(self, j: int) -> None:
        """Agent ``j`` is gone: wake a lockstep receive blocked on it (its link's ``CLOSED`` item is
        queued after the samples that did arrive)."""
        self._lost_ids.add(j)
        sub = self._subs.get(j)
        if sub is not None and self.clock == Clock.LOCKSTEP:
            threading.Thread(target=self._undeclare, args=(sub,), daemon=True, name=f"lost-{j}").start()

    def _undeclare(self, sub: zenoh.Subscriber) -> None:
        """Undeclare ``sub`` (a lost neighbour's may have been undeclared by :meth:`_lost` already);
        the loop only ever uses the subscription's callback (:attr:`handlers`), never ``sub`` itself."""
        with self._subs_lock, contextlib.suppress(zenoh.ZError):
            sub.undeclare()

    def _drop_lost(self, j: int, k: int) -> None:
        """Leave lost agent ``j`` out from step ``k`` on: it sent nothing this step needs."""
        last = self._inbox.links[j].last_pushed if j in self._inbox.links else -1
        self._row = [(i, w) for i, w in self._row if i != j]
        self._pending = [(s, [(i, w) for i, w in row if i != j], g) for s, row, g in self._pending]
        self._inbox.unwire([i for i in self._inbox.links if i != j])
        self._handlers.pop(j, None)
        sub = self._subs.pop(j, None)
        if sub is not None:
            self._undeclare(sub)
        self._wired = sorted(self._inbox.links)
        self.event(
            "unsubscribe", k, f"agent {j} is lost (its last sample here: step {last}); left out from step {k}", [j]
        )

    @staticmethod
    def _on_ping(query: zenoh.Query) -> None:
        query.reply(query.key_expr, b"")

    def _sync_with(self, j: int) -> None:
        """Make sure agent ``j`` knows our new subscription before anyone is told we are wired.

        Zenoh keeps the order of what one session sends over one path, so once ``j`` has answered
        a query sent after the subscription was declared, ``j`` has the declaration too and will
        not filter out its next samples (with a router as with a full mesh of peers).
        """
        deadline = time.monotonic() + SYNC_TIMEOUT
        while True:  # a query with nobody to answer it ends at once: ask again until the deadline
            for reply in self.session.get(keys.ping(self.run, j), timeout=SYNC_TIMEOUT):
                if reply.ok is not None:
                    return
            if j in self._lost_ids:  # it died, and the run goes on without it (on_agent_loss = "continue")
                return
            if time.monotonic() > deadline:
                break
            time.sleep(CTL_POLL)
        raise AgentFault(f"agent {self.id}: neighbour agent {j} does not answer (is it running?)")

    def _handle_ctl(self, msg: object) -> None:
        """Act on a control message that :meth:`_on_ctl` admitted."""
        if isinstance(msg, pb.Grant):
            self._grant = max(self._grant, int(msg.until_step))
            self._start_wall = msg.start_wall or self._start_wall
            if self.clock == Clock.LOCKSTEP:
                self._lookahead = int(msg.lookahead)
                self._batch_size = LEADER_BATCH if self.id == 0 else self._lookahead + 1
        elif isinstance(msg, pb.Topology):
            self._on_topology(msg)
        elif isinstance(msg, pb.NetworkUpdate):
            self._on_network(msg)
        elif isinstance(msg, pb.FaultCommand):
            self._on_fault(msg)
        elif isinstance(msg, pb.Stop):
            raise Stopped(msg.reason, msg.error)

    def poll_ctl(self, block: bool) -> None:
        """Handle queued control messages; with ``block``, wait for one (in short slices)."""
        try:
            msg = self._ctl.get(timeout=CTL_POLL) if block else self._ctl.get_nowait()
        except queue.Empty:
            return
        self._handle_ctl(msg)
        while True:
            try:
                msg = self._ctl.get_nowait()
            except queue.Empty:
                return
            self._handle_ctl(msg)

    def _on_topology(self, msg: pb.Topology) -> None:
        """Subscribe to the new neighbours now (held at ``hold_step``); switch at ``step``.

        Switches that are due at the hold step are applied first, exactly as the reference
        runner does (drop old neighbours, then wire the next graph's new ones).
        """
        hold = int(msg.hold_step)
        self.apply_due_switches(hold)
        row = sorted(
            (int(e.src), float(e.weight)) for e in msg.edges if e.dst == self.id and e.src not in self._lost_ids
        )
        added = self._inbox.wire([j for j, _ in row], start=hold)
        for j in added:
            key = keys.state(self.run, j)
            link = self._intake.link(j, acl.agent_role(j), key, hold if self.clock == Clock.LOCKSTEP else None)
            self._subs[j] = self.session.declare_subscriber(key, link.handler())
            self._handlers[j] = link
            self.event("subscribe", hold, f"epoch {msg.epoch}: subscribed to agent {j}", [j])
        self._wired = sorted(self._inbox.links)
        for j in added:
            self._sync_with(j)
        # In step order (a graph announced again for a step comes after the first announcement).
        at = bisect.bisect_right([s for s, _, _ in self._pending], int(msg.step))
        self._pending.insert(at, (int(msg.step), row, int(msg.graph_index)))
        self.status(pb.AgentStatus.WIRED, hold, epoch=int(msg.epoch))

    def frozen_at(self, k: int) -> bool:
        """Whether the robot is to hold still at step ``k`` (frozen, or a late start not begun)."""
        return self._out is not None and k >= self._out[0]

    def hold_from(self, step: int) -> None:
        """Hold still from ``step`` until told the step to go on at (a late realtime start)."""
        self._out = (step, None)

    def told_back(self) -> int | None:
        """The step a robot holding still was told it goes on at (None: not told yet, or not held)."""
        return None if self._out is None else self._out[1]

    def hold(self, k: int) -> None:
        """Frozen from step ``k``: what was computed so far goes out, and the event says so."""
        assert self._out is not None
        self.flush_telemetry()
        late = f" (told step {self._out[0]})" if self._out[0] != k else ""
        self._out = (k, self._out[1])  # held since k (later than told if the word came late)
        self.event("frozen", k, f"agent {self.id}: frozen at step {k}{late}, holding still", [self.id])

    def go_on(self, k: int) -> None:
        """Held still (frozen, or a late start waiting for its step) and back at ``k``: go on from
        the held state with a plant instance started at ``k`` (a late start's own if ``k`` is its start)."""
        assert self._out is not None
        since, told = self._out
        self._out = None
        if k != self.start_step:
            self._robot.resume(self.open_plant(k, self._robot.x))
        late = f" (told step {told})" if told is not None and told != k else ""
        held = f" from the state held since step {since}" if self.profile.steps else ""
        self.event(
            "resumed", k, f"agent {self.id}: {'goes on' if held else 'starts'} at step {k}{late}{held}", [self.id]
        )

    def _on_fault(self, msg: pb.FaultCommand) -> None:
        """A fault of this agent: freeze from ``step`` (back at ``until_step`` if known), or come
        back at ``step``. Out of the graph comes as a Topology; a crash is the orchestrator's kill."""
        if int(msg.agent) != self.id:
            return
        step = int(msg.step)
        if msg.kind == "freeze":
            self._out = (step, int(msg.until_step) or None)
        elif msg.kind == "recover" and self._out is not None:
            self._out = (self._out[0], step)

    def _on_network(self, msg: pb.NetworkUpdate) -> None:
        """Apply the links into this agent (a large update comes in parts: the one with ours counts)."""
        step, late_ok = int(msg.step), self.clock == Clock.REALTIME
        mine = [link for link in msg.links if link.dst == self.id and not link.is_default]
        if not mine:
            return
        applied = step
        for link in mine:
            applied = max(applied, self._inbox.apply_change(step, int(link.src), wire.link_params(link), late_ok))
        late = f" (arrived late: from step {applied} on)" if applied > step else ""
        self.event("network", step, f"impairments updated from step {step}{late}", [])

    def apply_due_switches(self, k: int) -> None:
        """Put in force every pending graph whose step has come: drop old neighbours' subscriptions."""
        while self._pending and self._pending[0][0] <= k:
            _, row, sigma = self._pending.pop(0)
            self._row, self._sigma = row, sigma
            for j in self._inbox.unwire([j for j, _ in row]):
                self._handlers.pop(j, None)
                self._undeclare(self._subs.pop(j))
                self.event("unsubscribe", k, f"unsubscribed from agent {j}", [j])
            self._wired = sorted(self._inbox.links)

    # --- publishing -----------------------------------------------------------------------------

    def status(self, kind: pb.AgentStatus.Kind, step: int, epoch: int = 0, message: str = "") -> None:
        z = self._robot.z if kind in (pb.AgentStatus.REACHED, pb.AgentStatus.DONE) else ()
        msg = pb.AgentStatus(
            sender=self.id,
            step=step,
            time=step * self.h,
            kind=kind,
            epoch=epoch,
            message=message,
            subscriptions=sorted(self._subs),
            z=z,
            x=self._robot.x if kind == pb.AgentStatus.REACHED else (),
        )
        self._pub_status.put(msg.SerializeToString())

    def event(self, kind: str, step: int, text: str, agents: Sequence[int]) -> None:
        msg = pb.Event(sender=self.id, step=step, time=step * self.h, kind=kind, text=text, agents=list(agents))
        self._pub_event.put(msg.SerializeToString())

    def publish_state(self, k: int, close: bool = True) -> None:
        """Add ``x_k`` to the state batch; send the batch when it is full or ``close`` says so."""
        r, batch, prof = self._robot, self._batch, self.profile
        batch.add(k, r.x, r.z)
        if close or batch.count >= self._batch_size:
            batch_first = batch.first
            data = batch.take(self.id, self.h).SerializeToString()
            prof.lap("encode")
            self._pub_state.put(data, source_info=zenoh.SourceInfo(self._source, batch_first))
            prof.published += 1
            prof.lap("publish")

    def compute(self, k: int, nbrs: list[Neighbour]) -> bool:
        """Step the robot at ``k`` with these neighbour states and batch its telemetry (both loops);
        whether a telemetry batch went out."""
        prof = self.profile
        prof.lap("other")
        rec = self._robot.step(k, nbrs)
        prof.lap("controller")
        prof.steps += 1
        self._telemetry.add(rec, self._sigma)
        sent = self._telemetry.due
        if sent:
            self.flush_telemetry()
        prof.lap("telemetry")
        return sent

    def flush_telemetry(self) -> None:
        for key, reason, count in self._admission.changed():
            self.event(admission.REJECTED, self._k, admission.event_text(key, reason, count), [])
        if self._telemetry.count:
            links = [pb.LinkStat(src=j, **buf.stats.as_dict()) for j, buf in sorted(self._inbox.links.items())]
            msg = self._telemetry.take(links, self._misses, self.malformed, self.profile.message())
            self._pub_tel.put(msg.SerializeToString())

    # --- a step ---------------------------------------------------------------------------------

    def begin(self, k: int) -> None:
        """Step ``k`` is the one being computed (what events and faults name)."""
        self._k = k

    def missed_deadline(self) -> None:
        """The realtime loop finished a step after its deadline."""
        self._misses += 1

    def finish(self, message: str = "") -> None:
        """Every step is computed: the last telemetry and DONE go out; then wait for the
        orchestrator's stop (:class:`Stopped`), so nothing is torn down while others still read us."""
        self.flush_telemetry()
        self.status(pb.AgentStatus.DONE, self.scenario.n_steps, message=message)
        self._finished = True
        while True:
            self.poll_ctl(block=True)

    # --- receiving ------------------------------------------------------------------------------

    def neighbours(self, k: int) -> list[Neighbour]:
        """Lockstep: the states of step ``k``'s neighbours, as their links deliver them (after :meth:`receive`)."""
        return self._inbox.neighbours(k, self._row)

    def receive(self, k: int) -> None:
        """Lockstep: block until every wired neighbour's samples up to ``k - L`` (and at least its
        link's first sample) are in the inbox, taking every link's samples in the order they come
        (so a link we do not wait for cannot back up, see :mod:`agents.wire.state_intake`)."""
        need = k - self._lookahead
        links, prof = self._inbox.links, self.profile
        for j in list(self._wired):
            buf = links[j]
            target = need if need > buf.start else buf.start
            while buf.last_pushed < target:
                if self._handlers[j].closed:  # its subscription is gone: agent j is lost (_lost)
                    if j not in self._lost_ids:
                        raise AgentFault(f"agent {self.id}: the subscription to agent {j} closed")
                    self._drop_lost(j, k)
                    break
                got = self._take_states(block=True)
                prof.lap("wait_neighbours")
                if got is not None:
                    src, rows = got
                    into = links[src]
                    for m, z in rows:
                        into.push(m, z)

    def drain(self, now: float) -> None:
        """Realtime: take every sample that has arrived (never wait), stamped ``now``."""
        while self._intake.queue.qsize():
            got = self._take_states(block=False)
            if got is not None:
                src, rows = got
                for m, z in rows:
                    self._inbox.arrive(src, m, z, now)

    def released(self, k: int, now: float) -> tuple[list[Neighbour], int]:
        """Realtime: the newest sample per link released by ``now`` (zero-order hold), and how many
        neighbours had none released yet."""
        return self._inbox.released(k, self._row, now)

    def _take_states(self, block: bool) -> tuple[int, list[tuple[int, tuple[float, ...]]]] | None:
        """The next admitted sample of a current link, as ``(sender, [(step, z), ...])``; with
        ``block``, wait for the next item of any link. None if there was none, or it was not a
        sample of a current link (a link closed, or one undeclared already). A sender that ran
        too far ahead is a fault naming its key (see :mod:`agents.wire.state_intake`)."""
        item = self._intake.take(block)
        if item is None:
            return None
        link, rows = item
        self.profile.received += 1
        if self._handlers.get(link.src) is not link:
            return None
        if rows == OVERFLOW:
            raise AgentFault(
                f"agent {self.id}: {link.role} ran more than {link.queued - link.taken} states ahead on {link.key} "
                f"at step {self._k} (a flood on its key?); its later samples were dropped"
            )
        if rows == CLOSED or isinstance(rows, str):
            return None
        return link.src, rows

    # --- loops ----------------------------------------------------------------------------------

    def _wait_for_peers(self, timeout: float = 60.0) -> None:
        """Wait until every agent's liveliness token is visible from here: with a full mesh of
        peers this means the direct link to each has been made (peers do not relay)."""
        n = len(self.scenario.agents)
        deadline = time.monotonic() + timeout
        while True:
            seen = {
                keys.agent_of(str(r.ok.key_expr))
                for r in self.session.liveliness().get(keys.alive(self.run))
                if r.ok is not None
            }
            if len(seen & set(range(n))) == n:
                return
            if time.monotonic() > deadline:
                missing = sorted(set(range(n)) - seen)
                raise AgentFault(f"agent {self.id}: agents {missing} not reachable after {timeout:g} s")
            time.sleep(0.05)

    def announce_ready(self, started: Callable[[], bool]) -> None:
        """Publish READY with the scenario's fingerprint until wired, again every 0.5 s (for an
        orchestrator that joins agents already running), and wait until ``started()``."""
        # A late robot finds its neighbours when wired (_sync_with); so does every client of the
        # router (the router relays): with 100 clients, each asking every 50 ms for every token
        # was ~200k replies/s through the router during start-up.
        if self.mesh and not self.start_step:
            self._wait_for_peers()
        last = -1.0
        while not started():
            if not self._pending and not self._row and time.monotonic() - last > READY_REPEAT:
                self.status(pb.AgentStatus.READY, 0, message=f"scenario {self.scenario.fingerprint()}")
                last = time.monotonic()
            self.poll_ctl(block=True)

    def close(self) -> None:
        for sub in self._subs.values():
            self._undeclare(sub)
        self._handlers.clear()
        self._subs.clear()
        self._ctl_sub.undeclare()
        self._ping.undeclare()
        self._token.undeclare()
        self._robot.close()
