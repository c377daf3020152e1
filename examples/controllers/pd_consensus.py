"""A controller that is not part of the package: PD (second-order) leader-following consensus.

Use it with ``controller.kind = "examples/controllers/pd_consensus.py:PdConsensus"`` (a relative path
is relative to the scenario file). In the consensus coordinates ``z = [p, q]`` (positions ``p``,
velocities ``q``; eq. 31 for a WMR, where ``q' = vaux`` by eq. 32) each follower applies

    vaux_i = -kp * sum_j a_ij ((p_i - p_off_i) - (p_j - p_off_j)) - kd * sum_j a_ij (q_i - q_j)

(the neighbourhood error of eq. 9 without the sliding surface: classical second-order consensus),
then eq. (30) turns ``vaux`` into the WMR inputs ``[ua, uw]``; on a double-integrator plant
``u = vaux``. Parameters: ``kp`` > 0 (default 4), ``kd`` > 0 (default 3), ``v_min`` (eq. 30's
zero-speed guard). Other keys of the ``[controller]`` table are left to the other kinds.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from swarm import wmr
from swarm.control.base import ControlOutput, Neighbour, SelfState, local_error


class PdConsensus:
    @classmethod
    def validate(cls, params: Mapping[str, Any]) -> None:
        for name in ("kp", "kd", "v_min"):
            value = params.get(name, 1.0)
            if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
                raise ValueError(f"controller.{name}: must be a number > 0 (got {value!r})")

    def __init__(self, params: Mapping[str, Any], plant_model: str) -> None:
        self.validate(params)
        self.kp = float(params.get("kp", 4.0))
        self.kd = float(params.get("kd", 3.0))
        self.v_min = float(params.get("v_min", wmr.V_MIN_DEFAULT))
        self.wmr = plant_model == "wmr"

    def __call__(self, t: float, me: SelfState, neighbours: Sequence[Neighbour]) -> ControlOutput:
        e = local_error(me, neighbours)  # sum_j a_ij ((z_i - p_i) - (z_j - p_j)), eq. (9)
        half = len(e) // 2
        s = tuple(self.kp * e[c] + self.kd * e[half + c] for c in range(half))
        vaux = tuple(-v for v in s)
        u = wmr.u_from_v(me.x, vaux, self.v_min) if self.wmr else vaux  # eq. (30)
        return ControlOutput(u=u, s=s, v=vaux)
