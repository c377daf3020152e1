"""The recorder: every sample published under ``swarm/<run>/**`` goes into one MCAP file.

Layout of the file (readers: :mod:`orchestrator.record.recording`, Foxglove, Rerun, ``mcap`` CLI):

* **Channels.** One channel per Zenoh key expression, registered when its first sample arrives.
  A key of the swarm's key space (``swarm.keys.message_name(key)`` is a message name) gets
  ``topic = key``, ``message_encoding = "protobuf"`` and the schema ``swarm.v1.<Message>``
  (``encoding = "protobuf"``, data = ``swarm.wire.file_descriptor_set()``), so protobuf-aware
  tools decode it without this project. Channel metadata: ``{"swarm.key": key}``.
* **Malformed samples are recorded too, never dropped**, on schema-less channels
  (``schema_id = 0``, ``message_encoding = "application/octet-stream"``) whose metadata says why:

  - a *foreign* key (no message type known for it): ``topic = key``,
    metadata ``{"swarm.key": key, "swarm.malformed": "foreign key"}``;
  - a known key whose payload does not parse as its type: ``topic = key + "/malformed"``,
    metadata ``{"swarm.key": key, "swarm.malformed": "undecodable swarm.v1.<Message>"}``.
    The decodable samples of that key stay on the key's own protobuf channel, so a protobuf
    channel never holds a message that fails to decode;
  - with ``sources=`` (``--check-sources``; ``up`` sets it): a state or control sample whose Zenoh
    source info does not name the session of its publisher's role (agent ``j`` for ``state/<j>``,
    the orchestrator for ``ctl/*``): ``topic = key + "/foreign-session"``, metadata
    ``{"swarm.key": key, "swarm.malformed": "foreign session"}`` — the agents reject the same
    samples (:mod:`agents.admission`), so the trajectory rebuilt from the file is what they used.

  Both are counted per key in :meth:`Recorder.malformed`. Always use the ``swarm.key`` channel
  metadata (not the topic) to recover the Zenoh key. Zenoh DELETE samples (the swarm never sends
  them) are recorded like undecodable ones with reason ``"delete sample"``.
* **Times.** ``log_time`` = receive time (wall clock, ``time.time_ns()`` taken as the sample
  leaves Zenoh, in the drain thread or the callback, before any MCAP work); ``publish_time`` =
  the sender's ``wall_time`` for a ``StateSample`` that sets it, otherwise the receive time.
  ``sequence`` = per-channel arrival index (0, 1, 2, ...). The sender's step and simulation time
  are inside the message.
* **Metadata records** written at the start: ``run`` (run id, key expression, start time, schema
  package/version, recorder pid), ``versions`` (python, zenoh, fmpy, numpy, mcap, protobuf,
  swarm-emulator) and every record passed in ``metadata=``. At finalization: ``recorder_stats``
  with ``received:<key>`` and ``malformed:<key>`` counts (decimal strings) and totals.
* **Attachments** written at the start: whatever is passed in ``attachments=`` (the process entry
  attaches the scenario file as ``scenario.toml``).
* **Chunks** are zstd-compressed (plain ``mcap`` writer, 1 MiB chunks) and closed at least every
  0.5 s (``FLUSH_INTERVAL_S``), so a file cut by SIGKILL is readable with ``NonSeekingReader`` up to
  the last flush.
* **``PATH.part``.** The file is written as ``PATH.part`` and renamed to ``PATH`` only after
  ``finish()``: ``PATH`` is always a complete, indexed file. A stale ``PATH`` is removed when the
  recording starts. After a SIGKILL only ``PATH.part`` exists; :func:`orchestrator.record.recording.resolve`
  (used by every reader function) falls back to it when ``PATH`` is missing.

How it keeps up (``intake="fifo"``, the default): the subscriber hands samples to a Zenoh
``FifoChannel`` (Rust side, no GIL taken on Zenoh's receive thread); a drain thread moves
``(key, payload bytes, receive ns)`` from it to a ``collections.deque``; a writer thread pops the
deque, classifies each sample and writes MCAP. ``intake="callback"`` puts the deque append in a
Python callback instead: as fast when flat out, but Zenoh's receive thread then waits for the GIL
whenever the writer holds it, and on a router session that delays every routed sample (measured
with ``benchmarks/recorder_throughput.py`` at 50k msg/s on 2 loaded cores: p99 round trip of two
other clients 32-63 ms with the callback, 8-26 ms with the FIFO). Nothing is dropped by the
recorder: the deque is unbounded (high-water mark reported as ``max_backlog``); the Zenoh channel
holds ``FIFO_CAPACITY`` samples and, if ever full, back-pressures the session instead of losing
samples.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType
from typing import IO, Any

import zenoh
from google.protobuf.message import DecodeError
from google.protobuf.message import Message as PbMessage
from mcap.writer import CompressionType, Writer

from agents import credentials
from agents.run_watch import OrchestratorWatch
from agents.session import for_role
from orchestrator.record import versions
from orchestrator.record.recording import part_path
from swarm import keys, wire
from swarm.acl import RECORDER, publisher_role
from swarm.proto import swarm_pb2 as pb

log = logging.getLogger(__name__)

FLUSH_INTERVAL_S = 0.5
"""The current chunk is closed and written at least this often (seconds)."""
CHUNK_SIZE = 1024 * 1024
"""Uncompressed chunk size (bytes) at which a chunk is closed before the flush interval."""
FIFO_CAPACITY = 1 << 16
"""Capacity of Zenoh's channel with the ``fifo`` intake (a full channel stalls the session)."""
STOP_QUIET_S = 0.5
"""The process entry ends this long after the last sample once a ``Stop`` has arrived."""
RAW_ENCODING = "application/octet-stream"
RESERVED_METADATA = frozenset({"run", "versions", "recorder_stats"})
"""Metadata record names the recorder writes itself (``metadata=`` may not use them)."""
MALFORMED_FOREIGN = "foreign key"
MALFORMED_DELETE = "delete sample"
MALFORMED_SOURCE = "foreign session"

