"""What an agent accepts from the wire, checked before it acts on anything; rejections counted.

Defence in depth behind the router's access control (``swarm.security.acl``), and the only defence with
``--insecure``:

- a **control message** (``ctl/grant``, ``ctl/topology``, ``ctl/network``, ``ctl/stop``, ``ctl/fault``) is decoded
  first and accepted only if it names the orchestrator as sender and its Zenoh source info names
  the orchestrator's session;
- a **state sample** of agent ``j`` (one state, or a lookahead batch of ``count`` states) is
  accepted only if it decodes, names ``j`` as sender, carries as many finite components per step as
  the receiver's state, starts at the step the link expects, and its source info names agent
  ``j``'s session.

Sessions have fixed ids per role and run (``swarm.security.credentials.zid_of``), and each publisher puts
its session's entity id in every sample's source info. Zenoh 1.x does not authenticate source info
(the sender writes it): it stops samples from any other session that does not bother to forge it
(a stray tool, a misconfigured run, the garbage of a fuzzer), not a determined forger on an open
network — that is what the credentials and the router's rules are for, which make the key itself
the proof of origin (only agent ``j`` may put ``state/<j>``; only the orchestrator ``ctl/*``), and
the router names a second session of a role (:mod:`orchestrator.launch.impostors`).

Every rejection is counted per (key, reason); :meth:`Admission.changed` hands the counts that moved
to the node, which records them as ``Event(kind="rejected")`` messages (:func:`event_text`).
"""

from __future__ import annotations

import math
import re
import threading
from collections import Counter
from collections.abc import Callable

import zenoh

from swarm.proto import swarm_pb2 as pb
from swarm.wire import codec as wire
from swarm.wire import keys

REJECTED = "rejected"  # the Event kind
_TEXT = re.compile(r"^(?P<reason>[a-z-]+) on (?P<key>\S+): (?P<count>\d+)$")

# Reasons (short, stable: they appear in recordings and tables).
UNDECODABLE = "undecodable"
UNKNOWN_KEY = "unknown-key"
NOT_ORCHESTRATOR = "not-from-orchestrator"
WRONG_SENDER = "wrong-sender"
NO_SOURCE = "no-source-info"
WRONG_SOURCE = "wrong-session"
BAD_SIZE = "wrong-size"
NOT_FINITE = "not-finite"
OUT_OF_SEQUENCE = "out-of-sequence"

CONTROL = {
    "grant": pb.Grant,
    "topology": pb.Topology,
    "network": pb.NetworkUpdate,
    "stop": pb.Stop,
    "fault": pb.FaultCommand,
}


def event_text(key: str, reason: str, count: int) -> str:
    return f"{reason} on {key}: {count}"


def parse_event_text(text: str) -> tuple[str, str, int] | None:
    """``(key, reason, count)`` of a ``rejected`` Event's text, or None."""
    m = _TEXT.match(text)
    return (m["key"], m["reason"], int(m["count"])) if m else None


class Admission:
    """The checks of one agent; ``zid_of_role`` gives the session id a role's samples must carry."""

    def __init__(self, run: str, zid_of_role: Callable[[str], str], state_size: int) -> None:
        self.run = run
        self.zid_of_role = zid_of_role
        self.state_size = state_size
        self.rejected: Counter[tuple[str, str]] = Counter()
        self._reported: Counter[tuple[str, str]] = Counter()
        self._lock = threading.Lock()
        self._zids: dict[str, str] = {}

    @property
    def total(self) -> int:
        return sum(self.rejected.values())

    def _reject(self, key: str, reason: str) -> None:
        with self._lock:
            self.rejected[(key, reason)] += 1

    def _zid(self, role: str) -> str:
        if role not in self._zids:
            self._zids[role] = self.zid_of_role(role)
        return self._zids[role]

    def _from(self, sample: zenoh.Sample, role: str) -> str | None:
        """None if the sample's source info names ``role``'s session, else the reason."""
        info = sample.source_info
        if info is None:
            return NO_SOURCE
        return None if str(info.source_id.zid) == self._zid(role) else WRONG_SOURCE

    def control(self, sample: zenoh.Sample) -> object | None:
        """The decoded control message of ``sample`` if it is acceptable, else None (counted)."""
        key = str(sample.key_expr)
        cls = CONTROL.get(key.rsplit("/", 1)[-1]) if key.startswith(keys.ctl(self.run, "")) else None
        if cls is None:
            self._reject(key, UNKNOWN_KEY)
            return None
        msg = wire.decode(cls, sample.payload.to_bytes())
        reason = (
            UNDECODABLE
            if msg is None
            else (NOT_ORCHESTRATOR if msg.sender != keys.ORCHESTRATOR_ID else self._from(sample, "orchestrator"))
        )
        if reason is not None:
            self._reject(key, reason)
            return None
        return msg

    def state(
        self, j: int, role: str, sample: zenoh.Sample, expected: int | None
    ) -> list[tuple[int, tuple[float, ...]]]:
        """``(step, z)`` of each state of agent ``j``'s sample (role ``role``) if acceptable, else
        none (counted)."""
        # The session first: it is the cheapest check, and what a flood of foreign samples fails.
        reason = self._from(sample, role)
        msg = wire.decode(pb.StateSample, sample.payload.to_bytes()) if reason is None else None
        if reason is None:
            reason = self._state_content(j, msg, expected)
        if reason is not None or msg is None:
            self._reject(str(sample.key_expr), reason or UNDECODABLE)
            return []
        if len(msg.z) == self.state_size:
            return [(int(msg.step), tuple(msg.z))]
        return [(m, tuple(z)) for m, _, z in wire.state_rows(msg)]

    def _state_content(self, j: int, msg: pb.StateSample | None, expected: int | None) -> str | None:
        """None if ``msg`` is a well-formed state sample of agent ``j`` at ``expected``, else the reason."""
        if msg is None:
            return UNDECODABLE
        if msg.sender != j:
            return WRONG_SENDER
        if len(msg.z) != self.state_size * wire.state_count(msg):
            return BAD_SIZE
        if not all(map(math.isfinite, msg.z)):
            return NOT_FINITE
        if expected is not None and msg.step != expected:
            return OUT_OF_SEQUENCE
        return None

    def changed(self) -> list[tuple[str, str, int]]:
        """``(key, reason, count so far)`` for every count that moved since the last call."""
        with self._lock:
            moved = [(k, r, n) for (k, r), n in sorted(self.rejected.items()) if self._reported[(k, r)] != n]
            self._reported = Counter(self.rejected)
        return moved
