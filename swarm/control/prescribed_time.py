"""The comparison protocol of the paper's section 6: prescribed-time formation tracking, ref. [30].

Kind ``pt30``. Followers are double integrators ``p' = v``, ``v' = u`` with
``z = [p (2), v (2)]`` (the leader's ``z`` is ``[px, py, vx, vy]``, eq. 31 for a WMR leader), and
the protocol as section 6 states it::

    u_i = -(c + b mu'(t)/mu(t)) sum_{j in N_i} a*_ij [Kp ((p_i - P_i) - (p_j - P_j)) + Kv (v_i - v_j)]

with the formation offsets ``P_i`` (first half of ``offset``) on the position part and the leader
among the neighbours. For a WMR follower ``u`` is taken as the auxiliary input of eq. (30).
Telemetry: ``s`` is the local error ``sum_j a*_ij [Kp (...) + Kv (...)]`` that the gain multiplies,
``v`` the double-integrator input, ``gain`` empty (no switching gain; the time-varying factor is
:meth:`PrescribedTimeController.gain`).

The scaling function. The paper does not state ``mu``; we use the standard prescribed-time one::

    mu(t) = (T / (T - t))^q        for 0 <= t < T,      so  mu'/mu = q / (T - t).

``mu'/mu`` grows without bound as ``t -> T``; in a sampled loop that makes the closed loop unstable
before ``T``, so it is clipped to ``mu_rate_max`` (the clip is active for
``t > T - q / mu_rate_max``). At and after ``T`` ``mu`` is held at its value at ``T`` (so
``mu'/mu = 0``) and the protocol continues with the constant gain ``c``: this is the usual way
prescribed-time designs are operated beyond the prescribed time.

Defaults (``c, b, Kp, Kv, T, q, mu_rate_max`` = 4, 1, 4, 3, 1.5 s, 2, 50 /s; ``v_min`` = 0.05 m/s
for WMR followers). The paper gives none of them. ``Kv / (2 sqrt(Kp)) * sqrt(c lambda)`` ~ 0.9 for
the smallest Laplacian eigenvalue of the paper's graphs (~0.38): well damped; the peak gain
``(c + b mu_rate_max) Kv lambda_max ~ 700 /s`` keeps ``h * gain < 1`` at ``h = 1 ms``. In our
simulation of section 6 (double-integrator followers with the paper's disturbances) the position
errors fall from 1.5 to about 0.2 at ``T`` and stay in a disturbance-limited band of about +-0.13
afterwards, slower and less robust than the SMC (0.6 s, +-0.025), which is the comparison of the
paper's Figures 8-10.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

from swarm.control import _params as P
from swarm.control.base import ControlOutput, Neighbour, SelfState, local_error
from swarm.wmr import V_MIN_DEFAULT, u_from_v

PT30_DEFAULTS = {
    "c": 4.0,
    "b": 1.0,
    "Kp": 4.0,
    "Kv": 3.0,
    "T": 1.5,
    "q": 2.0,
    "mu_rate_max": 50.0,
    "v_min": V_MIN_DEFAULT,
}
P.register_keys("pt30", PT30_DEFAULTS)


def mu(t: float, horizon: float, q: float) -> float:
    """The scaling function ``mu(t) = (T / (T - t))^q`` for ``t < T``, held at ``mu(T)`` after.

    ``mu(T)`` itself is infinite; the held value is reported as ``inf`` (only ``mu'/mu`` is used
    by the protocol).
    """
    if t < 0.0:
        return 1.0
    if t >= horizon:
        return float("inf")
    return (horizon / (horizon - t)) ** q


def mu_rate(t: float, horizon: float, q: float, rate_max: float) -> float:
    """``mu'/mu = q / (T - t)`` for ``t < T``, clipped to ``rate_max``; 0 at and after ``T``."""
    if t >= horizon:
        return 0.0
    if t < 0.0:
        t = 0.0
    gap = horizon - t
    return rate_max if q >= rate_max * gap else q / gap


class PrescribedTimeController:
    """Ref. [30]'s prescribed-time formation tracking protocol as section 6 states it."""

    kind: ClassVar[str] = "pt30"

    @classmethod
    def validate(cls, params: Mapping[str, Any]) -> None:
        """All parameters are positive numbers."""
        cls._parse(params)

    @classmethod
    def _parse(cls, params: Mapping[str, Any]) -> dict[str, float]:
        P.reject_unknown(params, PT30_DEFAULTS, cls.kind)
        return {name: P.number(params, name, value, positive=True) for name, value in PT30_DEFAULTS.items()}

    def __init__(self, params: Mapping[str, Any], plant_model: str) -> None:
        if plant_model not in ("wmr", "integrator"):
            raise ValueError(f"controller: plant model must be 'wmr' or 'integrator' (got {plant_model!r})")
        p = self._parse(params)
        self.params = p
        self.plant_model = plant_model
        self._wmr = plant_model == "wmr"
        self._c, self._b, self._kp, self._kv = p["c"], p["b"], p["Kp"], p["Kv"]
        self._T, self._q, self._rate_max, self._v_min = p["T"], p["q"], p["mu_rate_max"], p["v_min"]

    def gain(self, t: float) -> float:
        """``c + b mu'(t)/mu(t)``, the time-varying gain of the protocol."""
        return self._c + self._b * mu_rate(t, self._T, self._q, self._rate_max)

    def __call__(self, t: float, me: SelfState, neighbours: Sequence[Neighbour]) -> ControlOutput:
        zi = me.z
        n = len(zi)
        if n % 2:
            raise ValueError(
                f"controller kind 'pt30' needs z = [positions, velocities] (even length); agent "
                f"{me.id}'s z has {n} entries"
            )
        half = n // 2
        # local consensus error: positions (with offsets) and velocities, summed over neighbours
        e = local_error(me, neighbours)
        ep, ev = e[:half], e[half:]
        g = self.gain(t)
        kp, kv = self._kp, self._kv
        # the combined local error plays the role of S_i in telemetry; there is no switching gain
        s = tuple(kp * ep[c] + kv * ev[c] for c in range(half))
        v = tuple(-g * s[c] for c in range(half))
        u = u_from_v(me.x, v, self._v_min) if self._wmr else v  # eq. (30) for a WMR follower
        return ControlOutput(u=u, s=s, v=v)
