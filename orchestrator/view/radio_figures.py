"""The figures of a run with radio links or agents out (``fig11_radio_plan.png``, ``fig12_radio_links.png``;
without radio links ``fig11_agents_out_plan.png``, ``fig12_agents_out.png``).

As :mod:`orchestrator.view.figures`, each is data first (tests check it), then drawn with Agg:

- :func:`plan` -> :class:`RadioPlan`: the paths of the robots and, at a few instants (one panel
  each), where they were, the radio range drawn as a circle around each robot (and the range
  plus the hysteresis, beyond which a link that is up breaks, dashed), and the links in force then
  coloured by the packet loss announced for them; agents out at that instant are grey crosses at the
  last position they reported. Axes in metres, one legend for the marks. A run without radio links
  but with agents out gets the same plan of the graph's links, named ``fig11_agents_out_plan``.
- :func:`link_quality` -> :class:`~orchestrator.view.figures.FigureData`: over time, the
  distance of every radio pair that was ever linked (with the range and the range plus hysteresis
  as levels) and the packet loss announced for each link while it was up (:mod:`orchestrator.view.
  radio_data`); shaded: the intervals without a spanning tree rooted at the leader (red) and
  those an agent was out (grey, one shade per agent).

:func:`write_radio_figures` writes them for a run with radio links; for a run without radio links
but with agents out, the link figure shows the out intervals over the followers' position errors.
``up`` (into ``OUT/figures``, unless ``--no-figures``) and ``report RUN.mcap`` call
:func:`write_for_recording`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from orchestrator.record import recording
from orchestrator.view import figures, radio_data, view_data
from orchestrator.view.figures import DPI, FigureData, Panel, Series, Span
from orchestrator.view.radio_data import Pair
from orchestrator.view.view_data import RunData
from swarm.analysis.trajectory import Trajectory
from swarm.scenario.model import Scenario

GAP_COLOR = "tab:red"
OUT_COLORS = ("0.35", "tab:brown", "tab:purple", "tab:olive")
LOSS_CMAP = "RdYlGn_r"  # green: no loss, red: every packet lost


@dataclass
class RadioSnapshot:
    """The robots at step ``k``: positions, links in force with their announced loss, who is out."""

    t: float
    k: int
    points: dict[int, tuple[float, float]]
    links: dict[Pair, float]  # pair -> announced loss (NaN: not announced)
    out: tuple[int, ...] = ()
    spanning_tree: bool = True


@dataclass
class RadioPlan:
    name: str
    title: str
    paths: dict[int, Series]  # Series.t holds px, Series.y holds py
    snapshots: list[RadioSnapshot]
    range: float | None  # None: no radio links (agents out only)
    range_off: float | None = None  # range + hysteresis (None: no hysteresis)

    def has_data(self) -> bool:
        return bool(self.snapshots) and any(np.isfinite(s.y).any() for s in self.paths.values())


def spans(data: RunData) -> list[Span]:
    """The shaded intervals: without a spanning tree, and each agent's time out (seconds)."""
    n, h = data.trajectory.n_steps, data.trajectory.h
    out = [
        Span(*g.seconds(h), "no spanning tree (Assumption 6)", GAP_COLOR)
        for g in radio_data.spanning_tree_gaps(data.events, n)
    ]
    for m, (_agent, ivs) in enumerate(radio_data.out_intervals(data.events, n).items()):
        out += [Span(*iv.seconds(h), iv.label, OUT_COLORS[m % len(OUT_COLORS)]) for iv in ivs]
    return out


def _pair_label(pair: Pair) -> str:
    return f"{pair[0]}-{pair[1]}"


