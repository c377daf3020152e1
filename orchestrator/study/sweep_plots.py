"""What a sweep shows: the summary table and the PNG plots of metrics against delay (or radio range).

As for the run figures (:mod:`orchestrator.view.figures`), each plot is first *data*
(:func:`metric_plot` -> :class:`MetricPlot`: per curve the delays, the median over seeds and the
spread min..max), which tests check, then drawn with matplotlib's Agg canvas (:func:`render`).

The x-axis (:data:`AXES`) is the delay, or the radio range (``range_m``) of a sweep that swept
the range and not the delay: the delay study is about delay, and a range swept with it becomes
a curve parameter like the loss (its critical delays are found per range). When both were swept,
the plots against range are written too (one curve per delay). One curve per (controller, loss)
- and per jitter, range or delay (whichever is not the x-axis) when several were swept. Runs
whose metric is undefined (e.g. the settling time of a run that never settles, or a failed run)
are left out of the median; the ``consensus`` plot (fraction of seeds that reached it) shows how
many there were. Files: ``plots/<metric>_vs_delay.png`` (or ``_vs_range.png``) for each of
:data:`METRICS`, and ``plots/overview.png`` (against the first x-axis); the critical delays of a
``--critical`` sweep (and the theory's tau* when it applies) are drawn as vertical lines.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from orchestrator.study.sweep_store import as_bool, as_float
from swarm.analysis import metrics, verdict

MIN_DURATION = verdict.min_duration(metrics.DEFAULT_WINDOW, metrics.DEFAULT_HOLD)  # shorter runs are short_run

METRICS: dict[str, str] = {
    "consensus": "position consensus reached (fraction of seeds)",
    "decaying": "error envelope decays (fraction of seeds)",
    "settling_time": "settling time into the band (s)",
    "steady_state_error": "steady-state error max |e| (m)",
    "rms": "RMS position error, steady window (m)",
    "iae": "IAE of the position error (m s)",
    "max_abs_s": "max |S_i|, steady window",
    "chattering": "chattering: mean |u_k+1 - u_k| per step",
    "growth_rate": "error envelope growth rate (1/s)",
    "without_spanning_tree_s": "time without a spanning tree (s, Assumption 6)",
}
AXES: dict[str, tuple[str, str]] = {  # x-axis -> (CSV column, axis label)
    "delay": ("delay_ms", "delay on every link (ms)"),
    "range": ("range_m", "radio range (m)"),
}
RADIO_METRICS = frozenset({"without_spanning_tree_s"})  # plotted for sweeps of radio scenarios only
LOG_SCALE = frozenset({"steady_state_error", "rms", "iae", "max_abs_s", "chattering"})
OVERVIEW = ("consensus", "steady_state_error", "iae", "chattering")
OVERVIEW_DECAY = ("decaying", "steady_state_error", "growth_rate", "iae")
DPI = 110


@dataclass
class Curve:
    label: str
    x: np.ndarray  # delay (ms) or range (m): the plot's axis
    median: np.ndarray
    lo: np.ndarray  # min over seeds
    hi: np.ndarray  # max over seeds
    n: np.ndarray  # runs with a defined value at each x


@dataclass
class Marker:
    """A vertical line: the critical delay of curve ``curve`` (None: the theory's tau*)."""

    label: str
    delay_ms: float
    curve: int | None


@dataclass
class MetricPlot:
    metric: str
    ylabel: str
    curves: list[Curve]
    log: bool = False
    markers: list[Marker] = field(default_factory=list)
    axis: str = "delay"  # a key of AXES

    def has_data(self) -> bool:
        return any(np.isfinite(c.median).any() for c in self.curves)


def _value(row: Mapping[str, str], metric: str) -> float | None:
    if metric in ("consensus", "decaying"):
        b = as_bool(row.get(metric))
        return None if b is None else float(b)
    if row.get("status") != "ok":
        return None
    return as_float(row.get(metric))


CurveKey = tuple[str, str, str, str]  # controller, loss, jitter_ms, the other axis's value (range or delay)


def _other(axis: str) -> str:
    """The CSV column of the axis that is not ``axis``."""
    return AXES["range" if axis == "delay" else "delay"][0]


def swept(rows: Sequence[Mapping[str, str]], column: str) -> bool:
    return len({r.get(column, "") for r in rows}) > 1


def plot_axes(rows: Sequence[Mapping[str, str]]) -> list[str]:
    """The x-axes of a sweep's plots (see the module docstring): the delay first."""
    out = [a for a, (column, _) in AXES.items() if swept(rows, column)]
    return out or ["delay"]


def curve_groups(rows: Sequence[Mapping[str, str]], axis: str = "delay") -> dict[CurveKey, list[Mapping[str, str]]]:
    """Rows by (controller, loss, jitter_ms, the other axis), in first-seen order."""
    other = _other(axis)
    out: dict[CurveKey, list[Mapping[str, str]]] = {}
    for r in rows:
        out.setdefault((r["controller"], r["loss"], r["jitter_ms"], r.get(other, "")), []).append(r)
    return out


def curve_label(key: CurveKey, several_jitters: bool, several_others: bool = False, axis: str = "delay") -> str:
    controller, loss, jitter, other = key
    label = f"{controller}, loss {float(loss):g}"
    label += f", jitter {float(jitter):g} ms" if several_jitters else ""
    if several_others and other:
        label += f", range {float(other):g} m" if axis == "delay" else f", delay {float(other):g} ms"
    return label


def _same_range(group: Mapping[str, Any], range_m: str) -> bool:
    mine = group.get("range_m")
    return (mine is None) == (range_m == "") and (mine is None or abs(float(mine) - float(range_m)) < 1e-9)


def critical_markers(keys: Sequence[CurveKey], critical: Mapping[str, Any] | None) -> list[Marker]:
    """The critical delays of ``critical.json`` matching the curves ``keys`` (of plots against
    delay), and tau* if present."""
    if not critical:
        return []
    out = []
    several_ranges = len({k[3] for k in keys}) > 1
    for n, (ctrl, loss, jitter, range_m) in enumerate(keys):
        for g in critical.get("groups", []):
            same = (
                g["controller"] == ctrl
                and float(g["loss"]) == float(loss)
                and abs(float(g["jitter_ms"]) - float(jitter)) < 1e-9
                and _same_range(g, range_m)
            )
            if same and g.get("critical_ms") is not None:
                where = f", range {float(range_m):g} m" if several_ranges and range_m else ""
                out.append(Marker(f"critical {ctrl}, loss {float(loss):g}{where}", float(g["critical_ms"]), n))
    theory = critical.get("theory")
    if theory and critical.get("uniform_delay"):
        out.append(Marker(f"tau* = {theory['tau_star_ms']:.1f} ms (theory)", float(theory["tau_star_ms"]), None))
    return out


def metric_plot(
    rows: Sequence[Mapping[str, str]], metric: str, critical: Mapping[str, Any] | None = None, axis: str = "delay"
) -> MetricPlot:
    """Median and min..max over seeds of ``metric`` against ``axis`` (delay or range), one curve per group."""
    column = AXES[axis][0]
    rows = [r for r in rows if r.get(column, "") != ""]  # no range: a run without radio links
    groups = curve_groups(rows, axis)
    several_jitters, several_others = len({k[2] for k in groups}) > 1, len({k[3] for k in groups}) > 1
    curves = []
    for key, members in groups.items():
        by_x: dict[float, list[float]] = {}
        for r in members:
            v = _value(r, metric)
            by_x.setdefault(float(r[column]), [])
            if v is not None and np.isfinite(v):
                by_x[float(r[column])].append(v)
        d = np.array(sorted(by_x))
        vals = [by_x[x] for x in d]
        med = np.array([np.median(v) if v else np.nan for v in vals])
        lo = np.array([min(v) if v else np.nan for v in vals])
        hi = np.array([max(v) if v else np.nan for v in vals])
        label = curve_label(key, several_jitters, several_others, axis)
        curves.append(Curve(label, d, med, lo, hi, np.array([len(v) for v in vals])))
    markers = critical_markers(list(groups), critical) if axis == "delay" else []
    return MetricPlot(metric, METRICS.get(metric, metric), curves, log=metric in LOG_SCALE, markers=markers, axis=axis)


def _draw(ax: Axes, plot: MetricPlot) -> None:
    for n, c in enumerate(plot.curves):
        color = f"C{n % 10}"
        ax.plot(c.x, c.median, marker="o", markersize=3, linewidth=1.2, color=color, label=c.label)
        if np.any(c.hi > c.lo):
            ax.fill_between(c.x, c.lo, c.hi, color=color, alpha=0.18, linewidth=0)
    for m in plot.markers:
        color, style = ("k", "--") if m.curve is None else (f"C{m.curve % 10}", ":")
        ax.axvline(m.delay_ms, color=color, linestyle=style, linewidth=1.0, label=m.label)
    positive = all((c.lo[np.isfinite(c.lo)] > 0).all() for c in plot.curves)
    if plot.log and positive:
        ax.set_yscale("log")
    ax.set_xlabel(AXES[plot.axis][1])
    ax.set_ylabel(plot.ylabel)
    ax.grid(True, linewidth=0.3)


def render(plot: MetricPlot, path: Path, dpi: int = DPI) -> Path:
    fig = Figure(figsize=(7.0, 4.4))
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.12, top=0.9)
    ax = fig.subplots()
    _draw(ax, plot)
    ax.legend(loc="best", fontsize="small")
    ax.set_title(f"{plot.ylabel} vs {plot.axis} (median, band: min..max over seeds)", fontsize="small")
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi)
    return path


