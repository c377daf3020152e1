"""The run's Zenoh router: ``python -m orchestrator router --listen tcp/127.0.0.1:7447``.

There is no ``zenohd`` on PyPI; a Python session opened in ``router`` mode routes for every
client of the run (``shared/notes/zenoh-python.md``). It prints ``ready <endpoint>`` once
listening and runs until SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import contextlib
import random
import signal
import socket
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from types import FrameType

import zenoh

from agents import session as session_mod
from agents.run_watch import OrchestratorWatch
from swarm import keys


def free_port() -> int:
    """A free TCP port on 127.0.0.1 below the kernel's ephemeral range (an ephemeral port can be
    taken as the source port of another connection later, see the Zenoh notes)."""
    high = 30000
    with contextlib.suppress(OSError, ValueError, IndexError):
        high = min(high, int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0]) - 1)
    rng = random.Random()
    for _ in range(200):
        port = rng.randrange(max(1024, high - 10000), high)
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    raise RuntimeError(f"no free TCP port below {high} on 127.0.0.1")


def distinct_free_ports(n: int) -> list[int]:
    """``n`` different free ports (see :func:`free_port`)."""
    ports: list[int] = []
    while len(ports) < n:
        port = free_port()
        if port not in ports:
            ports.append(port)
    return ports


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m orchestrator router", description=__doc__)
    p.add_argument("--listen", action="append", default=[], help="endpoint(s), default tcp/0.0.0.0:7447")
    p.add_argument("--run", default="", help="the run this router serves (a label for logs and process lists)")
    p.add_argument("--exit-after-stop", type=float, default=0.0, metavar="S",
                   help="with --run: exit S seconds after the run's stop message or after its orchestrator is "
                        "gone (so that `docker compose up` ends by itself); 0 = run until a signal")
    args = p.parse_args(argv)
    listen = args.listen or ["tcp/0.0.0.0:7447"]
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    stopped_at: list[float] = []
    with zenoh.open(session_mod.config("router", listen=listen)) as session:
        if args.run and args.exit_after_stop > 0:
            session.declare_subscriber(keys.ctl(args.run, "stop"), lambda _s: stopped_at.append(time.monotonic()))
            _watch = OrchestratorWatch(session, args.run, lambda: stopped_at.append(time.monotonic()))
        print("ready " + " ".join(listen), flush=True)
        while not stop.wait(0.5):
            if stopped_at and time.monotonic() - stopped_at[0] >= args.exit_after_stop:
                print(f"run {args.run} stopped (or its orchestrator is gone) {args.exit_after_stop:g} s ago: "
                      "exiting", flush=True)
                break
    return 0
