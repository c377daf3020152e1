"""The software a run ran with, in one place: what the MCAP recording and ``metrics.json`` carry.

Both list the interpreter and the installed distributions, read with :func:`installed`. The two
lists and their spelling are part of two file formats (the recording's ``versions`` metadata,
``metrics.json``'s ``versions`` object), so each keeps its own keys, order and "missing" marker.
"""

from __future__ import annotations

import functools
import platform
import tomllib
from importlib import metadata
from pathlib import Path

from swarm.wire import codec as wire

PROJECT = "swarm-emulator"
# The recording's `versions` metadata: label -> distribution, then `schema`; "not installed" if missing.
RECORDING = (
    ("zenoh", "eclipse-zenoh"),
    ("fmpy", "fmpy"),
    ("numpy", "numpy"),
    ("mcap", "mcap"),
    ("protobuf", "protobuf"),
    (PROJECT, PROJECT),
)
NOT_INSTALLED = "not installed"
# metrics.json's `versions`: distribution names; None (JSON null) if missing.
METRICS = (PROJECT, "numpy", "scipy", "matplotlib", "fmpy", "eclipse-zenoh", "protobuf", "mcap")


def installed(dist: str) -> str | None:
    """The installed version of distribution ``dist``, or None."""
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


@functools.cache
def _recording() -> tuple[tuple[str, str], ...]:
    out = {"python": platform.python_version()}
    for label, dist in RECORDING:
        out[label] = installed(dist) or NOT_INSTALLED
    if out[PROJECT] == NOT_INSTALLED:
        out[PROJECT] = _project_version_from_checkout()
    out["schema"] = f"{wire.PACKAGE} v{wire.SCHEMA_VERSION}"
    return tuple(out.items())


def of_recording() -> dict[str, str]:
    """Versions of the interpreter, the libraries that shape a run, and the project (for the MCAP)."""
    return dict(_recording())


def of_metrics() -> dict[str, str | None]:
    """Python and the versions of the packages a run depends on (``None`` if not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for dist in METRICS:
        out[dist] = installed(dist)
    return out


def _project_version_from_checkout() -> str:
    """The version in the checkout's pyproject.toml when the project is run uninstalled."""
    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    try:
        with pyproject.open("rb") as f:
            return str(tomllib.load(f)["project"]["version"]) + " (checkout)"
    except (OSError, KeyError, tomllib.TOMLDecodeError):
        return "unknown"
