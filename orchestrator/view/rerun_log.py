"""Columnar Rerun logging of a run (``rr.send_columns``), used by the converter and the live view.

Everything is sent as columns over the two timelines of :mod:`orchestrator.view.rerun_layout`: one
``send_columns`` call per entity and batch, never one ``log`` call per sample, so a 10 s, 1 kHz,
3-follower run (about 250 000 scalars and 500 map frames) converts in about a second.

Time series are logged at the full step rate; the map is logged in *frames* (every
``round(1 / (rate h))``-th step), each frame holding the robots, their headings, their trails
(the last ``trail`` seconds of frames), the desired formation and the links in force.

Errors are those of the paper's section 6 (:meth:`swarm.analysis.trajectory.Trajectory.errors`):
``ex = px_i - px_0 - p_i,x``, ``ey`` likewise, ``ev = v_i - v_0``, ``ephi = wrap(phi_i - phi_0)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np
import rerun as rr

from orchestrator.view import radio_data, rerun_radio
from orchestrator.view import rerun_layout as L
from orchestrator.view.radio_data import Pair, edges_at
from orchestrator.view.rerun_columns import log_scalars, piecewise, time_columns
from orchestrator.view.view_data import EventRow, LinkReport, NetworkChange, ProfileReport, RunData, TopologyChange
from swarm.analysis.trajectory import Trajectory
from swarm.scenario.model import Scenario

Edge = tuple[int, int, float]  # (i, j, a_ij): i receives from j
_AGG: Literal["MinMax"] = "MinMax"  # keep the envelope of chattering signals when the plot zooms out


def view_spec(scenario: Scenario, trajectory: Trajectory | None = None, events: Sequence[EventRow] = ()) -> L.ViewSpec:
    """What the blueprint shows for this scenario (speed/heading errors only where defined; the
    Radio tab with radio links or, from ``events``, agents out)."""
    followers = tuple(a.id for a in scenario.followers)
    inputs = scenario.followers[0].plant.control_inputs if followers else ()
    has_speed = has_heading = any(len(a.plant.outputs) >= 4 for a in scenario.agents)
    if trajectory is not None and followers:
        err = trajectory.errors(followers[0])
        has_speed, has_heading = bool(np.isfinite(err[:, 2]).any()), bool(np.isfinite(err[:, 3]).any())
    out = any(e.kind in ("out", "back") for e in events)
    return L.ViewSpec(followers, tuple(inputs), has_speed, has_heading, radio=scenario.radio is not None, out=out)


# --- static styling ------------------------------------------------------------------------------


def log_styles(rec: rr.RecordingStream, scenario: Scenario, spec: L.ViewSpec) -> None:
    """Names and colours of every series, the graph nodes, the run description (static)."""
    for i in spec.followers:
        c = L.color(i)
        for name in L.ERROR_NAMES:
            rec.log(
                L.error(name, i),
                rr.SeriesLines(colors=[c], names=[f"{name} {L.agent_name(i)}"], widths=[1.2], aggregation_policy=_AGG),
                static=True,
            )
        for k, input_name in enumerate(spec.input_names):
            rec.log(
                L.sliding(k, i),
                rr.SeriesLines(colors=[c], names=[f"S_{i},{k + 1}"], aggregation_policy=_AGG),
                static=True,
            )
            rec.log(
                L.control_input(k, i),
                rr.SeriesLines(colors=[c], names=[f"{input_name} {L.agent_name(i)}"], aggregation_policy=_AGG),
                static=True,
            )
    for path, sign in ((L.BAND_UPPER, "+"), (L.BAND_LOWER, "-")):
        rec.log(
            path, rr.SeriesLines(colors=[L.BAND_COLOR], names=[f"{sign}{spec.band:g} band"], widths=[1.0]), static=True
        )
    rec.log(
        L.SIGMA, rr.SeriesLines(colors=[(220, 220, 220)], names=["sigma"], interpolation_mode="StepAfter"), static=True
    )
    n = len(scenario.agents)
    ids = [str(i) for i in range(n)]
    rec.log(
        L.GRAPH,
        rr.GraphNodes(
            node_ids=ids,
            labels=["0 (leader)", *ids[1:]],
            colors=[L.color(i) for i in range(n)],
            positions=L.node_positions(n),
        ),
        static=True,
    )
    rec.log(L.RUN_INFO, rr.TextDocument(run_description(scenario), media_type="text/markdown"), static=True)


def run_description(scenario: Scenario) -> str:
    """Markdown shown in the "Run" tab."""
    net = scenario.network
    plants = ", ".join(sorted({a.plant.name for a in scenario.followers}))
    lines = [
        f"# {scenario.name}",
        f"- source: `{scenario.source}`",
        f"- leader + {scenario.n_followers} followers ({plants}), controller **{scenario.controller.kind}**",
        f"- h = {scenario.h:g} s, duration {scenario.duration:g} s, seed {scenario.seed}, clock {scenario.clock}",
        f"- graphs: {', '.join(g.name for g in scenario.graphs)}",
        f"- default link: {net.default.describe()}, own-measurement delay {net.self_delay * 1e3:g} ms",
    ]
    if net.links:
        lines.append(f"- {len(net.links)} per-link overrides, {len(net.changes)} scheduled changes")
    return "\n".join(lines) + "\n"


# --- time series ---------------------------------------------------------------------------------


def log_follower(
    rec: rr.RecordingStream, h: float, i: int, steps: np.ndarray, errors: np.ndarray, s: np.ndarray, u: np.ndarray
) -> int:
    """Errors ``(n, 4)``, ``S_i`` and ``u_i`` ``(n, m)`` of follower ``i`` at ``steps``."""
    sent = 0
    for col, name in enumerate(L.ERROR_NAMES):
        sent += log_scalars(rec, L.error(name, i), steps, h, errors[:, col])
    for c in range(s.shape[1]):
        sent += log_scalars(rec, L.sliding(c, i), steps, h, s[:, c])
    for c in range(u.shape[1]):
        sent += log_scalars(rec, L.control_input(c, i), steps, h, u[:, c])
    return sent


def log_bands(rec: rr.RecordingStream, h: float, n_steps: int, band: float) -> None:
    ends = np.array([0, max(n_steps - 1, 0)])
    log_scalars(rec, L.BAND_UPPER, ends, h, np.full(2, band))
    log_scalars(rec, L.BAND_LOWER, ends, h, np.full(2, -band))


def log_sigma(rec: rr.RecordingStream, h: float, sigma: np.ndarray) -> int:
    """sigma(t) (1-based) at its change points and the last step (drawn as a staircase)."""
    sigma = np.asarray(sigma)
    valid = np.flatnonzero(sigma >= 0)
    if valid.size == 0:
        return 0
    s = sigma[valid]
    keep = np.concatenate([[0], np.flatnonzero(s[1:] != s[:-1]) + 1, [s.size - 1]])
    keep = np.unique(keep)
    return log_scalars(rec, L.SIGMA, valid[keep], h, s[keep].astype(float) + 1.0)


def log_series(rec: rr.RecordingStream, traj: Trajectory, band: float = L.PAPER_BAND) -> int:
    """Every follower's errors, S and u at every step, sigma and the bands."""
    steps = np.arange(traj.n_steps)
    sent = sum(log_follower(rec, traj.h, i, steps, traj.errors(i), traj.s[i], traj.u[i]) for i in traj.followers)
    log_bands(rec, traj.h, traj.n_steps, band)
    return sent + log_sigma(rec, traj.h, traj.sigma)


