"""``python -m orchestrator router``: a Zenoh router for a run; the router's process is
:mod:`orchestrator.launch.router` (its ``main``), started this way by ``up`` and by compose files."""

from __future__ import annotations

from orchestrator.launch.router import main

__all__ = ["main"]
