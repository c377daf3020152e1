"""The scenario: the TOML file's model, its sections and paths, generated scenarios, robot specs and faults.

The public names (:class:`Scenario`, :func:`load`, ...) are re-exported from :mod:`swarm.scenario.model` on
first use, so importing a sibling module (``swarm.scenario.faults``) does not load the whole model.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from swarm.scenario.model import Scenario, ScenarioError, from_dict, load, with_overrides

__all__ = ["Scenario", "ScenarioError", "from_dict", "load", "with_overrides"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from swarm.scenario import model

        return getattr(model, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