_IDLE_POLL_S = 0.002
_DRAIN_BATCH = 256
_DRAIN_GRACE_S = 0.05


@dataclass(frozen=True)
class RecorderStats:
    """What a finished recording holds (also written into it as ``recorder_stats``)."""

    path: Path
    run: str
    received: dict[str, int] = field(default_factory=dict)
    malformed: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    stop_ns: int = 0
    max_backlog: int = 0
    error: str | None = None

    @property
    def messages(self) -> int:
        """Samples recorded in total."""
        return sum(self.received.values())

    @property
    def malformed_total(self) -> int:
        """Malformed or foreign samples (recorded, and counted here)."""
        return sum(self.malformed.values())

    @property
    def duration_s(self) -> float:
        return max(0, self.stop_ns - self.start_ns) / 1e9

    def summary_line(self) -> str:
        """One line for a terminal."""
        size = self.path.stat().st_size if self.path.exists() else 0
        line = (
            f"recorded {self.messages} messages on {len(self.received)} keys "
            f"({self.malformed_total} malformed) in {self.duration_s:.1f} s "
            f"-> {self.path} ({size / 1e6:.2f} MB)"
        )
        if self.error:
            line += f"; ERROR: {self.error}"
        return line


class _Key:
    """Per-key bookkeeping of the writer thread."""

    __slots__ = ("key", "cls", "is_state", "channel", "bad_channel", "received", "malformed", "seq", "source",
                 "foreign_channel")

    def __init__(self, key: str, cls: type[PbMessage] | None) -> None:
        self.key = key
        self.cls = cls
        self.is_state = cls is pb.StateSample
        self.channel = 0
        self.bad_channel = 0
        self.received = 0
        self.malformed = 0
        self.seq = 0
        self.source: str | None = None  # the session id its samples must carry (None: not checked)
        self.foreign_channel = 0


