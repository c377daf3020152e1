"""``python -m orchestrator bench``: measure the swarm (see :mod:`orchestrator.measure.bench`)."""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from orchestrator.commands import scenario_flags
from orchestrator.launch import scenario_choice
from orchestrator.measure import bench, soak
from orchestrator.measure.bench import Case, default_cases, format_results, measure, select_cases
from swarm import command_line
from swarm.exit_codes import ExitCode
from swarm.scenario.model import Scenario


def _scenario(case: Case) -> Scenario:
    """The scenario of a case's ``up`` flags, read as ``up`` reads them."""
    p = command_line.ArgumentParser()
    scenario_flags.add_arguments(p)
    known, _ = p.parse_known_args([*case.flags, "--duration", str(case.duration)])
    return scenario_choice.resolve(scenario_flags.choice(known))


def main(argv: Sequence[str] | None = None) -> int:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator bench",
        description=bench.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--duration", type=float, default=3.0, help="simulated seconds of the lockstep cases (h = 1 ms)")
    p.add_argument("--realtime-duration", type=float, default=10.0, help="simulated seconds of the realtime case")
    p.add_argument("--ring", type=int, default=30, help="followers of the ring case (default 30)")
    p.add_argument(
        "--big-ring",
        type=int,
        default=100,
        metavar="N",
        help="followers of the big ring cases, lockstep and realtime (default 100; 0 = none)",
    )
    p.add_argument(
        "--helics-core",
        action="append",
        default=[],
        metavar="CORE",
        help="HELICS core(s) of the paper-helics case (repeatable; default tcpss; also tcp, zmq)",
    )
    p.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="LABEL",
        help="run only the cases whose label contains this text (repeatable; one in no label is an error)",
    )
    p.add_argument(
        "--soak",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="instead: a realtime soak of SECONDS (ring, h = 10 ms): RSS growth and lost samples",
    )
    p.add_argument("--soak-agents", type=int, default=10, help="followers of the soak (default 10)")
    p.add_argument("--soak-growth", type=float, default=0.10, help="largest RSS growth the soak accepts (0.10)")
    p.add_argument(
        "--soak-up",
        action="append",
        default=[],
        metavar="FLAG",
        help="with --soak: a flag for up (repeatable, e.g. --soak-up=--recorder --soak-up=process)",
    )
    args = p.parse_args(argv)
    if args.soak > 0:
        return soak.soak(args.soak, args.soak_agents, args.soak_growth, args.soak_up)
    cases = default_cases(
        args.duration, args.realtime_duration, args.ring, args.helics_core or ["tcpss"], args.big_ring
    )
    if args.only:
        try:
            cases = select_cases(cases, args.only)
        except ValueError as exc:
            print(f"bench: --only: {exc}", file=sys.stderr)
            return ExitCode.BAD_INPUT
    if importlib.util.find_spec("helics") is None:
        skipped = [c.label for c in cases if c.runner == "helics"]
        if skipped:
            print(f"skipping {', '.join(skipped)}: no helics package (pip install -e '.[bench]')", file=sys.stderr)
        cases = [c for c in cases if c.runner != "helics"]
    results, failed = [], []
    with tempfile.TemporaryDirectory(prefix="swarm-bench-") as tmp:
        for case in cases:
            print(f"measuring {case.label} ...", file=sys.stderr, flush=True)
            try:
                results.append(measure(case, _scenario(case), Path(tmp)))
            except RuntimeError as exc:  # one failed case does not cost the others' figures
                print(f"error: {exc}", file=sys.stderr, flush=True)
                failed.append(case.label)
    print(format_results(results))
    if failed:
        print(f"error: not measured (the run failed): {', '.join(failed)}", file=sys.stderr)
    return ExitCode.ERROR if failed else ExitCode.OK
