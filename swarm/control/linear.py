"""Classical first-order leader-follower consensus (Olfati-Saber & Murray, 2004), kind ``linear``.

For single-integrator agents ``z' = u``::

    u_i = gain * sum_{j in N_i} a_ij ((z_j - p_j) - (z_i - p_i))

with the leader pinning the followers it is linked to (``j = 0`` when ``a_i0 > 0``) and the
formation offsets ``p``. It acts on every component of ``z``, so ``u`` has one entry per entry
of ``z``: it fits integrator plants whose control inputs drive their outputs one to one (the
built-in single integrator). It has no meaning for a WMR; building it for plant model ``wmr`` is
an error. Parameter: ``gain`` > 0 (default 1.0).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

from swarm.control import _params as P
from swarm.control.base import ControlOutput, Neighbour, SelfState, local_error

P.register_keys("linear", ("gain",))


class LinearConsensusController:
    """``u_i = gain * sum_j a_ij ((z_j - p_j) - (z_i - p_i))``."""

    kind: ClassVar[str] = "linear"

    @classmethod
    def validate(cls, params: Mapping[str, Any]) -> None:
        """Only ``gain`` (> 0) is known."""
        P.reject_unknown(params, ("gain",), cls.kind)
        P.number(params, "gain", 1.0, positive=True)

    def __init__(self, params: Mapping[str, Any], plant_model: str) -> None:
        self.validate(params)
        if plant_model != "integrator":
            raise ValueError(
                f"controller kind 'linear' needs an integrator plant (z' = u), got plant model {plant_model!r}"
            )
        self.plant_model = plant_model
        self._gain = P.number(params, "gain", 1.0, positive=True)

    def __call__(self, t: float, me: SelfState, neighbours: Sequence[Neighbour]) -> ControlOutput:
        acc = [-e for e in local_error(me, neighbours)]  # sum_j a_ij ((z_j - p_j) - (z_i - p_i))
        g = self._gain
        u = tuple(g * v for v in acc)
        # the local consensus error sum_j a_ij (q_i - q_j) plays the role of S_i for telemetry
        return ControlOutput(u=u, s=tuple(-v for v in acc), v=u)
