"""An agent's states not yet published: one ``StateSample``, a lookahead batch when it holds more than one."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from swarm.proto import swarm_pb2 as pb


@dataclass
class StateBatch:
    """Consecutive states of one agent not yet published (one ``StateSample`` when sent)."""

    first: int = 0
    count: int = 0
    x: list[float] = field(default_factory=list)
    z: list[float] = field(default_factory=list)

    def add(self, k: int, x: Sequence[float], z: Sequence[float]) -> None:
        if self.count == 0:
            self.first = k
        self.x.extend(x)
        self.z.extend(z)
        self.count += 1

    def take(self, sender: int, h: float) -> pb.StateSample:
        """The batch as one message (a single state stays a v1 message: no count, no h), emptied."""
        batch = self.count > 1
        msg = pb.StateSample(
            sender=sender,
            step=self.first,
            time=self.first * h,
            x=self.x,
            z=self.z,
            wall_time=time.time(),
            count=self.count if batch else 0,
            h=h if batch else 0.0,
        )
        self.x, self.z, self.count = [], [], 0
        return msg
