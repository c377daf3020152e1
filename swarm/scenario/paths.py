"""The files a scenario refers to: the user's controller file and plant FMUs.

A relative path in a scenario file is relative to that file's folder. :func:`anchor` makes such paths
absolute (against the scenario's folder when a file is loaded, else the working directory), so the
table can be written anywhere (``up`` saves the resolved scenario in the run's output folder, and every
agent loads that copy) and still name the same files.

:func:`portable` is the table the scenario fingerprint is computed from: file paths replaced by the
SHA-256 of the files' content, so the fingerprint changes when a file's content does and not when the
same file lives in another folder (another host of a joined run).
"""

from __future__ import annotations

import copy
import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from swarm import files

BUILTIN_FMU_PREFIX = "builtin:"


def is_file_kind(kind: str) -> bool:
    """Whether a ``controller.kind`` names a Python file (``path/to/file.py:Class``)."""
    target, sep, _ = kind.rpartition(":")
    return bool(sep) and (target.endswith(".py") or "/" in target)


def anchor_kind(kind: str, base_dir: Path) -> str:
    """``kind`` with a relative file path made absolute against ``base_dir`` (other kinds unchanged)."""
    if not is_file_kind(kind):
        return kind
    target, _, attr = kind.rpartition(":")
    return f"{_absolute(target, base_dir)}:{attr}"


def anchor(table: Mapping[str, Any], base_dir: Path) -> dict[str, Any]:
    """A copy of ``table`` whose relative ``controller.kind`` file and ``plants.*.fmu`` paths are made
    absolute against ``base_dir`` (anything malformed is left for the scenario validation to report)."""
    out = copy.deepcopy(dict(table))
    ctrl = out.get("controller")
    if isinstance(ctrl, dict) and isinstance(ctrl.get("kind"), str):
        ctrl["kind"] = anchor_kind(ctrl["kind"], base_dir)
    plants = out.get("plants")
    if isinstance(plants, dict):
        for spec in plants.values():
            fmu = spec.get("fmu") if isinstance(spec, dict) else None
            if isinstance(fmu, str) and fmu and not fmu.startswith(BUILTIN_FMU_PREFIX):
                spec["fmu"] = _absolute(fmu, base_dir)
    return out


def _absolute(path: str, base_dir: Path) -> str:
    p = Path(path).expanduser()
    return str(p if p.is_absolute() else (base_dir / p).resolve())


def file_digest(path: str | Path, kind: files.Kind) -> str:
    """``sha256:<hex>`` of a file's content (``missing:<path>`` when it cannot be read as a ``kind``)."""
    try:
        with files.open_regular(path, kind) as f:
            return "sha256:" + hashlib.file_digest(f, "sha256").hexdigest()
    except (files.InputFileError, OSError):
        return f"missing:{path}"


def portable(table: Mapping[str, Any], controller_digest: str | None) -> dict[str, Any]:
    """A copy of ``table`` with file paths replaced by content digests (for the fingerprint).

    ``controller_digest`` is the digest of the file defining a user controller (``None``: built in).
    """
    out = copy.deepcopy(dict(table))
    ctrl = out.get("controller")
    if controller_digest is not None and isinstance(ctrl, dict):
        kind = str(ctrl.get("kind", ""))
        if is_file_kind(kind):
            kind = f"{Path(kind.rpartition(':')[0]).name}:{kind.rpartition(':')[2]}"
        ctrl["kind"] = f"{kind}@{controller_digest}"
    for spec in (out.get("plants") or {}).values():
        fmu = spec.get("fmu") if isinstance(spec, dict) else None
        if isinstance(fmu, str) and not fmu.startswith(BUILTIN_FMU_PREFIX):
            spec["fmu"] = file_digest(fmu, files.FMU)
    return out
