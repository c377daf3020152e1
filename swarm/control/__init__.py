"""Control protocols: the paper's SMCP and its boundary-layer variant, ref. [30], linear consensus.

``CONTROLLERS`` maps the built-in ``controller.kind`` names to the controller class; each class has
``validate(params)`` and is built with ``cls(params, plant_model)``. Any other kind (an installed
entry point, ``module:Class`` or ``file.py:Class``) is resolved by :mod:`swarm.control.plugins`; the
interface is documented in :mod:`swarm.control.base`.

- ``smc``: eq. (17) with ``sgn`` (:mod:`swarm.control.smc`);
- ``smc-sat``: eq. (17) with the boundary layer ``sat(S/phi)``;
- ``pt30``: the prescribed-time comparison protocol of ref. [30] (:mod:`swarm.control.prescribed_time`);
- ``linear``: first-order consensus with leader pinning (:mod:`swarm.control.linear`).
"""

from __future__ import annotations

from swarm.control.base import Controller, ControlOutput, Neighbour, SelfState
from swarm.control.linear import LinearConsensusController
from swarm.control.prescribed_time import PrescribedTimeController
from swarm.control.smc import SaturatedSlidingModeController, SlidingModeController

CONTROLLERS: dict[str, type] = {
    cls.kind: cls
    for cls in (
        SlidingModeController,
        SaturatedSlidingModeController,
        PrescribedTimeController,
        LinearConsensusController,
    )
}

__all__ = ["CONTROLLERS", "ControlOutput", "Controller", "Neighbour", "SelfState"]
