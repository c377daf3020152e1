"""``python -m orchestrator.commands.results.live_view``: the live Rerun view's process
(:mod:`orchestrator.view.live_view`), started by ``up --view``."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Sequence
from types import FrameType

import zenoh

from orchestrator.view import live_view
from orchestrator.view.live_view import DEFAULT_VIEWER, LiveViewOptions
from swarm import command_line
from swarm.command_line import add_credentials_flag
from swarm.exit_codes import ExitCode
from swarm.scenario import model as scenario_mod
from swarm.security import credentials
from swarm.wire import keys


def main(argv: Sequence[str] | None = None) -> int:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator.commands.results.live_view",
        description=live_view.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--run", required=True, help="the run id (swarm/<run>/...)")
    p.add_argument("--connect", required=True, help="the run's Zenoh router, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--scenario", required=True, help="the run's scenario file (up writes OUT/scenario.toml)")
    add_credentials_flag(p)
    sink = p.add_mutually_exclusive_group()
    sink.add_argument("--spawn", action="store_true", help="start a native viewer (needs a display)")
    sink.add_argument("--save", default=None, metavar="PATH.rrd", help="stream into an .rrd file")
    sink.add_argument("--viewer", default=DEFAULT_VIEWER, help=f"a running viewer (default {DEFAULT_VIEWER})")
    p.add_argument("--rate", type=float, default=30.0, help="map frames per wall-clock second (default 30)")
    p.add_argument("--series-rate", type=float, default=100.0, help="time-series samples per simulated second")
    p.add_argument("--flush", type=float, default=0.5, help="send the time series every FLUSH wall seconds")
    p.add_argument("--nice", type=int, default=10, help="lower this process's priority by NICE (default 10)")
    p.add_argument("--trail", type=float, default=2.0, help="trails keep the last TRAIL x RATE frames (default 2)")
    args = p.parse_args(argv)
    if not (0 < args.rate <= 120 and args.series_rate > 0 and args.trail >= 0 and args.flush > 0):
        p.error("--rate must be in (0, 120], --series-rate and --flush > 0, --trail >= 0")
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    if args.nice and hasattr(os, "nice"):
        os.nice(args.nice)  # the swarm comes first when the cores are busy
    options = LiveViewOptions(
        run=args.run,
        connect=args.connect,
        scenario=args.scenario,
        credentials=args.credentials,
        spawn=args.spawn,
        save=args.save,
        viewer=args.viewer,
        rate=args.rate,
        series_rate=args.series_rate,
        flush=args.flush,
        trail=args.trail,
    )
    try:
        return live_view.run(options, stop)
    except (scenario_mod.ScenarioError, keys.KeyExprError, credentials.CredentialError, zenoh.ZError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT


if __name__ == "__main__":
    from agents import parent_watch

    parent_watch.arm_from_environment()  # started by `up --view`: end when `up` is gone
    sys.exit(main())
