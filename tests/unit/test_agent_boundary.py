"""The boundary between an agent's node (its I/O and state) and the loops that pace it.

The loops (:mod:`agents.clocks.lockstep`, :mod:`agents.clocks.realtime`) and the process around
them (:mod:`agents.serve`) decide *when*; :class:`agents.node.AgentNode` does the rest. Read from
their code (ast): they use only the node's public names, assign none of its attributes, and reach
through it into no collaborator but its configuration and its loop profile.
"""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

from agents.node import AgentNode

REPO = Path(__file__).resolve().parents[2]
LOOPS = ("agents/clocks/lockstep.py", "agents/clocks/realtime.py", "agents/serve.py")
THROUGH = {"scenario", "profile", "stop_requested"}
"""What a loop may reach into: what runs (the scenario), its own timing (the profile), the stop flag."""


def _node_uses(path: Path) -> list[tuple[int, str, ast.AST]]:
    uses = []
    tree = ast.parse(path.read_text(), str(path))
    parents = {child: parent for parent in ast.walk(tree) for child in ast.iter_child_nodes(parent)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "node":
            uses.append((node.lineno, node.attr, parents[node]))
    return uses


def _public_names() -> set[str]:
    source = inspect.getsource(AgentNode.__init__)
    assigned = {
        n.attr for n in ast.walk(ast.parse(source.strip().replace("\n    ", "\n"))) if isinstance(n, ast.Attribute)
    }
    return {n for n in set(dir(AgentNode)) | assigned if not n.startswith("_")}


def test_the_loops_use_only_the_nodes_public_names() -> None:
    public = _public_names()
    wrong = [
        f"{path}:{line} node.{attr}"
        for path in LOOPS
        for line, attr, _ in _node_uses(REPO / path)
        if attr.startswith("_") or attr not in public
    ]
    assert not wrong, "the loops reach past the node's interface:\n" + "\n".join(wrong)


def test_the_loops_assign_no_attribute_of_the_node() -> None:
    wrong = []
    for path in LOOPS:
        for line, attr, parent in _node_uses(REPO / path):
            targets = (
                parent.targets
                if isinstance(parent, ast.Assign)
                else [parent.target]
                if isinstance(parent, (ast.AugAssign, ast.AnnAssign))
                else []
            )
            if any(isinstance(t, ast.Attribute) and t.attr == attr for t in targets):
                wrong.append(f"{path}:{line} node.{attr} = ...")
    assert not wrong, "the loops set the node's state directly:\n" + "\n".join(wrong)


def test_the_loops_reach_into_no_collaborator_of_the_node() -> None:
    wrong = [
        f"{path}:{line} node.{attr}.{parent.attr}"
        for path in LOOPS
        for line, attr, parent in _node_uses(REPO / path)
        if isinstance(parent, ast.Attribute) and attr not in THROUGH
    ]
    assert not wrong, "the loops reach through the node:\n" + "\n".join(wrong)


def test_the_interface_is_read_from_the_code() -> None:
    assert {"begin", "receive", "compute", "finish", "grant"} <= _public_names()
    assert "_inbox" not in _public_names() and "inbox" not in _public_names()
