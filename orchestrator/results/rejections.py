"""The messages the agents rejected during a run, from the recording (``rejected`` Events).

Each agent records, as it goes, the running count of what it rejected per (key, reason)
(:mod:`agents.wire.admission`); the last count of each is the total.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from agents.wire import admission
from orchestrator.record import recording

Rejections = dict[tuple[int, str, str], int]  # (agent, key, reason) -> count


def from_recording(path: str | Path) -> Rejections:
    found: Rejections = {}
    for event in recording.events(path):
        if event.kind != admission.REJECTED:
            continue
        parsed = admission.parse_event_text(event.text)
        if parsed is not None:
            key, reason, count = parsed
            where = (int(event.sender), key, reason)
            found[where] = max(found.get(where, 0), count)
    return found


def as_json(found: Rejections) -> list[dict[str, object]]:
    return [{"agent": a, "key": k, "reason": r, "count": n} for (a, k, r), n in sorted(found.items())]


def format_table(found: Rejections, in_recording: int = 0, dropped_by_agents: Mapping[int, int] | None = None) -> str:
    """A small table for the terminal: what the agents rejected by key and reason, then the malformed
    samples the recorder counted (``in_recording``) and the malformed or foreign samples each agent
    dropped (``dropped_by_agents``, from its telemetry). "none" only when all of them are nothing."""
    dropped = {a: n for a, n in sorted((dropped_by_agents or {}).items()) if n}
    lines = []
    if found:
        rows = [
            ("agent", "key", "reason", "count"),
            *((str(a), k, r, str(n)) for (a, k, r), n in sorted(found.items())),
        ]
        widths = [max(len(row[c]) for row in rows) for c in range(4)]
        lines = ["rejected messages (dropped by the agents' own checks):"]
        lines += ["  " + "  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)) for row in rows]
    elif in_recording or dropped:
        lines = ["rejected messages: none reported by key (a faulted run's agents may not have reported theirs)"]
    else:
        return "rejected messages: none"
    if in_recording:
        lines.append(f"malformed samples in the recording: {in_recording:,}")
    if dropped:
        per_agent = ", ".join(f"agent {a}: {n:,}" for a, n in dropped.items())
        lines.append(f"malformed or foreign samples the agents dropped: {per_agent}")
    return "\n".join(lines)
