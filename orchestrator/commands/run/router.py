"""``python -m orchestrator router``: a Zenoh router for a run (:mod:`orchestrator.launch.router`), started
this way by ``up`` and by compose files."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from orchestrator.launch import router
from orchestrator.launch.router import STOP_QUIET_S, RouterOptions
from swarm import command_line
from swarm.command_line import add_credentials_flag


def main(argv: Sequence[str] | None = None) -> int:
    p = command_line.ArgumentParser(prog="python -m orchestrator router", description=router.__doc__)
    p.add_argument("--listen", action="append", default=[], help="endpoint(s), default tcp/0.0.0.0:7447")
    p.add_argument("--run", default="", help="the run this router serves (a label for logs and process lists)")
    p.add_argument(
        "--exit-after-stop",
        type=float,
        default=0.0,
        metavar="S",
        help="with --run: exit S seconds after the run's stop message or after its orchestrator is "
        "gone (so that `docker compose up` ends by itself), and with --record as soon as the "
        "recording is finished and the orchestrator is gone; 0 = run until a signal",
    )
    p.add_argument(
        "--record",
        type=Path,
        default=None,
        metavar="PATH",
        help="with --run: record swarm/<run>/** into this MCAP file from inside the router (state and "
        "control samples not from their role's session are recorded apart, see the recorder)",
    )
    p.add_argument("--scenario", type=Path, default=None, help="with --record: scenario TOML to attach")
    p.add_argument(
        "--meta",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="with --record: extra entry of the recording's 'recording' metadata record (repeatable)",
    )
    p.add_argument(
        "--quiet-s",
        type=float,
        default=STOP_QUIET_S,
        help="with --record: finish the recording this long after the last sample once a Stop came",
    )
    add_credentials_flag(p)
    args = p.parse_args(argv)
    return router.serve(
        RouterOptions(
            listen=tuple(args.listen),
            run=args.run,
            exit_after_stop=args.exit_after_stop,
            record=args.record,
            scenario=args.scenario,
            meta=tuple(args.meta),
            quiet_s=args.quiet_s,
            credentials=args.credentials,
        )
    )
