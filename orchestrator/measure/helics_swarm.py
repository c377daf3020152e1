"""The same swarm as a HELICS federation: the bench's general-purpose co-simulation yardstick.

``bench`` compares the Zenoh swarm with a framework made for exactly this exchange: HELICS
(``pip install helics``; ``.[bench]`` or the test extra). Every agent is a HELICS value federate in a
process of its own, running the same :class:`agents.robot.Robot` (controller + FMU through fmpy) as
an agent of ``up``; one broker coordinates time over loopback TCP, like Zenoh's (core ``tcpss``,
the fastest of HELICS's network cores here; ``tcp`` and ``zmq`` ran slower). Each agent publishes
``z_k`` (a double vector) at ``t_k = k h``, requests ``t_{k+1}`` (uninterruptible: granted exactly
that), reads the ``z_k`` of its neighbours in the graph in force at step ``k`` and computes step
``k``: one time grant and one state per agent per step, as in the lockstep swarm. Each follower
subscribes to every agent it hears in any graph of the schedule (a HELICS federate declares its
inputs before it runs) and uses those of the current graph; the leader, who depends on nobody, may
run ahead (as the swarm's leader sends its states ahead).

What it leaves out, so that the comparison favours HELICS: no recording, no telemetry, no security,
no impairments (a scenario with delay, loss or radio links is refused). The trajectory is
bit-identical with the in-process reference runner (``tests/integration/test_helics_swarm.py``).

Each federate process writes its z per step, its loop's wall and CPU time into an ``.npz`` file;
:func:`run` starts the broker (in the calling process) and the federates, and returns the figures.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from agents.robot import Robot, open_plant
from agents.wire.inbox import Inbox
from orchestrator.launch import scenario_choice
from orchestrator.launch.router import free_port
from swarm.network import rewiring
from swarm.scenario.model import Scenario


@dataclass(frozen=True)
class HelicsResult:
    steps_per_s: float  # n / the slowest federate's loop wall time
    cpu_us: float  # CPU per step of every federate's loop and the broker
    z: dict[int, np.ndarray]  # per agent, z_k for k = 0..n-1


def check_comparable(scenario: Scenario) -> None:
    """Refuse (ValueError) a scenario whose run the federation would not reproduce."""
    if scenario.radio is not None or scenario.faults or not scenario.network.is_ideal():
        raise ValueError(
            f"{scenario.source}: the HELICS federation runs ideal links and a fixed schedule only "
            "(no delay, loss, radio links or faults)"
        )


def _helics() -> ModuleType:
    try:
        import helics
    except ImportError as exc:
        raise RuntimeError("the HELICS comparison needs the helics package: pip install -e '.[bench]'") from exc
    return helics


def federate(scenario: Scenario, agent: int, broker: str, core: str, out: Path) -> None:
    """One agent as a HELICS value federate (the process's whole job)."""
    h = _helics()
    plan = rewiring.plan(scenario)
    rows = [(r.step, r.graph.neighbours(agent)) for r in plan.rewires]
    heard = sorted({j for _, row in rows for j, _ in row})
    info = h.helicsCreateFederateInfo()
    h.helicsFederateInfoSetCoreTypeFromString(info, core)
    h.helicsFederateInfoSetCoreInitString(info, f"--federates=1 --broker_address={broker} --loglevel=error")
    h.helicsFederateInfoSetTimeProperty(info, h.HELICS_PROPERTY_TIME_DELTA, scenario.h)
    h.helicsFederateInfoSetFlagOption(info, h.HELICS_FLAG_UNINTERRUPTIBLE, True)
    fed = h.helicsCreateValueFederate(f"agent-{agent}", info)
    pub = h.helicsFederateRegisterGlobalPublication(fed, f"state/{agent}", h.HELICS_DATA_TYPE_VECTOR, "")
    inputs = {j: h.helicsFederateRegisterSubscription(fed, f"state/{j}", "") for j in heard}
    robot = Robot(scenario, agent, open_plant(scenario.agents[agent]))
    inbox = Inbox(scenario, agent)
    n, dt = scenario.n_steps, scenario.h
    z = np.empty((n, len(robot.z)))
    h.helicsFederateEnterExecutingMode(fed)
    wall, cpu = time.perf_counter(), time.process_time()
    r = 0
    for k in range(n):
        while r + 1 < len(rows) and rows[r + 1][0] <= k:
            r += 1
        z[k] = robot.z
        h.helicsPublicationPublishVector(pub, list(robot.z))
        h.helicsFederateRequestTime(fed, (k + 1) * dt)
        nbrs = [inbox.neighbour(j, w, tuple(h.helicsInputGetVector(inputs[j]))) for j, w in rows[r][1]]
        robot.step(k, nbrs)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    h.helicsFederateDisconnect(fed)
    h.helicsFederateFree(fed)
    robot.close()
    np.savez(out, z=z, wall=wall, cpu=cpu)
    h.helicsCloseLibrary()


def _read(path: Path) -> dict[str, np.ndarray]:
    """What a federate wrote (its file closed again)."""
    with np.load(path) as data:
        return {name: data[name] for name in data.files}


def run(scenario: Scenario, workdir: Path, core: str = "tcpss", timeout: float = 600.0) -> HelicsResult:
    """Run ``scenario`` as a HELICS federation (broker here, one process per agent) on HELICS core
    ``core`` (a network core on loopback: ``tcpss``, its fastest here, ``tcp`` or ``zmq``); its figures."""
    check_comparable(scenario)
    h = _helics()
    workdir.mkdir(parents=True, exist_ok=True)
    scenario_file = scenario_choice.write_resolved(scenario, workdir / "scenario.toml")
    n_agents = len(scenario.agents)
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    broker = h.helicsCreateBroker(core, "", f"-f {n_agents} --local_port={port} --loglevel=error")
    procs = []
    try:
        cpu0 = time.process_time()
        for agent in range(n_agents):
            cmd = [
                sys.executable,
                "-m",
                "orchestrator.commands.run.helics_federate",
                "--scenario",
                str(scenario_file),
                "--agent",
                str(agent),
                "--broker",
                address,
                "--core",
                core,
                "--out",
                str(workdir / f"{agent}.npz"),
            ]
            procs.append(subprocess.Popen(cmd, env={**os.environ, "PYTHONUNBUFFERED": "1"}))
        deadline = time.monotonic() + timeout
        for agent, p in enumerate(procs):
            if p.wait(timeout=max(1.0, deadline - time.monotonic())) != 0:
                raise RuntimeError(f"HELICS federate of agent {agent} exited with {p.returncode}")
        h.helicsBrokerWaitForDisconnect(broker, 10_000)
        broker_cpu = time.process_time() - cpu0
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        h.helicsBrokerDisconnect(broker)
        h.helicsBrokerFree(broker)
    done = {a: _read(workdir / f"{a}.npz") for a in range(n_agents)}
    n = scenario.n_steps
    wall = max(float(d["wall"]) for d in done.values())
    cpu = sum(float(d["cpu"]) for d in done.values()) + broker_cpu
    return HelicsResult(n / wall, 1e6 * cpu / n, {a: d["z"] for a, d in done.items()})