# --- the map ---------------------------------------------------------------------------------------


def frame_steps(n_steps: int, h: float, rate: float) -> np.ndarray:
    """Steps of the map frames: every ``round(1/(rate h))``-th step, and the last one."""
    stride = max(1, round(1.0 / (rate * h)))
    return np.unique(np.concatenate([np.arange(0, n_steps, stride), [n_steps - 1]])) if n_steps else np.arange(0)


def arrow_length(poses: Mapping[int, np.ndarray]) -> float:
    """Heading arrows: 4 % of the extent of all paths (at least 5 cm)."""
    pts = np.concatenate([p[:, :2] for p in poses.values()])
    pts = pts[np.isfinite(pts).all(axis=1)]
    if pts.size == 0:
        return 0.1
    return max(0.05, 0.04 * float(np.ptp(pts, axis=0).max()))


def log_frames(
    rec: rr.RecordingStream,
    h: float,
    steps: np.ndarray,
    poses: Mapping[int, np.ndarray],
    edges: Sequence[Sequence[Edge]],
    offsets: Mapping[int, np.ndarray],
    trail_frames: int,
    arrow: float,
    history: Mapping[int, np.ndarray] | None = None,
    link_loss: Sequence[Mapping[Pair, float]] | None = None,
    radio_range: float | None = None,
) -> int:
    """Map frames at ``steps``; ``poses[i]`` is ``(F, 4)``: ``px, py, v, phi`` at those steps.

    Instance ``n`` of the robots, headings and trails is agent ``agents[n]`` (sorted ids), so the
    static colours and labels of :func:`log_map_styles` apply. ``history[i]`` (``(H, 2)``) are
    earlier frame positions the trails continue from (the live view's previous ticks). Radio runs:
    ``link_loss[n]`` (pair -> announced loss at frame ``n``) colours the links, and ``radio_range``
    draws the range around each robot (:mod:`orchestrator.view.rerun_radio`). Returns the number
    of frames sent.
    """
    steps = np.asarray(steps)
    f = steps.size
    if f == 0 or not poses:
        return 0
    agents = sorted(poses)
    times = time_columns(steps, h)
    xy = np.stack([poses[i][:, :2] for i in agents], axis=1)  # (F, N, 2)
    n = len(agents)
    robots = rr.Points2D.columns(positions=xy.reshape(-1, 2)).partition([n] * f)
    rr.send_columns(L.ROBOTS, indexes=times, columns=robots, recording=rec)
    phi = np.stack([poses[i][:, 3] for i in agents], axis=1)  # (F, N)
    if np.isfinite(phi).any():
        vec = arrow * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
        cols = rr.Arrows2D.columns(origins=xy.reshape(-1, 2), vectors=vec.reshape(-1, 2)).partition([n] * f)
        rr.send_columns(L.HEADINGS, indexes=times, columns=cols, recording=rec)
    paths = []
    for i in agents:
        past = history.get(i) if history else None
        past = np.zeros((0, 2)) if past is None else past
        paths.append((np.vstack([past, poses[i][:, :2]]), past.shape[0]))
    per_frame = []
    for k in range(f):
        for full, base in paths:
            seg = full[max(0, base + k - trail_frames) : base + k + 1]
            per_frame.append(seg[np.isfinite(seg).all(axis=1)])
    trails = rr.LineStrips2D.columns(strips=per_frame).partition([n] * f)
    rr.send_columns(L.TRAILS, indexes=times, columns=trails, recording=rec)
    _log_links(rec, times, poses, edges, link_loss)
    _log_formation(rec, h, steps, poses, offsets)
    if radio_range is not None:
        rerun_radio.log_range(rec, times, xy, agents, radio_range)
    return f


