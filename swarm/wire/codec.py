"""Encoding and defensive decoding of the ``swarm.v1`` messages (``swarm/proto/swarm.proto``).

``decode`` never raises on bad bytes: it returns None, so receivers count and drop malformed or
foreign samples instead of crashing.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import TypeVar

from google.protobuf.descriptor_pb2 import FileDescriptorSet
from google.protobuf.message import DecodeError, Message

from swarm.network.impairments import Burst, LinkParams, NetworkSpec
from swarm.proto import swarm_pb2 as pb

SCHEMA_VERSION = 4  # v3 (v2 + AgentStatus.z, Telemetry.z) + AgentStatus.x, FaultCommand (ctl/fault)
PACKAGE = "swarm.v1"
M = TypeVar("M", bound=Message)


def decode(cls: type[M], payload: bytes) -> M | None:
    """Parse ``payload`` as ``cls``; None when it is not a valid message of that type."""
    msg = cls()
    try:
        msg.ParseFromString(payload)
    except (DecodeError, ValueError, TypeError):
        return None
    return msg


def message_class(name: str) -> type[Message]:
    return getattr(pb, name)


def file_descriptor_set() -> bytes:
    """The serialized FileDescriptorSet of the schema: the MCAP schema data for every channel."""
    fds = FileDescriptorSet()
    pb.DESCRIPTOR.CopyToProto(fds.file.add())
    return fds.SerializeToString()


def link_impairment(src: int, dst: int, p: LinkParams, is_default: bool = False) -> pb.LinkImpairment:
    """The wire form of one link's impairment."""
    b = p.burst
    return pb.LinkImpairment(
        src=src,
        dst=dst,
        delay=p.delay,
        jitter=p.jitter,
        loss=p.loss,
        burst=b is not None,
        p_gb=b.p_gb if b else 0.0,
        p_bg=b.p_bg if b else 0.0,
        loss_good=b.loss_good if b else 0.0,
        loss_bad=b.loss_bad if b else 0.0,
        is_default=is_default,
    )


UPDATE_BYTES = 16 * 1024
"""Largest ``NetworkUpdate`` put in one message (:func:`network_updates`). Zenoh's low-latency
transport does not fragment: a message above its batch size (48 KiB on these links) corrupts the
link's framing and the router drops the sender. Every directed link of 101 agents is ~60 KB
(measured: `up --topology ring --agents 100` lost every agent's link when the first one went out)."""


def _incoming(net: NetworkSpec, n_agents: int, step: int, dst: int) -> list[pb.LinkImpairment]:
    """The impairment of every link into ``dst`` in force from ``step``."""
    return [link_impairment(src, dst, net.params_at(src, dst, step)) for src in range(n_agents) if src != dst]


def network_update(net: NetworkSpec, n_agents: int, step: int, h: float, sender: int) -> pb.NetworkUpdate:
    """The ``NetworkUpdate`` of every directed link's impairment in ``net`` in force from ``step``."""
    links = [link for dst in range(n_agents) for link in _incoming(net, n_agents, step, dst)]
    return pb.NetworkUpdate(sender=sender, step=step, time=step * h, links=links, self_delay=net.self_delay)


def network_updates(
    net: NetworkSpec, n_agents: int, step: int, h: float, sender: int, max_bytes: int = UPDATE_BYTES
) -> list[pb.NetworkUpdate]:
    """:func:`network_update` in messages of at most ``max_bytes`` (one receiver's links may exceed
    it alone): each holds every link into some receivers, so each agent finds its own in one."""
    parts: list[list[pb.LinkImpairment]] = [[]]
    size = 0
    for dst in range(n_agents):
        row = _incoming(net, n_agents, step, dst)
        row_bytes = sum(link.ByteSize() + 3 for link in row)  # + the field's tag and length
        if parts[-1] and size + row_bytes > max_bytes:
            parts.append([])
            size = 0
        parts[-1] += row
        size += row_bytes
    return [
        pb.NetworkUpdate(sender=sender, step=step, time=step * h, links=links, self_delay=net.self_delay)
        for links in parts
    ]


def link_params(msg: pb.LinkImpairment) -> LinkParams:
    """The impairment a ``LinkImpairment`` describes."""
    burst = Burst(msg.p_gb, msg.p_bg, msg.loss_good, msg.loss_bad) if msg.burst else None
    return LinkParams(msg.delay, msg.jitter, msg.loss, burst)


def state_count(msg: pb.StateSample) -> int:
    """How many consecutive steps a ``StateSample`` carries (``count`` 0 means one)."""
    return max(1, int(msg.count))


def state_rows(msg: pb.StateSample) -> Iterator[tuple[int, Sequence[float], Sequence[float]]]:
    """``(step, x, z)`` of every step a ``StateSample`` carries, in order (a lookahead batch holds
    ``count`` rows, row-major); nothing when ``x`` or ``z`` is not ``count`` rows long."""
    count, k0 = state_count(msg), int(msg.step)
    if count == 1:
        yield k0, msg.x, msg.z
        return
    nx, rx = divmod(len(msg.x), count)
    nz, rz = divmod(len(msg.z), count)
    if rx or rz:
        return
    x, z = list(msg.x), list(msg.z)
    for n in range(count):
        yield k0 + n, x[n * nx : (n + 1) * nx], z[n * nz : (n + 1) * nz]


def split_states(msg: pb.StateSample) -> list[pb.StateSample]:
    """One single-step ``StateSample`` per step of ``msg`` (the same message when it holds one)."""
    if state_count(msg) == 1:
        return [msg]
    return [
        pb.StateSample(
            sender=msg.sender, step=k, time=msg.time + (k - msg.step) * msg.h, x=x, z=z, wall_time=msg.wall_time
        )
        for k, x, z in state_rows(msg)
    ]
