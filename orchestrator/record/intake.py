"""How the recorder's samples leave Zenoh: one subscriber on ``swarm/<run>/**`` feeding a deque.

Each sample becomes ``(key, payload bytes or None for a DELETE, receive ns, source session id or
None)``, its receive time taken here, before any MCAP work.

``intake="fifo"`` (the default): the subscriber hands samples to a Zenoh ``FifoChannel`` (Rust
side, no GIL taken on Zenoh's receive thread); a drain thread moves them to the deque, taking after
each blocking ``recv`` whatever else is waiting (up to ``DRAIN_BATCH``), so a busy stream costs one
wake-up per batch. ``intake="callback"`` appends in a Python callback instead: as fast when flat
out, but Zenoh's receive thread then waits for the GIL whenever the writer holds it, and on a
router session that delays every routed sample (measured with ``benchmarks/recorder_throughput.py``
at 50k msg/s on 2 loaded cores: p99 round trip of two other clients 32-63 ms with the callback,
8-26 ms with the FIFO). The Zenoh channel holds ``FIFO_CAPACITY`` samples and, if ever full,
back-pressures the session instead of losing samples.

Why the channel is small: a sample waiting in it is Zenoh's, zero-copy, and keeps the whole receive
buffer of its batch alive (~10 KB a sample with the run's transport settings,
``benchmarks/queued_sample_memory.py``), until the drain copies its payload out. With 65,536 places,
a 30,000-sample burst took the router hosting the recorder to 396 MB beside a second suite (issue
16), and to 426 MB with the drain slowed to ~5,000 samples/s on purpose (97 MB at full speed); with
1,024 places, 123 MB in that slowed run: the flood waits for the drain instead.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from swarm.wire import keys

log = logging.getLogger(__name__)

INTAKES = ("fifo", "callback")
FIFO_CAPACITY = 1 << 10
"""Capacity of Zenoh's channel with the ``fifo`` intake (a full channel stalls the session)."""
DRAIN_BATCH = 256
Item = tuple[str, bytes | None, int, str | None]
"""(key, payload or None for a DELETE, receive time ns, source session id or None)."""

_PUT = zenoh.SampleKind.PUT


def _source(sample: zenoh.Sample) -> str | None:
    """The session id in a sample's source info (None without one)."""
    info = sample.source_info
    return None if info is None else str(info.source_id.zid)


def _taker(append: Callable[[Item], None], with_source: bool) -> Callable[[zenoh.Sample], None]:
    """What hands one sample to ``append``: the minimum, the writer thread does all the rest."""
    now = time.time_ns

    def take(sample: zenoh.Sample) -> None:
        source = _source(sample) if with_source else None
        payload = sample.payload.to_bytes() if sample.kind == _PUT else None
        append((str(sample.key_expr), payload, now(), source))

    return take


class Intake:
    """The subscriber (and, for ``fifo``, its drain thread) from :meth:`declare` to :meth:`undeclare`."""

    def __init__(
        self,
        session: zenoh.Session,
        run: str,
        append: Callable[[Item], None],
        intake: str = "fifo",
        with_source: bool = False,
    ) -> None:
        if intake not in INTAKES:
            raise ValueError(f"intake must be 'callback' or 'fifo', not {intake!r}")
        self._session = session
        self._run = run
        self._kind = intake
        self._take = _taker(append, with_source)
        self._subscriber: zenoh.Subscriber[Any] | None = None
        self._drain: threading.Thread | None = None

    def declare(self) -> None:
        """Every sample routed to the session from now on is captured."""
        key = keys.everything(self._run)
        if self._kind == "callback":
            self._subscriber = self._session.declare_subscriber(key, self._take)
            return
        self._subscriber = self._session.declare_subscriber(key, zenoh.handlers.FifoChannel(FIFO_CAPACITY))
        self._drain = threading.Thread(
            target=self._drain_loop, args=(self._subscriber.handler,), name=f"recorder-rx-{self._run}", daemon=True
        )
        self._drain.start()

    def undeclare(self) -> None:
        """Stop capturing (samples Zenoh already queued may still be appended for a moment)."""
        if self._subscriber is not None:
            try:
                self._subscriber.undeclare()
            except Exception as exc:  # a session closed under us: the samples are in already
                log.debug("recorder: undeclare failed: %s", exc)
        if self._drain is not None:
            # Undeclaring closes Zenoh's channel, which ends the drain thread; a session closed
            # under us does too. Never wait forever on it (it is a daemon thread).
            self._drain.join(timeout=5.0)

    def _drain_loop(self, handler: Any) -> None:
        """The ``fifo`` intake: move samples from Zenoh's channel to the deque until undeclared."""
        take = self._take
        recv, try_recv = handler.recv, handler.try_recv
        while True:
            try:
                sample = recv()
            except zenoh.ZError:  # "channel is empty and closed": undeclared
                return
            taken = 0
            while sample is not None:
                take(sample)
                taken += 1
                if taken >= DRAIN_BATCH:
                    break
                try:
                    sample = try_recv()
                except zenoh.ZError:
                    return
