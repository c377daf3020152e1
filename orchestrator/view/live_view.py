"""A live Rerun view of a running swarm, in a process of its own.

Its process is ``python -m orchestrator.commands.results.live_view``:

    python -m orchestrator.commands.results.live_view --run RUN --connect tcp/127.0.0.1:PORT \
        --scenario OUT/scenario.toml
        [--spawn | --save PATH.rrd | --viewer URL] [--rate 30] [--series-rate 100] [--trail 2]

It is a Zenoh client of the run's router that subscribes to ``swarm/<run>/state/*``,
``telemetry/*``, ``event/*`` and ``ctl/*`` and streams a thinned view with the same blueprint and
entities as ``python -m orchestrator view`` (:mod:`orchestrator.view.rerun_layout`): one map frame per
tick (``--rate`` ticks per wall-clock second), time series sampled every ``1 / series-rate``
simulated seconds, the topology as it switches, impairments and events as they come.

It never slows the swarm: samples go into bounded *ring* channels inside Zenoh (no Python
callback; when the view falls behind, the oldest samples are dropped, never the swarm blocked),
and the main loop sleeps between ticks, drains the rings and sends a few columnar batches.

It prints ``ready`` once subscribed, and ends on the run's ``ctl/stop``, on SIGTERM or on Ctrl-C,
after flushing the view. ``--scenario`` (the resolved scenario that ``up`` writes into its output
folder) gives the agents, their plants and formation offsets.
"""

from __future__ import annotations

import threading
import time
import uuid
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr
import zenoh

from agents import session as session_mod
from agents.step_log import new_trajectory
from orchestrator.view import radio_data, rerun_log, rerun_radio, view_data
from orchestrator.view import rerun_layout as L
from orchestrator.view.rerun_file import has_display
from swarm.analysis.trajectory import Trajectory
from swarm.proto import swarm_pb2 as pb
from swarm.scenario import model as scenario_mod
from swarm.scenario.model import Scenario
from swarm.security import acl
from swarm.wire import codec as wire
from swarm.wire import keys

DEFAULT_VIEWER = "rerun+http://127.0.0.1:9876/proxy"
STATES_PER_AGENT = 32  # ring capacity per follower (the leader's: 4x): the newest steps a tick may sample


