"""One point of a sweep as a real swarm run (``sweep --runner swarm``), in a worker.

A point is ``python -m orchestrator up`` on the point's scenario: the run's own router, recorder
and one process per robot over Zenoh, lockstep or realtime (the scenario's ``run.clock``, i.e.
``sweep --clock``), with a run id and a folder of its own, ``DIR/runs/<point>/`` (its
``point.toml``, ``up.log``, ``run.mcap``, ``trajectories.csv``, ``metrics.json``, ``logs/``).
Its row is computed from the trajectory ``up`` rebuilt from the recording (``trajectories.csv``,
what crossed the wire) with the same code as the reference runner's rows, so a lockstep point
without impairments gives the reference's row to the bit (all but ``wall_time_s``).

``up`` runs as a child process, not inside the worker: its signal handling (SIGTERM = clean stop)
needs a main thread, which a Dask worker's task thread is not; a run that crashes, hangs or leaks
cannot take the worker with it; and the chain of lifelines holds however a worker ends: ``up``
gets the read end of a pipe only the worker holds (:mod:`agents.parent_watch`), so a worker that
dies (SIGKILL included) makes ``up`` stop its swarm, whose processes in turn end with ``up``.
A point that takes longer than its time-out is stopped the same way (SIGTERM, then SIGKILL).

A point that gives no result (``up`` exits non-zero: a fault, an invalid realtime run, bad
input) is a row with ``status = failed`` and the reason from ``up``'s last error line.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.launch import scenario_choice
from orchestrator.launch.processes import Processes
from orchestrator.study.sweep_grid import Point, Task, fmt_float, fmt_ms
from orchestrator.study.sweep_run import failed_row, metrics_row, point_row
from swarm.analysis.trajectory import Trajectory
from swarm.exit_codes import ExitCode
from swarm.scenario.model import from_dict

DEFAULT_TIMEOUT_S = 900.0
"""Seconds a point's ``up`` may take by default before it is stopped (``sweep --point-timeout``)."""
STOP_GRACE_S = 10.0
"""Seconds ``up`` has for its clean stop after the time-out, before it is killed."""


@dataclass(frozen=True)
class SwarmPoints:
    """How a sweep runs its points as swarms: under ``folder``/runs, each within ``timeout`` s;
    ``force``: launch even where the resource guards refuse (``up --force``)."""

    folder: Path
    timeout: float = DEFAULT_TIMEOUT_S
    force: bool = False


def point_name(point: Point) -> str:
    """The folder name of a point's run: its controller, delay, jitter, loss, seed (and range)."""
    name = f"{point.controller}-d{fmt_ms(point.delay)}ms-j{fmt_ms(point.jitter)}ms-l{fmt_float(point.loss)}"
    name += f"-s{point.seed}" + ("" if point.range is None else f"-r{fmt_float(point.range)}m")
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def run_id(point: Point) -> str:
    """The point's Zenoh run id (``swarm/<run>/**``): short, and the same on a re-run of the point."""
    return "pt-" + hashlib.sha256(repr(point.key).encode()).hexdigest()[:16]


def up_command(scenario_file: Path, run: str, out: Path, force: bool = False) -> list[str]:
    """The ``up`` of one point (after ``python``)."""
    point = ["--scenario", str(scenario_file), "--run", run, "--out", str(out)]
    return ["-m", "orchestrator", "up", *point, "--no-figures", *(["--force"] if force else [])]


def _reason(log: Path, code: int | None) -> str:
    """``up``'s last error line (else its last line), with its exit code."""
    try:
        lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        lines = []
    errors = [ln for ln in lines if ln.startswith("error:")]
    last = (errors or lines or ["(no output)"])[-1].removeprefix("error:").strip()
    return f"up exited with code {code}: {last}"


def result_row(task: Task, out: Path) -> dict[str, Any]:
    """The metric columns of a finished run, from its ``trajectories.csv`` and ``metrics.json``."""
    doc = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    traj = Trajectory.from_csv(out / "trajectories.csv", meta=out / "metrics.json")
    row = metrics_row(traj, task.band)
    row["without_spanning_tree_s"] = (doc.get("topology") or {}).get("without_spanning_tree_s")
    return row


def run_swarm_task(task: Task, points: SwarmPoints) -> dict[str, Any]:
    """Run one task as a swarm (``up`` as a child process) and return its CSV row."""
    started = time.perf_counter()
    out = points.folder / "runs" / point_name(task.point)
    try:
        scenario = from_dict(task.table, task.source)
        scenario_file = scenario_choice.write_resolved(scenario, out / "point.toml")
    except Exception as exc:  # bad input reaches the worker only if the client did not see it
        return failed_row(task, f"{type(exc).__name__}: {exc}", time.perf_counter() - started)
    procs = Processes(out)
    try:
        up = procs.start("up", up_command(scenario_file, run_id(task.point), out, points.force))
        try:
            code: int | None = up.proc.wait(points.timeout)
        except subprocess.TimeoutExpired:
            procs.terminate(["up"], grace=STOP_GRACE_S)
            reason = f"timed out after {points.timeout:g} s (see {up.log})"
            return failed_row(task, reason, time.perf_counter() - started)
        if code != ExitCode.OK:
            return failed_row(task, _reason(up.log, code), time.perf_counter() - started)
        row = point_row(task)
        row.update(result_row(task, out), status="ok")
    except Exception as exc:  # e.g. the run's outputs are missing or unreadable
        return failed_row(task, f"{type(exc).__name__}: {exc}", time.perf_counter() - started)
    finally:
        procs.close()
    row["wall_time_s"] = round(time.perf_counter() - started, 3)
    return row