class Recorder:
    """Records every sample under ``swarm/<run>/**`` of ``session`` into the MCAP file ``path``.

    Thread-safe to query (:meth:`counts`, :meth:`malformed`) while recording. :meth:`stop` is
    idempotent and must be called before the session is closed (the orchestrator does it in a
    ``finally``); the writer thread is a daemon, so a forgotten ``stop`` costs the file's
    finalization (``PATH.part`` stays, readable up to the last flush) but never hangs the exit.

    ``attachments`` (name -> bytes, e.g. ``{"scenario.toml": ...}``) and ``metadata`` (record name ->
    string map) are written at :meth:`start`. ``intake`` selects how samples leave Zenoh
    (``"fifo"``, the default, or ``"callback"``; see the module docstring).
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
        reserved = RESERVED_METADATA.intersection(metadata or {})
        if reserved:
            raise ValueError(f"metadata record names {sorted(reserved)} are the recorder's own")
        if intake not in ("callback", "fifo"):
            raise ValueError(f"intake must be 'callback' or 'fifo', not {intake!r}")
        self._intake = intake
        self._sources = sources
        self._session = session
        self.run = keys.check_run_id(run)
        self.path = Path(path)
        self._attachments = dict(attachments or {})
        self._metadata = {name: {str(k): str(v) for k, v in rec.items()} for name, rec in (metadata or {}).items()}
        self._queue: deque[tuple[str, bytes, int, str | None]] = deque()
        self._subscriber: zenoh.Subscriber[Any] | None = None
        self._thread: threading.Thread | None = None
        self._drain: threading.Thread | None = None
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._keys: dict[str, _Key] = {}
        self._keys_lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._fds = wire.file_descriptor_set()
        self._closing = threading.Event()
        self._stop_lock = threading.Lock()
        self._stats: RecorderStats | None = None
        self._started = False
        self._start_ns = 0
        self._max_backlog = 0
        self._last_ns = 0
        self._error: str | None = None
        self.stop_message: pb.Stop | None = None
        """The first ``Stop`` seen on ``ctl/stop`` (set by the writer thread)."""

    # ----------------------------------------------------------------------------- public API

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
        self._declare()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()  # PATH only ever names a finished recording, never a stale one
            self._stream = open(part_path(self.path), "wb")  # noqa: SIM115 (closed in _finish)
            writer = Writer(self._stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
            writer.start(profile="", library=f"swarm-emulator recorder ({versions.of_recording()[versions.PROJECT]})")
            self._write_start_records(writer)
            writer.flush()
        except BaseException:
            self._undeclare()
            if self._stream is not None:
                self._stream.close()
            self._stats = RecorderStats(path=self.path, run=self.run, start_ns=self._start_ns)
            raise
        self._writer = writer
        self._thread = threading.Thread(target=self._write_loop, name=f"recorder-{self.run}", daemon=True)
        self._thread.start()

    def _declare(self) -> None:
        append = self._queue.append
        now = time.time_ns
        if self._intake == "fifo":
            self._subscriber = self._session.declare_subscriber(
                keys.everything(self.run), zenoh.handlers.FifoChannel(FIFO_CAPACITY)
            )
            self._drain = threading.Thread(
                target=self._drain_loop,
                args=(self._subscriber.handler,),
                name=f"recorder-rx-{self.run}",
                daemon=True,
            )
            self._drain.start()
            return

        check = self._sources is not None

        def on_sample(sample: zenoh.Sample) -> None:
            # The minimum: the writer thread does all the rest.
            source = _source(sample) if check else None
            if sample.kind == _PUT:
                append((str(sample.key_expr), sample.payload.to_bytes(), now(), source))
            else:
                append((str(sample.key_expr), None, now(), source))  # type: ignore[arg-type]

        self._subscriber = self._session.declare_subscriber(keys.everything(self.run), on_sample)

    def _undeclare(self) -> None:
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
        """The ``fifo`` intake: move samples from Zenoh's channel to the deque until undeclared.

        After each blocking ``recv`` it takes whatever else is already waiting without blocking
        (up to ``_DRAIN_BATCH``), so a busy stream costs one wake-up per batch, not per sample.
        """
        append = self._queue.append
        now = time.time_ns
        recv, try_recv = handler.recv, handler.try_recv
        check = self._sources is not None
        while True:
            try:
                sample = recv()
            except zenoh.ZError:  # "channel is empty and closed": undeclared
                return
            taken = 0
            while sample is not None:
                source = _source(sample) if check else None
                if sample.kind == _PUT:
                    append((str(sample.key_expr), sample.payload.to_bytes(), now(), source))
                else:
                    append((str(sample.key_expr), None, now(), source))  # type: ignore[arg-type]
                taken += 1
                if taken >= _DRAIN_BATCH:
                    break
                try:
                    sample = try_recv()
                except zenoh.ZError:
                    return

    def counts(self) -> dict[str, int]:
        """Samples received per key so far (written or being written; excludes the backlog)."""
        with self._keys_lock:
            return {k: info.received for k, info in self._keys.items()}

    def malformed(self) -> dict[str, int]:
        """Malformed or foreign samples per key so far (only keys with at least one)."""
        with self._keys_lock:
            return {k: info.malformed for k, info in self._keys.items() if info.malformed}

    @property
    def error(self) -> str | None:
        """The first write error (disk full, file removed), or None: the file is then incomplete."""
        return self._error

    def backlog(self) -> int:
        """Samples received by the callback and not yet written."""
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
            self._undeclare()
            self._closing.set()
            if self._thread is not None:
                self._thread.join()
            self._stats = RecorderStats(
                path=self.path,
                run=self.run,
                received=self.counts(),
                malformed=self.malformed(),
                start_ns=self._start_ns,
                stop_ns=time.time_ns(),
                max_backlog=self._max_backlog,
                error=self._error,
            )
            if self._started and self._writer is not None:
                self._finish(self._stats)
            return self._stats

    # ----------------------------------------------------------------------------- writer thread

    def _write_start_records(self, writer: Writer) -> None:
        start = datetime.fromtimestamp(self._start_ns / 1e9, tz=UTC)
        writer.add_metadata(
            "run",
            {
                "run": self.run,
                "key_expr": keys.everything(self.run),
                "start_time_ns": str(self._start_ns),
                "start_time_utc": start.isoformat(timespec="microseconds"),
                "schema_package": wire.PACKAGE,
                "schema_version": str(wire.SCHEMA_VERSION),
                "recorder_pid": str(os.getpid()),
            },
        )
        writer.add_metadata("versions", versions.of_recording())
        for name, record in self._metadata.items():
            writer.add_metadata(name, record)
        for name, data in self._attachments.items():
            writer.add_attachment(self._start_ns, self._start_ns, name, _media_type(name), bytes(data))

    def _write_loop(self) -> None:
        queue = self._queue
        popleft = queue.popleft
        writer = self._writer
        assert writer is not None
        next_flush = time.monotonic() + FLUSH_INTERVAL_S
        dirty = False
        grace_until = 0.0
        while True:
            if queue:
                if len(queue) > self._max_backlog:
                    self._max_backlog = len(queue)
                # Check the clock every 512 samples: a busy stream still flushes on time.
                try:
                    for _ in range(min(len(queue), 512)):
                        self._record(writer, *popleft())
                except Exception as exc:  # never let the thread die with samples still arriving
                    self._fail(exc)
                dirty = True
            else:
                if self._closing.is_set():
                    # undeclare() returns at once and may still deliver queued samples: wait a bit.
                    now = time.monotonic()
                    if not grace_until:
                        grace_until = now + _DRAIN_GRACE_S
                    elif now >= grace_until:
                        break
                time.sleep(_IDLE_POLL_S)
            if dirty and time.monotonic() >= next_flush:
                self._flush(writer)
                dirty = False
                next_flush = time.monotonic() + FLUSH_INTERVAL_S
            elif not dirty and time.monotonic() >= next_flush:
                next_flush = time.monotonic() + FLUSH_INTERVAL_S

    def _flush(self, writer: Writer) -> None:
        if self._error:
            return
        try:
            writer.flush()
        except Exception as exc:  # disk full, file removed: keep counting, report at stop
            self._fail(exc)

    def _fail(self, exc: BaseException) -> None:
        error = f"{type(exc).__name__}: {exc}"
        self._error = self._error or error  # the first error is the cause; later ones follow from it
        log.error("recorder %s: writing %s failed: %s (still counting)", self.run, self.path, error)

    def _record(self, writer: Writer, key: str, payload: bytes | None, recv_ns: int, source: str | None) -> None:
        info = self._keys.get(key)
        if info is None:
            info = self._new_key(writer, key)
        self._last_ns = recv_ns
        publish_ns = recv_ns
        channel = info.channel
        cls = info.cls
        if info.source is not None and source != info.source:
            channel = info.foreign_channel or self._foreign_channel(writer, info)
            info.malformed += 1
        elif payload is None:
            payload, channel = b"", self._bad_channel(writer, info, MALFORMED_DELETE)
            info.malformed += 1
        elif cls is None:
            info.malformed += 1
        else:
            msg = cls()
            try:
                msg.ParseFromString(payload)
            except (DecodeError, ValueError, TypeError):
                channel = info.bad_channel or self._bad_channel(writer, info, f"undecodable {_schema(cls)}")
                info.malformed += 1
            else:
                if info.is_state:
                    wall = msg.wall_time  # type: ignore[attr-defined]
                    if wall > 0.0:
                        publish_ns = int(wall * 1e9)
                elif cls is pb.Stop and self.stop_message is None:
                    self.stop_message = msg  # type: ignore[assignment]
        info.received += 1
        info.seq += 1
        if self._error:
            return
        try:
            writer.add_message(channel, recv_ns, payload, publish_ns, info.seq - 1)
        except Exception as exc:
            self._fail(exc)

    def _new_key(self, writer: Writer, key: str) -> _Key:
        name = keys.message_name(key)
        cls = wire.message_class(name) if name else None
        info = _Key(key, cls)
        info.source = self._sources(key) if self._sources is not None and cls is not None else None
        if cls is None:
            info.channel = writer.register_channel(
                key, RAW_ENCODING, 0, {"swarm.key": key, "swarm.malformed": MALFORMED_FOREIGN}
            )
        else:
            schema = _schema(cls)
            schema_id = self._schemas.get(schema)
            if schema_id is None:
                schema_id = self._schemas[schema] = writer.register_schema(schema, "protobuf", self._fds)
            info.channel = writer.register_channel(key, "protobuf", schema_id, {"swarm.key": key})
        with self._keys_lock:
            self._keys[key] = info
        return info

    def _bad_channel(self, writer: Writer, info: _Key, reason: str) -> int:
        if info.cls is None:
            return info.channel  # a foreign key's channel is raw already
        if not info.bad_channel:
            info.bad_channel = writer.register_channel(
                info.key + "/malformed", RAW_ENCODING, 0, {"swarm.key": info.key, "swarm.malformed": reason}
            )
        return info.bad_channel

    def _foreign_channel(self, writer: Writer, info: _Key) -> int:
        info.foreign_channel = writer.register_channel(
            info.key + "/foreign-session", RAW_ENCODING, 0, {"swarm.key": info.key, "swarm.malformed": MALFORMED_SOURCE}
        )
        return info.foreign_channel

    def _finish(self, stats: RecorderStats) -> None:
        writer, stream = self._writer, self._stream
        assert writer is not None and stream is not None
        record = {
            "messages": str(stats.messages),
            "malformed": str(stats.malformed_total),
            "keys": str(len(stats.received)),
            "start_time_ns": str(stats.start_ns),
            "stop_time_ns": str(stats.stop_ns),
            "max_backlog": str(stats.max_backlog),
        }
        if stats.error:
            record["error"] = stats.error
        for key, n in sorted(stats.received.items()):
            record[f"received:{key}"] = str(n)
        for key, n in sorted(stats.malformed.items()):
            record[f"malformed:{key}"] = str(n)
        try:
            writer.add_metadata("recorder_stats", record)
            writer.finish()
            stream.flush()
            os.fsync(stream.fileno())
            stream.close()
            os.replace(part_path(self.path), self.path)
        except Exception as exc:
            self._fail(exc)
            with contextlib.suppress(Exception):
                stream.close()
        finally:
            self._writer = None


_PUT = zenoh.SampleKind.PUT


def _source(sample: zenoh.Sample) -> str | None:
    """The session id in a sample's source info (None without one)."""
    info = sample.source_info
    return None if info is None else str(info.source_id.zid)


