"""A run's trajectory rebuilt from its MCAP recording, i.e. from what actually crossed the wire.

States ``x_k, z_k`` come from every agent's ``StateSample``; ``u, S, v, k_i`` and ``sigma`` from
its ``Telemetry`` batches. Steps an agent never published stay NaN (a cut run).
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.step_log import new_trajectory
from orchestrator.record.recording import iter_messages
from swarm.analysis.trajectory import Trajectory
from swarm.network.impairments import NetworkChange, NetworkSpec
from swarm.proto import swarm_pb2 as pb
from swarm.scenario.model import Scenario
from swarm.wire import codec as wire
from swarm.wire import keys


@dataclass
class Replay:
    trajectory: Trajectory
    states: dict[int, int]  # StateSamples recorded per agent
    telemetry_steps: dict[int, int]  # steps covered by Telemetry per agent
    malformed: int
    deadline_misses: dict[int, int]  # late steps per agent, summed over its processes (a crash's restart)
    links: dict[int, list[pb.LinkStat]]  # the last link statistics each follower reported
    received: dict[int, int]  # neighbour states each agent received, over every link it ever had
    rejected: dict[int, int]  # malformed or foreign samples each agent counted and dropped
    profiles: dict[int, pb.Profile]  # the last (cumulative) loop profile each agent reported


class _LinkCounts:
    """Per (receiver, sender): a link's ``received`` count is cumulative over the life of its buffer
    and starts again at 0 when the link is wired anew; a drop banks the previous life's count."""

    def __init__(self) -> None:
        self._banked: dict[tuple[int, int], int] = {}
        self._current: dict[tuple[int, int], int] = {}

    def add(self, agent: int, links: list[pb.LinkStat]) -> None:
        for lk in links:
            key, n = (agent, int(lk.src)), int(lk.received)
            if n < self._current.get(key, 0):
                self._banked[key] = self._banked.get(key, 0) + self._current[key]
            self._current[key] = n

    def per_agent(self, agents: list[int]) -> dict[int, int]:
        out = dict.fromkeys(agents, 0)
        for (agent, _), n in [*self._banked.items(), *self._current.items()]:
            out[agent] += n
        return out


def process_misses(batches: Sequence[tuple[int, int]], kills: Sequence[int] = ()) -> int:
    """Late steps of one agent from its telemetry ``(first_step, cumulative misses)``: the counter
    starts again with each new process, and a process killed at step ``s`` (``kills``) sent every
    batch of it before ``s``, its successor none."""
    bounds = sorted(kills)
    total = last = process = 0
    for first, count in sorted(batches):
        owner = bisect.bisect_right(bounds, first)
        if owner != process:
            total, last, process = total + last, 0, owner
        last = max(last, count)
    return total + last


def from_recording(path: str | Path, scenario: Scenario, kills: Mapping[int, Sequence[int]] | None = None) -> Replay:
    """The run in ``path``; ``kills``: the steps each agent's process was killed at (crashes by plan),
    after which a new process counts its deadline misses anew."""
    traj = new_trajectory(scenario)
    n = traj.n_steps
    states = {a.id: 0 for a in scenario.agents}
    tel_steps = {a.id: 0 for a in scenario.agents}
    batches: dict[int, list[tuple[int, int]]] = {}  # (first step, cumulative deadline misses) per agent
    links: dict[int, list[pb.LinkStat]] = {}
    profiles: dict[int, pb.Profile] = {}
    counts = _LinkCounts()
    rejected = {a.id: 0 for a in scenario.agents}
    malformed = 0
    for rec in iter_messages(path, kinds=("state", "telemetry")):
        agent = keys.agent_of(rec.topic)
        msg = rec.msg
        if msg is None or agent not in states:
            malformed += 1
            continue
        if isinstance(msg, pb.StateSample):
            if msg.sender != agent:
                continue
            for k, x, z in wire.state_rows(msg):  # one state, or a lookahead batch
                if k < n:
                    traj.x[agent][k] = x
                    traj.z[agent][k] = z
                    states[agent] += 1
        elif isinstance(msg, pb.Telemetry) and msg.sender == agent:
            k0, c, m = int(msg.first_step), int(msg.count), int(msg.m)
            c = min(c, n - k0)
            if c <= 0 or m == 0:
                continue
            width = traj.m
            for name, values in (("u", msg.u), ("s", msg.s), ("v", msg.v), ("gain", msg.gain)):
                arr = np.asarray(values, dtype=float)
                if arr.size >= c * m:
                    getattr(traj, name)[agent][k0 : k0 + c, :m] = arr[: c * m].reshape(c, m)[:, :width]
            if agent == 0 and len(msg.sigma) >= c:
                traj.sigma[k0 : k0 + c] = np.asarray(msg.sigma[:c], dtype=np.int64)
            tel_steps[agent] += c
            batches.setdefault(agent, []).append((k0, int(msg.deadline_misses)))
            rejected[agent] = max(rejected[agent], int(msg.malformed))
            counts.add(agent, list(msg.links))
            if msg.links:
                links[agent] = list(msg.links)
            if msg.HasField("profile") and (agent not in profiles or msg.profile.steps >= profiles[agent].steps):
                profiles[agent] = msg.profile
    misses = {a: process_misses(b, (kills or {}).get(a, ())) for a, b in batches.items()}
    return Replay(traj, states, tel_steps, malformed, misses, links, counts.per_agent(list(states)), rejected, profiles)


def network_from_recording(path: str | Path, scenario: Scenario) -> NetworkSpec:
    """The impairments a run actually applied: its scenario's, plus every recorded NetworkUpdate.

    Each update after step 0 becomes a change setting every directed link it lists, so a
    reference run with this network reproduces a run whose impairments were changed live.
    """
    changes = list(scenario.network.changes)
    for rec in iter_messages(path, kinds=("network",)):
        msg = rec.msg
        if isinstance(msg, pb.NetworkUpdate) and msg.step > 0 and msg.sender == keys.ORCHESTRATOR_ID:
            links = {(int(lk.src), int(lk.dst)): wire.link_params(lk) for lk in msg.links if not lk.is_default}
            changes.append(NetworkChange(int(msg.step), None, links))
    net = scenario.network
    return NetworkSpec(net.default, net.links, net.self_delay, tuple(sorted(changes, key=lambda c: c.step)))
