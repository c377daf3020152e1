"""The realtime clock: steps paced by the wall clock, nobody waits for anybody.

Each step the node drains what has arrived, publishes its state, uses the newest *released*
sample of every current neighbour (zero-order hold) and sleeps to the next deadline
``start_wall + (k + 1) h / rtf``; a step that ends after its deadline counts as a miss.

Impairments are applied in wall-clock time on top of the real transport latency: a sample that
arrives at wall time ``a`` is released to the controller at ``a + d(m) h`` seconds, ``d(m)`` being
the same seeded per-sample delay (in steps) as in lockstep, and dropped when the loss model says
so (:meth:`swarm.network.impairments.LinkBuffer.arrive`, the same buffer and statistics as lockstep). A
neighbour of whom nothing has been released yet is left out of that step's sum (and counted).

Faults: a frozen robot keeps the wall-clock schedule but computes and sends nothing from the step
its ``FaultCommand(freeze)`` names, and goes on at the step its ``recover`` names (a new plant
instance from the held state). A robot that starts late (``--start-step``: it joins, or restarts
after a crash) holds still the same way until told the step it comes in at (``recover``; later
than its start step when its process was not ready in time). After every telemetry batch the
robot reports its plant outputs (``REACHED``): a crashed robot restarts from the last ones.
"""

from __future__ import annotations

import time

from agents.clocks.priority import FairWhenBehind
from agents.node import CTL_POLL, AgentNode
from swarm.proto import swarm_pb2 as pb


def run_realtime(node: AgentNode) -> None:
    """Pace the robot by the wall clock from the orchestrator's grant."""
    n = node.scenario.n_steps
    period = node.h / node.scenario.rtf
    absent = 0  # neighbour-steps with nothing released yet
    if node.start_step:
        node.hold_from(node.start_step)  # a late robot holds still until told its first step
    node.announce_ready(lambda: node.grant > 0 and bool(node.start_wall))
    priority = FairWhenBehind(node.rt_priority)
    node.event("priority", node.start_step, f"realtime loop at {priority.said}", [node.id])
    start = node.start_wall
    _wait(node, start + node.start_step * period)
    prof = node.profile
    prof.start()
    still = bool(node.start_step)  # holding still at the previous step
    for k in range(node.start_step, n):
        node.begin(k)
        node.poll_ctl(block=False)
        node.apply_due_switches(k)
        prof.lap("control")
        if _holding(node, k):
            if not still:
                node.hold(k)
            still = True
            _wait(node, start + (k + 1) * period)
            prof.lap("sleep")
            continue
        still = False
        node.publish_state(k)
        now = time.time()
        node.drain(now)
        prof.lap("decode")
        nbrs, missing = node.released(k, now)
        absent += missing
        if node.compute(k, nbrs):  # a batch went out: its plant outputs for a restart
            node.status(pb.AgentStatus.REACHED, k + 1)
        sleep = start + (k + 1) * period - time.time()
        if sleep > 0:
            priority.on_time()
            time.sleep(sleep)
        else:
            node.missed_deadline()
            priority.behind(-sleep / period)
        prof.lap("sleep")
    dropped = f"; fell behind at SCHED_FIFO {priority.dropped} times" if priority.dropped else ""
    node.finish(f"deadline misses: {node.misses}; absent: {absent}{dropped}")


def _holding(node: AgentNode, k: int) -> bool:
    """Whether the robot holds still at step ``k`` (frozen, or a late start not told its step yet);
    at the step it is told, it goes on (:meth:`AgentNode.go_on`; later if the word came late)."""
    if not node.frozen_at(k):
        return False
    back = node.told_back()
    if back is None or k < back:
        return True
    node.go_on(k)
    return False


def _wait(node: AgentNode, when: float) -> None:
    """Sleep until wall time ``when``, handling control messages meanwhile if that is long."""
    while when - time.time() > CTL_POLL:
        node.poll_ctl(block=True)
    left = when - time.time()
    if left > 0:
        time.sleep(left)
