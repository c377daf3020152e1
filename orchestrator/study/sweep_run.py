"""One run of a sweep, in a worker process: the in-process reference runner and the row of metrics.

The reference runner (:mod:`orchestrator.conduct.reference`) steps the same per-robot objects and the
same seeded link models as the multi-process lockstep swarm, and produces the same trajectory to
the bit for the same scenario and impairments; it costs one process instead of one per robot
plus a router and a recorder, so a sweep runs it, ``--jobs`` runs at a time.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from orchestrator.conduct import reference
from orchestrator.study import theory
from orchestrator.study.sweep_grid import Task, fmt_float, fmt_ms, fmt_range
from orchestrator.study.sweep_store import FAILED
from swarm.analysis import metrics
from swarm.analysis.trajectory import Trajectory
from swarm.network import rewiring
from swarm.scenario.model import from_dict


def final_error(traj: Trajectory) -> float | None:
    """Max over followers of ``max(|ex|, |ey|)`` at the last step."""
    if traj.n_steps == 0:
        return None
    vals = [float(np.nanmax(np.abs(traj.errors(i)[-1, :2]))) for i in traj.followers]
    finite = [v for v in vals if math.isfinite(v)]
    return max(finite) if finite else None


def metrics_row(traj: Trajectory, band: float = metrics.DEFAULT_BANDS["position"]) -> dict[str, Any]:
    """The metric columns of :mod:`orchestrator.study.sweep_store` for one trajectory (position band ``band``)."""
    summary = metrics.summarize(traj, bands={"position": band})
    sm = summary["swarm"]
    chatter = [c for c in sm["chattering"] if c is not None]
    gamma = theory.error_growth_rate(traj)
    return {
        "consensus": bool(sm["position_consensus"]),
        "verdict": sm["verdict"],
        "short_run": bool(summary["steady_window"]["short"]),
        "decaying": theory.decays(gamma),
        "growth_rate": gamma,
        "settling_time": sm["position"]["settle_time"],
        "steady_state_error": sm["position"]["steady_max"],
        "rms": sm["position"]["rms"],
        "iae": sm["position"]["iae"],
        "max_abs_s": sm["S"]["steady_max"],
        "chattering": max(chatter) if chatter else None,
        "final_error": final_error(traj),
    }


def point_row(task: Task) -> dict[str, Any]:
    """The columns that name a task's run (its point, step, duration and band), before any result."""
    p = task.point
    net = task.table.get("network", {})
    return {
        "scenario": task.table.get("run", {}).get("name", ""),
        "controller": p.controller,
        "delay_ms": fmt_ms(p.delay),
        "jitter_ms": fmt_ms(p.jitter),
        "loss": fmt_float(p.loss),
        "range_m": fmt_range(p.range),
        "self_delay_ms": fmt_ms(float(net.get("self_delay", 0.0))),
        "seed": str(p.seed),
        "h": task.table["run"].get("h"),
        "duration": task.table["run"].get("duration"),
        "band": task.band,
    }


def failed_row(task: Task, reason: str, seconds: float | None = None) -> dict[str, Any]:
    """The row of a task that gave no result (``status = failed``): its run could not be run or
    finished, e.g. a swarm fault or a lost worker. A re-run of the sweep runs it again."""
    row = point_row(task)
    row.update(status=FAILED, consensus=False, decaying=False, error=reason[:300])
    row["wall_time_s"] = None if seconds is None else round(seconds, 3)
    return row


def run_task(task: Task) -> dict[str, Any]:
    """Run one task and return its CSV row (``status = error`` with the message if it failed)."""
    row = point_row(task)
    started = time.perf_counter()
    try:
        scenario = from_dict(task.table, task.source)
        result = reference.run(scenario)
        row.update(metrics_row(result.trajectory, task.band))
        row["without_spanning_tree_s"] = rewiring.topology_report(result.planner, scenario.h)["without_spanning_tree_s"]
        row["status"] = "ok"
    except Exception as exc:  # a diverging or invalid run is a result too, named in the row
        row.update(status="error", consensus=False, decaying=False, error=f"{type(exc).__name__}: {exc}"[:300])
    row["wall_time_s"] = round(time.perf_counter() - started, 3)
    return row
