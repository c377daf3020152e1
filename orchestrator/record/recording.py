"""Reading recordings (MCAP files written by :mod:`orchestrator.record.recorder`) back.

Every function takes the path the recorder was given. A finished recording is read with the
seeking reader (its index and summary); a recording cut by SIGKILL (no summary/footer, and only
``PATH.part`` on disk, see :func:`resolve`) is read linearly with the stream reader up to the last
complete chunk; the truncated tail is ignored, never raised.

Messages come in the order the recorder received them (= log-time order). ``topic`` is always the
Zenoh key the sample arrived on (the ``swarm.key`` channel metadata), including for malformed
samples, whose MCAP topic is ``<key>/malformed``. ``message_name`` is the short ``swarm.v1`` name
(``"StateSample"``), None for a foreign key; ``msg`` is the decoded message, None when malformed or
foreign; ``raw`` the payload as received.
"""

from __future__ import annotations

import io
import struct
from collections import Counter, defaultdict
from collections.abc import Callable, Container, Iterable, Iterator
from pathlib import Path
from typing import IO, Any, NamedTuple

import zstandard
from google.protobuf.message import DecodeError
from google.protobuf.message import Message as PbMessage
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Chunk, Message, Metadata
from mcap.stream_reader import StreamReader

from swarm import files
from swarm.proto import swarm_pb2 as pb
from swarm.wire import codec as wire
from swarm.wire import keys

_SCHEMA_PREFIX = wire.PACKAGE + "."
# What a truncated tail can raise while it is parsed (short reads, bad lengths, cut zstd frames).
_TRUNCATION_ERRORS: tuple[type[BaseException], ...] = (
    McapError,
    EOFError,
    struct.error,
    ValueError,
    IndexError,
    KeyError,
    MemoryError,
)
_TRUNCATION_ERRORS += (zstandard.ZstdError,)  # not a ValueError
# and what a tiny file raises when the reader seeks before its start
_UNFINISHED_ERRORS: tuple[type[BaseException], ...] = (*_TRUNCATION_ERRORS, OSError)


class RecordedMessage(NamedTuple):
    """One recorded sample."""

    topic: str
    log_time_ns: int
    publish_time_ns: int
    message_name: str | None
    msg: PbMessage | None
    raw: bytes

    @property
    def malformed(self) -> bool:
        """True for a foreign key or a payload that did not decode as its type."""
        return self.msg is None


class _ChannelInfo(NamedTuple):
    key: str
    kind: str | None
    message_name: str | None
    cls: type[PbMessage] | None


def part_path(path: Path) -> Path:
    """Where a recording of ``path`` is written until it is finished: ``PATH.part``."""
    return path.with_name(path.name + ".part")


def resolve(path: str | Path) -> Path:
    """The file to read for ``path``: ``path`` itself, else ``PATH.part`` (a cut recording)."""
    path = Path(path)
    if path.exists():
        return path
    part = part_path(path)
    if part.exists():
        return part
    raise FileNotFoundError(f"no recording at {path} (nor {part.name})")


def is_finished(path: str | Path) -> bool:
    """True when the recording has its summary and footer (it was finalized)."""
    with files.open_regular(resolve(path), files.RECORDING) as f:
        return _seeking(f) is not None


def _kind(key: str) -> str | None:
    parts = key.split("/")
    if len(parts) < 3 or parts[0] != "swarm":
        return None
    return parts[3] if parts[2] == "ctl" and len(parts) > 3 else parts[2]


def _channel_info(channel: Channel) -> _ChannelInfo:
    key = channel.metadata.get("swarm.key", channel.topic)
    name = keys.message_name(key)
    cls: type[PbMessage] | None = None
    if name is not None and channel.schema_id != 0 and "swarm.malformed" not in channel.metadata:
        cls = wire.message_class(name)
    return _ChannelInfo(key, _kind(key), name, cls)


def _seeking(f: IO[bytes]) -> SeekingReader | None:
    """A seeking reader when the file is finished, else None (rewinds ``f``)."""
    try:
        reader = SeekingReader(f)
        if reader.get_summary() is not None:
            return reader
    except _UNFINISHED_ERRORS:
        pass
    f.seek(0, io.SEEK_SET)
    return None


def _stream_records(f: IO[bytes], emit_chunks: bool = False) -> Iterator[Any]:
    """Every record up to the first incomplete one (a cut file's tail is silently dropped)."""
    records = StreamReader(f, emit_chunks=emit_chunks, record_size_limit=None).records
    while True:
        try:
            record = next(records)
        except StopIteration:
            return
        except _TRUNCATION_ERRORS:
            return
        yield record


