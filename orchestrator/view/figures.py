"""PNG figures of a run in the style of the paper's section 6 (Figs. 2-10).

Every figure is made in two steps, so tests can check what is plotted without looking at pixels:

1. a *data* function (``position_errors``, ``velocity_errors``, ``yaw_errors``, ``paths``,
   ``sliding_variables``, ``topology``, ``comparison``) turns a :class:`~swarm.analysis.trajectory.Trajectory`
   into a :class:`FigureData` / :class:`PlaneData`: the exact samples, labels and band lines;
2. :func:`render` draws that data with matplotlib's Agg canvas (no display, no pyplot state) and
   writes the PNG.

Long runs are decimated for plotting only: each time series keeps, per bucket of samples, the
minimum and the maximum (so oscillation envelopes and peaks survive) and the indices kept are
stored in :attr:`Series.index`; a switching signal keeps exactly its change points. Metrics never
use these decimated samples.

Files written by :func:`write_figures` (with an optional prefix): ``fig2_topology.png``,
``fig3_position_errors.png``, ``fig4_velocity_errors.png``, ``fig5_yaw_errors.png``,
``fig6_paths.png``, ``fig7_sliding.png``; by :func:`write_comparison`:
``fig{7+i}_compare_agent{i}.png`` per common follower ``i`` (Figs. 8-10 for ``i = 1, 2, 3``).
Figures with nothing defined to plot (e.g. speed and heading of single integrators) are skipped.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from swarm.analysis.metrics import PAPER_BAND, reversed_followers
from swarm.analysis.trajectory import Trajectory, unwrap_angle

MAX_POINTS = 4000  # per plotted series after decimation
DPI = 110
# One dash pattern per follower (with its colour), so followers whose errors coincide (a symmetric
# formation) stay visible on top of each other: solid, dashed, dash-dot, dotted, long dash, ...
FOLLOWER_STYLES: tuple[str | tuple[float, tuple[float, ...]], ...] = (
    "-",
    (0, (5.0, 2.5)),
    (0, (6.0, 2.0, 1.5, 2.0)),
    (0, (1.5, 1.5)),
    (0, (10.0, 3.0)),
    (0, (3.0, 1.5, 1.5, 1.5, 1.5, 1.5)),
)
REVERSED_NOTE = "reversed"  # appended to the legend label of a follower driving backwards


@dataclass
class Series:
    """One plotted line: ``y[j]`` at ``t[j]``; ``index`` are the trajectory steps kept."""

    label: str
    t: np.ndarray
    y: np.ndarray
    index: np.ndarray
    step: bool = False  # drawn as a staircase (switching signals)
    style: str | tuple[float, tuple[float, ...]] = "-"  # a matplotlib line style


@dataclass
class Panel:
    """One axes of a time-series figure."""

    ylabel: str
    series: list[Series]
    bands: tuple[float, ...] = ()  # horizontal lines at +-band
    levels: tuple[tuple[float, str], ...] = ()  # labelled horizontal lines (y, label)
    title: str = ""
    zoom: tuple[float, float, float] | None = None  # inset: t_from, t_to, +-half height


@dataclass(frozen=True)
class Span:
    """A shaded time interval ``[t0, t1)`` across every panel (e.g. no spanning tree, an agent out)."""

    t0: float
    t1: float
    label: str
    color: str = "0.5"


@dataclass
class FigureData:
    """A time-series figure: panels stacked vertically sharing the time axis."""

    name: str
    title: str
    panels: list[Panel]
    xlabel: str = "t (s)"
    spans: list[Span] = field(default_factory=list)

    def has_data(self) -> bool:
        """True if some series has a finite sample."""
        return any(np.isfinite(s.y).any() for p in self.panels for s in p.series)


@dataclass
class Snapshot:
    """Positions of all agents at one instant (the formation shape)."""

    t: float
    k: int
    points: dict[int, tuple[float, float]]


@dataclass
class PlaneData:
    """Paths of the agents in the plane (Fig. 6)."""

    name: str
    title: str
    paths: dict[int, Series]  # Series.t holds px, Series.y holds py
    starts: dict[int, tuple[float, float]]
    ends: dict[int, tuple[float, float]]
    snapshots: list[Snapshot] = field(default_factory=list)
    headings: dict[int, float] = field(default_factory=dict)  # heading phi at the end (WMRs), drawn as an arrow

    def has_data(self) -> bool:
        """True if some path has a finite point."""
        return any(np.isfinite(s.y).any() for s in self.paths.values())


# ---------------------------------------------------------------------- decimation


def envelope_indices(y: np.ndarray, max_points: int = MAX_POINTS) -> np.ndarray:
    """Sorted sample indices keeping each bucket's min and max, plus the first and last sample."""
    n = len(y)
    if n <= max_points:
        return np.arange(n)
    buckets = max(1, max_points // 2)
    size = math.ceil(n / buckets)
    pad = buckets * size - n
    filled = np.where(np.isfinite(y), y, 0.0)
    lo = np.concatenate([filled, np.full(pad, np.inf)]).reshape(buckets, size)
    hi = np.concatenate([filled, np.full(pad, -np.inf)]).reshape(buckets, size)
    base = np.arange(buckets) * size
    idx = np.concatenate([base + lo.argmin(axis=1), base + hi.argmax(axis=1), [0, n - 1]])
    return np.unique(idx[idx < n])


def change_indices(values: np.ndarray) -> np.ndarray:
    """Indices where a piecewise-constant signal changes value, plus the first and last sample."""
    n = len(values)
    if n == 0:
        return np.arange(0)
    changes = np.flatnonzero(values[1:] != values[:-1]) + 1
    return np.unique(np.concatenate([[0], changes, [n - 1]]))


def stride_indices(n: int, max_points: int = MAX_POINTS) -> np.ndarray:
    """Evenly spaced indices (always including the last one)."""
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.concatenate([np.arange(0, n, math.ceil(n / max_points)), [n - 1]]))


