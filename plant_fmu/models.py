"""The built-in plant models: their variables, C sources and compile-time definitions.

Two models are built from ``plant_fmu/src``:

* ``wmr``: the wheeled mobile robot of eq. (29) of the paper, with additive disturbances,

  .. math::  \\dot p_x = v\\cos\\varphi + d_1,\\quad \\dot p_y = v\\sin\\varphi + d_2,\\quad
             \\dot v = u_a + d_3,\\quad \\dot\\varphi = u_\\omega + d_4.

* ``integrator_oR_nN``: a chain of ``R`` integrators in ``N`` dimensions, state
  ``x = [x_1..x_{RN}]`` in blocks of ``N`` (positions, velocities, ...):
  ``block_b' = block_{b+1} + d_b`` for ``b < R`` and ``block_R' = u + d_R``.

Every model has the same variable layout (mirrored by ``src/model.h``): states as outputs, then the
inputs (controls, then disturbances), then one fixed parameter per initial state, then ``max_step``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

MAX_ORDER = 9
MAX_DIM = 64
DEFAULT_MAX_STEP = 1e-4

_INTEGRATOR_RE = re.compile(r"integrator_o(\d+)_n(\d+)")


@dataclass(frozen=True)
class Variable:
    """One scalar Real variable of a model."""

    name: str
    description: str


@dataclass(frozen=True)
class ModelSpec:
    """Everything that defines one built-in FMU: its variables, its C model file and its -D flags."""

    identifier: str
    description: str
    states: tuple[Variable, ...]
    inputs: tuple[Variable, ...]
    initial_states: tuple[Variable, ...]
    model_source: str
    defines: tuple[tuple[str, str], ...] = ()

    @property
    def parameters(self) -> tuple[Variable, ...]:
        """Fixed parameters in value-reference order: the initial states, then ``max_step``."""
        return (*self.initial_states, Variable("max_step", "largest internal RK4 step (s)"))

    @property
    def variables(self) -> tuple[Variable, ...]:
        """All variables in value-reference order (value reference = position in this tuple)."""
        return (*self.states, *self.inputs, *self.parameters)


def wmr_spec() -> ModelSpec:
    """The wheeled mobile robot of eq. (29) with the disturbances d1..d4 as inputs."""
    states = (
        Variable("px", "position along x (m)"),
        Variable("py", "position along y (m)"),
        Variable("v", "linear velocity (m/s)"),
        Variable("phi", "heading angle (rad)"),
    )
    inputs = (
        Variable("ua", "linear acceleration command (m/s2)"),
        Variable("uw", "angular velocity command (rad/s)"),
        Variable("d1", "disturbance on px'"),
        Variable("d2", "disturbance on py'"),
        Variable("d3", "disturbance on v'"),
        Variable("d4", "disturbance on phi'"),
    )
    initial = tuple(Variable(f"{s.name}0", f"initial value of {s.name}") for s in states)
    return ModelSpec(
        identifier="wmr",
        description=("Wheeled mobile robot, eq. (29): px'=v cos(phi)+d1, py'=v sin(phi)+d2, v'=ua+d3, phi'=uw+d4"),
        states=states,
        inputs=inputs,
        initial_states=initial,
        model_source="wmr.c",
    )


def integrator_spec(order: int, dim: int) -> ModelSpec:
    """Chain of ``order`` integrators in ``dim`` dimensions (1 <= order <= 9, 1 <= dim <= 64)."""
    if not (1 <= order <= MAX_ORDER and 1 <= dim <= MAX_DIM):
        raise ValueError(f"integrator order must be in 1..{MAX_ORDER} and dimension in 1..{MAX_DIM}, got {order}x{dim}")
    nx = order * dim
    states = tuple(
        Variable(f"x{i + 1}", f"state {i + 1}: derivative {i // dim} of coordinate {i % dim + 1}") for i in range(nx)
    )
    inputs = tuple(Variable(f"u{j + 1}", f"input on coordinate {j + 1} of block {order}") for j in range(dim))
    inputs += tuple(Variable(f"d{i + 1}", f"disturbance on x{i + 1}'") for i in range(nx))
    initial = tuple(Variable(f"x{i + 1}_0", f"initial value of x{i + 1}") for i in range(nx))
    return ModelSpec(
        identifier=f"integrator_o{order}_n{dim}",
        description=(
            f"Chain of {order} integrator(s) in {dim} dimension(s): block_b' = block_(b+1) + d_b, block_R' = u + d_R"
        ),
        states=states,
        inputs=inputs,
        initial_states=initial,
        model_source="integrator_chain.c",
        defines=(("ORDER", str(order)), ("DIM", str(dim))),
    )


def builtin_spec(name: str) -> ModelSpec:
    """The spec of the built-in named ``wmr`` or ``integrator_oR_nN``; ValueError for anything else."""
    if name == "wmr":
        return wmr_spec()
    match = _INTEGRATOR_RE.fullmatch(name)
    if match:
        return integrator_spec(int(match.group(1)), int(match.group(2)))
    raise ValueError(f"unknown built-in plant {name!r}: expected 'wmr' or 'integrator_o<R>_n<N>'")
