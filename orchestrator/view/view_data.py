"""What a Rerun view shows of a run, gathered from its MCAP recording (or from a reference run).

:class:`RunData` is everything the converter (:mod:`orchestrator.view.rerun_file`) draws: the trajectory
rebuilt from the wire (:func:`orchestrator.record.replay.from_recording`: states every step, ``u, S,
v, sigma`` from the telemetry batches), the topologies put in force (``ctl/topology``: the
edges ``(i, j, a_ij)`` of ``G_sigma``, eq. 1), the impairments applied (``ctl/network``), the
measured link statistics of every follower (``LinkStat`` of its telemetry) and the events
(``event/*``: subscribe, unsubscribe, switch, network, fault, ...).

The scenario comes from the recording's ``scenario.toml`` attachment (the resolved table the
agents ran), so a recording is viewable on its own.
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from orchestrator.record.recording import iter_messages, read_attachments
from orchestrator.record.replay import from_recording as replay_recording
from orchestrator.view.profile_report import seconds as profile_seconds
from swarm import files
from swarm.analysis.trajectory import Trajectory
from swarm.proto import swarm_pb2 as pb
from swarm.scenario import model as scenario_mod
from swarm.scenario.model import Scenario, ScenarioError
from swarm.wire import keys

ORCHESTRATOR = keys.ORCHESTRATOR_ID


@dataclass(frozen=True)
class TopologyChange:
    """Graph ``graph_index`` (``name``) in force from ``step``; ``edges`` are ``(i, j, a_ij)``: i receives from j."""

    step: int
    graph_index: int
    name: str
    edges: tuple[tuple[int, int, float], ...]


@dataclass(frozen=True)
class LinkSetting:
    """Impairment applied on the directed link ``src -> dst`` (seconds, probability)."""

    src: int
    dst: int
    delay: float
    jitter: float
    loss: float
    burst: bool = False


@dataclass(frozen=True)
class NetworkChange:
    """Impairments in force for samples sent from ``step`` on."""

    step: int
    links: tuple[LinkSetting, ...]
    self_delay: float


@dataclass(frozen=True)
class LinkReport:
    """Cumulative statistics of link ``src -> dst`` since it was wired, reported at ``step``."""

    step: int
    dst: int
    src: int
    received: int
    lost: int
    mean_age_steps: float
    max_age_steps: int


@dataclass(frozen=True)
class ProfileReport:
    """Agent ``agent``'s cumulative loop profile (seconds per share, see :mod:`agents.profile`) at ``step``."""

    step: int
    agent: int
    wall_s: float
    seconds: dict[str, float]
    cpu_s: float


@dataclass(frozen=True)
class EventRow:
    step: int
    sender: int
    kind: str
    text: str
    agents: tuple[int, ...] = ()  # the agents the event names (subscribe: the neighbours; out/back: the agent)


@dataclass
class RunData:
    """A run as the views draw it; see the module docstring."""

    scenario: Scenario
    trajectory: Trajectory
    topology: list[TopologyChange] = field(default_factory=list)
    network: list[NetworkChange] = field(default_factory=list)
    links: list[LinkReport] = field(default_factory=list)
    events: list[EventRow] = field(default_factory=list)
    profiles: list[ProfileReport] = field(default_factory=list)
    run_id: str = ""

    @property
    def h(self) -> float:
        return self.scenario.h


def scenario_from_recording(path: str | Path) -> Scenario:
    """The scenario a recording was made with (its ``scenario.toml`` attachment)."""
    attachments = read_attachments(path)
    data = attachments.get("scenario.toml")
    if data is None:
        raise ScenarioError(f"{path}: the recording has no scenario.toml attachment; pass --scenario FILE")
    try:
        table = tomllib.loads(files.decode(data, f"{path}: the scenario.toml attachment"))
    except (files.InputFileError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"{path}: the scenario.toml attachment is not valid TOML: {exc}") from None
    # what the run's controller was is known; its class (maybe a user's file since gone) is not needed here
    return scenario_mod.from_dict(table, f"{Path(path).name}:scenario.toml", load_controller=False)


def schedule_topology(scenario: Scenario) -> list[TopologyChange]:
    """The topology changes the scenario's schedule implies (when none were recorded; none for
    radio links, whose graphs depend on the run)."""
    out: list[TopologyChange] = []
    if scenario.radio is not None:
        return out
    for start, _stop, g in scenario.schedule.segments(scenario.n_steps):
        graph = scenario.graphs[g]
        out.append(TopologyChange(start, g, graph.name, tuple(graph.edges())))
    return out