def series(
    label: str,
    t: np.ndarray,
    y: np.ndarray,
    max_points: int = MAX_POINTS,
    style: str | tuple[float, tuple[float, ...]] = "-",
) -> Series:
    """A :class:`Series` of ``y(t)`` decimated with :func:`envelope_indices`."""
    idx = envelope_indices(y, max_points)
    return Series(label=label, t=t[idx], y=y[idx], index=idx, style=style)


# ---------------------------------------------------------------------- what is plotted


def agent_label(i: int, reversed_: bool = False) -> str:
    """Legend label of an agent (``i = 5 (reversed)`` for a follower driving backwards)."""
    label = "leader" if i == 0 else f"i = {i}"
    return f"{label} ({REVERSED_NOTE})" if reversed_ else label


def settled_branch(angle: np.ndarray) -> np.ndarray:
    """A wrapped angle error unwrapped (continuous in time) and shifted by whole turns so that its last
    finite value is in ``[-pi, pi]``: a robot that turned a full circle ends near 0, one driving
    backwards is a line near ``+-pi`` (not a block of wrap-arounds between the two)."""
    y = unwrap_angle(angle)
    finite = y[np.isfinite(y)]
    if finite.size:
        y = y - 2.0 * math.pi * round(float(finite[-1]) / (2.0 * math.pi))
    return y


def follower_style(i: int) -> str | tuple[float, tuple[float, ...]]:
    """The line style of follower ``i`` (:data:`FOLLOWER_STYLES`; the leader is solid)."""
    return "-" if i == 0 else FOLLOWER_STYLES[(i - 1) % len(FOLLOWER_STYLES)]


def _error_panels(
    traj: Trajectory,
    columns: Sequence[tuple[int, str]],
    bands: tuple[float, ...],
    unwrap: bool = False,
) -> list[Panel]:
    panels = []
    errs = {i: traj.errors(i) for i in traj.followers}
    backwards = set(reversed_followers(traj))
    for col, ylabel in columns:
        lines = [
            series(
                agent_label(i, i in backwards),
                traj.t,
                settled_branch(errs[i][:, col]) if unwrap else errs[i][:, col],
                style=follower_style(i),
            )
            for i in traj.followers
        ]
        panels.append(Panel(ylabel=ylabel, series=lines, bands=bands))
    return panels