def _log_links(
    rec: rr.RecordingStream,
    times: list[rr.TimeColumn],
    poses: Mapping[int, np.ndarray],
    edges: Sequence[Sequence[Edge]],
    link_loss: Sequence[Mapping[Pair, float]] | None = None,
) -> None:
    segments: list[np.ndarray] = []
    colors: list[tuple[int, ...]] = []
    lengths = []
    for n, frame in enumerate(edges):
        count = 0
        for i, j, _w in frame:
            if i in poses and j in poses:
                seg = np.array([poses[j][n, :2], poses[i][n, :2]])
                if np.isfinite(seg).all():
                    segments.append(seg)
                    colors.append(
                        rerun_radio.link_color(
                            None if link_loss is None else link_loss[n], i, j, L.PIN_COLOR if j == 0 else L.LINK_COLOR
                        )
                    )
                    count += 1
        lengths.append(count)
    if not segments:
        return
    cols = rr.LineStrips2D.columns(strips=segments, colors=colors).partition(lengths)
    rr.send_columns(L.MAP_LINKS, indexes=times, columns=cols, recording=rec)


def _log_formation(
    rec: rr.RecordingStream,
    h: float,
    steps: np.ndarray,
    poses: Mapping[int, np.ndarray],
    offsets: Mapping[int, np.ndarray],
) -> None:
    """The desired positions ``z_0 + p_i`` and the shape leader -> targets -> leader."""
    followers = [i for i in sorted(offsets) if i != 0 and i in poses]
    if 0 not in poses or not followers or not any(np.any(offsets[i][:2] != 0) for i in followers):
        return
    lead = poses[0][:, :2]
    ok = np.isfinite(lead).all(axis=1)
    if not ok.any():
        return
    targets = np.stack([lead[ok] + np.asarray(offsets[i][:2]) for i in followers], axis=1)  # (F, M, 2)
    f, m = targets.shape[0], targets.shape[1]
    times = time_columns(steps[ok], h)
    colors = [L.color(i) for i in followers] * f
    pts = rr.Points2D.columns(positions=targets.reshape(-1, 2), colors=colors).partition([m] * f)
    rr.send_columns(L.TARGETS, indexes=times, columns=pts, recording=rec)
    shapes = [np.vstack([lead[ok][n], targets[n], lead[ok][n]]) for n in range(f)]
    rr.send_columns(L.FORMATION, indexes=times, columns=rr.LineStrips2D.columns(strips=shapes), recording=rec)


