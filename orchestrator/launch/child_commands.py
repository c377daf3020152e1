"""The command line of each role of a run (router, recorder, agent, live view), after ``python``.

One builder for ``up`` (which starts them as its children) and ``compose`` (which writes them into
the compose file), so the two cannot drift apart; :func:`zenoh_flags` spells a role's Zenoh
connection (``--mode``, ``--listen``, ``--connect``) the same way for every one of them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence


def zenoh_flags(connect: Sequence[str] = (), listen: Sequence[str] = (), mode: str | None = None) -> list[str]:
    """``[--mode MODE] [--listen EP]... [--connect EP]...`` of one role's Zenoh session."""
    flags = ["--mode", mode] if mode else []
    flags += [word for ep in listen for word in ("--listen", ep)]
    flags += [word for ep in connect for word in ("--connect", ep)]
    return flags


def router(listen: str, run: str, *extra: str) -> list[str]:
    return ["-m", "orchestrator", "router", "--listen", listen, "--run", run, *extra]


def router_recording(out: str, scenario: str, meta: str) -> list[str]:
    """The router's flags that make it record the run into ``out`` from inside its own process."""
    return ["--record", out, "--scenario", scenario, "--meta", f"security={meta}"]


def recorder(run: str, net: Sequence[str], out: str, scenario: str, meta: str, *extra: str) -> list[str]:
    """The recorder of ``run`` into ``out``, checking that samples come from the run's roles."""
    return [
        "-m",
        "orchestrator",
        "record",
        "--run",
        run,
        *net,
        "--out",
        out,
        "--scenario",
        scenario,
        "--check-sources",
        "--meta",
        f"security={meta}",
        *extra,
    ]


def agent(role: str, agent_id: int, run: str, scenario: str, net: Sequence[str], clock: str, *extra: str) -> list[str]:
    return [
        "-m",
        "agents",
        role,
        "--id",
        str(agent_id),
        "--run",
        run,
        "--scenario",
        scenario,
        *net,
        "--clock",
        clock,
        *extra,
    ]


def late_start(start_step: int, initial: Sequence[float] | None) -> list[str]:
    """The flags of a robot that starts late (a join, a restart) at ``start_step`` from ``initial``
    (``--initial=...``: a state may begin with a minus sign, which argparse would take for an option)."""
    flags = ["--start-step", str(start_step)] if start_step else []
    if initial is not None:
        flags.append("--initial=" + ",".join(repr(float(v)) for v in initial))
    return flags


def live_view(run: str, connect: str, scenario: str, *extra: str) -> list[str]:
    return [
        "-m",
        "orchestrator.commands.results.live_view",
        "--run",
        run,
        *zenoh_flags([connect]),
        "--scenario",
        scenario,
        *extra,
    ]


MALLOC_ARENAS = "2"
"""glibc malloc arenas of the router and the recorder, instead of one per thread of Zenoh's runtime.
Measured (40 s lockstep paper, the recorder inside the router): the router's RSS grew 68 -> 83 MB
with glibc's default, 57 -> 61 MB with 2 arenas (allocator fragmentation, not a leak)."""


def router_env() -> dict[str, str]:
    """The environment of the router and recorder processes (a MALLOC_ARENA_MAX set by the user wins)."""
    return {"MALLOC_ARENA_MAX": os.environ.get("MALLOC_ARENA_MAX", MALLOC_ARENAS)}