def steady_zoom(traj: Trajectory, band: float) -> tuple[float, float, float] | None:
    """Inset showing the steady state: the last 70 % of the run, +-3 bands high."""
    if traj.n_steps < 2:
        return None
    return (0.3 * traj.duration, traj.duration, 3.0 * band)


def position_errors(traj: Trajectory, band: float = PAPER_BAND) -> FigureData:
    """Fig. 3: ``ex`` and ``ey`` of every follower, with ``+-band`` lines and a steady-state inset."""
    cols = ((0, "X position error ex (m)"), (1, "Y position error ey (m)"))
    panels = _error_panels(traj, cols, (band,))
    for p in panels:
        p.zoom = steady_zoom(traj, band)
    return FigureData("fig3_position_errors", "Position errors of the followers", panels)


def velocity_errors(traj: Trajectory) -> FigureData:
    """Fig. 4: speed error ``ev = v_i - v_0`` of every follower."""
    panels = _error_panels(traj, ((2, "velocity error ev (m/s)"),), ())
    return FigureData("fig4_velocity_errors", "Velocity errors of the followers", panels)


def yaw_errors(traj: Trajectory) -> FigureData:
    """Fig. 5: heading error ``ephi`` of every follower, unwrapped on the branch of its last value
    (:func:`settled_branch`: a robot driving backwards is a line at ``+-pi``, not a block of
    wrap-arounds), with levels at ``+-pi`` when a follower is reversed."""
    panels = _error_panels(traj, ((3, "yaw error ephi, unwrapped (rad)"),), (), unwrap=True)
    if reversed_followers(traj):
        panels[0].levels = ((math.pi, "±π: heading reversed (driving backwards)"), (-math.pi, ""))
    return FigureData("fig5_yaw_errors", "Yaw angle errors of the followers", panels)


def sliding_variables(traj: Trajectory) -> FigureData:
    """Fig. 7: each component ``S_i,j`` of the sliding variable, one panel per component."""
    panels = []
    for j in range(traj.m):
        lines = [series(agent_label(i), traj.t, traj.s[i][:, j]) for i in traj.followers]
        panels.append(Panel(ylabel=f"S_{j + 1}", series=lines))
    return FigureData("fig7_sliding", "Sliding variables of the followers", panels)


def topology(traj: Trajectory) -> FigureData:
    """Fig. 2: the index ``sigma(t)`` of the graph in force (kept exactly at its change points)."""
    idx = change_indices(traj.sigma)
    line = Series("sigma", traj.t[idx], traj.sigma[idx].astype(float), idx, step=True)
    return FigureData("fig2_topology", "Topology switching signal", [Panel(ylabel="sigma(t)", series=[line])])


def snapshot_steps(n_steps: int, count: int = 4) -> np.ndarray:
    """``count`` evenly spaced steps from the first to the last (fewer for tiny runs)."""
    if n_steps == 0:
        return np.arange(0)
    return np.unique(np.linspace(0, n_steps - 1, max(1, count)).round().astype(int))


def paths(traj: Trajectory, snapshots: int = 4) -> PlaneData:
    """Fig. 6: ``(px, py)`` of every agent, start/end points and the formation at a few instants."""
    poses = {i: traj.pose(i) for i in traj.agents}
    idx = stride_indices(traj.n_steps)
    backwards = set(reversed_followers(traj))
    lines = {
        i: Series(agent_label(i, i in backwards), p[idx, 0], p[idx, 1], idx, style=follower_style(i))
        for i, p in poses.items()
    }

    def point(i: int, k: int) -> tuple[float, float]:
        return (float(poses[i][k, 0]), float(poses[i][k, 1]))

    last = traj.n_steps - 1
    shots = [
        Snapshot(float(traj.t[k]), int(k), {i: point(i, k) for i in traj.agents})
        for k in snapshot_steps(traj.n_steps, snapshots)
    ]
    return PlaneData(
        name="fig6_paths",
        title="Paths of the agents",
        paths=lines,
        starts={i: point(i, 0) for i in traj.agents} if traj.n_steps else {},
        ends={i: point(i, last) for i in traj.agents} if traj.n_steps else {},
        snapshots=shots,
        headings={i: float(poses[i][last, 3]) for i in traj.agents if traj.plant_models[i] == "wmr"}
        if traj.n_steps
        else {},
    )


