"""``python -m orchestrator record``: a recording process of its own for a run.

It records ``swarm/<run>/**`` (:class:`orchestrator.record.recorder.Recorder`) until SIGINT or
SIGTERM, or once the run is over and quiet (a ``Stop`` arrived, or the orchestrator's liveliness
token is gone) for ``--quiet-s``; then it finalizes the file and prints a summary line. Exit codes:
0 recorded, 1 no session or the file could not be written (the message names it), 2 bad arguments.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path
from types import FrameType

import zenoh

from agents.run_watch import OrchestratorWatch
from agents.session import for_role
from orchestrator.record.recorder import STOP_QUIET_S, Recorder, expected_sources
from swarm import command_line, files
from swarm.command_line import add_credentials_flag
from swarm.exit_codes import ExitCode
from swarm.security.acl import RECORDER
from swarm.wire import keys


def _parser() -> argparse.ArgumentParser:
    p = command_line.ArgumentParser(
        prog="swarm record",
        description="Record every sample of a run (swarm/<run>/**) into an MCAP file. Ends on SIGINT/"
        f"SIGTERM, or {STOP_QUIET_S} s after the last sample once a Stop has arrived on ctl/stop.",
    )
    p.add_argument("--run", required=True, help="run id (the <run> of swarm/<run>/**)")
    p.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint of the run's router, e.g. tcp/127.0.0.1:7447 (repeatable)",
    )
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT", help="endpoint to listen on")
    p.add_argument("--mode", default="client", choices=("client", "peer"), help="Zenoh mode (default client)")
    p.add_argument("--out", required=True, type=Path, help="the MCAP file to write (PATH.part until finished)")
    p.add_argument("--scenario", type=Path, help="scenario TOML, attached as scenario.toml")
    p.add_argument(
        "--meta",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="extra entry of the 'recording' metadata record (repeatable)",
    )
    add_credentials_flag(p)
    p.add_argument(
        "--check-sources",
        action="store_true",
        help="record state and control samples not from their role's session apart (see the docs)",
    )
    p.add_argument("--quiet-s", type=float, default=STOP_QUIET_S, help="quiet time after a Stop (s)")
    p.add_argument("--max-s", type=float, default=0.0, help="stop after this many seconds (0: no limit)")
    return p


class _StopFlag:
    """Set from a signal handler; polled by the main loop (SIGINT is not delivered inside recv)."""

    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self, signum: int, _frame: FrameType | None) -> None:
        self.signal = signum


def main(argv: list[str] | None = None) -> int:
    """``swarm record``: record a run until a signal or a Stop, finalize, print a summary line."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["record"]:  # tolerate being handed the subcommand name too
        args = args[1:]
    opts = _parser().parse_args(args)
    try:
        keys.check_run_id(opts.run)
    except keys.KeyExprError as exc:
        print(f"swarm record: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    attachments: dict[str, bytes] = {}
    if opts.scenario is not None:
        try:
            attachments["scenario.toml"] = files.read_bytes(opts.scenario, files.SCENARIO)
        except files.InputFileError as exc:
            print(f"swarm record: {exc}", file=sys.stderr)
            return ExitCode.BAD_INPUT
    extra: dict[str, str] = {}
    for item in opts.meta:
        k, sep, v = item.partition("=")
        if not sep:
            print(f"swarm record: --meta {item!r} is not KEY=VALUE", file=sys.stderr)
            return ExitCode.BAD_INPUT
        extra[k] = v
    if opts.scenario is not None:
        extra.setdefault("scenario_file", opts.scenario.name)
    metadata = {"recording": extra} if extra else None

    flag = _StopFlag()
    previous = {}
    if threading.current_thread() is threading.main_thread():  # signals only reach the main thread
        previous = {sig: signal.signal(sig, flag) for sig in (signal.SIGINT, signal.SIGTERM)}

    session: zenoh.Session | None = None
    recorder: Recorder | None = None
    try:
        try:
            cfg, cred = for_role(RECORDER, opts.run, opts.credentials, opts.mode, opts.connect, opts.listen)
            session = zenoh.open(cfg)
        except Exception as exc:
            print(
                f"swarm record: cannot open a Zenoh session ({', '.join(opts.connect)}): {exc}",
                file=sys.stderr,
            )
            return ExitCode.ERROR
        sources = expected_sources(opts.run, cred) if opts.check_sources else None
        recorder = Recorder(session, opts.run, opts.out, attachments=attachments, metadata=metadata, sources=sources)
        try:
            recorder.start()
        except OSError as exc:
            print(f"swarm record: cannot write {opts.out}: {exc}", file=sys.stderr)
            return ExitCode.ERROR
        print(f"swarm record [{opts.run}]: recording {keys.everything(opts.run)} -> {opts.out}", flush=True)
        # A run whose orchestrator is gone (killed, its host lost) is over as if it had sent Stop.
        orchestrator = OrchestratorWatch(session, opts.run, lambda: None)
        deadline = time.monotonic() + opts.max_s if opts.max_s > 0 else float("inf")
        reason = "time limit"
        while time.monotonic() < deadline:
            if flag.signal is not None:
                reason = signal.Signals(flag.signal).name
                break
            over = recorder.over(orchestrator.gone.is_set(), opts.quiet_s)
            if over is not None:
                reason = over
                break
            time.sleep(0.05)
        orchestrator.close()
        stats = recorder.stop()
        print(f"swarm record [{opts.run}, {reason}]: {stats.summary_line()}", flush=True)
        if stats.error:
            print(f"swarm record: cannot write {opts.out}: {stats.error}", file=sys.stderr, flush=True)
        return ExitCode.ERROR if stats.error else ExitCode.OK
    finally:
        if recorder is not None:
            recorder.stop()
        if session is not None:
            session.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == "__main__":
    sys.exit(main())
