"""Rerun logging of radio links and of agents out (see the entity tree of :mod:`orchestrator.view.rerun_layout`).

- the map: the radio range as a circle (``Ellipses2D``) around every robot at every map frame,
  and the links in force coloured by the loss announced for them (:func:`frame_losses`, used by
  :func:`orchestrator.view.rerun_log.log_frames`);
- the communication graph: ``link_loss``, the announced loss of each edge, next to its
  ``GraphEdges`` at every change of the topology or of the impairments;
- the Radio tab: the distance of every pair ever linked (with the range and the range plus the
  hysteresis), the loss announced for each link (1 while it is down: it delivers nothing), whether
  the leader reaches every present follower (Assumption 6), and whether each agent that was ever
  out is in the swarm. Out/back and Assumption 6 events are also in the event log (warnings).

The data are those of the figures (:mod:`orchestrator.view.radio_data`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import rerun as rr

from orchestrator.view import radio_data
from orchestrator.view import rerun_layout as L
from orchestrator.view.radio_data import LinkSeries, Pair
from orchestrator.view.rerun_columns import log_scalars, piecewise, time_columns
from orchestrator.view.view_data import EventRow, NetworkChange, RunData, TopologyChange
from swarm.network.radio import RadioSpec
from swarm.wire import keys


def log_radio_styles(rec: rr.RecordingStream, agents: Sequence[int], spec: RadioSpec | None) -> None:
    """Static styles: the range circles, the range levels, the status series."""
    if spec is not None:
        rec.log(L.MAP_RANGE, rr.Ellipses2D.from_fields(line_radii=[-1.0], draw_order=1.0), static=True)
        rec.log(
            L.RADIO_RANGE,
            rr.SeriesLines(colors=[(20, 20, 20)], names=[f"range {spec.range:g} m"], widths=[1.5]),
            static=True,
        )
        rec.log(
            L.RADIO_RANGE_OFF,
            rr.SeriesLines(colors=[(110, 110, 110)], names=[f"range + hysteresis {spec.range_off:g} m"]),
            static=True,
        )
    rec.log(
        L.SPANNING_TREE,
        rr.SeriesLines(colors=[L.GAP_COLOR], names=["spanning tree"], widths=[2.0], interpolation_mode="StepAfter"),
        static=True,
    )
    for i in agents:
        rec.log(
            L.present(i),
            rr.SeriesLines(
                colors=[L.color(i)], names=[f"{L.agent_name(i)} in the swarm"], interpolation_mode="StepAfter"
            ),
            static=True,
        )


def log_range(
    rec: rr.RecordingStream, times: list[rr.TimeColumn], xy: np.ndarray, agents: Sequence[int], radio_range: float
) -> None:
    """A circle of radius ``radio_range`` around every robot of every frame (``xy``: ``(F, N, 2)``)."""
    f, n = xy.shape[0], xy.shape[1]
    colors = [(*L.color(i), 110) for i in agents] * f
    half = np.full((f * n, 2), radio_range)
    cols = rr.Ellipses2D.columns(centers=xy.reshape(-1, 2), half_sizes=half, colors=colors).partition([n] * f)
    rr.send_columns(L.MAP_RANGE, indexes=times, columns=cols, recording=rec)


def frame_losses(series: LinkSeries, steps: np.ndarray) -> list[dict[Pair, float]]:
    """The announced loss of every link up, at each frame step."""
    return [{p: v for p in series.values if np.isfinite(v := radio_data.loss_at(series, p, int(k)))} for k in steps]


def link_color(loss: Mapping[Pair, float] | None, i: int, j: int, default: tuple[int, ...]) -> tuple[int, ...]:
    """The map colour of the link ``j -> i``: by its announced loss when known, else ``default``."""
    if loss is None:
        return default
    return L.loss_color(loss.get((min(i, j), max(i, j)), float("nan")))


def log_graph_loss(rec: rr.RecordingStream, h: float, topology: Sequence[TopologyChange], series: LinkSeries) -> int:
    """``link_loss`` on the graph entity, one value per edge of the ``GraphEdges`` in force (same order)."""
    if series.steps.size == 0:
        return 0
    edges = radio_data.edges_at(topology, series.steps)
    values = [
        radio_data.loss_at(series, (min(i, j), max(i, j)), int(k))
        for k, frame in zip(series.steps, edges, strict=True)
        for i, j, _w in frame
    ]
    lengths = [len(frame) for frame in edges]
    cols = rr.AnyValues.columns(link_loss=np.asarray(values, dtype=np.float64)).partition(lengths)
    rr.send_columns(L.GRAPH, indexes=time_columns(series.steps, h), columns=cols, recording=rec)
    return int(series.steps.size)


def log_link_series(rec: rr.RecordingStream, data: RunData, series: LinkSeries, steps: np.ndarray) -> int:
    """Distances at ``steps`` (the map frames), the range levels, and each link's loss (1 while down)."""
    radio, n, h = data.scenario.radio, data.trajectory.n_steps, data.trajectory.h
    assert radio is not None
    sent = 0
    for p, values in series.values.items():
        sent += log_scalars(rec, L.radio("distance", p), steps, h, radio_data.distance(data, p)[steps])
        down_is_lost = np.where(np.isfinite(values), values, 1.0)
        piecewise(rec, L.radio("loss", p), h, list(zip(series.steps.tolist(), down_is_lost, strict=True)), n - 1)
    ends = np.array([0, max(n - 1, 0)])
    log_scalars(rec, L.RADIO_RANGE, ends, h, np.full(2, radio.range))
    if radio.hysteresis > 0:
        log_scalars(rec, L.RADIO_RANGE_OFF, ends, h, np.full(2, radio.range_off))
    return sent