class LiveView:
    """The view's state between ticks: pending samples, trails, what was logged."""

    def __init__(
        self,
        scenario: Scenario,
        rec: rr.RecordingStream,
        rate: float,
        series_rate: float,
        trail: float,
        ring: int = STATES_PER_AGENT,
    ) -> None:
        self.sc = scenario
        self.rec = rec
        self.h = scenario.h
        self.agents = [a.id for a in scenario.agents]
        self.series_stride = max(1, round(1.0 / (series_rate * self.h)))
        self.trail_frames = max(1, round(trail * rate))
        self.pending: dict[int, dict[int, tuple[tuple[float, ...], tuple[float, ...]]]] = {i: {} for i in self.agents}
        self.history: dict[int, list[np.ndarray]] = {i: [] for i in self.agents}
        self.topology = view_data.schedule_topology(scenario)[:1]
        self.graph_logged = -1
        self.network: list[view_data.NetworkChange] = []
        self.link_last: dict[tuple[int, int], view_data.LinkReport] = {}
        self.last_step = -1
        self.ring = ring
        self.logged = {i: -1 for i in self.agents}
        self.last_sigma: int | None = None
        self.arrow = 0.0
        self.stopped: str | None = None
        self.frames = 0
        t = new_trajectory(scenario.with_overrides(duration=scenario.h))  # the layout of a trajectory, 1 step
        self._meta = (t.agents, t.plant_models, t.offsets, t.nx, t.nz, t.m)
        self.series: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        self.reports: list[view_data.LinkReport] = []

    def _buffer(self, path: str, steps: np.ndarray, values: np.ndarray) -> None:
        self.series.setdefault(path, []).append((steps, values))

    def flush(self) -> None:
        """Send the buffered time series (one columnar batch per entity) and link reports."""
        for path, parts in self.series.items():
            steps = np.concatenate([p[0] for p in parts])
            values = np.concatenate([p[1] for p in parts])
            rerun_log.log_scalars(self.rec, path, steps, self.h, values)
        self.series.clear()
        if self.reports:
            self.link_last = rerun_log.log_link_reports(self.rec, self.h, self.reports, self.link_last)
            self.reports.clear()

    # --- static part -----------------------------------------------------------------------------

    def start(self) -> L.ViewSpec:
        spec = rerun_log.view_spec(self.sc)
        rerun_log.log_styles(self.rec, self.sc, spec)
        rerun_log.log_map_styles(self.rec, self.agents)
        rerun_radio.log_radio_styles(self.rec, self.agents, self.sc.radio)
        rerun_log.log_bands(self.rec, self.h, self.sc.n_steps, spec.band)
        return spec

    # --- ingest (main thread, between ticks) --------------------------------------------------------

    def state(self, msg: pb.StateSample) -> None:
        i = int(msg.sender)
        if i in self.pending:
            for k, x, z in wire.state_rows(msg):  # one state, or a lookahead batch
                self.pending[i][k] = (tuple(x), tuple(z))

    def telemetry(self, msg: pb.Telemetry) -> None:
        i, k0, c, m = int(msg.sender), int(msg.first_step), int(msg.count), int(msg.m)
        if c <= 0 or m <= 0:
            return
        steps = np.arange(k0, k0 + c)
        keep = steps % self.series_stride == 0
        if i != 0:
            for name, path in (("s", L.sliding), ("u", L.control_input)):
                arr = np.asarray(getattr(msg, name), dtype=float)
                if arr.size >= c * m:
                    arr = arr[: c * m].reshape(c, m)
                    for col in range(m):
                        self._buffer(path(col, i), steps[keep], arr[keep, col])
        elif len(msg.sigma) >= c:
            sigma = np.asarray(msg.sigma[:c], dtype=np.int64)
            before = np.concatenate([[-1 if self.last_sigma is None else self.last_sigma], sigma[:-1]])
            pick = np.unique(np.concatenate([np.flatnonzero(sigma != before), [c - 1]]))
            self._buffer(L.SIGMA, steps[pick], sigma[pick].astype(float) + 1.0)
            self.last_sigma = int(sigma[-1])
        self.reports.extend(view_data.link_reports(msg))

    def control(self, key: str, payload: bytes) -> None:
        name = keys.message_name(key)
        if name is None:
            return
        msg = wire.decode(wire.message_class(name), payload)
        if msg is None:
            return
        if isinstance(msg, pb.Event):
            row = view_data.EventRow(int(msg.step), int(msg.sender), msg.kind, msg.text, tuple(msg.agents))
            rerun_log.log_events(self.rec, self.h, [row])
            for path, value in rerun_radio.status_point(row):
                self._buffer(path, np.array([row.step]), np.array([value]))
        elif isinstance(msg, pb.Topology):
            topology = view_data.topology_change(msg)
            self.topology = sorted(
                [t for t in self.topology if t.step != topology.step] + [topology], key=lambda t: t.step
            )
        elif isinstance(msg, pb.NetworkUpdate):
            view_data.with_change(self.network, view_data.network_change(msg))
            change = self.network[-1]
            rerun_log.log_network(self.rec, self.h, change.step + 1, [change])
        elif isinstance(msg, pb.Stop):
            self.stopped = msg.reason or "stop"
            rerun_log.log_events(
                self.rec, self.h, [view_data.EventRow(int(msg.step), int(msg.sender), "stop", self.stopped)]
            )

    # --- one tick ----------------------------------------------------------------------------------

    def _batch(self, rows: dict[int, list[int]]) -> Trajectory:
        """A small trajectory whose row ``n`` holds, for agent ``i``, its sample at step ``rows[i][n]``.

        Rows of an agent without a sample stay NaN; the paper's pose and errors then apply as is.
        """
        agents, models, offsets, nx, nz, m = self._meta
        n = max((len(r) for r in rows.values()), default=0)
        small = Trajectory.allocate(self.h, n, agents, models, offsets, nx, nz, m)
        for i, steps in rows.items():
            for row, k in enumerate(steps):
                sample = self.pending[i].get(k)
                if sample is not None:
                    small.x[i][row, : len(sample[0])] = sample[0]
                    small.z[i][row, : len(sample[1])] = sample[1]
        return small

    def tick(self) -> None:
        """Buffer the followers' sampled errors since the last tick and log one map frame."""
        lead = self.pending[0]
        for i in self.agents[1:]:
            steps = sorted(
                k for k in self.pending[i] if k > self.logged[i] and k in lead and k % self.series_stride == 0
            )
            if steps:
                err = self._batch({0: steps, i: steps}).errors(i)
                for col, name in enumerate(L.ERROR_NAMES):
                    self._buffer(L.error(name, i), np.array(steps), err[:, col])
                self.logged[i] = steps[-1]
        if all(self.pending[i] for i in self.agents):
            common = set.intersection(*(set(self.pending[i]) for i in self.agents))
            # the newest step every agent has, else each agent's newest sample (nearly in step)
            rows = {i: [max(common)] if common else [max(self.pending[i])] for i in self.agents}
            newest = max(k for r in rows.values() for k in r)
            if newest > self.last_step:
                self._frame(newest, self._batch(rows))
        self._trim()

    def _frame(self, step: int, traj: Trajectory) -> None:
        poses = {i: traj.pose(i) for i in self.agents}
        if self.arrow == 0.0:
            self.arrow = rerun_log.arrow_length(poses)
        history = {i: np.array(self.history[i][-self.trail_frames :]).reshape(-1, 2) for i in self.agents}
        frame = np.array([step])
        edges = radio_data.edges_at(self.topology, frame)
        radio = self.sc.radio
        loss = [rerun_radio.current_losses(self.network, edges[0])] if radio is not None else None
        rerun_log.log_frames(
            self.rec,
            self.h,
            frame,
            poses,
            edges,
            traj.offsets,
            self.trail_frames,
            self.arrow,
            history,
            link_loss=loss,
            radio_range=None if radio is None else radio.range,
        )
        for pair, value in (loss[0] if loss else {}).items():  # the Radio tab: links up, as they are
            a, b = (poses[i][0, :2] for i in pair)
            self._buffer(L.radio("distance", pair), frame, np.array([float(np.hypot(*(a - b)))]))
            self._buffer(L.radio("loss", pair), frame, np.array([value]))
        for i in self.agents:
            self.history[i].append(poses[i][0, :2])
            del self.history[i][: -self.trail_frames]
        self._log_graph(step)
        self.frames += 1
        self.last_step = step

    def _log_graph(self, step: int) -> None:
        due = [t for t in self.topology if self.graph_logged < t.step <= step]
        if due:
            rerun_log.log_graph(self.rec, self.h, due)
            self.graph_logged = due[-1].step

    def _trim(self) -> None:
        """Keep each agent's newest samples only (the leader's a little longer: the followers' errors need it)."""
        for i, p in self.pending.items():
            keep = (4 if i == 0 else 1) * self.ring
            if len(p) > keep:
                for k in sorted(p)[: len(p) - keep]:
                    del p[k]

    def finish(self) -> None:
        self.flush()
        if self.network:
            rerun_log.log_network(self.rec, self.h, self.last_step + 1, self.network[-1:])


