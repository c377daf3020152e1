"""The realtime clock: steps paced by the wall clock, nobody waits for anybody.

Each step the node drains what has arrived, publishes its state, uses the newest *released*
sample of every current neighbour (zero-order hold) and sleeps to the next deadline
``start_wall + (k + 1) h / rtf``; a step that ends after its deadline counts as a miss.

Impairments are applied in wall-clock time on top of the real transport latency: a sample that
arrives at wall time ``a`` is released to the controller at ``a + d(m) h`` seconds, ``d(m)`` being
the same seeded per-sample delay (in steps) as in lockstep, and dropped when the loss model says
so (:meth:`swarm.impairments.LinkBuffer.arrive`, the same buffer and statistics as lockstep). A
neighbour of whom nothing has been released yet is left out of that step's sum (and counted).
"""

from __future__ import annotations

import time

from agents.node import AgentNode
from agents.priority import raise_priority
from swarm.proto import swarm_pb2 as pb


def run_realtime(node: AgentNode) -> None:
    """Pace the robot by the wall clock from the orchestrator's single grant."""
    n = node.scenario.n_steps
    period = node.h / node.scenario.rtf
    absent = 0  # neighbour-steps with nothing released yet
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
        node.apply_due_switches(k)
        prof.lap("control")
        node.publish_state(k)
        now = time.time()
        for j, handler in list(node.handlers.items()):
            while (sample := handler.try_recv()) is not None:
                prof.received += 1
                for m, z in node.accept(j, sample, None):
                    node.inbox.arrive(j, m, z, now)
        prof.lap("decode")
        nbrs, missing = node.inbox.released(k, node.row, now)
        absent += missing
        node.compute(k, nbrs)
        sleep = start + (k + 1) * period - time.time()
        if sleep > 0:
            time.sleep(sleep)
        else:
            node.misses += 1
        prof.lap("sleep")
    node.flush_telemetry()
    node.status(pb.AgentStatus.DONE, n, message=f"deadline misses: {node.misses}; absent: {absent}")
    node.finished = True
    while True:
        node.poll_ctl(block=True)
