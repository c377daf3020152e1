"""What a run with faults reports, and which faults a run can apply at all (:mod:`swarm.scenario.faults`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from orchestrator.conduct.conductor import Conductor
from swarm.analysis.trajectory import Trajectory
from swarm.scenario import faults
from swarm.scenario.model import Scenario


def realised(conductor: Conductor, traj: Trajectory) -> dict[str, Any]:
    """For ``metrics.json``: when each agent was out (an agent lost without a plan: ``from_step`` is
    the first step it did not compute, as recorded, and ``seen_step`` the step of its ``out`` event,
    the swarm's progress when the orchestrator saw its liveliness token go: the agent had computed
    ahead of that by up to the lookahead, so ``from_step`` is the later) and the out/back events applied."""
    sc, desk = conductor.scenario, conductor.faults
    out = []
    planned = conductor.planner.faults
    taken = {f.agent for f in planned if f.kind == faults.LOST}
    unheld = [faults.Fault(i, faults.LOST, 0) for i in desk.lost if i not in taken]  # realtime: no hold
    for f in [*planned, *unheld]:
        if f.kind == faults.LOST:
            done = np.flatnonzero(np.isfinite(traj.z[f.agent]).all(axis=1))
            f = replace(f, start=int(done[-1]) + 1 if done.size else 0)
        out.append(f)
    intervals = faults.out_intervals(out, len(sc.agents), sc.h, sc.n_steps)
    for e in desk.events:  # when the orchestrator saw the loss; the agent may have computed ahead of that
        if e["event"] == "out" and e["kind"] == faults.LOST:
            for o in intervals[str(e["agent"])]:
                if o["kind"] == faults.LOST:
                    o.update(seen_step=e["step"], seen_s=e["t"])
    return {"on_agent_loss": sc.on_agent_loss, "out": intervals, "events": desk.events}


def kills(events: Sequence[Mapping[str, Any]]) -> dict[int, list[int]]:
    """The steps each agent's process was killed at (a crash by plan), from the desk's applied events."""
    out: dict[int, list[int]] = {}
    for e in events:
        if e["event"] == "out" and e["kind"] == "crash":
            out.setdefault(int(e["agent"]), []).append(int(e["step"]))
    return out


def check_runnable(scenario: Scenario, join: bool) -> None:
    """Refuse (ValueError) faults this run cannot apply: a crash or a join of agents not ours (``join``)."""
    if join and any(f.kind in ("crash", faults.JOIN) for f in scenario.faults):
        raise ValueError(
            f"{scenario.source}: faults: up --join cannot start or kill agent processes; a crash or a "
            "join needs agents started by up"
        )
