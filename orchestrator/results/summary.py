"""What a finished ``up`` reports: metrics from the recording, the output files and a summary.

Everything is taken from the recording (what crossed the wire), the conductor's decisions and the
run's own measurements (wall time, CPU of its processes); a realtime run that missed too many
deadlines is judged invalid here (:func:`orchestrator.results.outcome.realtime_check`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

from orchestrator.conduct.conductor import Conductor
from orchestrator.conduct.options import RunOptions
from orchestrator.launch import security
from orchestrator.record import recording
from orchestrator.record.replay import from_recording
from orchestrator.results import fault_report, rejections
from orchestrator.results.outcome import Outcome, existing, realtime_check
from orchestrator.results.outputs import write_json, write_run_outputs
from orchestrator.view import profile_report
from swarm.analysis import metrics
from swarm.analysis.trajectory import Trajectory
from swarm.network import rewiring
from swarm.scenario import faults
from swarm.scenario.model import Clock, Scenario


class FinishedRun(Protocol):
    """What the report reads of ``up``'s :class:`orchestrator.conduct.swarm_run.SwarmRun`."""

    scenario: Scenario
    options: RunOptions
    run_id: str
    out: Path
    record: Path | None
    clock: Clock
    cpu: dict[str, float]
    conductor: Conductor | None
    security: security.RunSecurity


def report(run: FinishedRun, wall: float | None, outcome: Outcome, quiet: bool = False) -> Outcome:
    """Metrics from the recording, the output files, and a summary printed to the terminal; the
    run's outcome, judged invalid here when a realtime run missed too many deadlines."""
    sc = run.scenario
    assert run.record is not None
    kills = {} if run.conductor is None else fault_report.kills(run.conductor.faults.events)
    replay = from_recording(run.record, sc, kills)
    if outcome.status == "fault" and not any(replay.states.values()) and not any(replay.telemetry_steps.values()):
        return _before_step_zero(run, outcome, quiet)
    summary = metrics.summarize(replay.trajectory)
    rejected = rejections.from_recording(run.record)
    n = sc.n_steps
    if run.clock == Clock.REALTIME and outcome.status == "ok":
        outcome = realtime_check(replay.deadline_misses, replay.telemetry_steps, run.options.max_late) or outcome
    in_recording = sum(recording.recorder_stats(run.record)[1].values()) or replay.malformed
    # Published: each agent publishes its state before computing a step, so at least the steps its
    # telemetry reports (the last batch is lost when it is killed) and at least what was recorded.
    published = {i: max(steps, replay.states[i]) for i, steps in replay.telemetry_steps.items()}
    extra = {
        "run": run.run_id,
        "scenario": sc.name,
        "clock": run.clock,
        "seed": sc.seed,
        "h": sc.h,
        "controller": sc.controller.kind,
        "network": {"default": sc.network.default.describe(), "self_delay": sc.network.self_delay},
        **outcome.as_json(),
        "wall_time_s": wall,
        "real_time_factor": (sc.duration / wall) if wall else None,
        "steps_per_s": (n / wall) if wall else None,
        # CPU of every process of the run while it ran (own children from /proc, launch excluded).
        "cpu_s": run.cpu or None,
        "cpu_per_step_us": (1e6 * sum(run.cpu.values()) / n) if run.cpu and wall else None,
        "profile": {str(a): profile_report.summary(p) for a, p in sorted(replay.profiles.items())},
        "recorded_states": replay.states,
        "published_states": published,
        "received_states": replay.received,
        "deadline_misses": replay.deadline_misses,
        "max_late": run.options.max_late if run.clock == Clock.REALTIME else None,
        "malformed_recorded": in_recording + sum(replay.rejected.values()),
        "malformed": {"in_recording": in_recording, "rejected_by_agents": replay.rejected},
        "recording": str(run.record),
        "security": run.security.metadata(),
        "rejected": rejections.as_json(rejected),
        "lead_steps": run.conductor.lead if run.conductor else None,
        "live_network_changes": [c.step for c in run.conductor.live_changes] if run.conductor else [],
        "topology": rewiring.topology_report(run.conductor.planner, sc.h) if run.conductor else None,
        "faults": fault_report.realised(run.conductor, replay.trajectory) if run.conductor else None,
    }
    # The table first, the figures after it (drawing them takes seconds that the table need not wait).
    written = write_run_outputs(run.out, replay.trajectory, summary, extra, with_figures=False, banner=outcome.banner())
    if not quiet:
        print(outcome.banner() + metrics.format_table(summary))
        if extra["faults"] and extra["faults"]["events"]:
            print(faults.format_out(extra["faults"]["out"]))
        if replay.profiles:
            print(profile_report.format_table(replay.profiles))
        print(rejections.format_table(rejected, in_recording, replay.rejected))
        print(f"security: {run.security.describe()}")
        line = f"recorded {sum(replay.states.values())} of {sum(published.values())} published state samples"
        if wall:
            line += f"; {n} steps in {wall:.2f} s wall = {n / wall:,.0f} steps/s, {sc.duration / wall:.2f}x real time"
        if wall and run.cpu:
            line += f"; CPU {sum(run.cpu.values()):.2f} s = {1e6 * sum(run.cpu.values()) / n:,.0f} µs per step"
        if run.clock == Clock.REALTIME:
            line += f"; deadline misses per agent {replay.deadline_misses}"
        print(line, flush=True)
    if not run.options.no_figures:
        _draw_figures(run, replay.trajectory)
    if not quiet:
        files = existing([run.record, written["trajectories"], written["metrics"]])
        print(
            "files: " + ", ".join(files) + (f", figures in {run.out / 'figures'}" if not run.options.no_figures else "")
        )
    return outcome


