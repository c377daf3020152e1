"""``python -m orchestrator view``: a recording as a Rerun .rrd (see :mod:`orchestrator.view.rerun_file`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from orchestrator.view import rerun_file
from orchestrator.view.rerun_file import convert, has_display, open_native, serve
from swarm import command_line
from swarm.exit_codes import ExitCode
from swarm.scenario.model import ScenarioError


def main(argv: Sequence[str] | None = None) -> int:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator view",
        description=rerun_file.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("recording", help="an MCAP recording (run.mcap; a cut run's run.mcap.part works too)")
    p.add_argument("--out", default=None, help="the .rrd to write (default: next to the recording)")
    p.add_argument("--scenario", default=None, help="scenario file, if the recording has no scenario.toml attachment")
    p.add_argument("--map-rate", type=float, default=50.0, help="map frames per simulated second (default 50)")
    p.add_argument("--trail", type=float, default=2.0, help="trail length in simulated seconds (default 2)")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--open", action="store_true", help="open the native viewer (needs a display)")
    how.add_argument("--serve", action="store_true", help="serve the web viewer on 127.0.0.1 until Ctrl-C")
    p.add_argument("--port", type=int, default=9090, help="web viewer port for --serve (default 9090)")
    p.add_argument("--grpc-port", type=int, default=9876, help="gRPC port for --serve (default 9876)")
    args = p.parse_args(argv)
    if args.map_rate <= 0 or args.trail < 0:
        p.error("--map-rate must be > 0 and --trail >= 0")
    try:
        conv = convert(args.recording, args.out, args.scenario, args.map_rate, args.trail)
    except ImportError:
        print("error: the view needs rerun-sdk: pip install 'swarm-emulator[view]'", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except (FileNotFoundError, ScenarioError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    c = conv.counts
    print(
        f"wrote {conv.rrd} in {conv.seconds:.2f} s: {c['scalars']:,} scalars, {c['frames']} map frames, "
        f"{c['switches']} topologies, {c['events']} events"
    )
    try:
        if args.serve:
            return serve(conv.rrd, args.port, args.grpc_port)
        if args.open and has_display():
            open_native(conv.rrd)
            print(f"opened the viewer on {conv.rrd}")
            return ExitCode.OK
        if args.open:
            print("no display here (DISPLAY/WAYLAND_DISPLAY unset): use --serve, or copy the file and run:")
        print(f"  rerun {conv.rrd}")
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    return ExitCode.OK
