"""Scenario tables built from others: ``extends = "paper.toml"`` and ``--set section.key=value``.

- ``extends``: a scenario file may name another one; the named file's table is read first and this
  file's tables are merged over it (tables key by key, arrays of tables element by element when they
  have the same length, anything else replaced). A relative name is looked up next to the extending
  file, then among the built-in scenarios (so ``extends = "paper.toml"`` works from any folder).
  Relative paths inside each file (a controller file, plant FMUs) stay relative to *that* file.
  Chains are followed up to :data:`MAX_DEPTH` files; a cycle is an error naming the files.
- ``--set`` settings: ``controller.alpha=3``, ``run.on_agent_loss=continue``, ``followers[1].initial=[0, 1, 0, 0]``.
  The value is read as a TOML value (number, boolean, string, array, inline table); a bare word that
  is not one is taken as a string. The key path must exist in the scenario's schema: the scenario's
  validation names an unknown key, and a path through something that is not a table is refused here.
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Callable, Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from swarm.scenario.tables import ScenarioError

MAX_DEPTH = 8

_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_-]*)((?:\[\d+\])*)$")


class OverrideError(ScenarioError):
    """A setting or an ``extends`` that cannot be applied (the message names it)."""


def builtin_dir() -> Path:
    """The folder of the scenarios that ship with the package."""
    return Path(str(resources.files("scenarios")))


def extended(
    path: Path,
    read: Callable[[Path], dict[str, Any]],
    anchor: Callable[[Mapping[str, Any], Path], dict[str, Any]],
    merge: Callable[[dict[str, Any], Mapping[str, Any]], dict[str, Any]],
    _chain: tuple[Path, ...] = (),
) -> dict[str, Any]:
    """The table of the scenario file ``path`` with its ``extends`` chain merged in (``extends`` removed).

    ``read`` reads one file's table (bounded, with one-line errors); ``anchor`` makes a table's relative
    file paths absolute against a folder: each parent is anchored to its own folder before the merge;
    ``merge`` lays a child's table over its parent's (the rule of variants).
    """
    here = path.resolve()
    if here in _chain:
        names = " -> ".join(p.name for p in (*_chain, here))
        raise OverrideError(f"{path.name}: extends: a cycle ({names})")
    if len(_chain) >= MAX_DEPTH:
        raise OverrideError(f"{path.name}: extends: more than {MAX_DEPTH} files in the chain")
    table = read(path)
    parent_name = table.pop("extends", None)
    if parent_name is None:
        return table
    if not isinstance(parent_name, str) or not parent_name.strip():
        raise OverrideError(f"{path.name}: extends: must be the name of a scenario file, got {parent_name!r}")
    parent = _find_parent(parent_name, path)
    base = anchor(extended(parent, read, anchor, merge, (*_chain, here)), parent.resolve().parent)
    return merge(base, table)


def _find_parent(name: str, child: Path) -> Path:
    candidate = Path(name).expanduser()
    found = [candidate] if candidate.is_absolute() else [child.resolve().parent / candidate, builtin_dir() / candidate]
    for option in found:
        if option.is_file():
            return option
    raise OverrideError(f"{child.name}: extends: {name!r} not found (looked in {', '.join(str(f) for f in found)})")


def parse_setting(text: str) -> tuple[str, Any]:
    """``"controller.alpha=3"`` -> ``("controller.alpha", 3)``; the value typed as TOML reads it."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise OverrideError(f"--set {text}: must be SECTION.KEY=VALUE, e.g. controller.alpha=3")
    return key, parse_value(raw)


def parse_value(raw: str) -> Any:
    """A TOML value (``3``, ``0.5``, ``true``, ``"a b"``, ``[1, 2]``, ``{a = 1}``), else the text itself."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def apply_settings(table: Mapping[str, Any], settings: Iterable[tuple[str, Any]]) -> dict[str, Any]:
    """A copy of ``table`` with each ``(key path, value)`` set; intermediate tables are made as needed.

    ``followers[1].initial`` indexes an array of tables (0-based, as TOML arrays are).
    """
    out = copy.deepcopy(dict(table))
    for key, value in settings:
        _set(out, key, value)
    return out


def _set(table: dict[str, Any], key: str, value: Any) -> None:
    steps = _steps(key)
    node: Any = table
    for i, (name, index) in enumerate(steps[:-1]):
        node = _child(node, name, index, key, ".".join(s for s, _ in steps[: i + 1]))
    name, index = steps[-1]
    if index is None:
        node[name] = value
        return
    array = node.get(name)
    if not isinstance(array, list) or not -len(array) <= index < len(array):
        raise OverrideError(f"--set {key}: {name} has no element [{index}]")
    array[index] = value


def _child(node: dict[str, Any], name: str, index: int | None, key: str, where: str) -> dict[str, Any]:
    if index is None:
        nxt = node.setdefault(name, {})
    else:
        array = node.get(name)
        if not isinstance(array, list) or not -len(array) <= index < len(array):
            raise OverrideError(f"--set {key}: {name} has no element [{index}]")
        nxt = array[index]
    if not isinstance(nxt, dict):
        raise OverrideError(f"--set {key}: {where} is a value, not a table")
    return nxt


def _steps(key: str) -> list[tuple[str, int | None]]:
    """``"followers[1].initial"`` -> ``[("followers", 1), ("initial", None)]`` (one index per segment)."""
    steps: list[tuple[str, int | None]] = []
    for segment in key.split("."):
        m = _SEGMENT.match(segment.strip())
        indices = re.findall(r"\[(\d+)\]", m.group(2)) if m else []
        if not m or len(indices) > 1:
            raise OverrideError(f"--set {key}: {segment!r} is not a key like controller.alpha or followers[1].initial")
        steps.append((m.group(1), int(indices[0]) if indices else None))
    return steps
