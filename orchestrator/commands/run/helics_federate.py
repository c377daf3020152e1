"""``python -m orchestrator.commands.run.helics_federate``: one federate process of the bench's HELICS
yardstick (:mod:`orchestrator.measure.helics_swarm`), started by the bench, never by hand."""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

from agents import parent_watch
from orchestrator.measure import helics_swarm
from swarm import command_line
from swarm.scenario.model import load


def main(argv: Sequence[str] | None = None) -> int:
    p = command_line.ArgumentParser(prog="python -m orchestrator.commands.run.helics_federate", description=__doc__)
    p.add_argument("--scenario", type=Path, required=True)
    p.add_argument("--agent", type=int, required=True)
    p.add_argument("--broker", required=True, help="the broker's address, e.g. tcp://127.0.0.1:23500")
    p.add_argument("--core", default="tcpss")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    parent_watch.arm(os.getppid(), pdeathsig=True)  # a federate ends with the run that started it
    helics_swarm.federate(load(args.scenario), args.agent, args.broker, args.core, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
