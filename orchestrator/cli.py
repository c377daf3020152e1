"""The ``swarm`` / ``python -m orchestrator`` command line: one subcommand per job.

Each subcommand lives in a module of its own name with a ``main(argv) -> int``, in the room of
``orchestrator.commands`` for its job (``run``, ``results``, ``study``, ``deploy``): ``up`` is
``orchestrator.commands.run.up``. This file only dispatches, so ``python -m orchestrator up --help``
is the up module's own help.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

from swarm.exit_codes import ExitCode

COMMANDS = {  # command: (its room in orchestrator.commands, what it does)
    "up": ("run", "run the swarm: one process per robot over Zenoh, recorded to MCAP"),
    "reference": ("run", "run the whole loop in one process (the yardstick)"),
    "check": ("study", "report the paper's design conditions for a scenario"),
    "impair": ("run", "change a running swarm's emulated impairments"),
    "fault": ("run", "take a robot of a running swarm out (crash, freeze, isolate) or back"),
    "record": ("run", "record swarm/<run>/** to MCAP (a process of its own)"),
    "router": ("run", "a Zenoh router for a run"),
    "bench": ("study", "measure steps/s, real-time factor, memory, recorder throughput"),
    "view": ("results", "turn a recording into a Rerun .rrd and open/serve it"),
    "sweep": ("study", "the delay study: a grid of lockstep runs in parallel"),
    "report": ("results", "metrics and paper-style figures of a recording or a sweep"),
    "compose": ("deploy", "generate a docker compose file for a scenario"),
    "stack": ("deploy", "generate a Docker Swarm stack: the swarm across hosts"),
    "credentials": ("deploy", "make a run's credentials for processes started by hand"),
}


def module_of(command: str) -> str:
    """The module of a command: ``orchestrator.commands.<room>.<command>``."""
    return f"orchestrator.commands.{COMMANDS[command][0]}.{command}"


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
    module = importlib.import_module(module_of(name))
    return int(module.main(rest) or 0)