def link_quality(data: RunData) -> FigureData:
    """Distance and announced loss of every radio pair ever linked, shaded as :func:`spans`."""
    traj, radio = data.trajectory, data.scenario.radio
    shaded = spans(data)
    if radio is None:  # agents out without radio links: the out intervals over the position errors
        fig = figures.position_errors(traj)
        return FigureData(
            "fig12_agents_out", "Position errors and the intervals agents were out", fig.panels[:1], spans=shaded
        )
    loss = radio_data.link_loss(data.topology, data.network)
    pairs = sorted(loss.values)
    dist = [figures.series(_pair_label(p), traj.t, radio_data.distance(data, p)) for p in pairs]
    levels: tuple[tuple[float, str], ...] = ((radio.range, f"range {radio.range:g} m"),)
    if radio.hysteresis > 0:
        levels += ((radio.range_off, f"range + hysteresis {radio.range_off:g} m"),)
    end = traj.n_steps - 1
    lines = []
    for p in pairs:
        steps, values = loss.steps, loss.values[p]
        if steps.size and steps[-1] < end:  # hold the last value to the end of the run
            steps, values = np.append(steps, end), np.append(values, values[-1])
        lines.append(Series(_pair_label(p), steps * traj.h, values, steps, step=True))
    panels = [
        Panel("distance between the robots (m)", dist, levels=levels),
        Panel("announced packet loss (link up)", lines),
    ]
    return FigureData("fig12_radio_links", "Radio links: distance and link quality", panels, spans=shaded)


def plan(data: RunData, instants: int = 4) -> RadioPlan:
    """The plan view at ``instants`` evenly spaced steps (see the module docstring)."""
    traj, radio = data.trajectory, data.scenario.radio
    base = figures.paths(traj, instants)
    loss = radio_data.link_loss(data.topology, data.network)
    n = traj.n_steps
    out = radio_data.out_intervals(data.events, n)
    gaps = radio_data.spanning_tree_gaps(data.events, n)
    shots = []
    for shot in base.snapshots:
        (edges,) = radio_data.edges_at(data.topology, np.array([shot.k]))
        links = {p: radio_data.loss_at(loss, p, shot.k) for p in sorted(radio_data.pairs_of(edges))}
        gone = tuple(a for a, ivs in out.items() if any(iv.start <= shot.k < iv.stop for iv in ivs))
        tree = not any(g.start <= shot.k < g.stop for g in gaps)
        points = {**shot.points, **{a: last_position(traj, a, shot.k) for a in gone}}  # a lost robot has no state
        shots.append(RadioSnapshot(shot.t, shot.k, points, links, gone, tree))
    if radio is None:  # agents out without radio links: the graph's links, not a radio plan
        return RadioPlan("fig11_agents_out_plan", "Links in force and agents out", base.paths, shots, None)
    return RadioPlan(
        "fig11_radio_plan",
        "Radio range and links in force",
        base.paths,
        shots,
        radio.range,
        None if radio.hysteresis <= 0 else radio.range_off,
    )


def last_position(traj: Trajectory, agent: int, k: int) -> tuple[float, float]:
    """Where ``agent`` was last seen at or before step ``k`` (NaN if never): an agent out has no state."""
    pos = traj.pose(agent)[: k + 1, :2]
    seen = np.flatnonzero(np.isfinite(pos).all(axis=1))
    return (float(pos[seen[-1], 0]), float(pos[seen[-1], 1])) if seen.size else (math.nan, math.nan)


def radio_figure_data(data: RunData) -> list[RadioPlan | FigureData]:
    """What :func:`write_radio_figures` draws (nothing for a run without radio links or agents out)."""
    if not radio_data.shows_radio(data):
        return []
    return [plan(data), link_quality(data)]


# ---------------------------------------------------------------------- drawing


def _draw_snapshot(ax: Any, data: RadioPlan, shot: RadioSnapshot, norm: Normalize) -> None:
    cmap = colormaps[LOSS_CMAP]
    for i, s in data.paths.items():
        ax.plot(s.t, s.y, color=f"C{i % 10}", linewidth=0.6, alpha=0.35)
    for (i, j), p in shot.links.items():
        (xi, yi), (xj, yj) = shot.points[i], shot.points[j]
        color = "0.5" if np.isnan(p) else cmap(norm(p))
        ax.plot([xi, xj], [yi, yj], color=color, linewidth=1.6, zorder=3)
    for i, (x, y) in shot.points.items():
        if i in shot.out:
            ax.plot(x, y, marker="x", color="0.5", markersize=7, linestyle="none", zorder=4)
            continue
        ax.plot(
            x,
            y,
            marker="*" if i == 0 else "o",
            color=f"C{i % 10}",
            markersize=9 if i == 0 else 5,
            linestyle="none",
            zorder=4,
        )
        if data.range is not None:
            ax.add_patch(Circle((x, y), data.range, fill=False, color=f"C{i % 10}", linewidth=0.7, alpha=0.6))
        if data.range_off is not None:
            ax.add_patch(
                Circle(
                    (x, y), data.range_off, fill=False, color=f"C{i % 10}", linewidth=0.5, alpha=0.35, linestyle="--"
                )
            )
    tree = "" if shot.spanning_tree else ", NO spanning tree"
    out = f", out: {', '.join(map(str, shot.out))}" if shot.out else ""
    ax.set_title(
        f"t = {shot.t:.3g} s: {len(shot.links)} links{tree}{out}",
        fontsize="small",
        color="k" if shot.spanning_tree else GAP_COLOR,
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, linewidth=0.3)
    ax.tick_params(labelsize="x-small")
    ax.set_xlabel("X (m)", fontsize="small")
    ax.set_ylabel("Y (m)", fontsize="small")