def render_overview(plots: Sequence[MetricPlot], path: Path, dpi: int = DPI) -> Path:
    fig = Figure(figsize=(11.0, 7.6))
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.08, top=0.93, hspace=0.3, wspace=0.25)
    axes = fig.subplots(2, 2).ravel()
    for ax, plot in zip(axes, plots, strict=False):
        _draw(ax, plot)
    axes[0].legend(loc="best", fontsize="x-small")
    fig.suptitle(f"{'Delay' if plots[0].axis == 'delay' else 'Radio range'} study: median over seeds, band min..max")
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi)
    return path


def plotted_metrics(rows: Sequence[Mapping[str, str]]) -> list[str]:
    """The metrics of :data:`METRICS` that a sweep of these rows plots (the radio's with radio rows only)."""
    radio = any(r.get("range_m") for r in rows)
    return [m for m in METRICS if radio or m not in RADIO_METRICS]


def write_plots(
    rows: Sequence[Mapping[str, str]], out_dir: Path, critical: Mapping[str, Any] | None = None, dpi: int = DPI
) -> list[Path]:
    """Every metric's PNG against each x-axis of :func:`plot_axes`, and the overview against the
    first (critical delays marked, if given); returns the files written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    axes = plot_axes(rows)
    written: list[Path] = []
    first: dict[str, MetricPlot] = {}
    for axis in axes:
        plots = {m: metric_plot(rows, m, critical, axis) for m in plotted_metrics(rows)}
        written += [render(p, out_dir / f"{m}_vs_{axis}.png", dpi) for m, p in plots.items() if p.has_data()]
        first = first or plots
    names = OVERVIEW_DECAY if critical and critical.get("criterion") == "decay" else OVERVIEW
    overview = [first[m] for m in names if first[m].has_data()]
    if overview:
        written.append(render_overview(overview, out_dir / "overview.png", dpi))
    return written


# --- the terminal table ------------------------------------------------------------------------------


def _median(values: Sequence[float | None]) -> float | None:
    vals = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.median(vals)) if vals else None


def summary_rows(rows: Sequence[Mapping[str, str]]) -> list[list[str]]:
    """One line per (controller, loss, jitter, [range,] delay): counts and medians over seeds.

    The columns are :func:`summary_headers`: with radio rows, the range follows the jitter and
    the median time without a spanning tree follows the chattering.
    """
    radio = any(r.get("range_m") for r in rows)
    groups: dict[tuple[str, str, str, str, float], list[Mapping[str, str]]] = {}
    for r in rows:
        key = (r["controller"], r["loss"], r["jitter_ms"], r.get("range_m") or "", float(r["delay_ms"]))
        groups.setdefault(key, []).append(r)
    out = []
    order = sorted(
        groups.items(), key=lambda kv: (kv[0][0], float(kv[0][1]), float(kv[0][2]), float(kv[0][3] or "-inf"), kv[0][4])
    )
    for (ctrl, loss, jitter, range_m, delay), members in order:
        ok = [r for r in members if r.get("status") == "ok"]
        reached = sum(1 for r in members if as_bool(r.get("consensus")))
        decays = sum(1 for r in members if as_bool(r.get("decaying")))
        cells = [
            ctrl,
            f"{float(loss):g}",
            f"{float(jitter):g}",
            *([f"{float(range_m):g}" if range_m else "-"] if radio else []),
            f"{delay:g}",
            f"{reached}/{len(members)}",
            f"{decays}/{len(members)}",
            verdict_counts(members),
            short_runs(members),
        ]
        for metric in (
            "settling_time",
            "steady_state_error",
            "rms",
            "iae",
            "max_abs_s",
            "chattering",
            *(["without_spanning_tree_s"] if radio else []),
        ):
            cells.append(_fmt(_median([as_float(r.get(metric)) for r in ok])))
        cells.append(str(len(members) - len(ok)) if len(ok) < len(members) else "")
        out.append(cells)
    return out


def verdict_counts(members: Sequence[Mapping[str, str]]) -> str:
    """The verdicts of a grid point's runs, e.g. ``3 yes``, ``2 no, 1 reversed`` (``-``: rows of an
    earlier version, which had none)."""
    counts: dict[str, int] = {}
    for r in members:
        if r.get("verdict"):
            counts[r["verdict"]] = counts.get(r["verdict"], 0) + 1
    return ", ".join(f"{n} {v}" for v, n in sorted(counts.items(), key=lambda kv: -kv[1])) or "-"


def short_runs(members: Sequence[Mapping[str, str]]) -> str:
    """``yes`` when every run of a grid point ended before its steady window (``n/m`` when some did)."""
    short = sum(1 for r in members if as_bool(r.get("short_run")))
    return "" if short == 0 else "yes" if short == len(members) else f"{short}/{len(members)}"


def _fmt(v: float | None) -> str:
    if v is None:
        return "-"
    return f"{v:.3g}" if abs(v) < 1e-2 or abs(v) >= 1e3 else f"{v:.3f}"


HEADERS = (
    "controller",
    "loss",
    "jitter ms",
    "delay ms",
    "pos. consensus",
    "decaying",
    "verdicts",
    "short run",
    "t_settle s",
    "steady |e| m",
    "RMS m",
    "IAE m s",
    "max|S|",
    "chatter",
    "errors",
)
RADIO_HEADERS = (*HEADERS[:3], "range m", *HEADERS[3:-1], "no tree s", HEADERS[-1])


def summary_headers(rows: Sequence[Mapping[str, str]]) -> tuple[str, ...]:
    """The columns of :func:`summary_rows` (``no tree s``: median time without a spanning tree)."""
    return RADIO_HEADERS if any(r.get("range_m") for r in rows) else HEADERS


def format_summary(rows: Sequence[Mapping[str, str]], width: int = 240) -> str:
    """The summary as plain text (medians over seeds)."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    bands = sorted({r.get("band", "") for r in rows})
    table = Table(
        title=f"sweep: medians over seeds (pos. consensus: runs whose position errors are in the {'/'.join(bands)} m "
        "band for >= 1 s; decaying: runs whose error envelope decays; verdicts: position, speed and heading; "
        f"short run: it ends before the steady window's start + hold, {MIN_DURATION:g} s)",
        box=box.ASCII2,
    )
    for n, h in enumerate(summary_headers(rows)):
        table.add_column(h, justify="left" if n == 0 else "right", no_wrap=True)
    for cells in summary_rows(rows):
        table.add_row(*cells)
    buf = io.StringIO()
    Console(file=buf, width=width, force_terminal=False, color_system=None, highlight=False).print(table)
    return buf.getvalue()