def scenario_network(scenario: Scenario) -> list[NetworkChange]:
    """The impairments the scenario implies on every follower link (when none were recorded)."""
    net = scenario.network
    pairs = [(src, dst) for dst in range(1, len(scenario.agents)) for src in range(len(scenario.agents)) if src != dst]
    steps = [0, *(c.step for c in net.changes if 0 < c.step < scenario.n_steps)]
    out = []
    for step in steps:
        links = []
        for src, dst in pairs:
            p = net.params_at(src, dst, step)
            links.append(LinkSetting(src, dst, p.delay, p.jitter, p.loss, p.burst is not None))
        out.append(NetworkChange(step, tuple(links), net.self_delay))
    return out


def topology_change(msg: pb.Topology) -> TopologyChange:
    """A ``ctl/topology`` message as a :class:`TopologyChange`."""
    edges = tuple(sorted((int(e.dst), int(e.src), float(e.weight)) for e in msg.edges))
    return TopologyChange(int(msg.step), int(msg.graph_index), msg.graph_name, edges)


def network_change(msg: pb.NetworkUpdate) -> NetworkChange:
    """A ``ctl/network`` message as a :class:`NetworkChange`."""
    links = tuple(LinkSetting(int(x.src), int(x.dst), x.delay, x.jitter, x.loss, x.burst) for x in msg.links)
    return NetworkChange(int(msg.step), links, float(msg.self_delay))


def with_change(changes: list[NetworkChange], change: NetworkChange) -> None:
    """Append ``change`` to ``changes`` (in step order), merged into the last one when it is of the
    same step: a large update comes in parts (:func:`swarm.wire.network_updates`), a later one wins."""
    if changes and changes[-1].step == change.step:
        last = changes[-1]
        links = {(x.src, x.dst): x for x in last.links} | {(x.src, x.dst): x for x in change.links}
        changes[-1] = NetworkChange(change.step, tuple(links.values()), change.self_delay)
    else:
        changes.append(change)


def link_reports(msg: pb.Telemetry) -> Iterable[LinkReport]:
    """The ``LinkStat`` of a telemetry batch, reported at its last step."""
    step = int(msg.first_step) + int(msg.count) - 1
    for s in msg.links:
        yield LinkReport(
            step,
            int(msg.sender),
            int(s.src),
            int(s.received),
            int(s.lost),
            float(s.mean_age_steps),
            int(s.max_age_steps),
        )


def profile_report(msg: pb.Telemetry) -> ProfileReport:
    """The loop profile of a telemetry batch, reported at its last step."""
    p = msg.profile
    return ProfileReport(
        int(msg.first_step) + int(msg.count) - 1,
        int(msg.sender),
        float(p.wall_s),
        profile_seconds(p),
        float(p.cpu_user_s + p.cpu_system_s),
    )


def from_recording(path: str | Path, scenario: Scenario | None = None, trajectory: Trajectory | None = None) -> RunData:
    """Everything the view draws, read from a finished or cut recording (``trajectory``: the one
    already rebuilt from it, if the caller has it)."""
    scenario = scenario or scenario_from_recording(path)
    data = RunData(scenario, trajectory if trajectory is not None else replay_recording(path, scenario).trajectory)
    for rec in iter_messages(path, kinds=("topology", "network", "event", "telemetry")):
        msg = rec.msg
        if msg is None:
            continue
        if not data.run_id:
            data.run_id = rec.topic.split("/")[1]
        if isinstance(msg, pb.Topology):
            data.topology.append(topology_change(msg))
        elif isinstance(msg, pb.NetworkUpdate):
            data.network.append(network_change(msg))
        elif isinstance(msg, pb.Event):
            data.events.append(
                EventRow(int(msg.step), int(msg.sender), msg.kind, msg.text, tuple(int(a) for a in msg.agents))
            )
        elif isinstance(msg, pb.Telemetry):
            data.links.extend(link_reports(msg))
            if msg.HasField("profile"):
                data.profiles.append(profile_report(msg))
    data.topology.sort(key=lambda t: t.step)
    network, data.network = sorted(data.network, key=lambda n: n.step), []
    for change in network:
        with_change(data.network, change)
    data.events.sort(key=lambda e: e.step)  # stable: receive order within a step
    if not data.topology:
        data.topology = schedule_topology(scenario)
    if not data.network:
        data.network = scenario_network(scenario)
    return data
