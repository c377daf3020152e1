"""The run's Zenoh router: ``python -m orchestrator router --listen tcp/127.0.0.1:7447``.

There is no ``zenohd`` on PyPI; a Python session opened in ``router`` mode routes for every
client of the run (``shared/notes/zenoh-python.md``). It prints ``ready <endpoint>`` once
listening and runs until SIGINT/SIGTERM. With ``--credentials DIR`` (a run's credentials folder)
it admits only the run's roles (mutual TLS and user/password) and enforces the run's access rules;
with ``--run`` too it prints an ``impostor session:`` line for every session that authenticated as a
role under another session id than the role's own (:mod:`orchestrator.launch.impostors`).

With ``--record PATH`` the run's recorder (:class:`orchestrator.record.recorder.Recorder`) lives in the
router's own process, on the router's session: every sample the router routes reaches it by
local delivery, with no socket hop and no process of its own (what ``up`` does). The recording
is finished once the run's ``Stop`` has arrived and the run has been quiet for ``--quiet-s``
(the line ``recording finished: ...`` is printed), or at SIGINT/SIGTERM; the router goes on
routing until it is told to end.
"""

from __future__ import annotations

import contextlib
import random
import signal
import socket
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

import zenoh

from agents import session as session_mod
from agents.run_watch import OrchestratorWatch
from orchestrator.launch.impostors import ImpostorWatch
from orchestrator.record.recorder import STOP_QUIET_S, Recorder, expected_sources
from swarm import files
from swarm.exit_codes import ExitCode
from swarm.security import acl, credentials
from swarm.wire import keys

RECORDING_FAILED = "recording failed:"
"""How the router's log line starts when its recorder cannot write (``up`` watches for it)."""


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


def _say(line: str) -> None:
    print(line, flush=True)


@dataclass(frozen=True)
class RouterOptions:
    """What a run's router does (the flags of ``python -m orchestrator router``)."""

    listen: Sequence[str] = ()  # endpoints; default tls/ or tcp/0.0.0.0:7447
    run: str = ""  # the run it serves (a label for logs and process lists)
    exit_after_stop: float = 0.0  # with run: exit this long after the run's Stop (0 = until a signal)
    record: Path | None = None  # with run: record swarm/<run>/** into this MCAP file
    scenario: Path | None = None  # with record: the scenario TOML to attach
    meta: Sequence[str] = ()  # with record: KEY=VALUE entries of the recording's metadata
    quiet_s: float = STOP_QUIET_S  # with record: finish this long after the last sample once a Stop came
    credentials: str | None = None  # the run's credentials folder


def serve(args: RouterOptions) -> int:
    """Route (and record) until a signal, or until the run is over with ``exit_after_stop``; the exit code."""
    if args.record is not None and not args.run:
        print("router: --record needs --run", file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        cred = credentials.from_args(args.credentials, acl.ROUTER)
        listen = args.listen or [f"{'tls' if cred else 'tcp'}/0.0.0.0:7447"]
        cfg = session_mod.config("router", listen=listen, credential=cred)
        attachments = (
            {"scenario.toml": files.read_bytes(args.scenario, files.SCENARIO)} if args.scenario is not None else {}
        )
    except (credentials.CredentialError, files.InputFileError, zenoh.ZError, OSError) as exc:
        print(f"router: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    bad = [item for item in args.meta if "=" not in item]
    if bad:
        print(f"router: --meta {bad[0]!r} is not KEY=VALUE", file=sys.stderr)
        return ExitCode.BAD_INPUT
    meta = dict(item.partition("=")[::2] for item in args.meta)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    stopped_at: list[float] = []
    # RUST_LOG=zenoh::net::routing::interceptor::access_control=trace shows what the rules drop.
    zenoh.init_log_from_env_or("error")
    code, finished = ExitCode.OK, False
    with zenoh.open(cfg) as session:
        recorder: Recorder | None = None
        watch: OrchestratorWatch | None = None
        impostors: ImpostorWatch | None = None
        try:
            if args.run and cred is not None:  # first: the router accepts links from its open on
                run, run_cred = args.run, cred
                impostors = ImpostorWatch(session, lambda role: credentials.session_zid(role, run, run_cred), _say)
            if args.record is not None:
                recorder = Recorder(
                    session,
                    args.run,
                    args.record,
                    attachments=attachments,
                    metadata={"recording": {"host": "router", **meta}},
                    sources=expected_sources(args.run, cred),
                )
                recorder.start()
            if args.run and (args.exit_after_stop > 0 or recorder is not None):
                # A run whose orchestrator is gone is over as if it had sent Stop.
                watch = OrchestratorWatch(session, args.run, lambda: stopped_at.append(time.monotonic()))
            if args.run and args.exit_after_stop > 0:
                session.declare_subscriber(keys.ctl(args.run, "stop"), lambda _s: stopped_at.append(time.monotonic()))
            print("ready " + " ".join(listen), flush=True)
            while not stop.wait(0.1):
                over = recorder.over(bool(watch and watch.gone.is_set()), args.quiet_s) if recorder else None
                if over == "write error" and recorder is not None:
                    # A recording that cannot be written is a fault of the run: the orchestrator reads
                    # this line, names the file and stops the run (the router goes on routing until then).
                    print(f"{RECORDING_FAILED} cannot write {args.record}: {recorder.error}", flush=True)
                    recorder.stop()
                    recorder, code = None, ExitCode.ERROR
                elif over is not None and recorder is not None:
                    print(f"recording finished: {recorder.stop().summary_line()}", flush=True)
                    recorder, finished = None, True
                if args.exit_after_stop > 0 and finished and watch is not None and watch.gone.is_set():
                    # Nothing to wait for: the recording is final and the orchestrator (which needs the
                    # router until it has every agent's end) has left. Ends within compose's grace.
                    print(f"run {args.run} is over and its recording is finished: exiting", flush=True)
                    break
                if args.exit_after_stop > 0 and stopped_at and time.monotonic() - stopped_at[0] >= args.exit_after_stop:
                    print(
                        f"run {args.run} stopped (or its orchestrator is gone) {args.exit_after_stop:g} s ago: exiting",
                        flush=True,
                    )
                    break
        finally:
            if recorder is not None:
                print(f"recording finished: {recorder.stop().summary_line()}", flush=True)
            if watch is not None:
                watch.close()
            if impostors is not None:
                impostors.close()
    return code
