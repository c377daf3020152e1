"""The import direction of the code base, read from every module's imports (ast): nothing points up, no cycle.

Layers: ``swarm`` (nothing of ours) <- ``plant_fmu`` <- ``agents`` <- ``orchestrator``. Inside
``orchestrator`` the sub-packages point one way too, read from the imports:

    commands -> api -> containers -> study -> measure -> results -> conduct -> launch -> view -> record

(``commands`` holds every entry point, a thin layer over the public API (``orchestrator.api``,
re-exported by ``orchestrator/__init__.py``); nothing below the command line imports ``argparse``;
``results`` reads what ``conduct`` ran, ``conduct`` drives what ``launch`` started; the command table,
``orchestrator.cli`` and ``__main__``, stands above them all and reaches the commands by name only).
Inside ``swarm`` and ``agents`` only the absence of cycles between modules is enforced: their
sub-packages (scenario/network/control, clocks/wire and the node) use each other.
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("swarm", "plant_fmu", "agents", "orchestrator")
# What each layer may import (besides itself); orchestrator's sub-packages by rank, highest first.
LAYERS = {
    "swarm": set(),
    "plant_fmu": {"swarm"},
    "agents": {"plant_fmu", "swarm"},
    "orchestrator": {"agents", "plant_fmu", "swarm"},
}
ORCHESTRATOR = ("commands", "api", "containers", "study", "measure", "results", "conduct", "launch", "view", "record")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            if not path.name.endswith("_pb2.py") and "_build" not in path.parts:
                found[module_name(path)] = path
    return found


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The modules of ours that ``name`` imports, anywhere in the file (functions, TYPE_CHECKING too)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                out.add(target)
    return out


def graph() -> dict[str, set[str]]:
    found = modules()
    known = set(found)
    return {name: imports(name, path, known) for name, path in found.items()}


def sub_package(name: str) -> str | None:
    parts = name.split(".")
    return parts[1] if parts[0] == "orchestrator" and len(parts) > 1 and parts[1] in ORCHESTRATOR else None


def test_every_import_points_down() -> None:
    wrong = []
    for name, targets in graph().items():
        layer = name.split(".")[0]
        for target in targets:
            other = target.split(".")[0]
            if other != layer and other not in LAYERS[layer]:
                wrong.append(f"{name} -> {target}")
                continue
            mine, theirs = sub_package(name), sub_package(target)
            if (
                layer == other == "orchestrator"
                and mine
                and theirs
                and mine != theirs
                and ORCHESTRATOR.index(mine) > ORCHESTRATOR.index(theirs)
            ):
                wrong.append(f"{name} -> {target} (orchestrator: {' -> '.join(ORCHESTRATOR)})")
            if layer == other == "orchestrator" and mine and theirs is None:
                wrong.append(f"{name} -> {target} (the command table is above the sub-packages)")
    assert not wrong, "imports against the direction:\n" + "\n".join(sorted(wrong))


def test_no_import_cycle() -> None:
    edges = graph()
    cycles: list[list[str]] = []
    state: dict[str, int] = {}  # 1 = on the path, 2 = done

    def visit(name: str, path: list[str]) -> None:
        state[name] = 1
        for target in sorted(edges[name]):
            if state.get(target) == 1:
                cycles.append(path[path.index(target) :] + [target])
            elif target not in state:
                visit(target, path + [target])
        state[name] = 2

    for name in sorted(edges):
        if name not in state:
            visit(name, [name])
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_the_graph_is_read() -> None:
    edges = graph()
    assert "orchestrator.record.recording" in edges["orchestrator.api"]
    assert "orchestrator.launch.processes" in edges["orchestrator.conduct.swarm_run"]
    assert "agents.robot" in edges["agents.node"]


# The modules that are command lines: argparse lives here and nowhere else (options are dataclasses below).
COMMAND_LINES = ("orchestrator.cli", "orchestrator.commands", "agents.cli", "plant_fmu.__main__", "swarm.command_line")


def test_nothing_below_the_command_line_sees_argparse() -> None:
    wrong = []
    for name, path in modules().items():
        if name.startswith(COMMAND_LINES):
            continue
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            if any(n.split(".")[0] == "argparse" for n in names):
                wrong.append(f"{name}:{node.lineno} imports argparse")
            if isinstance(node, ast.Attribute) and node.attr == "Namespace":
                wrong.append(f"{name}:{node.lineno} takes a Namespace")
    assert not wrong, "argparse below the command line:\n" + "\n".join(wrong)


ROOM_SIZE = 12
"""The most modules one package (one room) holds, ``__init__`` not counted: past that it holds two jobs."""


def test_no_room_holds_more_than_a_dozen_modules() -> None:
    rooms: dict[str, int] = {}
    for name, path in modules().items():
        if path.name != "__init__.py":
            rooms[name.rpartition(".")[0]] = rooms.get(name.rpartition(".")[0], 0) + 1
    assert "orchestrator.commands.run" in rooms
    crowded = {room: n for room, n in rooms.items() if n > ROOM_SIZE}
    assert not crowded, f"packages of more than {ROOM_SIZE} modules: {crowded}"


def test_every_command_is_a_module_of_its_own_name() -> None:
    from orchestrator import cli

    for command in cli.COMMANDS:
        room, _, module = cli.module_of(command).rpartition(".")
        assert module == command.replace("-", "_") and (REPO / room.replace(".", "/") / f"{module}.py").is_file()