def _drain(sub: zenoh.Subscriber[Any], limit: int) -> list[zenoh.Sample]:
    out: list[zenoh.Sample] = []
    while len(out) < limit:
        s = sub.try_recv()
        if s is None:
            break
        out.append(s)
    return out


@dataclass(frozen=True)
class LiveViewOptions:
    """What the live view shows and where it sends it (the flags of its process)."""

    run: str  # the run id
    connect: str  # the run's Zenoh router
    scenario: str  # the run's scenario file (up writes OUT/scenario.toml)
    credentials: str | None = None
    spawn: bool = False  # a native viewer (needs a display)
    save: str | None = None  # stream into an .rrd file
    viewer: str = DEFAULT_VIEWER  # a running viewer's address
    rate: float = 30.0  # map frames per wall-clock second
    series_rate: float = 100.0  # time-series samples per simulated second
    flush: float = 0.5  # send the time series every FLUSH wall seconds
    trail: float = 2.0  # trails keep the last TRAIL x RATE frames


def open_sink(rec: rr.RecordingStream, args: LiveViewOptions, bp: Any) -> str:
    if args.save:
        rec.save(args.save, default_blueprint=bp)
        return f"saving to {args.save}"
    if args.spawn:
        if not has_display():
            raise OSError(
                "no display here for --spawn (DISPLAY/WAYLAND_DISPLAY unset): use --save PATH.rrd or --viewer URL"
            )
        rec.spawn(default_blueprint=bp)
        return "spawned a viewer"
    rec.connect_grpc(args.viewer, default_blueprint=bp)
    return f"streaming to {args.viewer}"


