"""The realtime clock: steps paced by the wall clock, nobody waits for anybody.

Each step the node drains what has arrived, publishes its state, uses the newest *released*
sample of every current neighbour (zero-order hold) and sleeps to the next deadline
``start_wall + (k + 1) h / rtf``; a step that ends after its deadline counts as a miss.

Impairments are applied in wall-clock time on top of the real transport latency: a sample that
arrives at wall time ``a`` is released to the controller at ``a + d(m) h`` seconds, ``d(m)`` being
the same seeded per-sample delay (in steps) as in lockstep, and dropped when the loss model says
so. A neighbour of whom nothing has been released yet is left out of that step's sum (and counted).
"""

from __future__ import annotations

import time
from collections import deque
from typing import TYPE_CHECKING

from agents.node import TELEMETRY_BATCH
from agents.priority import raise_priority
from swarm.control import Neighbour
from swarm.proto import swarm_pb2 as pb

if TYPE_CHECKING:
    from agents.node import AgentNode


class RealtimeLinks:
    """Wall-clock release of impaired samples, per sender."""

    def __init__(self, node: AgentNode) -> None:
        self.node = node
        self._pending: dict[int, deque[tuple[float, int, tuple[float, ...]]]] = {}
        self._current: dict[int, tuple[int, tuple[float, ...]]] = {}
        self.absent = 0  # neighbour-steps with nothing released yet

    def arrive(self, j: int, step: int, z: tuple[float, ...], now: float) -> None:
        buf = self.node.inbox.links[j]
        buf.stats.received += 1
        delivered, delay = buf.model.fate(step)
        if not delivered and step != buf.start:
            buf.stats.lost += 1
            return
        self._pending.setdefault(j, deque()).append((now + delay * self.node.h, step, z))

    def neighbours(self, k: int, row: list[tuple[int, float]], now: float) -> list[Neighbour]:
        inbox = self.node.inbox
        out = []
        for j, weight in row:
            queue_j = self._pending.get(j, deque())
            keep: deque[tuple[float, int, tuple[float, ...]]] = deque()
            for release, m, z in queue_j:
                if release <= now:
                    if j not in self._current or m > self._current[j][0]:
                        self._current[j] = (m, z)
                else:
                    keep.append((release, m, z))
            self._pending[j] = keep
            if j not in self._current:
                self.absent += 1
                continue
            m, z = self._current[j]
            stats = inbox.links[j].stats
            stats.steps += 1
            stats.age_sum += max(0, k - m)
            stats.age_max = max(stats.age_max, k - m)
            out.append(inbox.neighbour(j, weight, z))
        return out

    def forget(self, dropped: list[int]) -> None:
        for j in dropped:
            self._pending.pop(j, None)
            self._current.pop(j, None)


def run_realtime(node: AgentNode) -> None:
    """Pace the robot by the wall clock from the orchestrator's single grant."""
    n = node.scenario.n_steps
    period = node.h / node.scenario.rtf
    links = RealtimeLinks(node)
    node.announce_ready(lambda: node.grant > 0 and bool(node.start_wall))
    priority = raise_priority(node.rt_priority)
    node.event("priority", 0, f"realtime loop at {priority}", [node.id])
    start = node.start_wall
    delay = start - time.time()
    if delay > 0:
        time.sleep(delay)
    prof = node.profile
    prof.start()
    for k in range(n):
        node.k = k
        node.poll_ctl(block=False)
        before = set(node.inbox.links)
        node.apply_due_switches(k)
        links.forget(sorted(before - set(node.inbox.links)))
        prof.lap("control")
        node.publish_state(k)
        now = time.time()
        for j, sub in list(node.subs.items()):
            while (sample := sub.handler.try_recv()) is not None:
                prof.received += 1
                for m, z in node.accept(j, sample, None):
                    links.arrive(j, m, z, now)
        prof.lap("decode")
        nbrs = links.neighbours(k, node.row, now)
        prof.lap("other")
        rec = node.robot.step(k, nbrs)
        prof.lap("controller")
        prof.steps += 1
        node.telemetry.add(rec, node.sigma)
        if node.telemetry.count >= TELEMETRY_BATCH:
            node.flush_telemetry()
        prof.lap("telemetry")
        sleep = start + (k + 1) * period - time.time()
        if sleep > 0:
            time.sleep(sleep)
        else:
            node.misses += 1
        prof.lap("sleep")
    node.flush_telemetry()
    node.status(pb.AgentStatus.DONE, n, message=f"deadline misses: {node.misses}; absent: {links.absent}")
    node.finished = True
    while True:
        node.poll_ctl(block=True)
