"""``python -m orchestrator fault --run ID --connect EP --agent N --kind crash|freeze|isolate
[--until SECONDS | --recover]``: take a robot of a running swarm out (or bring it back).

The request goes to the run's orchestrator (``swarm/<run>/ctl/fault-request``), which applies it at
the next window boundary (lockstep: every 0.5 s of simulated time at most; realtime: from a step
~250 ms of wall time ahead), exactly as a scheduled ``[[faults]]`` entry from that step: the agent
leaves the graph (its neighbours unsubscribe), and ``isolate`` keeps it running alone, ``freeze``
holds it still, ``crash`` kills its process. With ``--until SECONDS`` (simulated time) it comes back
then (a crashed robot as a new process from the state it had; in realtime from the first step after
that new process is ready, if it is not by then); ``--recover`` brings back an agent that is out
now, at the next window boundary. The orchestrator records what it applied (``out`` / ``back``
events, ``metrics.json``) and refuses, with a ``rejected`` event naming the reason, what it cannot
apply (an unknown agent, an agent that is out already, an ``--until`` that has passed).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from orchestrator.commands import flags
from orchestrator.conduct import request as live_request
from swarm import command_line
from swarm.exit_codes import ExitCode
from swarm.proto import swarm_pb2 as pb
from swarm.scenario import faults
from swarm.wire import keys


def request(args: argparse.Namespace) -> pb.FaultCommand:
    if args.recover:
        if args.until is not None:
            raise ValueError("--recover and --until: give one (--recover brings the agent back at the next window)")
        kind = "recover"
    elif args.kind is None:
        raise ValueError("--kind crash|freeze|isolate is needed (or --recover)")
    else:
        kind = args.kind
    if args.agent < 0:
        raise ValueError(f"--agent {args.agent}: must be an agent id (0 is the leader)")
    if args.until is not None and not args.until > 0:
        raise ValueError(f"--until {args.until:g}: must be a time of the run in seconds (> 0)")
    return pb.FaultCommand(sender=keys.ORCHESTRATOR_ID - 1, agent=args.agent, kind=kind, until=args.until or 0.0)


def main(argv: Sequence[str] | None = None) -> int:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator fault", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    flags.add_target(p)
    p.add_argument("--agent", type=int, required=True, help="the agent id (0 is the leader)")
    p.add_argument("--kind", choices=faults.KINDS, default=None, help="what happens to it")
    p.add_argument(
        "--until",
        type=float,
        default=None,
        metavar="SECONDS",
        help="simulated time at which it comes back (default: it stays out)",
    )
    p.add_argument("--recover", action="store_true", help="bring back an agent that is out, at the next window")
    args = p.parse_args(argv)
    try:
        msg = request(args)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    code = live_request.send(flags.target(args), "fault-request", msg.SerializeToString())
    if code == ExitCode.OK:
        until = f" until t = {args.until:g} s" if args.until is not None else ""
        print(
            f"requested for run {args.run}: agent {args.agent} {msg.kind}{until} (at the next window boundary; "
            "realtime: ~250 ms ahead)"
        )
    return code
