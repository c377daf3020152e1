"""The ``swarm`` / ``python -m orchestrator`` command line: one subcommand per job.

Each subcommand lives in its own module with a ``main(argv) -> int``; this file only dispatches,
so ``python -m orchestrator up --help`` is the up module's own help.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

from swarm.exit_codes import ExitCode

COMMANDS = {
    "up": ("orchestrator.commands.up", "run the swarm: one process per robot over Zenoh, recorded to MCAP"),
    "reference": ("orchestrator.commands.reference", "run the whole loop in one process (the yardstick)"),
    "check": ("orchestrator.commands.check", "report the paper's design conditions for a scenario"),
    "impair": ("orchestrator.commands.impair", "change a running swarm's emulated impairments"),
    "fault": ("orchestrator.commands.fault", "take a robot of a running swarm out (crash, freeze, isolate) or back"),
    "record": ("orchestrator.commands.record", "record swarm/<run>/** to MCAP (a process of its own)"),
    "router": ("orchestrator.commands.router", "a Zenoh router for a run"),
    "bench": ("orchestrator.commands.bench", "measure steps/s, real-time factor, memory, recorder throughput"),
    "view": ("orchestrator.commands.view", "turn a recording into a Rerun .rrd and open/serve it"),
    "sweep": ("orchestrator.commands.sweep", "the delay study: a grid of lockstep runs in parallel"),
    "report": ("orchestrator.commands.report", "metrics and paper-style figures of a recording or a sweep"),
    "compose": ("orchestrator.commands.compose", "generate a docker compose file for a scenario"),
    "stack": ("orchestrator.commands.stack", "generate a Docker Swarm stack: the swarm across hosts"),
    "credentials": ("orchestrator.commands.credentials", "make a run's credentials for processes started by hand"),
}


def usage() -> str:
    width = max(map(len, COMMANDS))
    lines = ["usage: python -m orchestrator <command> [options]   (or: swarm <command>)", "", "commands:"]
    lines += [f"  {name:<{width}}  {text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "python -m orchestrator <command> --help for a command's options."]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(usage())
        return ExitCode.OK if args else ExitCode.BAD_INPUT
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        print(f"unknown command {name!r}\n\n{usage()}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    module = importlib.import_module(COMMANDS[name][0])
    return int(module.main(rest) or 0)