def _schema(cls: type[PbMessage]) -> str:
    return cls.DESCRIPTOR.full_name


def _media_type(name: str) -> str:
    suffix = name.rsplit(".", 1)[-1].lower() if "." in name else ""
    return {
        "toml": "application/toml",
        "json": "application/json",
        "txt": "text/plain",
        "csv": "text/csv",
        "yaml": "application/yaml",
        "yml": "application/yaml",
        "xml": "application/xml",
    }.get(suffix, "application/octet-stream")


# --------------------------------------------------------------------------------- process entry


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swarm record",
        description="Record every sample of a run (swarm/<run>/**) into an MCAP file. Ends on SIGINT/"
        f"SIGTERM, or {STOP_QUIET_S} s after the last sample once a Stop has arrived on ctl/stop.",
    )
    p.add_argument("--run", required=True, help="run id (the <run> of swarm/<run>/**)")
    p.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint of the run's router, e.g. tcp/127.0.0.1:7447 (repeatable)",
    )
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT", help="endpoint to listen on")
    p.add_argument("--mode", default="client", choices=("client", "peer"), help="Zenoh mode (default client)")
    p.add_argument("--out", required=True, type=Path, help="the MCAP file to write (PATH.part until finished)")
    p.add_argument("--scenario", type=Path, help="scenario TOML, attached as scenario.toml")
    p.add_argument(
        "--meta",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="extra entry of the 'recording' metadata record (repeatable)",
    )
    credentials.add_argument(p)
    p.add_argument("--check-sources", action="store_true",
                   help="record state and control samples not from their role's session apart (see the docs)")
    p.add_argument("--quiet-s", type=float, default=STOP_QUIET_S, help="quiet time after a Stop (s)")
    p.add_argument("--max-s", type=float, default=0.0, help="stop after this many seconds (0: no limit)")
    return p


