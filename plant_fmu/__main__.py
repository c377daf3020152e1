"""Command line: ``python -m plant_fmu build [--out DIR] [--integrator RxN ...] [--force]``."""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from pathlib import Path

from plant_fmu.build import DEFAULT_BUILTINS, build_fmu
from plant_fmu.errors import PlantBuildError
from plant_fmu.resolve import default_build_dir
from swarm import command_line
from swarm.exit_codes import ExitCode


def _integrator(text: str) -> str:
    match = re.fullmatch(r"(\d+)[xX](\d+)", text)
    if not match:
        raise argparse.ArgumentTypeError(f"expected ORDERxDIM such as 2x2, got {text!r}")
    return f"integrator_o{int(match.group(1))}_n{int(match.group(2))}"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    parser = command_line.ArgumentParser(prog="python -m plant_fmu", description="Build the plant FMUs.")
    sub = parser.add_subparsers(dest="command", required=True)
    build = sub.add_parser("build", help="build the built-in FMUs (skipped when up to date)")
    build.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output directory (default: $SWARM_FMU_DIR, else plant_fmu/_build)",
    )
    build.add_argument(
        "--integrator",
        type=_integrator,
        action="append",
        default=[],
        metavar="RxN",
        help="also build a chain of R integrators in N dimensions (repeatable)",
    )
    build.add_argument("--force", action="store_true", help="rebuild even when up to date")
    args = parser.parse_args(argv)

    out = args.out if args.out is not None else default_build_dir()
    names = list(dict.fromkeys([*DEFAULT_BUILTINS, *args.integrator]))
    try:
        for name in names:
            path, built = build_fmu(name, out, force=args.force)
            print(f"{'built' if built else 'up to date'}: {path}")
    except PlantBuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.ERROR
    return ExitCode.OK


if __name__ == "__main__":
    sys.exit(main())