def _draw_figures(run: FinishedRun, trajectory: Trajectory) -> list[Path]:
    """The run's figures into ``out/figures``: the paper's, then radio range, link quality and
    agents out (matplotlib is imported here, after the table is out)."""
    from orchestrator.view import figures, radio_figures

    out = run.out / "figures"
    assert run.record is not None
    return [
        *figures.write_figures(trajectory, out),
        *radio_figures.write_for_recording(run.record, run.scenario, trajectory, out),
    ]


def _before_step_zero(run: FinishedRun, outcome: Outcome, quiet: bool) -> Outcome:
    """A run that faulted before any agent computed a step has no numbers to report: one line, and
    a ``metrics.json`` that says which agents were not ready (no trajectory, no table)."""
    n = len(run.scenario.agents)
    states = {} if run.conductor is None else run.conductor.agents
    not_ready = [i for i in range(n) if not (i in states and states[i].ready)]
    doc = {
        "run": run.run_id,
        "scenario": run.scenario.name,
        "clock": run.clock,
        **outcome.as_json(),
        "started": False,
        "agents_not_ready": not_ready,
        "recording": str(run.record),
        "security": run.security.metadata(),
    }
    run.out.mkdir(parents=True, exist_ok=True)
    write_json(run.out / "metrics.json", doc)
    if not quiet:
        print(
            f"no results: the run stopped during start-up, before step 0 ({n - len(not_ready)} of {n} agents "
            f"ready{'; not ready: ' + agent_ranges(not_ready) if not_ready else ''}); the agents' logs are in "
            f"{run.out / 'logs'}"
        )
    return outcome


def agent_ranges(agents: Sequence[int]) -> str:
    """``[0, 1, 2, 5, 7, 8]`` as ``"agents 0-2, 5, 7-8"`` (``"agent 5"`` for one)."""
    spans: list[list[int]] = []
    for i in sorted(agents):
        if spans and i == spans[-1][1] + 1:
            spans[-1][1] = i
        else:
            spans.append([i, i])
    text = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in spans)
    return f"agent{'s' if len(agents) > 1 else ''} {text}"
