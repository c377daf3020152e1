"""An agent's controller signals, batched: ``TELEMETRY_BATCH`` steps per ``Telemetry`` message, or
fewer when the batch is ``TELEMETRY_WALL_S`` old (a slow swarm still shows its progress)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from agents.robot import StepRecord
from swarm.proto import swarm_pb2 as pb

TELEMETRY_BATCH = 100  # steps per Telemetry message
TELEMETRY_WALL_S = 0.5
"""Wall seconds after which a batch goes out with fewer steps: the orchestrator sees an agent's
progress in its telemetry, and 101 agents on 2 cores computed 100 steps in ~9 s, past the 5 s
hang timeout (measured: `up --topology ring --agents 100` stopped as "no progress" while running)."""


@dataclass
class TelemetryBuffer:
    """Accumulates per-step controller signals into Telemetry batches."""

    sender: int
    h: float
    first: int = 0
    u: list[float] = field(default_factory=list)
    s: list[float] = field(default_factory=list)
    v: list[float] = field(default_factory=list)
    gain: list[float] = field(default_factory=list)
    sigma: list[int] = field(default_factory=list)
    count: int = 0
    m: int = 0
    z: tuple[float, ...] = ()  # consensus coordinates at the last step added
    opened: float = 0.0  # monotonic time of the batch's first step

    def add(self, rec: StepRecord, sigma: int) -> None:
        if self.count == 0:
            self.first = rec.k
            self.opened = time.monotonic()
        out = rec.out
        self.m = len(out.u)
        self.u.extend(out.u)
        self.s.extend(out.s)
        self.v.extend(out.v)
        self.gain.extend(out.gain or (math.nan,) * self.m)
        self.sigma.append(sigma)
        self.z = rec.z
        self.count += 1

    @property
    def due(self) -> bool:
        """Whether the batch should go out now (full, or old)."""
        return self.count >= TELEMETRY_BATCH or (self.count > 0 and time.monotonic() - self.opened >= TELEMETRY_WALL_S)

    def take(self, links: list[pb.LinkStat], misses: int, malformed: int, profile: pb.Profile) -> pb.Telemetry:
        msg = pb.Telemetry(
            sender=self.sender,
            first_step=self.first,
            time=self.first * self.h,
            count=self.count,
            m=self.m,
            u=self.u,
            s=self.s,
            v=self.v,
            gain=self.gain,
            sigma=self.sigma,
            links=links,
            deadline_misses=misses,
            malformed=malformed,
            profile=profile,
            z=self.z,
        )
        self.u, self.s, self.v, self.gain, self.sigma, self.count = [], [], [], [], [], 0
        return msg
