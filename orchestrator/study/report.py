"""``python -m orchestrator report RUN.mcap | SWEEP_DIR``: metrics and paper-style figures.

A recording: the trajectory is rebuilt from what crossed the wire
(:func:`orchestrator.record.replay.from_recording`, the scenario being the recording's ``scenario.toml``
attachment); the metrics table is printed and the figures of section 6 are written as PNGs:
Fig. 2 (sigma(t)), Fig. 3 (position errors with the +-0.02 band), Fig. 4 (velocity errors),
Fig. 5 (yaw errors), Fig. 6 (paths and formation), Fig. 7 (sliding variables), for a run with
radio links or agents out Fig. 11 (the radio range and the links in force at a few instants) and
Fig. 12 (distance and link quality over time, shaded where there was no spanning tree and where
agents were out; :mod:`orchestrator.view.radio_figures`) and, unless
``--no-compare``, Figs. 8-10: each follower's position errors under the recorded run against the
prescribed-time protocol of ref. [30] on the same scenario (:mod:`orchestrator.study.comparison`),
which is run here with the in-process reference runner. Output: ``--out`` (default:
``report/`` next to the recording), with ``metrics.txt``.

A sweep directory (``python -m orchestrator sweep --out DIR``): the summary table of
``DIR/sweep.csv``, the critical delays of ``DIR/critical.json`` if any, and the plots of metrics
against delay and, for a radio scenario, radio range (default ``DIR/plots``); with radio rows the
table has the range and the median time without a spanning tree.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from orchestrator.conduct import reference
from orchestrator.record import replay
from orchestrator.study import comparison, sweep_plots
from orchestrator.study.sweep_store import read_rows
from orchestrator.view import figures, radio_figures, view_data
from swarm.analysis import metrics
from swarm.exit_codes import ExitCode
from swarm.scenario import model as scenario_mod
from swarm.scenario.model import Scenario


def label(scenario: Scenario) -> str:
    return {"smc": "SMCP", "smc-sat": "SMCP (boundary layer)", "pt30": "[30]"}.get(
        scenario.controller.kind, scenario.controller.kind
    )


def report_recording(path: Path, out: Path | None, scenario_file: str | None, compare: bool) -> int:
    scenario = scenario_mod.load(scenario_file) if scenario_file else view_data.scenario_from_recording(path)
    traj = replay.from_recording(path, scenario).trajectory
    summary = metrics.summarize(traj)
    table = metrics.format_table(summary)
    print(f"{path}: {scenario.name}, controller {scenario.controller.kind}, {traj.n_steps} steps rebuilt from the wire")
    print(table)
    out = out or path.parent / "report"
    written = figures.write_figures(traj, out)
    written += radio_figures.write_for_recording(path, scenario, traj, out)
    (out / "metrics.txt").write_text(table, encoding="utf-8")
    if compare and scenario.controller.kind != comparison.KIND:
        other = comparison.counterpart(scenario)
        result = reference.run(other)
        print(
            f"comparison: ref. [30] on the same scenario ({other.name}), run with the in-process reference runner "
            f"in {result.wall_time:.1f} s"
        )
        other_table = metrics.format_table(metrics.summarize(result.trajectory))
        print(other_table)
        (out / "metrics_pt30.txt").write_text(other_table, encoding="utf-8")
        written += figures.write_comparison(
            traj, f"{label(scenario)} (recorded)", result.trajectory, "[30] (reference runner)", out
        )
    elif compare:
        print("comparison skipped: the recording already runs ref. [30] (pt30)")
    print(f"{len(written)} figures in {out}: {', '.join(p.name for p in written)}")
    return ExitCode.OK


def report_sweep(directory: Path, out: Path | None) -> int:
    rows = read_rows(directory / "sweep.csv")
    if not rows:
        print(f"error: {directory / 'sweep.csv'} has no rows", file=sys.stderr)
        return ExitCode.BAD_INPUT
    print(sweep_plots.format_summary(rows))
    crit = directory / "critical.json"
    doc = json.loads(crit.read_text(encoding="utf-8")) if crit.exists() else None
    if isinstance(doc, dict) and "groups" in doc:
        print(sweep_plots.format_critical(doc))
    elif doc is not None:
        print(f"({crit} is not a critical-delay document of this version; re-run the sweep with --critical)")
        doc = None
    out = out or directory / "plots"
    written = sweep_plots.write_plots(rows, out, doc)
    print(f"{len(written)} plots in {out}")
    return ExitCode.OK
