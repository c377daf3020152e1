"""Where one agent process spends its time: back-to-back shares of its main loop.

The main loop calls :meth:`LoopProfile.lap` with the name of the share that has just ended; every
clock reading ends one share and starts the next, so the shares add up to the loop's wall time
(what :meth:`LoopProfile.message` reports as ``wall_s`` is measured separately, from the first
reading to the last, so the sum can be checked against it). CPU time and context switches come
from ``getrusage`` for the whole process (Zenoh's threads included), counted from :meth:`start`
(start-up and imports excluded).

:class:`TimedPlant` splits the robot's step into the control law and the FMU step by lapping
around the plant call.
"""

from __future__ import annotations

import resource
import time
from collections.abc import Sequence

from agents.robot import Plant
from swarm.proto import swarm_pb2 as pb

SHARES = (
    "controller",
    "plant",
    "encode",
    "publish",
    "decode",
    "wait_neighbours",
    "wait_grant",
    "control",
    "telemetry",
    "sleep",
    "other",
)
"""The shares of the loop, in the order of :class:`swarm.v1.Profile`'s ``*_s`` fields."""


class LoopProfile:
    """Cumulative shares of one agent's main loop (seconds), counts of state messages."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(SHARES, 0.0)
        self.steps = 0
        self.published = 0
        self.received = 0
        self._first = 0.0
        self._last = 0.0
        self._clock = time.perf_counter
        self._usage = resource.getrusage(resource.RUSAGE_SELF)

    def start(self) -> None:
        """The loop begins now (the first share starts)."""
        self._usage = resource.getrusage(resource.RUSAGE_SELF)
        self._first = self._last = self._clock()

    def lap(self, share: str) -> None:
        """``share`` ended now; the next share starts."""
        now = self._clock()
        self.seconds[share] += now - self._last
        self._last = now

    @property
    def wall(self) -> float:
        """Seconds from :meth:`start` to the last lap."""
        return self._last - self._first

    def message(self) -> pb.Profile:
        """The profile so far as a ``swarm.v1.Profile`` (with the process's CPU time and switches)."""
        use, base = resource.getrusage(resource.RUSAGE_SELF), self._usage
        return pb.Profile(
            steps=self.steps,
            wall_s=self.wall,
            cpu_user_s=use.ru_utime - base.ru_utime,
            cpu_system_s=use.ru_stime - base.ru_stime,
            voluntary_switches=use.ru_nvcsw - base.ru_nvcsw,
            involuntary_switches=use.ru_nivcsw - base.ru_nivcsw,
            messages_published=self.published,
            messages_received=self.received,
            **{f"{name}_s": value for name, value in self.seconds.items()},
        )


class TimedPlant:
    """A plant whose steps are laps of ``profile``: the time before the call was the controller's."""

    def __init__(self, plant: Plant, profile: LoopProfile) -> None:
        self._plant = plant
        self._profile = profile

    def step(self, t: float, h: float, inputs: Sequence[float]) -> tuple[float, ...]:
        self._profile.lap("controller")
        y = self._plant.step(t, h, inputs)
        self._profile.lap("plant")
        return y

    def outputs(self) -> tuple[float, ...]:
        return self._plant.outputs()

    def close(self) -> None:
        self._plant.close()