def log_map_styles(rec: rr.RecordingStream, agents: Sequence[int]) -> None:
    """Colours, sizes and labels of the map entities (static; instance n = agent ``sorted(agents)[n]``)."""
    ids = sorted(agents)
    colors = [L.color(i) for i in ids]
    rec.log(
        L.ROBOTS,
        rr.Points2D.from_fields(
            radii=[-7.0 if i == 0 else -6.0 for i in ids],
            colors=colors,
            labels=[L.agent_name(i) for i in ids],
            show_labels=True,
        ),
        static=True,
    )
    rec.log(L.HEADINGS, rr.Arrows2D.from_fields(colors=colors, radii=[-1.5]), static=True)
    rec.log(L.TRAILS, rr.LineStrips2D.from_fields(colors=[(*c, 200) for c in colors], radii=[-1.5]), static=True)
    rec.log(L.MAP_LINKS, rr.LineStrips2D.from_fields(radii=[-1.0], draw_order=5.0), static=True)
    rec.log(L.TARGETS, rr.Points2D.from_fields(radii=[-3.0]), static=True)
    rec.log(L.FORMATION, rr.LineStrips2D.from_fields(colors=[(200, 200, 200, 120)], radii=[-0.8]), static=True)


def log_leader_path(rec: rr.RecordingStream, xy: np.ndarray, max_points: int = 5000) -> None:
    """The leader's whole path as one static strip (decimated to ``max_points``)."""
    xy = xy[np.isfinite(xy).all(axis=1)]
    if xy.shape[0] < 2:
        return
    stride = max(1, int(np.ceil(xy.shape[0] / max_points)))
    strip = np.vstack([xy[::stride], xy[-1:]])
    rec.log(L.LEADER_PATH, rr.LineStrips2D([strip], colors=[(*L.LEADER_COLOR, 110)], radii=[-1.0]), static=True)


# --- graph, network, events ---------------------------------------------------------------------------


