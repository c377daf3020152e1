"""Radio links that follow the robots: the graph and the link quality from the agents' positions.

The paper switches among given graphs on a schedule (section 2.1); a real radio instead links the
robots that are close enough. With ``[network.radio]`` the graph is recomputed every ``update``
seconds from the agents' positions (the first two consensus coordinates ``z``: ``px, py`` of a
WMR, eq. 31, or ``x1, x2`` of an integrator agent):

- **range with hysteresis**: the link between agents ``i`` and ``j`` at distance ``d`` comes up when
  ``d <= range`` and, once up, stays up until ``d > range + hysteresis`` (so links do not flap at the
  edge). Links are symmetric among followers (both receive each other, weight 1); the leader only
  sends (row 0 of the adjacency stays zero, section 2.1).
- **packet error rate** ``p(d)`` per sample on a link that is up, from one of two models:

  ``soft-edge`` (default): a logistic edge, ``p(d) = loss_max / (1 + exp(-(d - edge) / softness))``
  with ``edge`` defaulting to ``range`` (half of ``loss_max`` at the range);

  ``log-distance``: log-distance path loss ``PL(d) = pl0 + 10 n log10(d / d0)`` [dB], the SNR
  ``tx_power - PL(d) - noise_floor`` [dB], and a logistic error curve in the SNR,
  ``p = 1 / (1 + exp((SNR - snr50) / snr_width))`` (``snr50``: the SNR at which half the packets are
  lost).

  ``p(d)`` is combined with the scenario's own loss on that link as independent losses,
  ``1 - (1 - loss)(1 - p(d))``.
- **distance-dependent delay**: ``delay_per_m`` seconds per metre added to the link's constant delay.

The positions at a hold give the graph of the next switch and the link quality of the samples sent
from that hold on (:class:`swarm.network.rewiring.Planner`), in the Zenoh swarm and in the reference runner
alike, so a lockstep run stays bit-identical.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from swarm.network.graphs import Graph
from swarm.network.impairments import LinkParams

MODELS = ("soft-edge", "log-distance")

Position = tuple[float, float]
Pair = tuple[int, int]  # (low id, high id): one undirected radio link


@dataclass(frozen=True)
class RadioSpec:
    """``[network.radio]``: distances in metres, times in seconds, powers in dBm / dB."""

    range: float
    hysteresis: float = 0.0
    update: float = 0.1
    model: str = "soft-edge"
    loss_max: float = 1.0
    edge: float | None = None  # soft-edge: the distance of half loss_max (default: range)
    softness: float = 0.25
    tx_power: float = 0.0
    pl0: float = 40.0
    d0: float = 1.0
    exponent: float = 2.7
    noise_floor: float = -95.0
    snr50: float = 8.0
    snr_width: float = 1.5
    delay_per_m: float = 0.0

    @property
    def range_off(self) -> float:
        """The distance beyond which a link that is up goes down."""
        return self.range + self.hysteresis

    def update_steps(self, h: float) -> int:
        return max(1, int(round(self.update / h)))

    def error_rate(self, d: float) -> float:
        """``p(d)``: the probability that one sample is lost at distance ``d`` (module docstring)."""
        if self.model == "log-distance":
            path_loss = self.pl0 + 10.0 * self.exponent * math.log10(max(d, 1e-3) / self.d0)
            snr = self.tx_power - path_loss - self.noise_floor
            return _logistic(-(snr - self.snr50) / self.snr_width)
        edge = self.range if self.edge is None else self.edge
        return self.loss_max * _logistic((d - edge) / self.softness)

    def extra_delay(self, d: float) -> float:
        return self.delay_per_m * d

    def max_extra_delay(self) -> float:
        """The largest added delay a link that is up can have (at ``range_off``)."""
        return self.extra_delay(self.range_off)

    def link_params(self, base: LinkParams, d: float) -> LinkParams:
        """The scenario's parameters of one directed link, as the radio makes them at distance ``d``."""
        p = self.error_rate(d)
        loss = 1.0 - (1.0 - base.loss) * (1.0 - p)
        return replace(base, loss=min(1.0, max(0.0, loss)), delay=base.delay + self.extra_delay(d))


def _logistic(x: float) -> float:
    if x > 700:
        return 1.0
    return 1.0 / (1.0 + math.exp(-x))


def position(z: Sequence[float]) -> Position:
    """An agent's position on the plane: its first two consensus coordinates."""
    return (float(z[0]), float(z[1]))


def distance(a: Position, b: Position) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def links_up(spec: RadioSpec, positions: Mapping[int, Position], previous: frozenset[Pair] | None) -> frozenset[Pair]:
    """The radio links that are up at these positions, given those up before (``None`` at the start).

    Only agents in ``positions`` take part (an agent that is out has no radio).
    """
    ids = sorted(positions)
    up = set()
    for n, i in enumerate(ids):
        for j in ids[n + 1 :]:
            d = distance(positions[i], positions[j])
            was_up = previous is not None and (i, j) in previous
            if d <= spec.range or (was_up and d <= spec.range_off):
                up.add((i, j))
    return frozenset(up)


def graph_of(pairs: frozenset[Pair], n_agents: int, name: str) -> Graph:
    """The communication graph of the radio links ``pairs``: followers both ways, the leader sending."""
    a = np.zeros((n_agents, n_agents))
    for i, j in pairs:
        a[j, i] = 1.0  # j > i >= 0: j receives from i (also from the leader when i == 0)
        if i != 0:
            a[i, j] = 1.0
    return Graph(name, a)


def link_changes(
    spec: RadioSpec,
    positions: Mapping[int, Position],
    pairs: frozenset[Pair],
    base: Mapping[tuple[int, int], LinkParams],
) -> dict[tuple[int, int], LinkParams]:
    """Per directed link ``(src, dst)`` of ``pairs``: its parameters at the current distances.

    ``base`` holds the scenario's own parameters of each of those links at that step.
    """
    out = {}
    for i, j in sorted(pairs):
        d = distance(positions[i], positions[j])
        for src, dst in ((i, j), (j, i)):
            if dst != 0:
                out[(src, dst)] = spec.link_params(base[(src, dst)], d)
    return out
