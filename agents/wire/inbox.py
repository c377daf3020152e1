"""A follower's receive side: one impaired link buffer per wired neighbour.

Both the Zenoh agent process and the in-process reference runner push the samples they receive
into an :class:`Inbox` and ask it for the neighbour states to use at step ``k``; the link models
(:mod:`swarm.network.impairments`) decide delay and loss identically in both. The realtime clock hands
samples over as they arrive (:meth:`Inbox.arrive`) and uses what is released by the wall clock
(:meth:`Inbox.released`).
"""

from __future__ import annotations

from collections.abc import Iterable

from swarm.control import Neighbour
from swarm.network.impairments import LinkBuffer, LinkModel, LinkParams, NetworkSpec
from swarm.scenario.model import Scenario


class Inbox:
    """Link buffers of receiver ``me``, keyed by sender id."""

    def __init__(self, scenario: Scenario, me: int) -> None:
        self.me = me
        self._network: NetworkSpec = scenario.network
        self._h = scenario.h
        self._seed = scenario.seed
        self._models: dict[int, LinkModel] = {}
        self.links: dict[int, LinkBuffer] = {}
        # Static facts about every agent a neighbour sample does not carry (from the scenario).
        self._offsets = {a.id: a.offset for a in scenario.agents}
        self._d_bounds = {a.id: a.disturbance_bound() for a in scenario.agents}

    def _model(self, src: int) -> LinkModel:
        if src not in self._models:
            self._models[src] = LinkModel(src, self.me, self._network, self._h, self._seed)
        return self._models[src]

    def wire(self, senders: Iterable[int], start: int) -> list[int]:
        """Open a buffer for every sender not wired yet, starting at sample ``start``; the new ones."""
        added = []
        for src in sorted(senders):
            if src not in self.links:
                self.links[src] = LinkBuffer(self._model(src), start)
                added.append(src)
        return added

    def unwire(self, keep: Iterable[int]) -> list[int]:
        """Close the buffer of every sender not in ``keep``; the closed ones."""
        keep = set(keep)
        dropped = [src for src in sorted(self.links) if src not in keep]
        for src in dropped:
            del self.links[src]
        return dropped

    def apply_change(self, step: int, src: int, params: LinkParams, late_ok: bool = False) -> int:
        """Put ``params`` in force on the link from ``src`` from ``step`` (see :meth:`LinkModel.apply`)."""
        return self._model(src).apply(step, params, late_ok)

    def push(self, src: int, m: int, z: tuple[float, ...]) -> None:
        self.links[src].push(m, z)

    def neighbours(self, k: int, row: Iterable[tuple[int, float]]) -> list[Neighbour]:
        """The neighbour states to use at step ``k`` for the graph row ``((j, a_ij), ...)``."""
        out = []
        for j, weight in row:
            _, z = self.links[j].select(k)
            out.append(self.neighbour(j, weight, z))
        return out

    def arrive(self, src: int, m: int, z: tuple[float, ...], now: float) -> None:
        """Realtime: sample ``m`` of ``src`` came off the wire at wall time ``now``."""
        self.links[src].arrive(m, z, now, self._h)

    def released(self, k: int, row: Iterable[tuple[int, float]], now: float) -> tuple[list[Neighbour], int]:
        """Realtime: the newest sample released by ``now`` of every neighbour in ``row`` (zero-order
        hold), and how many of them have had none released yet (left out of the sum)."""
        out, absent = [], 0
        for j, weight in row:
            got = self.links[j].latest(k, now) if j in self.links else None
            if got is None:
                absent += 1
                continue
            out.append(self.neighbour(j, weight, got[1]))
        return out, absent

    def neighbour(self, j: int, weight: float, z: tuple[float, ...]) -> Neighbour:
        """The controller's view of sender ``j`` with state ``z`` and weight ``a_ij``."""
        return Neighbour(j, weight, z, self._offsets[j], self._d_bounds[j], j == 0)