def log_status(rec: rr.RecordingStream, data: RunData) -> None:
    """Assumption 6 (1: the leader reaches every present follower) and each agent's presence, as steps."""
    n, h = data.trajectory.n_steps, data.trajectory.h
    gaps = radio_data.spanning_tree_gaps(data.events, n)
    points = [(0, 1.0)]
    for g in gaps:
        points += [(g.start, 0.0), (g.stop, 1.0)] if g.stop < n else [(g.start, 0.0)]
    piecewise(rec, L.SPANNING_TREE, h, sorted(dict(points).items()), n - 1)
    for agent, ivs in radio_data.out_intervals(data.events, n).items():
        changes = [(0, 1.0)]
        for iv in ivs:
            changes += [(iv.start, 0.0)] + ([(iv.stop, 1.0)] if iv.stop < n else [])
        piecewise(rec, L.present(agent), h, sorted(dict(changes).items()), n - 1)


def current_losses(network: Sequence[NetworkChange], edges: Sequence[radio_data.Edge]) -> dict[Pair, float]:
    """The live view's link colours: the loss of each link in ``edges`` in the latest network update."""
    if not network:
        return {}
    latest = {(x.src, x.dst): x.loss for x in network[-1].links}
    return {p: latest.get(p, float("nan")) for p in radio_data.pairs_of(edges)}


def status_point(event: EventRow) -> list[tuple[str, float]]:
    """What one orchestrator event changes in the status series (the live view logs it as it comes)."""
    if event.sender != keys.ORCHESTRATOR_ID:
        return []
    if event.kind == "assumption-6":
        return [(L.SPANNING_TREE, 0.0 if radio_data.tree_lost(event) else 1.0)]
    if event.kind in ("out", "back"):
        return [(L.present(a), 0.0 if event.kind == "out" else 1.0) for a in event.agents]
    return []


def log_radio(rec: rr.RecordingStream, data: RunData, frames: np.ndarray, series: LinkSeries | None) -> int:
    """Everything of this module but the map (which :func:`orchestrator.view.rerun_log.log_frames`
    draws); returns the number of scalars sent."""
    if not radio_data.shows_radio(data):
        return 0
    out_agents = sorted(radio_data.out_intervals(data.events, data.trajectory.n_steps))
    log_radio_styles(rec, out_agents, data.scenario.radio)
    sent = 0
    if series is not None:
        sent += log_link_series(rec, data, series, frames)
        log_graph_loss(rec, data.trajectory.h, data.topology, series)
    log_status(rec, data)
    return sent
