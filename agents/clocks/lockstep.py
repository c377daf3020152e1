"""The lockstep clock: an agent computes step ``k`` as soon as its links have the samples they promise.

Step ``k``: publish ``x_k``; read every wired neighbour's samples up to ``k - L`` (blocking, in
neighbour order; Zenoh keeps each publisher's order); let the link models pick what arrives;
compute and step. The data is the synchronisation: no barrier per step, only grants at events.
``L`` is the grant's lookahead (see :mod:`agents.node` for the batching it allows).

Faults (:mod:`swarm.scenario.faults`): a robot that starts late begins at ``node.start_step``; a frozen one
holds still from the step it is told until it is told to come back (:func:`hold_still`); a
neighbour lost without a plan wakes a receive blocked on it, and is left out from the first step
for which it sent nothing (:meth:`AgentNode.receive`).
"""

from __future__ import annotations

from agents.node import AgentNode
from swarm.proto import swarm_pb2 as pb


def run_lockstep(node: AgentNode) -> None:
    """Compute the steps the orchestrator grants, as soon as the neighbours' samples are in."""
    n = node.scenario.n_steps
    k = node.start_step
    node.announce_ready(lambda: node.grant > k)
    prof = node.profile
    prof.start()
    first = True  # the first step of a granted window
    while k < n:
        if k >= node.grant:
            while k >= node.grant and not node.frozen_at(k):
                node.poll_ctl(block=True)
            prof.lap("wait_grant")
            first = True
        node.poll_ctl(block=False)
        prof.lap("control")
        if node.frozen_at(k):
            k = hold_still(node, k)
            first = True
            continue
        step_once(node, k, close=first or k + 1 >= node.grant)
        first = False
        k += 1
        if k == node.grant:
            node.flush_telemetry()
            node.status(pb.AgentStatus.REACHED, k)
            prof.lap("telemetry")
    node.finish()


def hold_still(node: AgentNode, k: int) -> int:
    """Frozen from step ``k``: compute and send nothing until told the step to come back at, then
    go on from the held state with a new plant instance started then; that step."""
    node.hold(k)
    while (back := node.told_back()) is None:
        node.poll_ctl(block=True)
    node.go_on(back)
    return back


def step_once(node: AgentNode, k: int, close: bool = True) -> None:
    """One lockstep step; ``close`` sends the state batch with ``x_k`` in it."""
    prof = node.profile
    node.begin(k)
    node.apply_due_switches(k)
    prof.lap("control")
    node.publish_state(k, close)
    node.receive(k)
    node.compute(k, node.neighbours(k))