def run(args: LiveViewOptions, stop: threading.Event) -> int:
    """View run ``args.run`` until it stops or ``stop`` is set; the exit code."""
    scenario = scenario_mod.load(args.scenario)
    keys.check_run_id(args.run)
    rec = rr.RecordingStream(L.APP_ID, recording_id=uuid.uuid4())
    view = LiveView(scenario, rec, args.rate, args.series_rate, args.trail)
    bp = L.blueprint(rerun_log.view_spec(scenario))
    where = open_sink(rec, args, bp)
    n = len(scenario.agents)
    cfg, _ = session_mod.for_role(acl.LIVE_VIEW, args.run, args.credentials, connect=[args.connect])
    session = zenoh.open(cfg)
    try:
        states = [
            session.declare_subscriber(
                keys.state(args.run, i), zenoh.handlers.RingChannel((4 if i == 0 else 1) * STATES_PER_AGENT)
            )
            for i in view.agents
        ]
        tel = session.declare_subscriber(keys.telemetry(args.run, "*"), zenoh.handlers.RingChannel(16 * n))
        ctl = [
            session.declare_subscriber(k, zenoh.handlers.RingChannel(4096))
            for k in (keys.event(args.run), keys.ctl(args.run))
        ]
        view.start()
        print(f"ready: live view of run {args.run} ({where})", flush=True)
        cpu0, wall0 = time.process_time(), time.monotonic()
        period = 1.0 / args.rate
        next_tick = next_flush = time.monotonic()
        while not stop.is_set():
            for sub in ctl:
                for s in _drain(sub, 4096):
                    view.control(str(s.key_expr), s.payload.to_bytes())
            for s in _drain(tel, 16 * n):
                tel_msg = wire.decode(pb.Telemetry, s.payload.to_bytes())
                if tel_msg is not None:
                    view.telemetry(tel_msg)
            for sub in states:
                for s in _drain(sub, 4 * STATES_PER_AGENT):
                    msg = wire.decode(pb.StateSample, s.payload.to_bytes())
                    if msg is not None:
                        view.state(msg)
            view.tick()
            if time.monotonic() >= next_flush:
                view.flush()
                next_flush = time.monotonic() + args.flush
            if view.stopped:
                cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
                print(
                    f"run {args.run} stopped ({view.stopped}): {view.frames} frames; the view used {cpu:.2f} s "
                    f"CPU in {wall:.1f} s ({100 * cpu / max(wall, 1e-9):.0f} % of a core)",
                    flush=True,
                )
                break
            next_tick = max(next_tick + period, time.monotonic())
            stop.wait(max(0.0, next_tick - time.monotonic()))
        view.finish()
    finally:
        session.close()
        rec.flush()
        rec.disconnect()
    return 0