def expected_sources(run: str, cred: credentials.Credential | None) -> Callable[[str], str | None]:
    """Key -> the session id its samples must carry (state and control keys; None for others)."""

    def source(key: str) -> str | None:
        role = publisher_role(run, key)
        return None if role is None else credentials.session_zid(role, run, cred)

    return source


class _StopFlag:
    """Set from a signal handler; polled by the main loop (SIGINT is not delivered inside recv)."""

    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self, signum: int, _frame: FrameType | None) -> None:
        self.signal = signum


def main(argv: list[str] | None = None) -> int:
    """``swarm record``: record a run until a signal or a Stop, finalize, print a summary line."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["record"]:  # tolerate being handed the subcommand name too
        args = args[1:]
    opts = _parser().parse_args(args)
    try:
        keys.check_run_id(opts.run)
    except keys.KeyExprError as exc:
        print(f"swarm record: {exc}", file=sys.stderr)
        return 2
    attachments: dict[str, bytes] = {}
    if opts.scenario is not None:
        try:
            attachments["scenario.toml"] = opts.scenario.read_bytes()
        except OSError as exc:
            print(f"swarm record: cannot read scenario {opts.scenario}: {exc}", file=sys.stderr)
            return 2
    extra: dict[str, str] = {}
    for item in opts.meta:
        k, sep, v = item.partition("=")
        if not sep:
            print(f"swarm record: --meta {item!r} is not KEY=VALUE", file=sys.stderr)
            return 2
        extra[k] = v
    if opts.scenario is not None:
        extra.setdefault("scenario_file", opts.scenario.name)
    metadata = {"recording": extra} if extra else None

    flag = _StopFlag()
    previous = {}
    if threading.current_thread() is threading.main_thread():  # signals only reach the main thread
        previous = {sig: signal.signal(sig, flag) for sig in (signal.SIGINT, signal.SIGTERM)}

    session: zenoh.Session | None = None
    recorder: Recorder | None = None
    try:
        try:
            cfg, cred = for_role(RECORDER, opts.run, opts.credentials, opts.mode, opts.connect, opts.listen)
            session = zenoh.open(cfg)
        except Exception as exc:
            print(
                f"swarm record: cannot open a Zenoh session ({', '.join(opts.connect)}): {exc}",
                file=sys.stderr,
            )
            return 1
        sources = expected_sources(opts.run, cred) if opts.check_sources else None
        recorder = Recorder(session, opts.run, opts.out, attachments=attachments, metadata=metadata, sources=sources)
        try:
            recorder.start()
        except OSError as exc:
            print(f"swarm record: cannot write {opts.out}: {exc}", file=sys.stderr)
            return 1
        print(f"swarm record [{opts.run}]: recording {keys.everything(opts.run)} -> {opts.out}", flush=True)
        # A run whose orchestrator is gone (killed, its host lost) is over as if it had sent Stop.
        orchestrator = OrchestratorWatch(session, opts.run, lambda: None)
        deadline = time.monotonic() + opts.max_s if opts.max_s > 0 else float("inf")
        reason = "time limit"
        while time.monotonic() < deadline:
            if flag.signal is not None:
                reason = signal.Signals(flag.signal).name
                break
            over = recorder.over(orchestrator.gone.is_set(), opts.quiet_s)
            if over is not None:
                reason = over
                break
            time.sleep(0.05)
        orchestrator.close()
        stats = recorder.stop()
        print(f"swarm record [{opts.run}, {reason}]: {stats.summary_line()}", flush=True)
        if stats.error:
            print(f"swarm record: cannot write {opts.out}: {stats.error}", file=sys.stderr, flush=True)
        return 1 if stats.error else 0
    finally:
        if recorder is not None:
            recorder.stop()
        if session is not None:
            session.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == "__main__":
    sys.exit(main())
