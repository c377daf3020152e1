"""One robot's per-step logic: read neighbours, compute the control, step the FMU plant.

:class:`Robot` is the single plain object that both the Zenoh agent process and the in-process
reference runner drive, so the numbers cannot differ between them. It does no I/O: the caller
hands it the neighbour states for step ``k`` (already delayed/dropped by the link models) and
publishes what it returns.

Step ``k`` (time ``t_k = k h``): the plant outputs ``x_k`` are known; the control ``u_k`` is
computed from ``x_k`` and the neighbours' samples and held over ``[t_k, t_k + h)`` (zero-order
hold), together with the disturbance ``d(t_k)``; the FMU integrates to ``x_{k+1}``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from plant_fmu.check import check_plant
from plant_fmu.stepper import FmuPlant
from swarm.control import Controller, ControlOutput, Neighbour, SelfState, plugins
from swarm.scenario.model import AgentSpec, Scenario, to_consensus


class AgentFault(RuntimeError):
    """The robot cannot go on (NaN state, plant failure); the message names the agent and step."""


class Plant(Protocol):
    def step(self, t: float, h: float, inputs: Sequence[float]) -> tuple[float, ...]: ...
    def outputs(self) -> tuple[float, ...]: ...
    def close(self) -> None: ...


@dataclass(frozen=True)
class StepRecord:
    """What a robot did at one step (for telemetry and trajectories)."""

    k: int
    x: tuple[float, ...]  # plant outputs x_k the control was computed from
    z: tuple[float, ...]  # consensus coordinates of x_k
    out: ControlOutput


def open_plant(
    agent: AgentSpec, instance: str | None = None, start_time: float = 0.0, initial: Sequence[float] | None = None
) -> FmuPlant:
    """An FMU instance for ``agent`` with its initial state set through the FMU's parameters (the FMU is
    first checked against the plant declaration, :func:`plant_fmu.check.check_plant`).

    A robot that starts late (a join, a restart after a crash) or goes on after a freeze gets an
    instance started at ``start_time`` from ``initial`` (its held state; default the scenario's):
    FMI 2.0 steps must follow each other in time, so a plant that held still is instantiated again.
    """
    spec = agent.plant
    params: dict[str, float] = dict(spec.parameters)
    params.update(zip(spec.initial_parameters, agent.initial if initial is None else initial, strict=True))
    return FmuPlant(
        check_plant(spec),
        instance or f"agent{agent.id}",
        inputs=(*spec.control_inputs, *spec.disturbance_inputs),
        outputs=spec.outputs,
        parameters=params,
        start_time=start_time,
    )


def make_controller(scenario: Scenario, agent: AgentSpec) -> Controller:
    """The follower's controller: a built-in kind, an installed one or the user's own (:mod:`swarm.control.plugins`)."""
    cls = plugins.resolve(scenario.controller.kind).cls
    params: Mapping[str, Any] = scenario.controller.params
    return cls(params, agent.plant.model)


class Robot:
    """Controller + plant of one agent (the leader runs open loop on its own inputs)."""

    def __init__(self, scenario: Scenario, agent_id: int, plant: Plant) -> None:
        self.spec = scenario.agents[agent_id]
        self.id = agent_id
        self.h = scenario.h
        self.plant = plant
        self.controller = None if self.spec.is_leader else make_controller(scenario, self.spec)
        self._model = self.spec.plant.model
        self._d_bound = self.spec.disturbance_bound()
        self.x = tuple(float(v) for v in plant.outputs())
        self.z = to_consensus(self._model, self.x)
        self._check(0, self.x)
        # Own-measurement delay (network.self_delay): the controller sees z_{k - d_self}.
        self._self_delay = scenario.network.self_delay_steps(scenario.h)
        self._own_history: deque[tuple[float, ...]] = deque([self.z], maxlen=self._self_delay + 1)
        m = len(self.spec.plant.control_inputs)
        self._nan = tuple(math.nan for _ in range(m))
        self._output_checked = False

    def _check_output(self, out: object) -> None:
        """A controller's first output has the sizes the plant and the telemetry need (a user's may not)."""
        where = f"agent {self.id} ({self.spec.role}): controller {type(self.controller).__name__}"
        if not isinstance(out, ControlOutput):
            raise AgentFault(f"{where} returned a {type(out).__name__}, not a ControlOutput")
        m = len(self._nan)
        sizes = {"u": len(out.u), "s": len(out.s), "v": len(out.v), "gain": len(out.gain) or m}
        wrong = [f"{name} has {n} entries" for name, n in sizes.items() if n != m]
        if wrong:
            raise AgentFault(
                f"{where}: {', '.join(wrong)}; the plant has {m} control inputs (u, s, v and gain "
                "must have one entry each)"
            )
        self._output_checked = True

    def _check(self, k: int, x: Sequence[float]) -> None:
        if not all(math.isfinite(v) for v in x):
            raise AgentFault(f"agent {self.id} ({self.spec.role}): non-finite state {tuple(x)} at step {k}")

    def step(self, k: int, neighbours: Sequence[Neighbour]) -> StepRecord:
        """Compute ``u_k`` from ``x_k`` and ``neighbours``, advance the plant to ``x_{k+1}``."""
        t = k * self.h
        x, z = self.x, self.z
        if self.controller is None:
            u = tuple(sig(t) for sig in self.spec.inputs)
            out = ControlOutput(u, self._nan, self._nan)
        else:
            z_seen = self._own_history[0] if self._self_delay else z
            me = SelfState(self.id, x, z_seen, self.spec.offset, self._d_bound)
            try:
                out = self.controller(t, me, neighbours)
            except Exception as exc:  # a user's controller may fail in any way: name it, the agent and the step
                raise AgentFault(
                    f"agent {self.id} ({self.spec.role}): controller {type(self.controller).__name__} "
                    f"failed at step {k}: {type(exc).__name__}: {exc}"
                ) from exc
            if not self._output_checked:
                self._check_output(out)
            u = out.u
        d = tuple(sig(t) for sig in self.spec.disturbance)
        x_next = self.plant.step(t, self.h, (*u, *d))
        self._check(k + 1, x_next)
        self.x = x_next
        self.z = to_consensus(self._model, x_next)
        if self._self_delay:
            self._own_history.append(self.z)
        return StepRecord(k, x, z, out)

    def resume(self, plant: Plant) -> None:
        """Go on after holding still (a freeze) with ``plant``, a new instance started from the held
        state ``x`` (see :func:`open_plant`); the controller keeps its state."""
        self.plant.close()
        self.plant = plant
        self.x = tuple(float(v) for v in plant.outputs())
        self.z = to_consensus(self._model, self.x)

    def close(self) -> None:
        self.plant.close()
