"""``python -m orchestrator up``: a real swarm of processes on Zenoh, recorded to MCAP.

Starts the run's Zenoh router (unless ``--connect`` names one), the recorder process (unless
``--no-record``), one process per agent (unless ``--join``: then the agents are already running,
e.g. in containers, and are found by their liveliness tokens), and conducts the run (lockstep or
realtime). At the end it stops everything, waits for the recording to be finalized and rebuilds
the trajectory from the recording — from what crossed the wire — for the metrics table,
``trajectories.csv``, ``metrics.json`` and the figures.

SIGTERM is handled like Ctrl-C: the swarm is stopped and the recording finalized. Every child
ends itself within ~2 s if this process dies without cleaning up (even SIGKILL).

A realtime run whose late steps exceed ``--max-late`` (default 1 %) of any agent's steps is not
a result: it is reported as invalid (table, ``metrics.json``'s ``outcome``) and exits with 4.

Exit codes: 0 done, 2 bad input, 3 a fault during the run (named in the message), 4 an invalid
result (realtime deadlines missed), 130 Ctrl-C, 143 SIGTERM.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from agents.clocks.priority import DEFAULT_RT_PRIORITY
from orchestrator.commands import scenario_flags
from orchestrator.commands.flags import security_flags
from orchestrator.conduct.options import DEFAULT_MAX_LATE, RunOptions
from orchestrator.launch import guards, scenario_choice, signals
from orchestrator.launch.processes import LAUNCH_WINDOW_PER_CORE
from swarm import command_line
from swarm.exit_codes import ExitCode
from swarm.scenario.model import Clock, ScenarioError


def add_arguments(p: argparse.ArgumentParser) -> None:
    scenario_flags.add_arguments(p)
    r = p.add_argument_group("run")
    r.add_argument("--clock", choices=[c.value for c in Clock], default=None, help="default: the scenario's")
    r.add_argument("--rtf", type=float, default=None, help="real-time factor of the realtime clock")
    r.add_argument(
        "--rt-priority",
        type=int,
        default=None,
        metavar="N",
        help="realtime clock: the agents' control loops run at SCHED_FIFO priority N where permitted "
        f"(root or CAP_SYS_NICE), else at nice -N; 0 = off (default {DEFAULT_RT_PRIORITY} when the loops "
        "leave a core to spare, about 300 us of CPU a step each, else 0: FIFO loops on every core starve the router)",
    )
    r.add_argument(
        "--max-late",
        type=float,
        default=DEFAULT_MAX_LATE,
        metavar="FRACTION",
        help="realtime: the largest share of late steps of any agent for the run to count as a result "
        f"(default {DEFAULT_MAX_LATE:g}; above it the run is invalid, exit code 4)",
    )
    r.add_argument("--run", default=None, help="run id (default: <scenario>-<random>)")
    r.add_argument("--out", default=None, help="output folder (default runs/<run>)")
    r.add_argument("--record", default=None, help="MCAP path (default <out>/run.mcap)")
    r.add_argument("--no-record", action="store_true", help="do not start a recorder (an external one records)")
    r.add_argument(
        "--recorder",
        choices=["router", "process"],
        default="router",
        help="where the run's own recorder lives with the run's own router: inside the router's "
        "process (default, no socket hop) or in a process of its own",
    )
    r.add_argument("--connect", default=None, help="use this Zenoh router instead of starting one")
    r.add_argument(
        "--network",
        choices=["router", "mesh"],
        default="router",
        help="router: every process is a client of the run's router (default); mesh: a full mesh of "
        "peers without a router",
    )
    r.add_argument("--join", action="store_true", help="do not launch agents: join those already running")
    r.add_argument(
        "--ready-timeout",
        type=float,
        default=60.0,
        help="seconds to wait for the next agent to be ready (the start-up goes on while agents come up)",
    )
    r.add_argument(
        "--launch-window",
        type=int,
        default=None,
        metavar="N",
        help=f"agent processes starting at once; the next is launched when one is ready (default "
        f"{LAUNCH_WINDOW_PER_CORE} per core of this machine; 0 = all at once, what a mesh always does)",
    )
    r.add_argument("--hang-timeout", type=float, default=5.0, help="seconds without progress that are a fault")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    r.add_argument(
        "--force",
        action="store_true",
        help=guards.FORCE_HELP,
    )
    r.add_argument(
        "--view",
        action="store_true",
        help="stream a live Rerun view (a native viewer with a display, else OUT/live.rrd)",
    )
    security_flags(p.add_argument_group("security (default: fresh per-run credentials in OUT/secrets)"))


def options(args: argparse.Namespace) -> RunOptions:
    """The run options of a parsed ``up`` command line (the scenario is chosen apart)."""
    return RunOptions(
        run=args.run,
        out=args.out,
        record=args.record,
        no_record=args.no_record,
        recorder=args.recorder,
        connect=args.connect,
        network=args.network,
        join=args.join,
        ready_timeout=args.ready_timeout,
        launch_window=args.launch_window,
        hang_timeout=args.hang_timeout,
        no_figures=args.no_figures,
        force=args.force,
        view=args.view,
        rt_priority=args.rt_priority,
        max_late=args.max_late,
        insecure=args.insecure,
        credentials=args.credentials,
    )


def main(argv: Sequence[str] | None = None) -> int:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator up", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_arguments(p)
    args = p.parse_args(argv)
    signals.stop_on_signals()
    try:
        # the scenario and the user's controller first: bad input is refused before the run's
        # machinery (FMI, the conductor, the progress bar, the report) is even imported
        scenario = scenario_choice.resolve(scenario_flags.choice(args))
    except (ScenarioError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    from plant_fmu.check import check_plants
    from plant_fmu.errors import PlantError

    try:
        check_plants(scenario)  # before the conductor is loaded: a plant that cannot be is bad input
    except PlantError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    from orchestrator import api

    try:
        run = api.prepare(scenario, options(args), plants_checked=True)
    except (ScenarioError, PlantError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        return api.conduct(run).exit_code
    except KeyboardInterrupt as exc:
        return signals.exit_code(exc)
