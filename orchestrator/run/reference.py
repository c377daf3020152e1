"""The in-process reference runner: the whole leader-follower loop in one process.

One FMU instance per robot (leader included), the same :class:`agents.robot.Robot` per-step
object and :class:`agents.inbox.Inbox` link models as the Zenoh agents, the same event plan
(:mod:`swarm.rewiring`). It is the yardstick the distributed swarm is compared with, bit for bit.

Per step ``k``: every agent "publishes" ``(k, z_k)`` into the inboxes of the followers wired to
it, then every follower reads its current neighbours through its link models and computes
``u_k``, and every plant is stepped to ``k + 1``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from agents.inbox import Inbox
from agents.robot import Robot, open_plant
from agents.step_log import new_trajectory, store
from swarm import rewiring
from swarm.scenario import Scenario
from swarm.trajectory import Trajectory


@dataclass
class ReferenceResult:
    trajectory: Trajectory
    wall_time: float  # seconds spent stepping


def run(scenario: Scenario, lead: int | None = None) -> ReferenceResult:
    """Run ``scenario`` in this process and return its trajectory (``lead``: see :func:`rewiring.plan`)."""
    plan = rewiring.plan(scenario, lead)
    n = scenario.n_steps
    traj = new_trajectory(scenario)
    robots = [Robot(scenario, a.id, open_plant(a)) for a in scenario.agents]
    inboxes = {a.id: Inbox(scenario, a.id) for a in scenario.followers}
    graph = scenario.graphs[plan.rewires[0].graph]
    for i, box in inboxes.items():
        box.wire([j for j, _ in graph.neighbours(i)], start=0)
    holds = {r.hold: r for r in plan.rewires[1:]}
    switches = {r.step: r for r in plan.rewires[1:]}
    started = time.perf_counter()
    try:
        for k in range(n):
            # The switch first (drop the old neighbours), then the next rewire's early wiring.
            if k in switches:
                graph = scenario.graphs[switches[k].graph]
                for i, box in inboxes.items():
                    box.unwire([j for j, _ in graph.neighbours(i)])
            if k in holds:
                upcoming = scenario.graphs[holds[k].graph]
                for i, box in inboxes.items():
                    box.wire([j for j, _ in upcoming.neighbours(i)], start=k)
            traj.sigma[k] = scenario.schedule.graph_at(k)
            for robot in robots:
                for box in inboxes.values():
                    if robot.id in box.links:
                        box.push(robot.id, k, robot.z)
            for robot in robots:
                nbrs = inboxes[robot.id].neighbours(k, graph.neighbours(robot.id)) if robot.id in inboxes else []
                store(traj, robot.id, robot.step(k, nbrs))
    finally:
        for robot in robots:
            robot.close()
    return ReferenceResult(traj, time.perf_counter() - started)