def _chunk_bytes(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        return zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    if chunk.compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(chunk.data)
    if chunk.compression == "":
        return chunk.data
    raise McapError(f"unsupported chunk compression {chunk.compression!r}")


_HEAD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")


def _chunk_messages(chunk: Chunk, on_channel: Callable[[Channel], None]) -> Iterator[tuple[int, int, int, bytes]]:
    """``(channel id, log time, publish time, data)`` of a chunk's messages, parsed in one pass.

    This is the hot loop of reading a recording (the ``mcap`` record objects cost ~3x more).
    Channel records met on the way are handed to ``on_channel``; other records are skipped.
    """
    try:
        buf = _chunk_bytes(chunk)
    except _TRUNCATION_ERRORS:
        return  # a chunk cut by SIGKILL: the end of what is readable
    view = memoryview(buf)
    pos, end = 0, len(buf)
    head, message = _HEAD.unpack_from, _MESSAGE.unpack_from
    while pos + _HEAD.size <= end:
        opcode, length = head(buf, pos)
        body = pos + _HEAD.size
        pos = body + length
        if pos > end:
            return
        if opcode == Opcode.MESSAGE:
            cid, _seq, log_time, publish_time = message(buf, body)
            yield cid, log_time, publish_time, bytes(view[body + _MESSAGE.size : pos])
        elif opcode == Opcode.CHANNEL:
            on_channel(Channel.read(ReadDataStream(io.BytesIO(buf[body:pos]))))


def iter_messages(
    path: str | Path, kinds: Container[str] | None = None, decode: bool = True
) -> Iterator[RecordedMessage]:
    """Every recorded sample, in receive order, from a finished or a cut recording.

    ``kinds`` keeps only keys of those kinds (``"state"``, ``"telemetry"``, ``"status"``, ``"event"``,
    ``"grant"``, ``"topology"``, ``"network"``, ``"stop"``, or a foreign key's third element); the
    others are skipped before decoding. ``decode=False`` leaves ``msg`` None (raw only, fastest).

    A finished file is read through its chunk index (chunks holding none of the wanted channels
    are not even decompressed); a cut file linearly, every complete chunk.
    """
    with files.open_regular(resolve(path), files.RECORDING) as f:
        reader = _seeking(f)
        infos: dict[int, _ChannelInfo] = {}

        def on_channel(channel: Channel) -> None:
            infos.setdefault(channel.id, _channel_info(channel))

        if reader is not None:
            summary = reader.get_summary()
            assert summary is not None
            for channel in summary.channels.values():
                on_channel(channel)
            wanted = {cid for cid, i in infos.items() if kinds is None or i.kind in kinds}
            if not wanted:
                return

            def indexed() -> Iterator[tuple[int, int, int, bytes]]:
                for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                    if index.message_index_offsets and wanted.isdisjoint(index.message_index_offsets):
                        continue
                    f.seek(index.chunk_start_offset + _HEAD.size, io.SEEK_SET)  # past opcode and length
                    yield from _chunk_messages(Chunk.read(ReadDataStream(f)), on_channel)

            raw = indexed()
        else:

            def linear() -> Iterator[tuple[int, int, int, bytes]]:
                for record in _stream_records(f, emit_chunks=True):
                    if isinstance(record, Chunk):
                        yield from _chunk_messages(record, on_channel)
                    elif isinstance(record, Channel):
                        on_channel(record)
                    elif isinstance(record, Message):  # an unchunked writer's messages
                        yield record.channel_id, record.log_time, record.publish_time, record.data

            raw = linear()
        yield from _decode_all(raw, infos, kinds, decode)


def _decode_all(
    raw: Iterable[tuple[int, int, int, bytes]],
    infos: dict[int, _ChannelInfo],
    kinds: Container[str] | None,
    decode: bool,
) -> Iterator[RecordedMessage]:
    last_cid, info = -1, None
    for cid, log_time, publish_time, data in raw:
        if cid != last_cid:
            info = infos.get(cid)
            last_cid = cid
        if info is None or (kinds is not None and info.kind not in kinds):
            continue
        msg = None
        if decode and info.cls is not None:
            msg = info.cls()
            try:
                msg.ParseFromString(data)
            except (DecodeError, ValueError, TypeError):
                msg = None
        yield RecordedMessage(info.key, log_time, publish_time, info.message_name, msg, data)


def read_attachments(path: str | Path) -> dict[str, bytes]:
    """Attachments by name (the scenario is ``scenario.toml``)."""
    with files.open_regular(resolve(path), files.RECORDING) as f:
        reader = _seeking(f)
        if reader is not None:
            return {a.name: a.data for a in reader.iter_attachments()}
        return {r.name: r.data for r in _stream_records(f) if isinstance(r, Attachment)}


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """Metadata records by name: ``run``, ``versions``, ``recorder_stats`` (finished files only), ..."""
    with files.open_regular(resolve(path), files.RECORDING) as f:
        reader = _seeking(f)
        if reader is not None:
            return {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        return {r.name: dict(r.metadata) for r in _stream_records(f) if isinstance(r, Metadata)}


def recorder_stats(path: str | Path) -> tuple[dict[str, int], dict[str, int]]:
    """``(received, malformed)`` per key from the ``recorder_stats`` record ({} for a cut file)."""
    record = read_metadata(path).get("recorder_stats", {})
    received = {k[len("received:") :]: int(v) for k, v in record.items() if k.startswith("received:")}
    malformed = {k[len("malformed:") :]: int(v) for k, v in record.items() if k.startswith("malformed:")}
    return received, malformed


def summary(path: str | Path) -> dict[str, Any]:
    """Counts and time span of a recording.

    Keys: ``path`` (the file read), ``finished``, ``messages``, ``per_topic`` (per Zenoh key),
    ``per_message`` (per message name; foreign keys under ``"<foreign>"``), ``malformed`` (per key),
    ``time_span_ns`` (first, last log time; (0, 0) when empty), ``duration_s``.
    """
    file = resolve(path)
    per_topic: Counter[str] = Counter()
    per_message: Counter[str] = Counter()
    malformed: Counter[str] = Counter()
    first = last = 0
    finished = is_finished(file)
    for m in iter_messages(file, decode=True):
        per_topic[m.topic] += 1
        per_message[m.message_name or "<foreign>"] += 1
        if m.msg is None:
            malformed[m.topic] += 1
        if not first or m.log_time_ns < first:
            first = m.log_time_ns
        last = max(last, m.log_time_ns)
    return {
        "path": str(file),
        "finished": finished,
        "messages": sum(per_topic.values()),
        "per_topic": dict(per_topic),
        "per_message": dict(per_message),
        "malformed": dict(malformed),
        "time_span_ns": (first, last),
        "duration_s": (last - first) / 1e9,
    }


def _by_agent(path: str | Path, kind: str, order: Callable[[Any], int] | None) -> dict[int, list[Any]]:
    out: dict[int, list[Any]] = defaultdict(list)
    agents: dict[str, int | None] = {}
    for m in iter_messages(path, kinds=(kind,)):
        if m.msg is None:
            continue
        agent = agents.get(m.topic, -1)
        if agent == -1:
            agent = agents[m.topic] = keys.agent_of(m.topic)
        out[m.msg.sender if agent is None else agent].append(m.msg)  # type: ignore[attr-defined]
    if order is not None:
        for msgs in out.values():
            msgs.sort(key=order)
    return dict(sorted(out.items()))


def per_agent_states(path: str | Path) -> dict[int, list[pb.StateSample]]:
    """Every recorded state per agent id (from its key), one single-step StateSample per step
    (lookahead batches are split, see :func:`swarm.wire.codec.split_states`), sorted by step (stable)."""
    out = _by_agent(path, "state", None)
    return {
        agent: sorted((one for msg in msgs for one in wire.split_states(msg)), key=lambda s: s.step)
        for agent, msgs in out.items()
    }


def telemetry(path: str | Path) -> dict[int, list[pb.Telemetry]]:
    """Every decodable Telemetry batch per agent id, sorted by ``first_step`` (stable)."""
    return _by_agent(path, "telemetry", lambda t: t.first_step)


def statuses(path: str | Path) -> dict[int, list[pb.AgentStatus]]:
    """Every decodable AgentStatus per agent id, in receive order."""
    return _by_agent(path, "status", None)


def events(path: str | Path) -> list[pb.Event]:
    """Every decodable Event (agents' and the orchestrator's), in receive order."""
    return [m.msg for m in iter_messages(path, kinds=("event",)) if m.msg is not None]  # type: ignore[misc]


def control(path: str | Path) -> list[RecordedMessage]:
    """The control plane (grants, topologies, network updates, stops), in receive order."""
    return list(iter_messages(path, kinds=("grant", "topology", "network", "stop")))
