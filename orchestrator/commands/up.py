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
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from agents.clocks.priority import DEFAULT_RT_PRIORITY
from orchestrator.launch import guards, output_paths, scenario_flags, security, signals
from orchestrator.launch.processes import LAUNCH_WINDOW_PER_CORE
from orchestrator.results.outcome import DEFAULT_MAX_LATE
from swarm import command_line
from swarm.scenario.model import Scenario, ScenarioError

if TYPE_CHECKING:
    from orchestrator.conduct.swarm_run import SwarmRun


def add_arguments(p: argparse.ArgumentParser) -> None:
    scenario_flags.add_arguments(p)
    r = p.add_argument_group("run")
    r.add_argument("--clock", choices=["lockstep", "realtime"], default=None, help="default: the scenario's")
    r.add_argument("--rtf", type=float, default=None, help="real-time factor of the realtime clock")
    r.add_argument(
        "--rt-priority",
        type=int,
        default=DEFAULT_RT_PRIORITY,
        metavar="N",
        help="realtime clock: the agents' control loops run at SCHED_FIFO priority N where permitted "
        f"(root or CAP_SYS_NICE), else at nice -N (default {DEFAULT_RT_PRIORITY}; 0 = off)",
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
    security.add_arguments(p.add_argument_group("security (default: fresh per-run credentials in OUT/secrets)"))


def _guard(run: SwarmRun) -> None:
    """Refuse (GuardError) a launch this machine cannot hold, unless --force."""
    args, n = run.args, len(run.scenario.agents)
    mesh = args.network == "mesh" and args.connect is None
    launch = guards.Launch(
        agents=0 if args.join else n,
        run_agents=n,
        router=args.connect is None and not mesh,
        recorder=run.own_recorder,
        view=args.view,
        mesh=mesh,
    )
    sc = run.scenario
    work = guards.Work(n, sc.h, sc.duration, run.record if run.own_recorder else None, run.out)
    guards.warn_forced(guards.check_work(work, force=args.force) + guards.check(launch, force=args.force))


def _wait_finished(path: Path, timeout: float) -> None:
    """Wait for an external recorder to finish ``path`` (it renames PATH.part when done)."""
    deadline = time.monotonic() + timeout
    while not path.exists() and time.monotonic() < deadline:
        time.sleep(0.1)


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
        scenario = scenario_flags.resolve(args)
    except (ScenarioError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from plant_fmu.check import check_plant
    from plant_fmu.errors import PlantError

    try:
        for plant in {a.plant.name: a.plant for a in scenario.agents}.values():
            # build once here, not in every agent at the same time; a plant that cannot be is bad input
            check_plant(plant, scenario.source)
    except PlantError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return _launch(scenario, args)


def _launch(scenario: Scenario, args: argparse.Namespace) -> int:
    """Check what needs the run's machinery (folders, credentials, the machine's limits), then run and report."""
    from orchestrator.conduct.conductor import RunFault
    from orchestrator.conduct.progress import RunProgress
    from orchestrator.conduct.swarm_run import SwarmRun
    from orchestrator.record import recording
    from orchestrator.results import fault_report
    from orchestrator.results.outcome import Outcome
    from plant_fmu.errors import PlantError

    try:
        fault_report.check_runnable(scenario, bool(args.join))
        if not 0.0 <= args.max_late <= 1.0:
            raise ValueError(f"--max-late {args.max_late:g}: must be a share of the steps between 0 and 1")
        run = SwarmRun(scenario, args)
        security.given_folder(args, run.run_id)  # another run's credentials are refused first
        _guard(run)
        output_paths.check_folder(run.out, "--out")
        if run.record is not None and run.own_recorder:
            output_paths.check_file(run.record, "--record" if args.record else "--out")
        run.secure()
    except (ScenarioError, PlantError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    code, reason, wall = 0, "finished", None
    outcome = Outcome("ok")
    progress = RunProgress(scenario)  # a bar on a terminal, else a line every few seconds
    try:
        print(
            f"run {run.run_id}: {scenario.name}, {len(scenario.agents)} agents, {scenario.clock}, "
            f"{scenario.duration:g} s at h = {scenario.h:g} s; output in {run.out}",
            flush=True,
        )
        run.start()
        with progress:
            wall = run.conduct(progress)
    except RunFault as fault:
        code, reason, outcome = 3, str(fault), Outcome.fault(str(fault), fault.agents)
        print(f"error: {fault}", file=sys.stderr)
    except PlantError as exc:
        code, reason = 2, str(exc)
        print(f"error: {exc}", file=sys.stderr)
    except KeyboardInterrupt as exc:
        code = signals.exit_code(exc)
        reason = "terminated (SIGTERM)" if isinstance(exc, signals.Terminated) else "interrupted (Ctrl-C)"
        print(f"{reason.split()[0]}: stopping the swarm", file=sys.stderr)
    finally:
        with signals.deferred(deliver=False):  # a second signal does not cut the clean-up short
            run.close(reason, error=code != 0)
    if code in (130, 143):
        print(f"stopped; the recording is {run.record}" if run.record else "stopped", file=sys.stderr)
        return code
    if run.record is not None and not run.own_recorder:
        _wait_finished(run.record, 30.0)
    if run.record is not None and (run.record.exists() or recording.part_path(run.record).exists()):
        # imported here: the report's figures (matplotlib) are not loaded to refuse bad input
        from orchestrator.results import summary as up_report

        try:
            outcome = up_report.report(run, wall if code == 0 else None, outcome)
        except OSError as exc:  # e.g. the output folder's disk is full
            print(f"error: cannot write {exc.filename or run.out}: {exc.strerror or exc}", file=sys.stderr)
            code = code or 3
        except Exception as exc:  # the run's own error matters more than a failed report
            print(f"error: could not build the report from {run.record}: {exc}", file=sys.stderr)
            code = code or 3
        if code == 0 and outcome.status == "invalid":
            print(f"error: {outcome.reason}", file=sys.stderr)
            code = outcome.exit_code
    elif code == 0 and run.record is not None:
        print(f"error: the recording {run.record} is missing", file=sys.stderr)
        code = 3
    return code