def comparison(
    traj_a: Trajectory, label_a: str, traj_b: Trajectory, label_b: str, i: int, band: float = PAPER_BAND
) -> FigureData:
    """Figs. 8-10: ``ex`` and ``ey`` of follower ``i`` under two runs."""
    ea, eb = traj_a.errors(i), traj_b.errors(i)
    panels = []
    for col, ylabel in ((0, "X position error ex (m)"), (1, "Y position error ey (m)")):
        lines = [series(label_a, traj_a.t, ea[:, col]), series(label_b, traj_b.t, eb[:, col], style="--")]
        zoom = steady_zoom(traj_a if traj_a.duration >= traj_b.duration else traj_b, band)
        panels.append(Panel(ylabel=ylabel, series=lines, bands=(band,), zoom=zoom))
    title = f"Agent i = {i}: {label_a} vs {label_b}"
    return FigureData(f"fig{7 + i}_compare_agent{i}", title, panels)


def figure_data(traj: Trajectory) -> list[FigureData | PlaneData]:
    """Everything :func:`write_figures` draws, in order."""
    return [
        topology(traj),
        position_errors(traj),
        velocity_errors(traj),
        yaw_errors(traj),
        paths(traj),
        sliding_variables(traj),
    ]


# ---------------------------------------------------------------------- drawing


def _color(i: int) -> str:
    return f"C{i % 10}"


def _draw_lines(ax: Any, panel: Panel) -> None:
    for j, s in enumerate(panel.series):
        kw = {"label": s.label, "linewidth": 1.1, "linestyle": s.style, "color": _color(j + 1), "alpha": 0.9}
        if s.step:
            ax.step(s.t, s.y, where="post", **kw)
        else:
            ax.plot(s.t, s.y, **kw)
    for b in panel.bands:
        for y in (b, -b):
            ax.axhline(y, color="0.4", linewidth=0.8, linestyle=":")
    n = -1
    for y, label in panel.levels:  # an unlabelled level continues the one before (e.g. -pi after +pi)
        n += 1 if label or n < 0 else 0
        ax.axhline(y, color="k", linewidth=0.9, linestyle=("--", ":", "-.")[n % 3], label=label or None)


def _draw_spans(ax: Any, spans: Sequence[Span], with_labels: bool) -> None:
    seen: set[str] = set()
    for sp in spans:
        label = sp.label if with_labels and sp.label not in seen else None
        seen.add(sp.label)
        ax.axvspan(sp.t0, sp.t1, color=sp.color, alpha=0.18, linewidth=0, label=label)


def _draw_zoom(ax: Any, panel: Panel) -> None:
    if panel.zoom is None:
        return
    t_from, t_to, half = panel.zoom
    inset = ax.inset_axes((0.3, 0.35, 0.45, 0.55))
    _draw_lines(inset, panel)
    inset.set_xlim(t_from, t_to)
    inset.set_ylim(-half, half)
    inset.tick_params(labelsize="x-small")
    inset.grid(True, linewidth=0.3)


