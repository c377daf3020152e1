"""The messages the agents rejected during a run, from the recording (``rejected`` Events).

Each agent records, as it goes, the running count of what it rejected per (key, reason)
(:mod:`agents.wire.admission`); the last count of each is the total.
"""

from __future__ import annotations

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


def format_table(found: Rejections) -> str:
    """A small table for the terminal ('rejected: none' when nothing was rejected)."""
    if not found:
        return "rejected messages: none"
    rows = [("agent", "key", "reason", "count"), *((str(a), k, r, str(n)) for (a, k, r), n in sorted(found.items()))]
    widths = [max(len(row[c]) for row in rows) for c in range(4)]
    lines = ["rejected messages (dropped by the agents' own checks):"]
    lines += ["  " + "  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)) for row in rows]
    return "\n".join(lines)
