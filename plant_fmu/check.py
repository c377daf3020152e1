"""Whether an FMU can be a scenario's plant, checked with fmpy before any instance is made.

A plant ``[plants.NAME]`` declares how the agent's signals map onto the FMU's variables. The FMU must be
an FMI 2.0 co-simulation FMU with a binary for this platform, ``control_inputs`` and
``disturbance_inputs`` must be Real variables of causality ``input``, ``outputs`` Real variables (of
any causality; normally ``output``), ``initial_parameters`` and ``parameters`` Real, Integer or
Boolean variables of causality ``parameter`` (or ``input``). A foreign FMU (not ``builtin:``) must also
pass ``fmpy.validation.validate_fmu`` unless the plant says ``validate = false``.

:func:`variable_problem` is the one rule for a variable's role, used here and by
:class:`plant_fmu.stepper.FmuPlant`.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import fmpy
from fmpy.model_description import ModelVariable
from fmpy.validation import validate_fmu

from plant_fmu.errors import PlantError
from plant_fmu.resolve import resolve_fmu
from plant_fmu.unpack import unpack
from swarm.scenario.model import PlantSpec, Scenario
from swarm.scenario.paths import BUILTIN_FMU_PREFIX


@dataclass(frozen=True)
class Role:
    """What a variable used as ``name`` must be: one of ``causalities`` (``None``: any) and ``types``."""

    name: str
    causalities: tuple[str, ...] | None
    types: tuple[str, ...]


INPUT = Role("input", ("input",), ("Real",))
OUTPUT = Role("output", None, ("Real",))
PARAMETER = Role("parameter", ("parameter", "input"), ("Real", "Integer", "Boolean"))


def variable_problem(by_name: Mapping[str, ModelVariable], name: str, role: Role) -> str | None:
    """Why variable ``name`` cannot serve as ``role`` (``None``: it can)."""
    var = by_name.get(name)
    if var is None:
        known = ", ".join(sorted(by_name)[:40])
        return f"unknown {role.name} variable {name!r} (variables: {known})"
    if role.causalities is not None and var.causality not in role.causalities:
        return f"variable {name!r} has causality {var.causality!r}, it cannot be used as {role.name}"
    if var.type not in role.types:
        return f"{role.name} variable {name!r} is of type {var.type}, expected {'/'.join(role.types)}"
    return None


_lock = threading.Lock()
_validated: dict[tuple[str, int, int], list[str]] = {}


def _validation_problems(path: Path) -> list[str]:
    """``validate_fmu``'s problems with the FMU (once per file version and process)."""
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    with _lock:
        if key not in _validated:
            _validated[key] = [str(p) for p in validate_fmu(str(path))]
        return _validated[key]


def check_plant(spec: PlantSpec, source: str = "") -> Path:
    """The FMU file of ``spec`` (built first if it is a built-in one), checked to be able to serve as that
    plant; else a :class:`PlantError` naming the plant, the FMU file and what is wrong (``source``, the
    scenario file, prefixes it)."""
    where = f"{source + ': ' if source else ''}plants.{spec.name}"
    try:
        path = resolve_fmu(spec.fmu)
        where += f" (FMU {path})"
        _, md = unpack(path)
    except PlantError as exc:
        raise PlantError(f"{where}: {exc}") from None
    if md.fmiVersion != "2.0":
        raise PlantError(f"{where}: FMI version {md.fmiVersion}; a plant must be an FMI 2.0 FMU")
    if md.coSimulation is None:
        raise PlantError(
            f"{where}: not a co-simulation FMU (it offers model exchange only); a plant must be FMI 2.0 co-simulation"
        )
    platforms = fmpy.supported_platforms(str(path))
    if fmpy.platform not in platforms:
        raise PlantError(
            f"{where}: no binary for this platform ({fmpy.platform}); it has: {', '.join(platforms) or 'none'}"
        )
    by_name = {v.name: v for v in md.modelVariables}
    fields = (
        ("control_inputs", spec.control_inputs, INPUT),
        ("disturbance_inputs", spec.disturbance_inputs, INPUT),
        ("outputs", spec.outputs, OUTPUT),
        ("initial_parameters", spec.initial_parameters, PARAMETER),
        ("parameters", tuple(spec.parameters), PARAMETER),
    )
    for field, names, role in fields:
        for name in names:
            problem = variable_problem(by_name, name, role)
            if problem:
                raise PlantError(f"{where}: {field}: {problem}")
    if spec.validate and not spec.fmu.startswith(BUILTIN_FMU_PREFIX):
        problems = _validation_problems(path)
        if problems:
            raise PlantError(
                f"{where}: fmpy.validation.validate_fmu found {len(problems)} problem(s): "
                f"{'; '.join(problems[:3])}; set plants.{spec.name}.validate = false to use it anyway"
            )
    return path


def check_plants(scenario: Scenario) -> None:
    """Check every plant of a scenario once (built here, not in every agent at the same time); a
    plant that cannot be is bad input (:class:`~plant_fmu.errors.PlantError`)."""
    for plant in {a.plant.name: a.plant for a in scenario.agents}.values():
        check_plant(plant, scenario.source)