def format_critical(doc: Mapping[str, Any]) -> str:
    """The critical-delay results of ``critical.json`` (with the theory's numbers when present)."""
    where = " and on the own measurement" if doc.get("uniform_delay") else ", own measurement undelayed"
    runs = f"{doc['duration_s']:g} s runs; " if doc.get("duration_s") is not None else ""
    lines = [f"critical delay (criterion: {doc.get('criterion')}; {runs}delay on every link{where})"]
    if doc.get("short_run"):
        lines.append(f"  SHORT RUNS: {doc['short_run']} (the delays below may not hold for longer runs)")
    theory = doc.get("theory")
    for g in doc.get("groups", []):
        if g["outcome"] == "found":
            text = (
                f"{g['critical_ms']:.2f} ms (consensus at {g['last_consensus_ms']:g} ms, "
                f"lost at {g['first_lost_ms']:g} ms)"
            )
        elif g["outcome"] == "below_range":
            text = f"consensus already lost at {g['last_consensus_ms']:g} ms"
        else:
            text = f"consensus holds up to {g['first_lost_ms']:g} ms at least"
        where = "" if g.get("range_m") is None else f" range {g['range_m']:g} m"
        lines.append(
            f"  {g['controller']:8s} loss {g['loss']:<5g} jitter {g['jitter_ms']:<4g} ms{where}: {text}"
            + ("  (non-monotone)" if g.get("non_monotone") else "")
        )
        if "tau_star_ms" in g:
            rel = g.get("relative_error")
            lines.append(
                f"    theory: tau* = pi / (2 lambda_max(g L1)) = pi / (2 * {g['lambda_max']:g}) = "
                f"{g['tau_star_ms']:.2f} ms (Olfati-Saber & Murray 2004)"
                + ("" if rel is None else f"; found / predicted - 1 = {100 * rel:+.2f} %")
            )
            lo_ms, hi_ms = g["tau_discrete_ms"]
            lines.append(
                f"    on the h = {1e3 * doc['h']:g} ms grid (Levin & May): stable up to {lo_ms:g} ms, "
                f"unstable from {hi_ms:g} ms"
            )
        elif theory is not None:
            lines.append(
                f"    theory: with the delay on the neighbour links only, first-order consensus is "
                f"delay-independent; tau* = {theory['tau_star_ms']:.2f} ms is the uniform-delay bound"
            )
    return "\n".join(lines)
