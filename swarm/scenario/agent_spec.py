"""What one agent is made of: its plant (an FMI 2.0 co-simulation FMU and how its outputs map to
the consensus coordinates z), its initial state, formation offset, disturbances and inputs, and
the controller kind with its parameters."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from swarm import wmr
from swarm.signals import Signal


@dataclass(frozen=True)
class PlantSpec:
    """How an agent's body maps onto an FMI 2.0 co-simulation FMU.

    ``fmu`` is ``builtin:NAME`` (built by ``plant_fmu``) or a path to any ``.fmu`` (made absolute;
    relative to the scenario file). ``model`` tells how plant outputs map to the consensus coordinates
    ``z``: ``wmr`` (eq. 31, outputs px, py, v, phi) or ``integrator`` (outputs are ``z`` already).
    ``validate``: a foreign FMU must pass ``fmpy.validation.validate_fmu`` (``plant_fmu.check``).
    """

    name: str
    fmu: str
    model: str
    control_inputs: tuple[str, ...]
    disturbance_inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    initial_parameters: tuple[str, ...]
    parameters: Mapping[str, float] = field(default_factory=dict)
    validate: bool = True


BUILTIN_PLANTS: dict[str, PlantSpec] = {
    "wmr": PlantSpec(
        name="wmr",
        fmu="builtin:wmr",
        model="wmr",
        control_inputs=("ua", "uw"),
        disturbance_inputs=("d1", "d2", "d3", "d4"),
        outputs=("px", "py", "v", "phi"),
        initial_parameters=("px0", "py0", "v0", "phi0"),
        parameters={"max_step": 1e-4},
    ),
    "single-integrator": PlantSpec(
        name="single-integrator",
        fmu="builtin:integrator_o1_n2",
        model="integrator",
        control_inputs=("u1", "u2"),
        disturbance_inputs=("d1", "d2"),
        outputs=("x1", "x2"),
        initial_parameters=("x1_0", "x2_0"),
        parameters={"max_step": 1e-4},
    ),
    "double-integrator": PlantSpec(
        name="double-integrator",
        fmu="builtin:integrator_o2_n2",
        model="integrator",
        control_inputs=("u1", "u2"),
        disturbance_inputs=("d1", "d2", "d3", "d4"),
        outputs=("x1", "x2", "x3", "x4"),
        initial_parameters=("x1_0", "x2_0", "x3_0", "x4_0"),
        parameters={"max_step": 1e-4},
    ),
}


def to_consensus(model: str, x: Sequence[float]) -> tuple[float, ...]:
    """Consensus coordinates z of plant outputs x: eq. (31) for a WMR, x itself otherwise."""
    return wmr.z_from_x(x) if model == "wmr" else tuple(float(v) for v in x)


def consensus_size(plant: PlantSpec) -> int:
    """Size of the consensus coordinates z: 4 for a WMR (eq. 31), else the number of outputs."""
    return 4 if plant.model == "wmr" else len(plant.outputs)


@dataclass(frozen=True)
class AgentSpec:
    """One robot. ``id`` 0 is the leader; followers are ``1..M``."""

    id: int
    plant: PlantSpec
    initial: tuple[float, ...]
    offset: tuple[float, ...] = ()  # formation offset p_i in consensus coordinates z (section 6)
    disturbance: tuple[Signal, ...] = ()
    inputs: tuple[Signal, ...] = ()  # the leader's own inputs (uF_d, omega_d for a WMR)

    @property
    def is_leader(self) -> bool:
        return self.id == 0

    @property
    def role(self) -> str:
        return "leader" if self.is_leader else "follower"

    def disturbance_bound(self) -> float:
        """``d̄_i`` of Assumption 4: a bound of ``||d_i||`` (2-norm of the component bounds)."""
        return float(math.hypot(*(s.bound() for s in self.disturbance)))


@dataclass(frozen=True)
class ControllerSpec:
    """``kind`` as resolved by :mod:`swarm.control.plugins` (a user file's path made absolute),
    the parameters, and ``source_digest``: the digest of a user controller's file (``None``: built in)."""

    kind: str
    params: Mapping[str, Any]
    source_digest: str | None = None