def _legend_handles(data: RadioPlan) -> list[Any]:
    """What the marks of the plan mean (one legend for all panels)."""
    from matplotlib.lines import Line2D

    def mark(marker: str, label: str, color: str = "0.2", size: float = 6) -> Any:
        return Line2D([], [], marker=marker, color=color, markersize=size, linestyle="none", label=label)

    handles = [mark("*", "leader", "C0", 9), mark("o", "follower (colour: its path)", "C1")]
    if any(shot.out for shot in data.snapshots):
        handles.append(mark("x", "agent out (last position)", "0.5", 7))
    link = "radio link in force" if data.range is not None else "graph link in force"
    handles.append(Line2D([], [], color="tab:green", linewidth=1.6, label=f"{link} (colour: announced loss)"))
    if data.range is not None:
        handles.append(Line2D([], [], color="0.3", linewidth=0.7, label=f"radio range {data.range:g} m"))
    if data.range_off is not None:
        handles.append(
            Line2D([], [], color="0.3", linewidth=0.5, linestyle="--", label=f"range + hysteresis {data.range_off:g} m")
        )
    handles.append(Line2D([], [], color="0.5", linewidth=0.6, alpha=0.5, label="paths over the whole run"))
    return handles


def render_plan(data: RadioPlan, path: Path, dpi: int = DPI) -> Path:
    cols = min(2, len(data.snapshots))
    rows = -(-len(data.snapshots) // cols)
    height = 4.8 * rows + 1.2
    fig = Figure(figsize=(5.2 * cols + 0.8, height))
    # fixed margins in inches: the title above, the legend below
    fig.subplots_adjust(left=0.08, right=0.88, bottom=1.0 / height, top=1 - 0.8 / height, hspace=0.3, wspace=0.22)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    norm = Normalize(0.0, 1.0)
    for ax, shot in zip(axes, data.snapshots, strict=False):
        _draw_snapshot(ax, data, shot, norm)
    for ax in axes[len(data.snapshots) :]:
        ax.set_visible(False)
    bar = fig.colorbar(_scalar_mappable(norm), ax=list(axes), fraction=0.03, pad=0.02)
    bar.set_label("announced packet loss of the link")
    fig.legend(handles=_legend_handles(data), loc="lower center", ncol=4, fontsize="small", frameon=False)
    fig.suptitle(data.title, fontsize="medium")
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi)
    return path


def _scalar_mappable(norm: Normalize) -> Any:
    from matplotlib.cm import ScalarMappable

    return ScalarMappable(norm=norm, cmap=colormaps[LOSS_CMAP])


def write_radio_figures(data: RunData, out_dir: str | Path, prefix: str = "", dpi: int = DPI) -> list[Path]:
    """Write the figures of :func:`radio_figure_data` that have data; return the PNG paths."""
    out = Path(out_dir)
    written = []
    for item in radio_figure_data(data):
        if not item.has_data():
            continue
        out.mkdir(parents=True, exist_ok=True)
        target = out / f"{prefix}{item.name}.png"
        written.append(
            render_plan(item, target, dpi) if isinstance(item, RadioPlan) else figures.render(item, target, dpi)
        )
    return written


def write_for_recording(
    path: str | Path, scenario: Scenario, trajectory: Trajectory, out_dir: str | Path, dpi: int = DPI
) -> list[Path]:
    """The radio figures of a recording (``trajectory``: the one rebuilt from it); none, and
    nothing read but the events, for a run without radio links or agents out."""
    if scenario.radio is None and not any(e.kind in ("out", "back") for e in recording.events(path)):
        return []
    return write_radio_figures(view_data.from_recording(path, scenario, trajectory), out_dir, dpi=dpi)