def log_graph(rec: rr.RecordingStream, h: float, topology: Sequence[TopologyChange]) -> int:
    """``GraphEdges`` at every switch: ``j -> i`` when ``i`` receives from ``j``."""
    if not topology:
        return 0
    steps = np.array([t.step for t in topology])
    edges = [(str(j), str(i)) for t in topology for i, j, _w in t.edges]
    lengths = [len(t.edges) for t in topology]
    cols = rr.GraphEdges.columns(edges=edges, graph_type=["directed"] * len(edges)).partition(lengths)
    rr.send_columns(L.GRAPH, indexes=time_columns(steps, h), columns=cols, recording=rec)
    return len(topology)


def log_network(rec: rr.RecordingStream, h: float, n_steps: int, changes: Sequence[NetworkChange]) -> None:
    """Impairments applied: one series per link, or one ``all`` series when every link is alike."""
    end = max(n_steps - 1, 0)
    if not changes:
        return
    links = sorted({(x.src, x.dst) for c in changes for x in c.links})
    uniform = all(len({(x.delay, x.jitter, x.loss) for x in c.links}) <= 1 for c in changes)
    names = {"all": links[:1]} if uniform else {L.link_name(s, d): [(s, d)] for s, d in links}
    for name, (pair, *_rest) in names.items():
        for what, scale, attr in (("delay_ms", 1e3, "delay"), ("jitter_ms", 1e3, "jitter"), ("loss", 1.0, "loss")):
            pts = []
            for c in changes:
                match = [x for x in c.links if (x.src, x.dst) == pair]
                if match:
                    pts.append((c.step, scale * getattr(match[0], attr)))
            piecewise(rec, L.network(what, name), h, pts, end)
    piecewise(rec, "network/self_delay_ms/all", h, [(c.step, 1e3 * c.self_delay) for c in changes], end)


def loss_fraction(prev: LinkReport | None, cur: LinkReport) -> float:
    """Lost / received since the previous report of the same link (counters restart on re-wiring)."""
    fresh = prev is None or cur.received < prev.received or cur.lost < prev.lost
    d_recv = cur.received - (0 if fresh or prev is None else prev.received)
    d_lost = cur.lost - (0 if fresh or prev is None else prev.lost)
    return d_lost / d_recv if d_recv > 0 else float("nan")


def log_link_reports(
    rec: rr.RecordingStream,
    h: float,
    reports: Sequence[LinkReport],
    previous: Mapping[tuple[int, int], LinkReport] | None = None,
) -> dict[tuple[int, int], LinkReport]:
    """Measured mean age (ms, since wiring) and loss fraction per report interval, per link.

    ``previous`` are the last reports already logged (the live view); returns the last ones now.
    """
    by_link: dict[tuple[int, int], list[LinkReport]] = {}
    for r in reports:
        by_link.setdefault((r.src, r.dst), []).append(r)
    last = dict(previous or {})
    for link, rows in by_link.items():
        rows.sort(key=lambda r: r.step)
        steps = np.array([r.step for r in rows])
        name = L.link_name(*link)
        log_scalars(rec, L.measured("age_ms", name), steps, h, np.array([r.mean_age_steps * h * 1e3 for r in rows]))
        loss = []
        for r in rows:
            loss.append(loss_fraction(last.get(link), r))
            last[link] = r
        log_scalars(rec, L.measured("loss", name), steps, h, np.array(loss))
    return last


