"""The recording's file: how samples of ``swarm/<run>/**`` are laid out in one MCAP file.

Readers: :mod:`orchestrator.record.recording`, Foxglove, Rerun, the ``mcap`` CLI.

* **Channels.** One channel per Zenoh key expression, registered when its first sample arrives.
  A key of the swarm's key space (``swarm.wire.keys.message_name(key)`` is a message name) gets
  ``topic = key``, ``message_encoding = "protobuf"`` and the schema ``swarm.v1.<Message>``
  (``encoding = "protobuf"``, data = ``swarm.wire.codec.file_descriptor_set()``), so protobuf-aware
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
    samples (:mod:`agents.wire.admission`), so the trajectory rebuilt from the file is what they used.

  Both are counted per key (:meth:`RecordingWriter.malformed`). Always use the ``swarm.key`` channel
  metadata (not the topic) to recover the Zenoh key. Zenoh DELETE samples (the swarm never sends
  them) are recorded like undecodable ones with reason ``"delete sample"``.
* **Times.** ``log_time`` = receive time (wall clock, ``time.time_ns()`` taken as the sample
  leaves Zenoh, before any MCAP work: :mod:`orchestrator.record.intake`); ``publish_time`` = the
  sender's ``wall_time`` for a ``StateSample`` that sets it, otherwise the receive time.
  ``sequence`` = per-channel arrival index (0, 1, 2, ...). The sender's step and simulation time
  are inside the message.
* **Metadata records** written at the start: ``run`` (run id, key expression, start time, schema
  package/version, recorder pid), ``versions`` (python, zenoh, fmpy, numpy, mcap, protobuf,
  swarm-emulator) and every record passed in ``metadata=``. At finalization: ``recorder_stats``
  with ``received:<key>`` and ``malformed:<key>`` counts (decimal strings) and totals.
* **Attachments** written at the start: whatever is passed in ``attachments=`` (the process entry
  attaches the scenario file as ``scenario.toml``).
* **Chunks** are zstd-compressed (plain ``mcap`` writer, 1 MiB chunks); the recorder closes one at
  least every 0.5 s, so a file cut by SIGKILL is readable with ``NonSeekingReader`` up to the last
  flush.
* **``PATH.part``.** The file is written as ``PATH.part`` and renamed to ``PATH`` only after
  :meth:`RecordingWriter.finish`: ``PATH`` is always a complete, indexed file. A stale ``PATH`` is
  removed when the recording starts. After a SIGKILL only ``PATH.part`` exists;
  :func:`orchestrator.record.recording.resolve` (used by every reader function) falls back to it
  when ``PATH`` is missing.

A write error (disk full, file removed) does not stop the counting: the first one is kept
(:attr:`RecordingWriter.error`), reported at the end and written into ``recorder_stats``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import IO

from google.protobuf.message import DecodeError
from google.protobuf.message import Message as PbMessage
from mcap.writer import CompressionType, Writer

from orchestrator.record import versions
from orchestrator.record.recording import part_path
from swarm.proto import swarm_pb2 as pb
from swarm.wire import codec as wire
from swarm.wire import keys

log = logging.getLogger(__name__)

CHUNK_SIZE = 1024 * 1024
"""Uncompressed chunk size (bytes) at which a chunk is closed before the flush interval."""
RAW_ENCODING = "application/octet-stream"
RESERVED_METADATA = frozenset({"run", "versions", "recorder_stats"})
"""Metadata record names the recorder writes itself (``metadata=`` may not use them)."""
MALFORMED_FOREIGN = "foreign key"
MALFORMED_DELETE = "delete sample"
MALFORMED_SOURCE = "foreign session"
_MEDIA_TYPES = {
    "toml": "application/toml",
    "json": "application/json",
    "txt": "text/plain",
    "csv": "text/csv",
    "yaml": "application/yaml",
    "yml": "application/yaml",
    "xml": "application/xml",
}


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
    """Per-key bookkeeping: its channels, counts and the session its samples must come from."""

    __slots__ = (
        "key",
        "cls",
        "is_state",
        "channel",
        "bad_channel",
        "received",
        "malformed",
        "seq",
        "source",
        "foreign_channel",
    )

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


def check_metadata(metadata: dict[str, dict[str, str]] | None) -> dict[str, dict[str, str]]:
    """``metadata`` as string maps; ValueError when it uses a record name of the recorder's own."""
    reserved = RESERVED_METADATA.intersection(metadata or {})
    if reserved:
        raise ValueError(f"metadata record names {sorted(reserved)} are the recorder's own")
    return {name: {str(k): str(v) for k, v in rec.items()} for name, rec in (metadata or {}).items()}


