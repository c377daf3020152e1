"""What lets a hundred robots share a host: network updates that fit one frame, the launch window,
the lease, telemetry that shows its progress, and the report of a run that never got to step 0."""

from __future__ import annotations

import time
import tomllib
from pathlib import Path

import pytest
import tomli_w

from agents import session
from agents.wire.telemetry import TELEMETRY_BATCH, TELEMETRY_WALL_S, TelemetryBuffer
from orchestrator.conduct import swarm_run
from orchestrator.launch.scenario_choice import paper_path
from orchestrator.results.summary import agent_ranges
from orchestrator.view.view_data import LinkSetting, NetworkChange, with_change
from swarm import host
from swarm.network.rewiring import Planner
from swarm.scenario.generate import generated
from swarm.scenario.model import Scenario, load
from swarm.wire import codec


def _ring(tmp_path: Path, followers: int, delay: float = 0.0) -> Scenario:
    table = generated(tomllib.loads(paper_path().read_text()), "ring", followers, seed=1)
    table["network"] = {**table.get("network", {}), "delay": delay, "jitter": delay / 2}
    path = tmp_path / "ring.toml"
    path.write_text(tomli_w.dumps(table))
    return load(path)


@pytest.mark.parametrize(("followers", "delay"), [(3, 0.0), (100, 0.02)])
def test_network_updates_fit_a_frame_and_add_up_to_every_link(tmp_path: Path, followers: int, delay: float) -> None:
    sc = _ring(tmp_path, followers, delay)
    n = len(sc.agents)
    parts = codec.network_updates(sc.network, n, 0, sc.h, 255)
    whole = codec.network_update(sc.network, n, 0, sc.h, 255)
    assert [link for part in parts for link in part.links] == list(whole.links)
    # Every part fits the bound (a receiver's own links may not be split), every receiver in one part.
    assert all(len(p.SerializeToString()) <= codec.UPDATE_BYTES for p in parts)
    receivers = [{int(link.dst) for link in p.links} for p in parts]
    assert sum(len(r) for r in receivers) == n
    if len(whole.SerializeToString()) > codec.UPDATE_BYTES:
        assert len(parts) > 1


def test_the_views_merge_an_update_sent_in_parts() -> None:
    a, b, c = (LinkSetting(s, d, 0.01 * s, 0.0, 0.0, False) for s, d in ((1, 0), (2, 0), (1, 2)))
    changes: list[NetworkChange] = []
    with_change(changes, NetworkChange(0, (a, b), 0.0))
    with_change(changes, NetworkChange(0, (c,), 0.0))
    later = LinkSetting(1, 0, 0.5, 0.0, 0.0, False)
    with_change(changes, NetworkChange(7, (later,), 0.0))
    assert changes == [NetworkChange(0, (a, b, c), 0.0), NetworkChange(7, (later,), 0.0)]


def test_a_planner_that_never_started_has_no_segments(tmp_path: Path) -> None:
    """A run that stopped before its first graph was announced (it raised inside a strict zip)."""
    assert Planner(_ring(tmp_path, 3), 0).segments() == []


def test_agents_not_ready_are_named_as_ranges() -> None:
    assert agent_ranges([5]) == "agent 5"
    assert agent_ranges([7, 0, 1, 2, 5, 8]) == "agents 0-2, 5, 7-8"


def test_the_launch_window_is_per_core_and_a_mesh_launches_everyone() -> None:
    cores = host.cores()
    assert swarm_run.launch_window(None, 101, mesh=False) == swarm_run.LAUNCH_WINDOW_PER_CORE * cores
    assert swarm_run.launch_window(3, 101, mesh=False) == 3
    assert swarm_run.launch_window(0, 101, mesh=False) == 101
    assert swarm_run.launch_window(3, 101, mesh=True) == 101


def test_the_lease_grows_with_the_processes_per_core(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(session.LEASE_ENV, raising=False)
    cores = host.cores()
    assert swarm_run.lease_ms(4) == session.DEFAULT_LEASE_MS
    assert swarm_run.lease_ms(104 * cores) == 104 * swarm_run.LEASE_MS_PER_PROCESS_PER_CORE
    monkeypatch.setenv(session.LEASE_ENV, "2500")  # the user's choice wins
    assert swarm_run.lease_ms(104 * cores) == 2500
    monkeypatch.setenv(session.LEASE_ENV, "soon")
    with pytest.raises(ValueError, match="SWARM_LEASE_MS='soon'"):
        session.lease_from_env()


def test_a_telemetry_batch_is_due_when_full_or_old() -> None:
    buf = TelemetryBuffer(1, 0.001)
    assert not buf.due
    buf.count, buf.opened = 1, 0.0  # opened long ago
    assert buf.due
    buf.count, buf.opened = TELEMETRY_BATCH - 1, time.monotonic()
    assert not buf.due  # young and short: unless TELEMETRY_WALL_S passes
    buf.count = TELEMETRY_BATCH
    assert buf.due
    assert TELEMETRY_WALL_S <= 1.0