def log_profiles(
    rec: rr.RecordingStream,
    h: float,
    reports: Sequence[ProfileReport],
    previous: Mapping[int, ProfileReport] | None = None,
) -> dict[int, ProfileReport]:
    """Each agent's loop profile per telemetry interval: every share in % of the interval's wall
    time, and the process's CPU in % of one core. ``previous``: the last reports already logged
    (the live view); returns the last ones now."""
    by_agent: dict[int, list[ProfileReport]] = {}
    for r in reports:
        by_agent.setdefault(r.agent, []).append(r)
    last = dict(previous or {})
    for agent, rows in by_agent.items():
        rows.sort(key=lambda r: r.step)
        steps: list[int] = []
        pct: dict[str, list[float]] = {name: [] for name in L.PROFILE_SHARES}
        cpu: list[float] = []
        for r in rows:
            prev = last.get(agent)
            wall = r.wall_s - (prev.wall_s if prev else 0.0)
            if wall <= 0:
                continue
            steps.append(r.step)
            for name in L.PROFILE_SHARES:
                pct[name].append(100.0 * (r.seconds[name] - (prev.seconds[name] if prev else 0.0)) / wall)
            cpu.append(100.0 * (r.cpu_s - (prev.cpu_s if prev else 0.0)) / wall)
            last[agent] = r
        if not steps:
            continue
        at = np.array(steps)
        for name, values in pct.items():
            log_scalars(rec, L.profile(name, agent), at, h, np.array(values))
        log_scalars(rec, L.profile("cpu", agent), at, h, np.array(cpu))
    return last


_LEVELS = {
    "fault": "ERROR",
    "error": "ERROR",
    "switch": "INFO",
    "network": "INFO",
    "subscribe": "DEBUG",
    "unsubscribe": "DEBUG",
    "out": "WARN",
    "back": "INFO",
    "late": "WARN",
    "assumption-6": "WARN",
}


def log_events(rec: rr.RecordingStream, h: float, rows: Sequence[EventRow]) -> int:
    """Events as text logs, one entity per sender."""
    by_sender: dict[int, list[EventRow]] = {}
    for e in rows:
        by_sender.setdefault(e.sender, []).append(e)
    for sender, evs in by_sender.items():
        steps = np.array([e.step for e in evs])
        text = [f"[{L.sender_name(sender)}] {e.kind}: {e.text}" for e in evs]
        level = [_LEVELS.get(e.kind, "INFO") for e in evs]
        rr.send_columns(
            L.events(sender),
            indexes=time_columns(steps, h),
            columns=rr.TextLog.columns(text=text, level=level),
            recording=rec,
        )
    return len(rows)


# --- a whole run ---------------------------------------------------------------------------------------


def log_run(rec: rr.RecordingStream, data: RunData, map_rate: float = 50.0, trail: float = 2.0) -> dict[str, Any]:
    """Log everything of ``data``; returns counts (scalars, frames, switches, events)."""
    traj, sc = data.trajectory, data.scenario
    spec = view_spec(sc, traj, data.events)
    log_styles(rec, sc, spec)
    log_map_styles(rec, traj.agents)
    scalars = log_series(rec, traj, spec.band)
    steps = frame_steps(traj.n_steps, traj.h, map_rate)
    seen = np.any([np.isfinite(traj.pose(i)[steps, :2]).all(axis=1) for i in traj.agents], axis=0)
    steps = steps[seen]  # a cut recording: no frames after the last state received
    poses = {i: traj.pose(i)[steps] for i in traj.agents}
    log_leader_path(rec, traj.pose(0)[:, :2])
    trail_frames = max(1, round(trail * map_rate))
    series = radio_data.link_loss(data.topology, data.network) if sc.radio is not None else None
    losses = None if series is None else rerun_radio.frame_losses(series, steps)
    frames = log_frames(
        rec,
        traj.h,
        steps,
        poses,
        edges_at(data.topology, steps),
        traj.offsets,
        trail_frames,
        arrow_length(poses),
        link_loss=losses,
        radio_range=None if sc.radio is None else sc.radio.range,
    )
    scalars += rerun_radio.log_radio(rec, data, steps, series)
    switches = log_graph(rec, traj.h, data.topology)
    log_network(rec, traj.h, traj.n_steps, data.network)
    log_link_reports(rec, traj.h, data.links)
    log_profiles(rec, traj.h, data.profiles)
    n_events = log_events(rec, traj.h, data.events)
    return {"scalars": scalars, "frames": frames, "switches": switches, "events": n_events}
