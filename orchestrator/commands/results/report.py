"""``python -m orchestrator report``: figures of a recording or a sweep (see :mod:`orchestrator.study.report`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from orchestrator.study import report
from orchestrator.study.report import report_recording, report_sweep
from orchestrator.study.sweep_store import StoreError
from plant_fmu.errors import PlantError
from swarm import command_line
from swarm.exit_codes import ExitCode
from swarm.scenario.model import ScenarioError


def main(argv: Sequence[str] | None = None) -> int:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator report",
        description=report.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("source", help="a recording (run.mcap) or a sweep directory")
    p.add_argument("--out", default=None, help="where to write the figures")
    p.add_argument("--scenario", default=None, help="scenario file, if the recording has no scenario attachment")
    p.add_argument("--no-compare", action="store_true", help="skip the ref. [30] comparison (Figs. 8-10)")
    args = p.parse_args(argv)
    source = Path(args.source)
    out = Path(args.out) if args.out else None
    try:
        if source.is_dir():
            return report_sweep(source, out)
        return report_recording(source, out, args.scenario, not args.no_compare)
    except (FileNotFoundError, ScenarioError, StoreError, PlantError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
