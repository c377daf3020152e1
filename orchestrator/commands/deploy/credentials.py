"""``python -m orchestrator credentials``: a run's credentials for processes started by hand
(:mod:`orchestrator.launch.security`)."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from swarm import command_line
from swarm.exit_codes import ExitCode
from swarm.security import credentials
from swarm.wire import keys


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m orchestrator credentials --run ID --agents N --out DIR``."""
    p = command_line.ArgumentParser(
        prog="python -m orchestrator credentials",
        description="Make a run's credentials (a CA, a certificate, key and password per "
        "role, the router's access rules) for processes started by hand.",
    )
    p.add_argument("--run", required=True, help="the run id")
    p.add_argument("--agents", type=int, required=True, help="followers (the leader is added, as in up)")
    p.add_argument("--out", required=True, help="the folder to write (mode 0700, files 0600)")
    args = p.parse_args(argv)
    try:
        keys.check_run_id(args.run)
        if args.agents < 1:
            raise ValueError(f"--agents {args.agents}: a run has at least one follower")
        folder = credentials.generate(Path(args.out), args.run, args.agents + 1)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    print(
        f"wrote the credentials of run {args.run} (agents 0..{args.agents}) to {folder}; give every process "
        f"--credentials {folder} and connect to tls/HOST:PORT"
    )
    return ExitCode.OK
