"""Where each agent's time went, from the ``Profile`` its telemetry carries (see :mod:`agents.profile`).

:func:`summary` turns one agent's last (cumulative) profile into the plain dict written to
``metrics.json`` (``profile``: per agent), :func:`format_table` into the table ``up`` and
``bench`` print: each share in % of the agent's loop wall time, the shares' sum against that wall
time (``accounted``), the process's CPU time per step and context switches per step.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from agents.profile import SHARES
from swarm.proto import swarm_pb2 as pb

MESSAGES_NOTE = (
    "Zenoh msgs: state messages an agent sent and took in; one carries one state or a lookahead batch of "
    "several, so they are fewer than the states metrics.json counts (published_states, received_states)"
)
SHORT = {
    "controller": "ctrl",
    "plant": "fmu",
    "encode": "enc",
    "publish": "pub",
    "decode": "dec",
    "wait_neighbours": "wait nbr",
    "wait_grant": "wait grant",
    "control": "ctl",
    "telemetry": "tel",
    "sleep": "sleep",
    "other": "other",
}


def seconds(msg: pb.Profile) -> dict[str, float]:
    """Seconds spent in each share of the loop."""
    return {name: float(getattr(msg, f"{name}_s")) for name in SHARES}


def summary(msg: pb.Profile) -> dict[str, Any]:
    """One agent's profile as plain numbers (shares in % of the loop's wall time)."""
    wall = float(msg.wall_s)
    secs = seconds(msg)
    steps = int(msg.steps)
    cpu = float(msg.cpu_user_s + msg.cpu_system_s)
    per = 1.0 / steps if steps else 0.0
    return {
        "steps": steps,
        "wall_s": wall,
        "share_pct": {name: (100.0 * s / wall if wall else 0.0) for name, s in secs.items()},
        "accounted_pct": 100.0 * sum(secs.values()) / wall if wall else 0.0,
        "cpu_s": cpu,
        "cpu_per_step_us": 1e6 * cpu * per,
        "voluntary_switches_per_step": msg.voluntary_switches * per,
        "involuntary_switches_per_step": msg.involuntary_switches * per,
        # Zenoh state messages, each one state or a lookahead batch of several (states: *_states of metrics.json)
        "messages_published": int(msg.messages_published),
        "messages_received": int(msg.messages_received),
    }


def format_table(profiles: Mapping[int, pb.Profile]) -> str:
    """One row per agent: the shares (% of its loop wall time), CPU and switches per step."""
    rows = {agent: summary(msg) for agent, msg in sorted(profiles.items())}
    used = [name for name in SHARES if any(r["share_pct"][name] >= 0.05 for r in rows.values())]
    head = ["agent", *(SHORT[name] for name in used), "sum", "CPU µs/step", "csw/step", "Zenoh msgs out/in"]
    body = []
    for agent, r in rows.items():
        body.append(
            [
                str(agent),
                *(f"{r['share_pct'][name]:.1f}" for name in used),
                f"{r['accounted_pct']:.1f}",
                f"{r['cpu_per_step_us']:,.0f}",
                f"{r['voluntary_switches_per_step'] + r['involuntary_switches_per_step']:.1f}",
                f"{r['messages_published']}/{r['messages_received']}",
            ]
        )
    widths = [max(len(h), *(len(row[c]) for row in body)) if body else len(h) for c, h in enumerate(head)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths, strict=True))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)) for row in body]
    lines.append(MESSAGES_NOTE)
    return "where the time went (% of each agent's loop wall time):\n" + "\n".join(lines)
