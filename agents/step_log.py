"""A scenario's trajectory, laid out for every robot and filled from :class:`agents.robot.Robot` steps.

What both runners need (the in-process reference runner, and replay or the live view of the process
runner): :func:`new_trajectory` allocates the arrays of a scenario, :func:`store` writes one step.
"""

from __future__ import annotations

from agents.robot import StepRecord
from swarm.analysis.trajectory import Trajectory
from swarm.scenario.model import Scenario, consensus_size


def new_trajectory(scenario: Scenario) -> Trajectory:
    agents = scenario.agents
    return Trajectory.allocate(
        h=scenario.h,
        n_steps=scenario.n_steps,
        agents=[a.id for a in agents],
        plant_models={a.id: a.plant.model for a in agents},
        offsets={a.id: a.offset for a in agents},
        nx={a.id: len(a.plant.outputs) for a in agents},
        nz=consensus_size(agents[0].plant),
        m=max(len(a.plant.control_inputs) for a in agents),
    )


def store(traj: Trajectory, agent: int, rec: StepRecord) -> None:
    out = rec.out
    traj.record(rec.k, agent, x=rec.x, z=rec.z, u=out.u, s=out.s, v=out.v, gain=out.gain or None)
