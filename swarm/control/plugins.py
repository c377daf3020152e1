"""Turning a scenario's ``controller.kind`` into a controller class: built-in, installed, or the user's own.

``kind`` is one of

- a built-in name (:data:`swarm.control.CONTROLLERS`: ``smc``, ``smc-sat``, ``pt30``, ``linear``);
- a name registered by an installed package in the entry-point group :data:`ENTRY_POINT_GROUP`
  (``[project.entry-points."swarm.controllers"] my-law = "mypkg.mycontrol:MyController"``);
  a built-in name always wins over an entry point of the same name;
- ``module:Class`` -- ``Class`` (a dotted path is allowed) of an importable module;
- ``path/to/file.py:Class`` -- ``Class`` of a Python file (a kind naming a file: its target ends in
  ``.py`` or contains a ``/``). A relative path is taken relative to the scenario file's folder (the
  scenario loader anchors it there, :mod:`swarm.scenario.paths`), or to the working directory where
  there is no file (a command-line ``--controller``).

What the class must offer is the :class:`swarm.control.base.Controller` protocol, checked here:
a callable ``validate(params)`` (raising ``ValueError`` for bad parameters), a constructor
``Class(params, plant_model)`` and ``__call__(t, me, neighbours) -> ControlOutput`` on its instances.
Every problem is a :class:`PluginError` saying what is wrong (file not found, no such attribute, not a
Controller, ...); the scenario loader prefixes it with the file and ``controller.kind``.

``ControllerRef.source`` is the file the class is defined in: the scenario's fingerprint includes a
digest of its content, so an orchestrator and agents whose controller files differ do not run together.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from swarm import files
from swarm.control import CONTROLLERS
from swarm.scenario.paths import anchor_kind, is_file_kind

ENTRY_POINT_GROUP = "swarm.controllers"


class PluginError(ValueError):
    """``controller.kind`` names no usable controller; the message says why."""


@dataclass(frozen=True)
class ControllerRef:
    """A resolved ``controller.kind``: the class, the kind as stored (a file path made absolute) and
    the file the class is defined in (``None`` for the built-in kinds)."""

    kind: str
    cls: type[Any]  # checked against the Controller protocol by resolve
    source: Path | None = None


def resolve(kind: str) -> ControllerRef:
    """The controller class ``kind`` names, checked against the Controller protocol."""
    if not isinstance(kind, str) or not kind.strip():
        raise PluginError("must be a controller name, 'module:Class' or 'path/to/file.py:Class'")
    if kind in CONTROLLERS:
        return ControllerRef(kind, CONTROLLERS[kind])
    target, sep, attr = kind.rpartition(":")
    if not sep:
        return _entry_point(kind)
    if not target or not attr:
        raise PluginError(f"{kind!r} must be 'module:Class' or 'path/to/file.py:Class'")
    if is_file_kind(kind):
        kind = anchor_kind(kind, Path.cwd())
        path = Path(kind.rpartition(":")[0])
        return _checked(kind, _attribute(_load_file(path), attr, str(path)), path)
    module = _import(target)
    return _checked(kind, _attribute(module, attr, f"module {target!r}"), _module_file(module))


def validate(ref: ControllerRef, params: Mapping[str, Any]) -> None:
    """``ref.cls.validate(params)``: a ``ValueError`` passes as is, anything else becomes a PluginError."""
    try:
        ref.cls.validate(params)
    except ValueError:
        raise
    except Exception as exc:
        raise PluginError(f"{_name(ref.cls)}.validate(params) raised {type(exc).__name__}: {exc}") from exc


# --- finding the class --------------------------------------------------------------------------


def _entry_point(name: str) -> ControllerRef:
    from importlib.metadata import entry_points  # here: ~80 ms and ~5 MB that a built-in kind never needs

    found = {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}
    if name not in found:
        installed = f"; installed ({ENTRY_POINT_GROUP}): {', '.join(sorted(found))}" if found else ""
        raise PluginError(
            f"unknown controller; known: {', '.join(sorted(CONTROLLERS))}{installed}; or give "
            "'module:Class' or 'path/to/file.py:Class'"
        )
    ep = found[name]
    try:
        obj = ep.load()
    except Exception as exc:
        raise PluginError(
            f"entry point {name!r} ({ep.value}) of group {ENTRY_POINT_GROUP} cannot be loaded: "
            f"{type(exc).__name__}: {exc}"
        ) from exc
    return _checked(name, obj, _module_file(sys.modules.get(getattr(obj, "__module__", ""), None)))


def _import(name: str) -> ModuleType:
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name is not None and (name == exc.name or name.startswith(exc.name + ".")):
            raise PluginError(f"no module named {exc.name!r} (is the package installed in this environment?)") from None
        raise PluginError(f"importing module {name!r} failed: {type(exc).__name__}: {exc}") from exc
    except Exception as exc:
        raise PluginError(f"importing module {name!r} failed: {type(exc).__name__}: {exc}") from exc


_loaded: dict[tuple[str, str], ModuleType] = {}


def _load_file(path: Path) -> ModuleType:
    """The module of a Python file, executed once per (path, content) and process."""
    try:
        data = files.read_bytes(path, files.CONTROLLER)
    except files.InputFileError as exc:
        raise PluginError(str(exc)) from None
    digest = hashlib.sha256(data).hexdigest()
    key = (str(path), digest)
    if key in _loaded:
        return _loaded[key]
    name = f"swarm_user_controller_{digest[:16]}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise PluginError(f"{path}: not a Python source file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickling look their module up here
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[name]
        raise PluginError(f"{path}: running the file failed: {type(exc).__name__}: {exc}") from exc
    _loaded[key] = module
    return module


def _attribute(module: ModuleType, attr: str, where: str) -> object:
    obj: object = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            classes = sorted(
                n for n, v in vars(module).items() if inspect.isclass(v) and v.__module__ == module.__name__
            )
            hint = f" (classes defined there: {', '.join(classes)})" if classes else ""
            raise PluginError(f"{where} has no attribute {attr!r}{hint}")
        obj = getattr(obj, part)
    return obj


def _module_file(module: ModuleType | None) -> Path | None:
    file = getattr(module, "__file__", None)
    return Path(file) if file else None


def _name(obj: object) -> str:
    return getattr(obj, "__qualname__", None) or repr(obj)


def _checked(kind: str, obj: object, source: Path | None) -> ControllerRef:
    """``obj`` if it is a class following the Controller protocol, else a PluginError saying what it lacks."""
    if not inspect.isclass(obj):
        raise PluginError(f"{_name(obj)} is a {type(obj).__name__}, not a class (a Controller is a class)")
    missing = []
    if not callable(getattr(obj, "validate", None)):
        missing.append("validate(params), a classmethod raising ValueError")
    if not any("__call__" in vars(c) for c in obj.__mro__[:-1]):
        missing.append("__call__(self, t, me, neighbours) -> ControlOutput")
    if missing:
        raise PluginError(
            f"{_name(obj)} is not a Controller: it lacks {' and '.join(missing)} (see swarm/control/base.py)"
        )
    try:
        inspect.signature(obj).bind(None, None)
    except TypeError:
        raise PluginError(
            f"{_name(obj)} is not a Controller: it must be built as {_name(obj)}(params, plant_model), "
            f"its signature is {inspect.signature(obj)}"
        ) from None
    except ValueError:
        pass  # no signature to inspect (a class implemented in C): trust it
    return ControllerRef(kind, obj, source)
