"""The in-process reference runner: the whole leader-follower loop in one process.

One FMU instance per robot (leader included), the same :class:`agents.robot.Robot` per-step
object and :class:`agents.wire.inbox.Inbox` link models as the Zenoh agents, the same event plan
(:mod:`swarm.network.rewiring`). It is the yardstick the distributed swarm is compared with, bit for bit.

Per step ``k``: every agent "publishes" ``(k, z_k)`` into the inboxes of the followers wired to
it, then every follower reads its current neighbours through its link models and computes
``u_k``, and every plant is stepped to ``k + 1``. Agents out of the swarm (faults) do what the
agent processes do (:class:`orchestrator.conduct.fleet.Fleet`): a frozen, crashed or not yet joined
robot neither publishes nor steps, an isolated one steps alone.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from agents.step_log import new_trajectory, store
from agents.wire.inbox import Inbox
from orchestrator.conduct.fleet import Fleet
from swarm.analysis.trajectory import Trajectory
from swarm.network import rewiring
from swarm.network.impairments import NetworkSpec
from swarm.scenario.model import Scenario


@dataclass
class ReferenceResult:
    trajectory: Trajectory
    wall_time: float  # seconds spent stepping
    planner: rewiring.Planner  # the graphs the run used (radio, faults) and when
    decisions: list[tuple[rewiring.Held, NetworkSpec]]  # every hold's decisions, the impairments in force after


def run(scenario: Scenario, lead: int | None = None) -> ReferenceResult:
    """Run ``scenario`` in this process and return its trajectory (``lead``: see :class:`rewiring.Planner`)."""
    planner = rewiring.Planner(scenario, lead)
    n = scenario.n_steps
    traj = new_trajectory(scenario)
    fleet = Fleet(scenario)
    inboxes = {a.id: Inbox(scenario, a.id) for a in scenario.followers}
    network = scenario.network  # with the changes made during the run, as the orchestrator keeps it
    first = planner.start()
    network = _announce(inboxes, first, network, planner)
    decisions = [(first, network)]
    current = first.rewires[0]
    for i, box in inboxes.items():
        box.wire([j for j, _ in current.graph.neighbours(i)], start=0)
    pending: list[rewiring.Rewire] = []  # announced, not in force yet
    holds = set(planner.hold_steps())
    started = time.perf_counter()
    try:
        for k in range(n):
            # As the agents do: the switches due first (drop the old neighbours), then what is
            # decided at a hold (wire the new ones), then a switch of that hold's own step.
            current = _switch(inboxes, pending, k, current)
            if k in holds:
                held = planner.at_hold(k, {i: robot.z for i, robot in fleet.robots.items()})
                fleet.apply(k, held.faults)
                network = _announce(inboxes, held, network, planner)
                decisions.append((held, network))
                for rewire in held.rewires:
                    for i, box in inboxes.items():
                        box.wire([j for j, _ in rewire.graph.neighbours(i)], start=k)
                    pending.append(rewire)
                    pending.sort(key=lambda r: r.step)  # stable: one announced again for a step comes after
                current = _switch(inboxes, pending, k, current)
            traj.sigma[k] = current.sigma
            robots = fleet.stepping()
            for robot in robots:
                for box in inboxes.values():
                    if robot.id in box.links:
                        box.push(robot.id, k, robot.z)
            graph = current.graph
            for robot in robots:
                nbrs = inboxes[robot.id].neighbours(k, graph.neighbours(robot.id)) if robot.id in inboxes else []
                store(traj, robot.id, robot.step(k, nbrs))
    finally:
        fleet.close()
    return ReferenceResult(traj, time.perf_counter() - started, planner, decisions)


def _switch(
    inboxes: dict[int, Inbox], pending: list[rewiring.Rewire], k: int, current: rewiring.Rewire
) -> rewiring.Rewire:
    """Put in force every pending rewire due by step ``k``; the one in force after."""
    while pending and pending[0].step <= k:
        current = pending.pop(0)
        for i, box in inboxes.items():
            box.unwire([j for j, _ in current.graph.neighbours(i)])
    return current


def _announce(
    inboxes: dict[int, Inbox], held: rewiring.Held, network: NetworkSpec, planner: rewiring.Planner
) -> NetworkSpec:
    """The impairments decided at a hold, put in force on every link as the agents do with the
    orchestrator's ``NetworkUpdate`` (every link's parameters at that step)."""
    for change in held.changes:
        network = network.with_change(change)
    if held.network_update:
        for me, box in inboxes.items():
            for src in range(len(planner.scenario.agents)):
                if src != me:
                    box.apply_change(held.step, src, network.params_at(src, me, held.step))
    return network
