"""The recorder: every sample published under ``swarm/<run>/**`` goes into one MCAP file.

Three parts, one job each: :mod:`orchestrator.record.intake` takes the samples out of Zenoh into a
deque (receive time stamped there), a writer thread here pops the deque and hands each sample to
:class:`orchestrator.record.writer.RecordingWriter`, which lays the file out (channels per key,
malformed samples apart, metadata, ``PATH.part`` renamed once finished; its module docstring is
the file format). The writer thread closes a chunk at least every ``FLUSH_INTERVAL_S``, so a file
cut by SIGKILL is readable up to the last flush. Nothing is dropped by the recorder, and its memory
is bounded: the deque holds at most ``MAX_BACKLOG`` samples (high-water mark reported as
``max_backlog``); when it is full the intake waits for the writer, so Zenoh's channel fills and
back-pressures the session (a flood then goes at the writer's pace). The process entry is
:mod:`orchestrator.commands.run.record`; the router may host a recorder in its own process
(:mod:`orchestrator.launch.router`).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

import zenoh

from orchestrator.record.intake import Intake, Item
from orchestrator.record.writer import RecorderStats, RecordingWriter, check_metadata
from swarm.proto import swarm_pb2 as pb
from swarm.security import credentials
from swarm.security.acl import publisher_role
from swarm.wire import keys

__all__ = ["FLUSH_INTERVAL_S", "MAX_BACKLOG", "STOP_QUIET_S", "Recorder", "RecorderStats", "expected_sources"]

FLUSH_INTERVAL_S = 0.5
"""The current chunk is closed and written at least this often (seconds)."""
STOP_QUIET_S = 0.5
"""A recording process ends this long after the last sample once a ``Stop`` has arrived."""
MAX_BACKLOG = 1 << 16
"""Samples taken from Zenoh and not yet written, at most (a few hundred bytes each)."""

_IDLE_POLL_S = 0.002
_WRITE_BATCH = 512  # samples between two looks at the clock: a busy stream still flushes on time
_DRAIN_GRACE_S = 0.05


def expected_sources(run: str, cred: credentials.Credential | None) -> Callable[[str], str | None]:
    """Key -> the session id its samples must carry (state and control keys; None for others)."""

    def source(key: str) -> str | None:
        role = publisher_role(run, key)
        return None if role is None else credentials.session_zid(role, run, cred)

    return source


class Recorder:
    """Records every sample under ``swarm/<run>/**`` of ``session`` into the MCAP file ``path``.

    Thread-safe to query (:meth:`counts`, :meth:`malformed`) while recording. :meth:`stop` is
    idempotent and must be called before the session is closed (the orchestrator does it in a
    ``finally``); the writer thread is a daemon, so a forgotten ``stop`` costs the file's
    finalization (``PATH.part`` stays, readable up to the last flush) but never hangs the exit.

    ``attachments`` (name -> bytes, e.g. ``{"scenario.toml": ...}``) and ``metadata`` (record name ->
    string map) are written at :meth:`start`. ``intake`` selects how samples leave Zenoh
    (``"fifo"``, the default, or ``"callback"``: :mod:`orchestrator.record.intake`). ``sources``
    (key -> session id, :func:`expected_sources`) records samples from another session apart.
    """

    def __init__(
        self,
        session: zenoh.Session,
        run: str,
        path: Path,
        attachments: dict[str, bytes] | None = None,
        metadata: dict[str, dict[str, str]] | None = None,
        *,
        intake: str = "fifo",
        sources: Callable[[str], str | None] | None = None,
    ) -> None:
        self._metadata = check_metadata(metadata)
        self.run = keys.check_run_id(run)
        self.path = Path(path)
        self._attachments = dict(attachments or {})
        self._queue: deque[Item] = deque()
        self._intake = Intake(session, self.run, self._append, intake, with_source=sources is not None)
        self._file = RecordingWriter(self.path, self.run, sources)
        self._thread: threading.Thread | None = None
        self._closing = threading.Event()
        self._stop_lock = threading.Lock()
        self._stats: RecorderStats | None = None
        self._started = False
        self._start_ns = 0
        self._max_backlog = 0
        self._last_ns = 0

    def start(self) -> None:
        """Declare the subscriber, then create ``PATH.part`` with header, metadata and attachments.

        After it returns, every sample routed to this session is captured. The subscriber comes
        first (samples queue until the file is ready), so ``PATH.part`` existing implies the
        subscription is declared (a container health check relies on it).
        """
        if self._started:
            return
        self._started = True
        self._start_ns = time.time_ns()
        self._intake.declare()
        try:
            self._file.open(self._start_ns, self._attachments, self._metadata)
        except BaseException:
            self._intake.undeclare()
            self._stats = RecorderStats(path=self.path, run=self.run, start_ns=self._start_ns)
            raise
        self._thread = threading.Thread(target=self._write_loop, name=f"recorder-{self.run}", daemon=True)
        self._thread.start()

    @property
    def stop_message(self) -> pb.Stop | None:
        """The first ``Stop`` recorded on ``ctl/stop`` (None so far)."""
        return self._file.stop_message

    def counts(self) -> dict[str, int]:
        """Samples received per key so far (written or being written; excludes the backlog)."""
        return self._file.counts()

    def malformed(self) -> dict[str, int]:
        """Malformed or foreign samples per key so far (only keys with at least one)."""
        return self._file.malformed()

    @property
    def error(self) -> str | None:
        """The first write error (disk full, file removed), or None: the file is then incomplete."""
        return self._file.error

    def backlog(self) -> int:
        """Samples taken from Zenoh and not yet written."""
        return len(self._queue)

    def over(self, orchestrator_gone: bool, quiet_s: float) -> str | None:
        """Why the recording should end now, or None: it cannot be written (a fault of the run), or
        the run is over (a Stop arrived, or the orchestrator is gone) and quiet for ``quiet_s``."""
        if self.error:
            return "write error"
        ended = self.stop_message is not None or orchestrator_gone
        if ended and self.idle_s() >= quiet_s:
            return "stop message" if self.stop_message is not None else "orchestrator gone"
        return None

    def idle_s(self) -> float:
        """Seconds since the last sample was received, once the backlog is empty (else 0)."""
        if self._queue or not self._last_ns:
            return 0.0 if self._queue else (time.time_ns() - self._start_ns) / 1e9
        return (time.time_ns() - self._last_ns) / 1e9

    def stop(self) -> RecorderStats:
        """Undeclare the subscriber, write what is queued, finish and rename the file; idempotent."""
        with self._stop_lock:
            if self._stats is not None:
                return self._stats
            self._intake.undeclare()
            self._closing.set()
            if self._thread is not None:
                self._thread.join()
            stats = RecorderStats(
                path=self.path,
                run=self.run,
                received=self.counts(),
                malformed=self.malformed(),
                start_ns=self._start_ns,
                stop_ns=time.time_ns(),
                max_backlog=self._max_backlog,
                error=self.error,
            )
            if self._file.is_open:
                self._file.finish(stats)
                stats = dataclasses.replace(stats, error=self.error)  # finishing may fail too
            self._stats = stats
            return stats

    def _append(self, item: Item) -> None:
        """The intake's hand-over: waits while the backlog is full (never once the recorder stops)."""
        queue = self._queue
        while len(queue) >= MAX_BACKLOG and not self._closing.is_set():
            time.sleep(_IDLE_POLL_S)  # a full backlog is seconds of the writer's work: polling is enough
        queue.append(item)

    def _write_loop(self) -> None:
        queue, popleft = self._queue, self._queue.popleft
        record = self._file.record
        next_flush = time.monotonic() + FLUSH_INTERVAL_S
        dirty = False
        grace_until = 0.0
        while True:
            if queue:
                self._max_backlog = max(self._max_backlog, len(queue))
                try:
                    for _ in range(min(len(queue), _WRITE_BATCH)):
                        item = popleft()
                        self._last_ns = item[2]
                        record(*item)
                except Exception as exc:  # never let the thread die with samples still arriving
                    self._file.fail(exc)
                dirty = True
            elif self._closing.is_set():
                # undeclare() returns at once and may still deliver queued samples: wait a bit.
                now = time.monotonic()
                if not grace_until:
                    grace_until = now + _DRAIN_GRACE_S
                elif now >= grace_until:
                    break
                time.sleep(_IDLE_POLL_S)
            else:
                time.sleep(_IDLE_POLL_S)
            if time.monotonic() >= next_flush:
                if dirty:
                    self._file.flush()
                    dirty = False
                next_flush = time.monotonic() + FLUSH_INTERVAL_S
