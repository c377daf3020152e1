"""Impairment changes during a real swarm run, scheduled and live: applied, recorded, reproducible."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import tomli_w

from orchestrator.commands.run import impair
from orchestrator.record import recording
from swarm.analysis.trajectory import Trajectory
from swarm.network.impairments import LinkParams
from swarm.scenario.model import load
from tests.support import (
    REPO,
    assert_same,
    kill_run,
    no_orphans,
    reference_of,
    router_endpoint,
    up,
    up_background,
    wait_for_pid,
    wait_for_recorded_states,
)

pytestmark = pytest.mark.slow


def test_scheduled_impairment_change_is_applied_recorded_and_reproducible(tmp_path: Path) -> None:
    import tomllib

    table = tomllib.loads((REPO / "scenarios" / "paper.toml").read_text())
    table["run"]["duration"] = 2.0
    table["network"]["changes"] = [
        {"at": 1.0, "delay": 0.03, "loss": 0.2},
        {"at": 1.5, "links": [{"from": 0, "to": 1, "delay": 0.0}]},
    ]
    path = tmp_path / "changes.toml"
    path.write_text(tomli_w.dumps(table))
    out = tmp_path / "changes"
    res = up("--scenario", str(path), "--run", "t-change", "--out", str(out), "--no-figures")
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-change")
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))
    updates = [m.msg for m in recording.iter_messages(out / "run.mcap", kinds=("network",))]
    assert [u.step for u in updates] == [0, 1000, 1500]
    by_link = {(link.src, link.dst): link for link in updates[2].links}
    assert by_link[(0, 1)].delay == 0.0 and by_link[(2, 1)].delay == 0.03 and by_link[(2, 1)].loss == 0.2
    applied = [e for e in recording.events(out / "run.mcap") if e.kind == "network"]
    assert {e.sender for e in applied} >= {1, 2, 3, 65535}


IMPAIR_FLAGS = ("--delay", "30ms", "--loss", "0.2")


def _ask_with_the_command(run: str, endpoint: str, secrets: Path) -> None:
    """``orchestrator impair``, a process of its own (started now: on a loaded machine its start-up
    lets a lockstep run go on for seconds)."""
    asked = subprocess.run(
        [sys.executable, "-m", "orchestrator", "impair", "--run", run, "--connect", endpoint]
        + ["--credentials", str(secrets), *IMPAIR_FLAGS],
        cwd=REPO,
        text=True,
        capture_output=True,
        timeout=60,
    )
    assert asked.returncode == 0, asked.stdout + asked.stderr


def _live_change_run(
    tmp_path: Path, run: str, *flags: str, session_ahead: bool = False, before_step: int = 10_000
) -> Path:
    """A 10 s paper run in which the operator sets 30 ms and 20 % loss on every link once the swarm
    steps (with ``orchestrator impair``, or with ``session_ahead`` from an operator session opened
    while the swarm starts: the change then lands within a window or two of the ask, whatever the
    load), before ``before_step``; checked against the reference replayed with the change as recorded."""
    from dataclasses import replace

    from orchestrator.conduct import reference
    from orchestrator.conduct import request as live_request
    from orchestrator.record.replay import network_from_recording

    out = tmp_path / run
    proc = up_background("--duration", "10.0", *flags, "--run", run, "--out", str(out), "--no-figures")
    session = None
    try:
        wait_for_pid(f"agents follower --id 3 --run {run}")
        endpoint = router_endpoint(run)
        target = live_request.RunTarget(run, endpoint, str(out / "secrets"))
        if session_ahead:
            session = live_request.open_session(target)
        # Ask once the swarm is stepping (not after a fixed sleep: on a loaded machine a short run could
        # be over, or not yet started, by then).
        wait_for_recorded_states(out / "run.mcap", agents=4, steps=100)
        if session is None:
            _ask_with_the_command(run, endpoint, out / "secrets")
        else:
            update = impair.network_update(LinkParams(delay=0.03, loss=0.2))  # what IMPAIR_FLAGS ask for
            live_request.put(session, target, "impair", update.SerializeToString())
        text, _ = proc.communicate(timeout=240)
    finally:
        if session is not None:
            session.close()
        if proc.poll() is None:
            proc.kill()
        kill_run(run)
    assert proc.returncode == 0, text
    doc = json.loads((out / "metrics.json").read_text())
    assert len(doc["live_network_changes"]) == 1
    step = doc["live_network_changes"][0]
    assert 0 < step < before_step
    sc = load(out / "scenario.toml")
    net = network_from_recording(out / "run.mcap", sc)
    assert net.params_at(0, 1, step).delay == 0.03 and net.params_at(0, 1, step - 1).delay == 0.0
    replayed = reference.run(replace(sc, network=net), lead=doc["lead_steps"]).trajectory
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), replayed)
    return out


def test_live_impairment_change_is_applied_recorded_and_replayable(tmp_path: Path) -> None:
    _live_change_run(tmp_path, "t-live")


def test_a_robot_restarted_after_a_live_change_uses_it_too(tmp_path: Path) -> None:
    """Follower 2 crashes at 8 s and a new process takes over at 9 s: it is told the impairments in
    force (changed live), so the run is still the replayed reference's, bit for bit."""
    table = tomllib.loads((REPO / "scenarios" / "paper.toml").read_text())
    table["faults"] = [{"at": 8.0, "agent": 2, "kind": "crash", "until": 9.0}]
    scenario = tmp_path / "restart.toml"
    scenario.write_text(tomli_w.dumps(table))
    # the change must land before the crash at step 8000: a session opened ahead, not a process
    # started late (beside a second suite the command's change landed at step 9500)
    out = _live_change_run(
        tmp_path, "t-live-restart", "--scenario", str(scenario), session_ahead=True, before_step=8000
    )
    doc = json.loads((out / "metrics.json").read_text())
    assert [(o["from_step"], o["until_step"]) for o in doc["faults"]["out"]["2"]] == [(8000, 9000)]
