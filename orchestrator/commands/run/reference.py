"""``python -m orchestrator reference``: the whole loop in one process, with the same outputs as up."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from agents.robot import AgentFault
from orchestrator.commands import scenario_flags
from orchestrator.conduct import reference
from orchestrator.launch import guards, scenario_choice
from orchestrator.results.outputs import write_run_outputs
from orchestrator.view import planned_data, radio_figures
from plant_fmu.errors import PlantError
from swarm import command_line
from swarm.analysis import metrics
from swarm.exit_codes import ExitCode
from swarm.scenario.model import ScenarioError


def main(argv: Sequence[str] | None = None) -> int:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator reference",
        description=reference.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    scenario_flags.add_arguments(p)
    p.add_argument("--out", default=None, help="write trajectories.csv, metrics.json and figures here")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--force", action="store_true", help=guards.FORCE_HELP)
    args = p.parse_args(argv)
    try:
        scenario = scenario_choice.resolve(scenario_flags.choice(args))
        out = Path(args.out) if args.out else None
        guards.warn_forced(
            guards.check_work(guards.Work(len(scenario.agents), scenario.h, scenario.duration, None, out), args.force)
        )
        result = reference.run(scenario)
    except (ScenarioError, PlantError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except AgentFault as exc:  # a fault during the run (a non-finite state, a failing controller), as in up
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.FAULT
    summary = metrics.summarize(result.trajectory)
    print(metrics.format_table(summary))
    wall = result.wall_time
    print(
        f"{scenario.n_steps} steps in {wall:.2f} s = {scenario.n_steps / wall:,.0f} steps/s, "
        f"{scenario.duration / wall:.2f}x real time (in one process)"
    )
    if args.out:
        extra = {
            "scenario": scenario.name,
            "runner": "reference",
            "seed": scenario.seed,
            "h": scenario.h,
            "controller": scenario.controller.kind,
            "wall_time_s": wall,
        }
        written = write_run_outputs(args.out, result.trajectory, summary, extra, with_figures=not args.no_figures)
        if not args.no_figures and (scenario.radio is not None or scenario.faults):
            data = planned_data.from_decisions(scenario, result.trajectory, result.decisions)
            radio_figures.write_radio_figures(data, Path(args.out) / "figures")
        print(
            f"files: {written['trajectories']}, {written['metrics']}"
            + ("" if args.no_figures else f", figures in {args.out}/figures")
        )
    return ExitCode.OK
