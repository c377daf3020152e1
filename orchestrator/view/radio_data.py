"""What the figures and the Rerun view show of radio links and of agents out of the swarm.

Pure functions of a run's records (:class:`orchestrator.view.view_data.RunData`), shared by
:mod:`orchestrator.view.radio_figures` and :mod:`orchestrator.view.rerun_radio`:

- the **intervals without a spanning tree** rooted at the leader (Assumption 6), from the
  orchestrator's ``assumption-6`` events (the conductor emits one when it is lost, "no spanning
  tree ... from step S", and one when it is regained);
- the **intervals each agent was out** (crash, freeze, isolate, or not yet joined), from the
  orchestrator's ``out`` / ``back`` events (``agents = [N]``, ``step = S``);
- the **radio links** in force (the recorded ``ctl/topology`` edges, one undirected pair ``(i, j)``,
  ``i < j``, per radio link) and their **quality**: the packet loss the orchestrator announced
  for them in ``ctl/network`` (the loss of ``i -> j``: ``j`` is never the leader, which only
  sends), ``NaN`` while the link is down, and the distance between the two robots.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from orchestrator.view.view_data import EventRow, NetworkChange, RunData, TopologyChange
from swarm.wire import keys

Pair = tuple[int, int]  # (low id, high id): one undirected radio link
Edge = tuple[int, int, float]  # (i, j, a_ij): i receives from j
LOST_PREFIX = "no spanning tree"  # an assumption-6 event that reports the tree lost (conductor's text)


@dataclass(frozen=True)
class Interval:
    """Steps ``[start, stop)``; ``agents``: whom it concerns (the agent out, or the unreachable)."""

    start: int
    stop: int
    label: str
    agents: tuple[int, ...] = ()

    def seconds(self, h: float) -> tuple[float, float]:
        return (self.start * h, self.stop * h)


def _orchestrator(events: Sequence[EventRow], kinds: tuple[str, ...]) -> list[EventRow]:
    return sorted((e for e in events if e.sender == keys.ORCHESTRATOR_ID and e.kind in kinds), key=lambda e: e.step)


def tree_lost(event: EventRow) -> bool:
    """Whether an ``assumption-6`` event reports the spanning tree lost (it names the followers cut
    off; recordings made before it did are told by the text)."""
    return bool(event.agents) or event.text.startswith(LOST_PREFIX)


def spanning_tree_gaps(events: Sequence[EventRow], n_steps: int) -> list[Interval]:
    """Where the leader reached not every present follower (from the ``assumption-6`` events)."""
    out, lost_at = [], None
    for e in _orchestrator(events, ("assumption-6",)):
        lost = tree_lost(e)
        if lost and lost_at is None:
            lost_at = e.step
        elif not lost and lost_at is not None:
            out.append(Interval(lost_at, e.step, "no spanning tree"))
            lost_at = None
    if lost_at is not None:
        out.append(Interval(lost_at, n_steps, "no spanning tree"))
    return [g for g in out if g.stop > g.start]


def out_intervals(events: Sequence[EventRow], n_steps: int) -> dict[int, list[Interval]]:
    """Per agent, when it was out of the swarm (from the ``out`` / ``back`` events)."""
    since: dict[int, int] = {}
    out: dict[int, list[Interval]] = {}
    for e in _orchestrator(events, ("out", "back")):
        for agent in e.agents:
            if e.kind == "out":
                since.setdefault(agent, e.step)
            else:  # a "back" with no "out" before: a late joiner, out from the start
                out.setdefault(agent, []).append(Interval(since.pop(agent, 0), e.step, f"agent {agent} out", (agent,)))
    for agent, start in since.items():
        out.setdefault(agent, []).append(Interval(start, n_steps, f"agent {agent} out", (agent,)))
    return {a: [i for i in ivs if i.stop > i.start] for a, ivs in sorted(out.items())}


def present(intervals: dict[int, list[Interval]], agents: Sequence[int], n_steps: int) -> dict[int, np.ndarray]:
    """Per agent, 1 at every step it was in the swarm, 0 while it was out."""
    out = {}
    for a in agents:
        flag = np.ones(n_steps)
        for iv in intervals.get(a, []):
            flag[iv.start : iv.stop] = 0.0
        out[a] = flag
    return out


def edges_at(topology: Sequence[TopologyChange], steps: np.ndarray) -> list[tuple[Edge, ...]]:
    """The edges in force at each step."""
    starts = [t.step for t in topology]
    out = []
    for k in steps:
        n = bisect.bisect_right(starts, int(k)) - 1
        out.append(topology[n].edges if n >= 0 else ())
    return out


def pairs_of(edges: Sequence[Edge]) -> set[Pair]:
    """The undirected links of a graph's edges."""
    return {(min(i, j), max(i, j)) for i, j, _w in edges}


def pairs_ever_up(topology: Sequence[TopologyChange]) -> list[Pair]:
    return sorted(set().union(*(pairs_of(t.edges) for t in topology))) if topology else []


def announced(network: Sequence[NetworkChange]) -> tuple[list[int], list[dict[tuple[int, int], float]]]:
    """The steps of the impairment changes and, from each on, the loss of every directed link."""
    steps: list[int] = []
    losses: list[dict[tuple[int, int], float]] = []
    current: dict[tuple[int, int], float] = {}
    for change in sorted(network, key=lambda c: c.step):
        current = {**current, **{(x.src, x.dst): x.loss for x in change.links}}
        steps.append(change.step)
        losses.append(current)
    return steps, losses


@dataclass
class LinkSeries:
    """A piecewise-constant quantity of each pair: value ``values[pair][n]`` from ``steps[n]`` on."""

    steps: np.ndarray
    values: dict[Pair, np.ndarray]


def link_loss(topology: Sequence[TopologyChange], network: Sequence[NetworkChange]) -> LinkSeries:
    """The announced packet loss of every link that was ever up (the loss of low -> high), at
    every change of the topology or of the impairments; ``NaN`` while the link is down."""
    steps = np.array(sorted({t.step for t in topology} | {c.step for c in network}), dtype=np.int64)
    pairs = pairs_ever_up(topology)
    up = [pairs_of(e) for e in edges_at(topology, steps)]
    change_steps, losses = announced(network)
    values = {p: np.full(steps.size, np.nan) for p in pairs}
    for n, k in enumerate(steps):
        at = bisect.bisect_right(change_steps, int(k)) - 1
        for p in up[n]:
            values[p][n] = losses[at].get(p, 0.0) if at >= 0 else 0.0
    return LinkSeries(steps, values)


def loss_at(series: LinkSeries, pair: Pair, step: int) -> float:
    """The value of ``pair`` in force at ``step``."""
    n = int(np.searchsorted(series.steps, step, side="right")) - 1
    return float(series.values[pair][n]) if n >= 0 and pair in series.values else float("nan")


def distance(data: RunData, pair: Pair) -> np.ndarray:
    """The distance between the two robots of ``pair`` at every step (m; positions: the first two
    consensus coordinates, as the radio sees them, :func:`swarm.network.radio.position`)."""
    a, b = (data.trajectory.z[i][:, :2] for i in pair)
    return np.hypot(*(a - b).T)


def shows_radio(data: RunData) -> bool:
    """Whether a run has something of this module to show: radio links, or agents out."""
    return data.scenario.radio is not None or bool(out_intervals(data.events, data.trajectory.n_steps))
