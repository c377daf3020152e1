"""The controller interface shared by every protocol.

A controller is pure code: no I/O, no clock. Once per step the agent hands it its own state and
the (possibly delayed) states of its current neighbours and gets the plant's control inputs
back, together with the protocol's internal signals for telemetry.

All vectors are plain tuples of floats: the per-step path must be cheap and bit-reproducible, so
the same inputs always give the same outputs whichever runner drives the controller.

Your own controller (``controller.kind = "path/to/file.py:MyLaw"``, ``"mypkg.mod:MyLaw"`` or a name
registered in the entry-point group ``swarm.controllers``; see :mod:`swarm.control.plugins`) is any
class with

- ``validate(params)`` (a classmethod or staticmethod): ``params`` is the ``[controller]`` table
  without ``kind``; raise ``ValueError("controller.NAME: what is wrong")`` for a bad value. It may
  ignore keys it does not know (the table may hold other kinds' parameters too);
- ``__init__(self, params, plant_model)``: ``plant_model`` is the follower's plant model, ``"wmr"``
  (then ``z`` is eq. 31's ``[px, py, v cos(phi), v sin(phi)]`` and ``u = [ua, uw]``) or
  ``"integrator"`` (``z`` are the plant outputs, ``u`` its control inputs); raise ``ValueError`` if it
  does not fit;
- ``__call__(self, t, me, neighbours) -> ControlOutput``, once per step for the step starting at
  ``t``: ``me`` is a :class:`SelfState`, ``neighbours`` the :class:`Neighbour` s of the current graph
  (the leader among them when the follower is linked to it). ``u``, ``s`` and ``v`` of the result each
  have one entry per control input of the plant; ``gain`` as many or none.

One instance serves one follower for the whole run (it may keep state between steps). It must be
deterministic (same inputs, same outputs): that is what makes ``up`` equal ``reference`` to the bit.
``kind`` (below) is only needed by the built-in classes, which are registered under it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol


@dataclass(frozen=True)
class Neighbour:
    """What follower ``i`` knows of neighbour ``j`` at one step.

    ``z`` are the neighbour's consensus coordinates (eq. 31 for a WMR), ``offset`` its formation
    offset ``p_j`` (zeros for the leader), ``weight`` the adjacency weight ``a_ij`` of the current
    graph, ``d_bound`` its disturbance bound ``d̄_j`` (Assumption 4, used by the online gain of
    eqs. 20-21) and ``is_leader`` whether ``j`` is agent 0.
    """

    id: int
    weight: float
    z: tuple[float, ...]
    offset: tuple[float, ...]
    d_bound: float = 0.0
    is_leader: bool = False


@dataclass(frozen=True)
class SelfState:
    """The follower's own view: plant outputs ``x``, consensus coordinates ``z``, offset ``p_i``."""

    id: int
    x: tuple[float, ...]
    z: tuple[float, ...]
    offset: tuple[float, ...]
    d_bound: float = 0.0


@dataclass(frozen=True)
class ControlOutput:
    """The plant's control inputs ``u`` and the protocol's signals for telemetry.

    ``s`` is the sliding variable S_i of eq. (9) (for protocols without one: the local consensus
    error that plays its role), ``v`` the auxiliary input (eq. 30's v_i, or ``u`` itself), ``gain``
    the switching gain k_i in use (empty when there is none).
    """

    u: tuple[float, ...]
    s: tuple[float, ...]
    v: tuple[float, ...]
    gain: tuple[float, ...] = ()


class Controller(Protocol):
    """One follower's control law."""

    kind: ClassVar[str]

    @classmethod
    def validate(cls, params: Mapping[str, Any]) -> None:
        """Raise ``ValueError`` naming the parameter at fault (e.g. ``controller.alpha: must be > 0``)."""
        ...

    def __call__(self, t: float, me: SelfState, neighbours: Sequence[Neighbour]) -> ControlOutput:
        """Control for the step starting at ``t`` (held constant over the step)."""
        ...


def local_error(me: SelfState, neighbours: Sequence[Neighbour]) -> list[float]:
    """The neighbourhood consensus error ``sum_j a_ij ((z_i - p_i) - (z_j - p_j))`` (inside eq. 9).

    Computed as ``(sum_j a_ij) (z_i - p_i) - sum_j a_ij (z_j - p_j)``; empty offsets count as zero.
    Every protocol builds on it: the SMCP multiplies it by ``C`` (eq. 9), linear consensus by ``-gain``,
    ref. [30] weighs its position and velocity halves by ``Kp`` and ``Kv``.
    """
    zi = me.z
    n = len(zi)
    deg = 0.0
    acc = [0.0] * n
    for nb in neighbours:
        a = nb.weight
        deg += a
        zj, pj = nb.z, nb.offset
        if pj:
            for c in range(n):
                acc[c] += a * (zj[c] - pj[c])
        else:
            for c in range(n):
                acc[c] += a * zj[c]
    pi = me.offset
    if pi:
        return [deg * (zi[c] - pi[c]) - acc[c] for c in range(n)]
    return [deg * zi[c] - acc[c] for c in range(n)]