def _draw_time_figure(fig: Figure, data: FigureData) -> None:
    axes = fig.subplots(len(data.panels), 1, sharex=True, squeeze=False)[:, 0]
    for n, (ax, panel) in enumerate(zip(axes, data.panels, strict=True)):
        _draw_spans(ax, data.spans, with_labels=n == 0)
        _draw_lines(ax, panel)
        _draw_zoom(ax, panel)
        ax.set_ylabel(panel.ylabel)
        ax.grid(True, linewidth=0.3)
        if n == 0 and len(panel.series) + len(panel.levels) + len(data.spans) > 1:
            entries = len(ax.get_legend_handles_labels()[1])
            ax.legend(loc="upper right", fontsize="small" if entries <= 8 else "x-small", ncol=1 + entries // 9)
    axes[-1].set_xlabel(data.xlabel)
    fig.suptitle(data.title)


def _draw_plane_figure(fig: Figure, data: PlaneData) -> None:
    ax = fig.subplots()
    for i, s in data.paths.items():  # the leader last, on top
        ax.plot(
            s.t,
            s.y,
            label=s.label,
            color=_color(i),
            linestyle=s.style,
            linewidth=1.8 if i == 0 else 1.2,
            alpha=0.9,
            zorder=3 if i == 0 else 2,
        )
    for i, (x, y) in data.starts.items():
        ax.plot(x, y, marker="o", color=_color(i), markersize=5, linestyle="none", zorder=4)
    for i, (x, y) in data.ends.items():
        ax.plot(x, y, marker="s" if i else "*", color=_color(i), markersize=6 if i else 9, linestyle="none", zorder=4)
    if data.headings:  # the heading at the end: against the path's direction for a robot driving backwards
        ids = [i for i in data.headings if all(map(math.isfinite, (*data.ends[i], data.headings[i])))]
        ends = np.array([data.ends[i] for i in ids]).reshape(-1, 2)
        phi = np.array([data.headings[i] for i in ids])
        ax.quiver(
            ends[:, 0],
            ends[:, 1],
            np.cos(phi),
            np.sin(phi),
            color=[_color(i) for i in ids],
            angles="xy",
            scale_units="inches",
            scale=2.5,
            width=0.004,
            zorder=5,
        )
    for shot in data.snapshots:
        pts = np.array([shot.points[i] for i in sorted(shot.points)])
        ring = np.vstack([pts, pts[:1]])
        ax.plot(ring[:, 0], ring[:, 1], color="0.55", linewidth=0.7, linestyle="--")
        ax.annotate(f"t={shot.t:.3g}s", pts[0], fontsize="x-small", color="0.3")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, linewidth=0.3)
    ax.legend(loc="best", fontsize="small")
    ax.set_title(
        data.title + " (o start, square/star end, arrow: heading at the end, grey dashed: formation)", fontsize="small"
    )


def render(data: FigureData | PlaneData, path: str | Path, dpi: int = DPI) -> Path:
    """Draw ``data`` to a PNG at ``path`` with the Agg canvas; return the path."""
    path = Path(path)
    if isinstance(data, PlaneData):
        fig = Figure(figsize=(6.4, 6.0))
        fig.subplots_adjust(left=0.11, right=0.97, bottom=0.09, top=0.93)
        _draw_plane_figure(fig, data)
    else:
        height = 1.2 + 2.6 * len(data.panels)
        fig = Figure(figsize=(7.0, height))
        # fixed margins (in inches) instead of tight_layout, which costs a second full draw
        fig.subplots_adjust(left=0.12, right=0.97, bottom=0.55 / height, top=1 - 0.55 / height, hspace=0.12)
        _draw_time_figure(fig, data)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi)
    return path


def _write_all(items: Sequence[FigureData | PlaneData], out_dir: str | Path, prefix: str, dpi: int) -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [render(d, out / f"{prefix}{d.name}.png", dpi=dpi) for d in items if d.has_data()]


def write_figures(traj: Trajectory, out_dir: str | Path, prefix: str = "", dpi: int = DPI) -> list[Path]:
    """Write the run's figures (Figs. 2-7 style) to ``out_dir``; return the PNG paths written."""
    return _write_all(figure_data(traj), out_dir, prefix, dpi)


def comparison_data(traj_a: Trajectory, label_a: str, traj_b: Trajectory, label_b: str) -> list[FigureData]:
    """One :func:`comparison` per follower present in both runs."""
    common = [i for i in traj_a.followers if i in traj_b.followers]
    return [comparison(traj_a, label_a, traj_b, label_b, i) for i in common]


def write_comparison(
    traj_a: Trajectory,
    label_a: str,
    traj_b: Trajectory,
    label_b: str,
    out_dir: str | Path,
    prefix: str = "",
    dpi: int = DPI,
) -> list[Path]:
    """Write Figs. 8-10 style comparisons (one per common follower); return the PNG paths."""
    return _write_all(comparison_data(traj_a, label_a, traj_b, label_b), out_dir, prefix, dpi)
