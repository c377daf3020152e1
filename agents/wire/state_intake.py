"""The wired neighbours' state samples, taken off Zenoh by callbacks that never block.

Why not one bounded Zenoh ``FifoChannel`` per neighbour read in neighbour order (what this
replaces, issue 16): a burst of samples on one neighbour's key filled that neighbour's channel
while the loop waited on another neighbour, and a full channel stalls the delivery of the whole
session, so the awaited sample never came and the run was wedged for good (seen with py-spy:
agent 1 blocked on agent 3's channel, agent 3 on agent 1's, their state/2 channels full).

Here each subscription's callback (run on the Python thread Zenoh gives every callback) checks a
sample at once (:mod:`agents.wire.admission`: decoded, from the sender's own session, in lockstep the
very step the link expects next) and hands only what the loop will use to **one** queue shared
by every link; what it rejects (foreign samples, steps already taken or out of sequence) is
dropped and counted per key and reason. The loop blocks on that single queue and takes whatever
comes first, so nothing it does not drain can fill up.

Bounded memory: Zenoh's channel in front of each callback is its default bounded one and always
drained (the callback waits for nothing but the GIL); the queue holds only accepted samples of
current links, at most ``MAX_AHEAD`` states per link ahead of what the loop has taken (a sender
further ahead than that is a fault naming its key, :data:`OVERFLOW`).
"""

from __future__ import annotations

import queue
from typing import Protocol

import zenoh

Rows = list[tuple[int, tuple[float, ...]]]
"""``(step, z)`` of each state a sample carries."""

MAX_AHEAD = 1 << 17
"""States per link the loop may have left untaken (a lookahead-batching leader a whole grant window
ahead stays far below: the old channel held 4096 samples of up to 50 states)."""

CLOSED = "closed"
"""Queue item of a link whose subscription is gone (after its last sample)."""
OVERFLOW = "overflow"
"""Queue item of a link whose sender ran more than MAX_AHEAD states ahead (its later samples are
dropped: the loop faults naming the key)."""


class Checker(Protocol):
    def state(self, j: int, role: str, sample: zenoh.Sample, expected: int | None) -> Rows: ...


class LinkIntake:
    """The callback of one subscription to neighbour ``src``'s state key."""

    def __init__(self, intake: StateIntake, src: int, role: str, key: str, start: int | None) -> None:
        self.intake = intake
        self.src = src
        self.role = role
        self.key = key
        self.expect = start  # lockstep: the step the next sample must start at; None = any (realtime)
        self.queued = 0  # states handed to the queue (by the callback's thread only)
        self.taken = 0  # states taken from it (by the loop's thread only)
        self.closed = False
        self.overflowed = False

    def handler(self) -> zenoh.handlers.Callback[zenoh.Sample]:
        return zenoh.handlers.Callback(self._on_sample, self._on_drop)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        if self.overflowed:
            return
        rows = self.intake.checker.state(self.src, self.role, sample, self.expect)
        if not rows:
            return  # rejected and counted by the checker
        if self.expect is not None:
            self.expect = rows[-1][0] + 1
        self.queued += len(rows)
        if self.queued - self.taken > MAX_AHEAD:
            self.overflowed = True
            self.intake.queue.put((self, OVERFLOW))
            return
        self.intake.queue.put((self, rows))

    def _on_drop(self) -> None:
        self.intake.queue.put((self, CLOSED))


Item = tuple[LinkIntake, Rows | str]


class StateIntake:
    """The single queue every link's callback feeds, and the links' callbacks."""

    def __init__(self, checker: Checker) -> None:
        self.checker = checker
        self.queue: queue.SimpleQueue[Item] = queue.SimpleQueue()

    def link(self, src: int, role: str, key: str, start: int | None) -> LinkIntake:
        return LinkIntake(self, src, role, key, start)

    def take(self, block: bool) -> Item | None:
        """The next item (waiting for one with ``block``), or None if there is none."""
        try:
            item = self.queue.get() if block else self.queue.get_nowait()
        except queue.Empty:
            return None
        link, rows = item
        if not isinstance(rows, str):
            link.taken += len(rows)
        elif rows == CLOSED:
            link.closed = True
        return item
