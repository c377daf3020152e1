"""The robots of the in-process reference runner under faults (:mod:`swarm.scenario.faults`).

Exactly what the agent processes do, in one place: a robot that is out by ``freeze`` holds still
(it is not stepped) and goes on at the end with a new FMU instance started then from the held state
(:meth:`agents.robot.Robot.resume`, as :func:`agents.clocks.lockstep.hold_still`); ``crash`` ends the robot
(its plant is closed) and, with an end, a new robot starts then from the held state, with a fresh
controller (a new process started with ``--start-step`` and ``--initial``); a follower that joins
starts at its join step from the scenario's initial state; ``isolate`` keeps stepping (with no
neighbours: the planner's graph has none for it).
"""

from __future__ import annotations

from collections.abc import Iterable

from agents.robot import Robot, open_plant
from swarm.scenario.faults import JOIN, Fault, FaultEvent
from swarm.scenario.model import Scenario


class Fleet:
    """Every robot of a scenario, the ones out of it included."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        late = {f.agent for f in scenario.faults if f.kind == JOIN}
        self.robots: dict[int, Robot] = {
            a.id: Robot(scenario, a.id, open_plant(a)) for a in scenario.agents if a.id not in late
        }
        self.out: dict[int, Fault] = {f.agent: f for f in scenario.faults if f.kind == JOIN}
        self._held: dict[int, tuple[float, ...]] = {}  # a crashed robot's last state

    def apply(self, k: int, events: Iterable[FaultEvent]) -> None:
        """The faults that begin or end at step ``k`` (before anybody steps ``k``)."""
        sc = self.scenario
        for ev in events:
            f, i = ev.fault, ev.fault.agent
            if ev.begin:
                self.out[i] = f
                if f.kind == "crash":
                    robot = self.robots.pop(i)
                    self._held[i] = robot.x
                    robot.close()
                continue
            self.out.pop(i, None)
            spec = sc.agents[i]
            if f.kind == "freeze":
                robot = self.robots[i]
                robot.resume(open_plant(spec, start_time=k * sc.h, initial=robot.x))
            elif f.kind in ("crash", JOIN):
                self.robots[i] = Robot(sc, i, open_plant(spec, start_time=k * sc.h, initial=self._held.pop(i, None)))

    def stepping(self) -> list[Robot]:
        """The robots that compute the current step: those not out, and the isolated ones."""
        return [r for i, r in sorted(self.robots.items()) if i not in self.out or self.out[i].stepping]

    def close(self) -> None:
        for robot in self.robots.values():
            robot.close()
