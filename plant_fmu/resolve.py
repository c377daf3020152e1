"""Where the built-in FMUs live, and turning an FMU reference into a file path."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

from plant_fmu.build import build_fmu
from plant_fmu.errors import PlantError
from swarm import files
from swarm.scenario.paths import BUILTIN_FMU_PREFIX as BUILTIN_PREFIX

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
    if not path.exists():
        raise PlantError(f"FMU file not found: {ref!r} (expected a path to a .fmu or builtin:<name>)")
    check_fmu_file(path)
    return path.resolve()


def check_fmu_file(path: Path) -> None:
    """A user's FMU: a regular file within :data:`swarm.files.FMU`'s limit, a zip whose members unpack
    to at most :data:`swarm.files.FMU_UNPACKED` (as its directory declares; a zip bomb is refused
    before a byte is extracted). Raises PlantError naming the file."""
    try:
        with files.open_regular(path, files.FMU) as f, zipfile.ZipFile(f) as zf:
            unpacked = sum(info.file_size for info in zf.infolist())
    except files.InputFileError as exc:
        raise PlantError(str(exc)) from None
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise PlantError(f"{path}: not an FMU (an FMU is a zip file: {exc})") from None
    if unpacked > files.FMU_UNPACKED:
        raise PlantError(
            f"{path}: unpacks to {files.size_text(unpacked)}, more than the "
            f"{files.size_text(files.FMU_UNPACKED)} a plant FMU may"
        )
