"""swarm: a Zenoh-networked swarm emulator with an FMU plant — the public Python API.

One import gives what the command line does::

    import orchestrator as sw

    sc = sw.load("scenarios/paper.toml", set={"controller.alpha": 3})
    res = sw.run(sc, out="runs/a")                       # a real swarm, one process per robot
    assert res.trajectory.equals(sw.reference(sc).trajectory)

- :func:`load` — a validated :class:`Scenario` from a file or a built-in topology, with overrides;
- :func:`run` — the swarm on Zenoh (``up``), a :class:`RunResult`; :class:`RunOptions` says how;
- :func:`reference` — the in-process reference runner (the yardstick);
- :func:`open_recording` — a run's MCAP file read back (:class:`Recording`);
- :func:`sweep` — the delay study (:class:`SweepOptions`);
- :class:`Controller` — the interface of a controller of your own (:mod:`swarm.control.base`).

Names are loaded on first use, so ``import orchestrator`` costs nothing until one is touched
(the child processes of a run import their own modules only).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from orchestrator.api import (
        Recording,
        ReferenceResult,
        RunOptions,
        RunResult,
        ScenarioChoice,
        load,
        open_recording,
        reference,
        run,
    )
    from orchestrator.study.api import SweepOptions, SweepResult, sweep
    from swarm.analysis.trajectory import Trajectory
    from swarm.control.base import Controller
    from swarm.scenario.model import Scenario, ScenarioError

_HOMES = {
    "load": "orchestrator.api",
    "run": "orchestrator.api",
    "reference": "orchestrator.api",
    "open_recording": "orchestrator.api",
    "Recording": "orchestrator.api",
    "ReferenceResult": "orchestrator.api",
    "RunOptions": "orchestrator.api",
    "RunResult": "orchestrator.api",
    "ScenarioChoice": "orchestrator.api",
    "sweep": "orchestrator.study.api",
    "SweepOptions": "orchestrator.study.api",
    "SweepResult": "orchestrator.study.api",
    "Trajectory": "swarm.analysis.trajectory",
    "Controller": "swarm.control.base",
    "Scenario": "swarm.scenario.model",
    "ScenarioError": "swarm.scenario.model",
}

__all__ = [
    "Controller",
    "Recording",
    "ReferenceResult",
    "RunOptions",
    "RunResult",
    "Scenario",
    "ScenarioChoice",
    "ScenarioError",
    "SweepOptions",
    "SweepResult",
    "Trajectory",
    "load",
    "open_recording",
    "reference",
    "run",
    "sweep",
]


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'orchestrator' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