class RecordingWriter:
    """``PATH.part`` from :meth:`open` to :meth:`finish` (renamed to ``PATH`` then).

    :meth:`record` and :meth:`flush` are called by one thread (the recorder's writer thread);
    :meth:`counts` and :meth:`malformed` may be asked from any thread meanwhile.
    """

    def __init__(self, path: Path, run: str, sources: Callable[[str], str | None] | None = None) -> None:
        self.path = Path(path)
        self.run = run
        self._sources = sources
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._keys: dict[str, _Key] = {}
        self._keys_lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._fds = wire.file_descriptor_set()
        self.error: str | None = None
        """The first write error (disk full, file removed), or None: the file is then incomplete."""
        self.stop_message: pb.Stop | None = None
        """The first ``Stop`` recorded on ``ctl/stop``."""

    def open(self, start_ns: int, attachments: dict[str, bytes], metadata: dict[str, dict[str, str]]) -> None:
        """Create ``PATH.part`` with the header, the start metadata and the attachments (on disk at return)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()  # PATH only ever names a finished recording, never a stale one
        self._stream = open(part_path(self.path), "wb")  # noqa: SIM115 (closed in finish or here)
        try:
            writer = Writer(self._stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
            writer.start(profile="", library=f"swarm-emulator recorder ({versions.of_recording()[versions.PROJECT]})")
            self._write_start_records(writer, start_ns, attachments, metadata)
            writer.flush()
        except BaseException:
            self._stream.close()
            raise
        self._writer = writer

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    def counts(self) -> dict[str, int]:
        """Samples received per key so far."""
        with self._keys_lock:
            return {k: info.received for k, info in self._keys.items()}

    def malformed(self) -> dict[str, int]:
        """Malformed or foreign samples per key so far (only keys with at least one)."""
        with self._keys_lock:
            return {k: info.malformed for k, info in self._keys.items() if info.malformed}

    def _write_start_records(
        self, writer: Writer, start_ns: int, attachments: dict[str, bytes], metadata: dict[str, dict[str, str]]
    ) -> None:
        start = datetime.fromtimestamp(start_ns / 1e9, tz=UTC)
        writer.add_metadata(
            "run",
            {
                "run": self.run,
                "key_expr": keys.everything(self.run),
                "start_time_ns": str(start_ns),
                "start_time_utc": start.isoformat(timespec="microseconds"),
                "schema_package": wire.PACKAGE,
                "schema_version": str(wire.SCHEMA_VERSION),
                "recorder_pid": str(os.getpid()),
            },
        )
        writer.add_metadata("versions", versions.of_recording())
        for name, record in metadata.items():
            writer.add_metadata(name, record)
        for name, data in attachments.items():
            writer.add_attachment(start_ns, start_ns, name, _media_type(name), bytes(data))

    def flush(self) -> None:
        """Close the current chunk (it is on disk then)."""
        if self.error or self._writer is None:
            return
        try:
            self._writer.flush()
        except Exception as exc:  # disk full, file removed: keep counting, report at the end
            self.fail(exc)

    def fail(self, exc: BaseException) -> None:
        """Keep the first error (the cause; later ones follow from it) and go on counting."""
        error = f"{type(exc).__name__}: {exc}"
        self.error = self.error or error
        log.error("recorder %s: writing %s failed: %s (still counting)", self.run, self.path, error)

    def record(self, key: str, payload: bytes | None, recv_ns: int, source: str | None) -> None:
        """One sample (``payload`` None: a DELETE) received at ``recv_ns`` from session ``source``."""
        writer = self._writer
        assert writer is not None, "record() before open()"
        info = self._keys.get(key)
        if info is None:
            info = self._new_key(writer, key)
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
        if self.error:
            return
        try:
            writer.add_message(channel, recv_ns, payload or b"", publish_ns, info.seq - 1)
        except Exception as exc:
            self.fail(exc)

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

    def finish(self, stats: RecorderStats) -> None:
        """Write ``recorder_stats`` and the index, sync, rename ``PATH.part`` to ``PATH``."""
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
            self.fail(exc)
            with contextlib.suppress(Exception):
                stream.close()
        finally:
            self._writer = None


def _schema(cls: type[PbMessage]) -> str:
    return cls.DESCRIPTOR.full_name


def _media_type(name: str) -> str:
    suffix = name.rsplit(".", 1)[-1].lower() if "." in name else ""
    return _MEDIA_TYPES.get(suffix, "application/octet-stream")
