"""``python -m orchestrator check``: the paper's own design conditions for a scenario.

Assumption 6 per graph, Theorem 1's graph condition, the k_i bound of eqs. (20)-(21) and the
feasibility of LMI (37), reported honestly (see :mod:`swarm.analysis.conditions`). Exit code 0 when every
condition holds, 1 when some do not (the run may still work: they are sufficient conditions).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from orchestrator.commands import scenario_flags
from orchestrator.launch import scenario_choice
from swarm import command_line
from swarm.analysis import conditions
from swarm.exit_codes import ExitCode
from swarm.scenario.model import ScenarioError


def main(argv: Sequence[str] | None = None) -> int:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator check", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    scenario_flags.add_arguments(p)
    args = p.parse_args(argv)
    try:
        scenario = scenario_choice.resolve(scenario_flags.choice(args))
    except (ScenarioError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    if scenario.radio is not None:
        print(
            f"error: {scenario.source}: [network.radio]: the paper's conditions are checked per graph of a "
            "fixed set; a radio scenario's graphs depend on the run (see metrics.json 'topology' for the "
            "time Assumption 6 failed)",
            file=sys.stderr,
        )
        return ExitCode.BAD_INPUT
    findings = conditions.check(scenario)
    print(conditions.format_report(findings))
    return ExitCode.OK if all(f.ok for f in findings) else ExitCode.ERROR
