"""``python -m orchestrator impair --run ID --connect EP --delay 30ms --loss 0.1``: change a run's
emulated impairments while it runs.

The request goes to the run's orchestrator (``swarm/<run>/ctl/impair``), which applies it at the
next window boundary in lockstep (every 0.5 s of simulated time at most) or 100 ms ahead in
realtime, announces it to every agent as a ``NetworkUpdate`` and records it. The defaults given
here replace the run's default link impairment as a whole (an option not given is 0); ``--link``
entries override single directed links.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from orchestrator.commands import flags, scenario_flags
from orchestrator.conduct import request as live_request
from orchestrator.launch import scenario_choice
from swarm import command_line
from swarm.exit_codes import ExitCode
from swarm.network.impairments import Burst, ImpairmentError, LinkParams
from swarm.proto import swarm_pb2 as pb
from swarm.scenario.model import ScenarioError
from swarm.wire import codec as wire
from swarm.wire import keys


def request(args: argparse.Namespace) -> pb.NetworkUpdate:
    net = scenario_choice.network_overrides(scenario_flags.choice(args))
    burst = Burst(net["burst"]["p_gb"], net["burst"]["p_bg"]) if "burst" in net else None
    default = LinkParams(net.get("delay", 0.0), net.get("jitter", 0.0), net.get("loss", 0.0), burst)
    default.validate("impair")
    links: list[tuple[int, int, LinkParams]] = []
    for link in net.get("links", []):
        params = LinkParams(link["delay"], 0.0, link.get("loss", 0.0))
        params.validate(f"impair --link {link['from']}:{link['to']}")
        links.append((link["from"], link["to"], params))
    return network_update(default, links)


def network_update(default: LinkParams, links: Sequence[tuple[int, int, LinkParams]] = ()) -> pb.NetworkUpdate:
    """The request on ``ctl/impair``: ``default`` for every link, then ``(src, dst, params)`` overrides."""
    return pb.NetworkUpdate(
        sender=keys.ORCHESTRATOR_ID - 1,
        links=[wire.link_impairment(0, 0, default, is_default=True)]
        + [wire.link_impairment(src, dst, params) for src, dst, params in links],
    )


def main(argv: Sequence[str] | None = None) -> int:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator impair", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    flags.add_target(p)
    for flag in ("--delay", "--jitter", "--loss", "--burst", "--self-delay"):
        p.add_argument(flag, default=None)
    p.add_argument("--link", action="append", default=[], metavar="SRC:DST:DELAY[:LOSS]")
    args = p.parse_args(argv)
    try:
        msg = request(args)
    except (ScenarioError, ImpairmentError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    code = live_request.send(flags.target(args), "impair", msg.SerializeToString())
    if code == ExitCode.OK:
        print(
            f"requested for run {args.run}: default {wire.link_params(msg.links[0]).describe()}"
            + "".join(f"; link {lk.src}->{lk.dst} {wire.link_params(lk).describe()}" for lk in msg.links[1:])
        )
    return code
