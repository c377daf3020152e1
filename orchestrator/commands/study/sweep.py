"""``python -m orchestrator sweep``: the delay study (see :mod:`orchestrator.study.sweep`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from orchestrator.commands import scenario_flags
from orchestrator.launch import guards
from orchestrator.study import api as study_api
from orchestrator.study import sweep
from orchestrator.study.cluster import ClusterError
from orchestrator.study.sweep import SweepOptions
from orchestrator.study.sweep_store import StoreError
from orchestrator.study.sweep_swarm import DEFAULT_TIMEOUT_S
from plant_fmu.errors import PlantError
from swarm import command_line
from swarm.analysis import metrics
from swarm.exit_codes import ExitCode
from swarm.scenario.model import Clock, ScenarioError

GRID_HELP = {
    "delay": "delays on every link: values and START:STOP:STEP ranges, e.g. 0:50ms:5ms (default: the scenario's)",
    "jitter": "jitters: e.g. 0,5ms (default: the scenario's)",
    "loss": "loss probabilities: e.g. 0,0.05,0.1 (default: the scenario's)",
    "controller": "controllers: e.g. smc,smc-sat,pt30 (default: the scenario's)",
    "seed": "first seed (default: the scenario's run.seed)",
}


def build_parser() -> argparse.ArgumentParser:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator sweep",
        description=sweep.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    scenario_flags.add_arguments(p)
    for action in p._actions:  # the shared flags become grid axes here
        if action.dest in GRID_HELP:
            action.help = GRID_HELP[action.dest]
    g = p.add_argument_group("sweep")
    g.add_argument(
        "--range",
        default=None,
        dest="radio_range",
        metavar="METRES",
        help="radio ranges of a scenario with [network.radio], metres: e.g. 2:4:0.5 or 2.5,3.2 "
        "(default: the scenario's)",
    )
    g.add_argument("--seeds", type=int, default=1, help="seeds per grid point (default 1)")
    g.add_argument("--out", default=None, help="results directory (sweep.csv, plots); resumable")
    g.add_argument("--jobs", type=int, default=None, help="worker processes (default: the number of cores)")
    g.add_argument("--force", action="store_true", help=guards.FORCE_HELP)
    g.add_argument(
        "--uniform-delay",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="own-measurement delay = link delay (default: the scenario's [study] uniform_delay)",
    )
    g.add_argument(
        "--band",
        type=float,
        default=metrics.DEFAULT_BANDS["position"],
        help="position band of practical consensus and of the settling time, m (default 0.05)",
    )
    g.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    w = p.add_argument_group("where and how the points run")
    w.add_argument(
        "--cluster",
        default=None,
        metavar="ADDRESS",
        help="run the points on a Dask cluster instead of local processes: local:N (a local cluster of N "
        "worker processes) or a scheduler's address, e.g. tcp://HOST:8786 (needs the extra 'cluster')",
    )
    w.add_argument(
        "--runner",
        choices=["reference", "swarm"],
        default="reference",
        help="reference: the in-process reference runner (default); swarm: a real swarm run (`up`: router, "
        "agents, recorder as processes) per point, in DIR/runs/<point>",
    )
    w.add_argument(
        "--clock", choices=[c.value for c in Clock], default=None, help="of --runner swarm (default: the scenario's)"
    )
    w.add_argument(
        "--point-timeout",
        type=float,
        default=DEFAULT_TIMEOUT_S,
        metavar="S",
        help=f"--runner swarm: seconds a point may take before it is stopped (default {DEFAULT_TIMEOUT_S:g})",
    )
    c = p.add_argument_group("critical delay")
    c.add_argument("--critical", action="store_true", help="find the critical delay by bisection")
    c.add_argument("--tol", default="1ms", help="bisection tolerance (default 1ms, at least one step)")
    c.add_argument(
        "--max-doublings",
        type=int,
        default=2,
        help="times the range is doubled while consensus still holds at its top (default 2)",
    )
    c.add_argument(
        "--criterion",
        choices=["band", "decay"],
        default=None,
        help="consensus = errors in the band (default) or a decaying envelope (theory)",
    )
    return p


def options(args: argparse.Namespace) -> SweepOptions:
    """The sweep of a parsed command line."""
    return scenario_flags.choice(args, SweepOptions)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        result = study_api.sweep(options(args))
    except (ScenarioError, StoreError, PlantError, ValueError, ClusterError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except KeyboardInterrupt:
        return ExitCode.INTERRUPTED
    return result.exit_code
