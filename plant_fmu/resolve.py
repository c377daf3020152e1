"""Where the built-in FMUs live, and turning an FMU reference into a file path."""

from __future__ import annotations

import os
from pathlib import Path

from plant_fmu.build import build_fmu
from plant_fmu.errors import PlantError
from swarm.scenario_paths import BUILTIN_FMU_PREFIX as BUILTIN_PREFIX

ENV_DIR = "SWARM_FMU_DIR"


def default_build_dir() -> Path:
    """``$SWARM_FMU_DIR`` if set, else ``_build/`` inside the plant_fmu package."""
    env = os.environ.get(ENV_DIR, "").strip()
    if env:
        return Path(env).expanduser()
    return Path(__file__).resolve().parent / "_build"


def resolve_fmu(ref: str) -> Path:
    """Path of the FMU named by ``ref``.

    ``builtin:wmr`` or ``builtin:integrator_o<R>_n<N>`` are (built if missing or stale, then) taken from
    :func:`default_build_dir`; anything else is a path to an existing ``.fmu`` file.
    Safe to call from several processes at once. Raises PlantBuildError / PlantError.
    """
    if ref.startswith(BUILTIN_PREFIX):
        path, _ = build_fmu(ref[len(BUILTIN_PREFIX) :], default_build_dir())
        return path
    path = Path(ref).expanduser()
    if not path.is_file():
        raise PlantError(f"FMU file not found: {ref!r} (expected a path to a .fmu or builtin:<name>)")
    return path.resolve()
